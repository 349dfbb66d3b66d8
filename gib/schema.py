"""One schema per artifact, and the one reader each artifact is read through (issue #50).

A schema names every field of an artifact with its kind (a number, a string, an array, an HDF5 group or
dataset, ...), its dtype, its shape, its range and whether it must be finite. Shapes relate fields by
name: "N" is bound by the first field that has it and must agree in every other ("N+" also requires
N >= 1). A size bound is checked against each array's declared shape (an .npz member's header, an HDF5
dataset's shape) before anything is read into memory. What a single field cannot say (episode ends that
increase, subtasks that tile a demo) is a rule of the schema.

    MASK, BED, SEGMENTS     the .npz of 04, 02 and 03            load_npz_as(SCHEMA, path)
    DETECT, EVAL            the JSON of 04 and 06                load_json_as(SCHEMA, path)
    CHECKPOINT              05's policy checkpoint               check(CHECKPOINT, ck, path)
    BED_CHECKPOINT          02's encoder checkpoint              check(BED_CHECKPOINT, ck, path)
    DEMOS_DATA, DEMO        a robomimic HDF5's data group, demo  check_h5(DEMO, group, ...)
    BOUNDS_ROW              a row of 03's --bounds CSV           read_bounds_csv(path, ...)
    gib.lerobot.INFO, EPISODE   a LeRobotDataset's meta/info.json and meta/episodes rows (gib/lerobot.py)

A bad field is one line: the file, the field, what it holds and what it must be, and the fix.
The readers in gib/io.py (load_demos, load_mask), gib/score_cli.py, gib/report.py and gib/diffusion.py
call these; a new field is added here, not checked by hand where it is used.
"""
from __future__ import annotations

import copy
import json
import math
import numbers
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gib.io import OBS_WIDTHS, UserError, _num, _refuse_constant, parse_json

MAX_DATASET_BYTES = 2**33   # 8 GiB: a declared shape beyond it is a lie or a mistake, refused before any read
MAX_TEXT_BYTES = 2**26      # 64 MiB: far beyond any JSON or CSV this project writes or reads


@dataclass(frozen=True)
class Field:
    """One field. kind: 'int', 'real', 'str', 'dict', 'str_list', 'int_list', 'real_list', 'array' (numbers),
    'strings' (an array of str), 'list' (each item an `each`), 'tensor' (a torch float tensor), 'json' (text holding `inner`; HDF5 attributes),
    'group' / 'dataset' (HDF5). shape: for lists, arrays, tensors and datasets, a tuple of dims (an int, a
    name bound across fields, None for any; '...' last for any trailing dims). dim: an int field's value
    binds that name. lo / hi bound numbers (every entry of an array). finite: floats must be finite."""
    kind: str
    shape: tuple | None = None
    lo: float | None = None
    hi: float | None = None
    dtype: str = "iufb"
    choices: tuple | None = None
    optional: bool = False
    null: bool = False
    default: Any = None
    finite: bool = True
    dim: str | None = None
    inner: "Field | None" = None
    fields: "Schema | None" = None
    each: "Field | None" = None


@dataclass(frozen=True)
class Schema:
    """An artifact (or a part of one): its fields, its HDF5 attributes, and rules relating fields, each
    rule a function (record, context) -> None or the problem in words."""
    name: str
    fix: str
    fields: dict = field(default_factory=dict)
    attrs: dict = field(default_factory=dict)
    rules: tuple = ()


def _shown(v) -> str:
    if isinstance(v, np.ndarray) and (v.size > 4 or (v.size == 0 and v.ndim > 1)):
        return f"an array of shape {v.shape} and type {v.dtype}"
    if type(v).__module__.startswith("torch"):
        return f"a {type(v).__name__} of shape {tuple(getattr(v, 'shape', ()))}"
    return repr(v.tolist() if isinstance(v, np.ndarray) else v)[:60]


def _range(f: Field) -> str:
    if f.lo is None and f.hi is None:
        return ""
    return f" in [{'-inf' if f.lo is None else _num(f.lo)}, {'inf' if f.hi is None else _num(f.hi)}]"


def _shape_text(spec, dims) -> str:
    out = []
    for s in spec:
        s2 = s.rstrip("+") if isinstance(s, str) else s
        name = s2 + (" >= 1" if s != s2 else "") if isinstance(s, str) else s2
        out.append("..." if s == "..." else "n" if s is None else str(dims.get(s2, name)) if isinstance(s, str) else str(s))
    return "(" + ", ".join(out) + ("," if len(out) == 1 else "") + ")"


def _bind_shape(spec, shape, dims) -> bool:
    """Does shape fit spec? Binds the named dims into dims only when it does."""
    spec = tuple(spec)
    rest = spec[-1:] == ("...",)
    fixed = spec[:-1] if rest else spec
    if len(shape) < len(fixed) or (not rest and len(shape) != len(fixed)):
        return False
    new = {}
    for s, n in zip(fixed, shape):
        if isinstance(s, int) and n != s:
            return False
        if isinstance(s, str):
            name = s.rstrip("+")
            if s.endswith("+") and n < 1:
                return False
            have = new.get(name, dims.get(name))
            if have is not None and have != n:
                return False
            new[name] = n
    dims.update(new)
    return True


def _dtype_word(kinds: str) -> str:
    return "floats" if kinds == "f" else "integers" if set(kinds) <= set("iub") else "numbers"


def _fail(label, value, expected, fix):
    raise UserError(f"{label} is {_shown(value)}, expected {expected}" + (f": {fix}" if fix else ""))


def check_value(f: Field, v, label: str, fix: str = "", dims: dict | None = None):
    """One value against its field; returns it as a plain value (an array for 'array'/'strings').
    label names the file and the field ('m.npz: rho'); dims: the named dims bound so far (updated)."""
    dims = {} if dims is None else dims
    if v is None and f.null:
        return None
    rng = _range(f)
    if f.kind in ("int", "real", "str") and isinstance(v, np.ndarray) and v.shape == ():
        v = v.item()
    if isinstance(v, np.generic):
        v = v.item()
    if f.kind == "int":
        if isinstance(v, bool) or not isinstance(v, numbers.Integral) or not _in(f, v):
            _fail(label, v, "an integer" + rng, fix)
        v = int(v)
        if f.dim:
            if dims.get(f.dim, v) != v:
                _fail(label, v, f"{dims[f.dim]} ({f.dim}, as the other fields have it)", fix)
            dims[f.dim] = v
        return v
    if f.kind == "real":
        if isinstance(v, bool) or not isinstance(v, numbers.Real) or not _finite(v) or not _in(f, v):
            _fail(label, v, "a finite number" + rng, fix)
        return float(v)
    if f.kind == "str":
        if not isinstance(v, str) or (f.choices is not None and v not in f.choices):
            _fail(label, v, "a string" + (f" among {list(f.choices)}" if f.choices is not None else ""), fix)
        return v
    if f.kind == "dict":
        if not isinstance(v, dict):
            _fail(label, v, "a mapping (a JSON object)", fix)
        if f.fields is not None:
            v = {**v, **check(f.fields, v, label, dims=dims, fix=fix, sep=".")}
        if f.each is not None:
            v = {k: check_value(f.each, x, f"{label}.{k}", fix, dims) for k, x in v.items()}
        return v
    if f.kind == "list":
        if not isinstance(v, list):
            _fail(label, v, "a list", fix)
        return [check_value(f.each, x, f"{label}[{i}]", fix, dims) for i, x in enumerate(v)] if f.each else v
    if f.kind in ("str_list", "int_list", "real_list"):
        item = {"str_list": "strings", "int_list": "integers", "real_list": "finite numbers"}[f.kind]
        ok = isinstance(v, (list, tuple)) and all(
            isinstance(x, str) if f.kind == "str_list" else
            (not isinstance(x, bool) and isinstance(x, numbers.Integral if f.kind == "int_list" else numbers.Real)
             and _finite(x) and _in(f, x)) for x in v)
        if not ok or (f.choices is not None and not all(x in f.choices for x in v)) or (
                f.shape is not None and not _bind_shape(f.shape, (len(v),), dims)):
            n = "" if f.shape is None else f"{_shape_text(f.shape, dims)[1:-2]} "
            _fail(label, v, f"a list of {n}{item}" + (rng if f.kind != "str_list" else "")
                  + (f" among {list(f.choices)}" if f.choices is not None else ""), fix)
        return list(v)
    if f.kind in ("array", "strings"):
        try:
            a = v if isinstance(v, np.ndarray) else np.asarray(v) if isinstance(v, (list, tuple, numbers.Number)) else None
        except ValueError:   # a ragged list
            a = None
        what = ("strings" if f.kind == "strings" else _dtype_word(f.dtype)) + (
            f" of shape {_shape_text(f.shape, dims)}" if f.shape is not None else "") + rng
        kinds = "U" if f.kind == "strings" else f.dtype
        if a is None or a.dtype.kind not in kinds or (f.shape is not None and not _bind_shape(f.shape, a.shape, dims)):
            _fail(label, v, what, fix)
        if f.finite and a.dtype.kind == "f" and not np.isfinite(a).all():
            n = int(a.size - np.isfinite(a).sum())
            raise UserError(f"{label} has {n} NaN/Inf value{'s' * (n > 1)} among {a.size}, expected finite {what}"
                            + (f": {fix}" if fix else ""))
        if f.kind == "array" and a.size and not (_in(f, np.nanmin(a)) and _in(f, np.nanmax(a))):
            if a.size <= 4:
                _fail(label, v, what, fix)
            raise UserError(f"{label} has values in [{_num(np.nanmin(a).item())}, {_num(np.nanmax(a).item())}], "
                            f"expected {what}" + (f": {fix}" if fix else ""))
        return a
    if f.kind == "tensor":
        import torch

        if not (isinstance(v, torch.Tensor) and v.layout == torch.strided and v.is_floating_point()
                and (f.shape is None or _bind_shape(f.shape, tuple(v.shape), dims))):
            want = f" of shape {_shape_text(f.shape, dims)}" if f.shape is not None else ""
            raise UserError(f"{label} is not {want and 'floats' + want or 'a float tensor'}: {fix}")
        if f.finite and not torch.isfinite(v).all():
            raise UserError(f"{label} holds NaN/Inf: {fix}")
        return v
    if f.kind == "json":
        try:
            raw = v.decode() if isinstance(v, bytes) else v
        except UnicodeDecodeError:
            raise UserError(f"{label} is not UTF-8 text: {fix}") from None
        if not isinstance(raw, str):
            _fail(label, v, "JSON text", fix)
        try:
            parsed = json.loads(raw, parse_constant=_refuse_constant)
        except (ValueError, RecursionError):
            raise UserError(f"{label} is not JSON ({raw[:40]!r}): {fix}") from None
        return check_value(f.inner, parsed, label, fix, dims)
    raise ValueError(f.kind)   # pragma: no cover


def _finite(x) -> bool:
    try:
        return math.isfinite(x)
    except OverflowError:   # an integer too large for a float (a JSON number of 400 digits)
        return False


def _in(f: Field, x) -> bool:
    return (f.lo is None or x >= f.lo) and (f.hi is None or x <= f.hi)


def check(schema: Schema, rec, where, dims: dict | None = None, fix: str | None = None, context=None,
          require=(), sep=": ") -> dict:
    """A record (a dict, an NpzFile's arrays, a checkpoint) against its schema: every field present (or optional),
    of its kind, shape and range; then the rules. Returns {field: checked value} (an absent optional field: its
    default). require: optional fields this reader needs. One-line UserError naming `where` and the field."""
    fix = schema.fix if fix is None else fix
    dims = {} if dims is None else dims
    if not isinstance(rec, dict):
        raise UserError(f"{where} is {_shown(rec)}, not {schema.name}: {fix}")
    missing = [k for k, f in schema.fields.items() if k not in rec and (not f.optional or k in require)]
    if missing:
        raise UserError(f"{where} lacks keys {missing} ({schema.name}): {fix}")
    out = {}
    for k, f in schema.fields.items():
        out[k] = check_value(f, rec[k], f"{where}{sep}{k}", fix, dims) if k in rec else copy.deepcopy(f.default)
    for rule in schema.rules:
        problem = rule(out, {**(context or {}), "dims": dims})
        if problem:
            raise UserError(f"{where}{sep}{problem}: {fix}")
    return out


# ----------------------------------------------------------------------------
# reading through a schema: .npz, JSON, CSV (size bounds before anything is read)
# ----------------------------------------------------------------------------
def npz_declared(path) -> dict:
    """{key: (shape, dtype)} of an .npz's members, from their .npy headers alone (nothing else is read)."""
    out = {}
    with zipfile.ZipFile(path) as z:
        for name in z.namelist():
            with z.open(name) as fh:
                version = np.lib.format.read_magic(fh)
                read = np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
                shape, _, dtype = read(fh, max_header_size=10_000)
            out[name[:-4] if name.endswith(".npy") else name] = (shape, dtype)
    return out


def _declared_bytes(shape, dtype) -> float:
    return float(np.prod(shape, dtype=np.float64)) * max(np.dtype(dtype).itemsize, 1)


def load_npz_as(schema: Schema, path, made_by: str, dims=None, context=None, require=()) -> dict:
    """An .npz artifact through its schema. Each member's declared shape is bounded before any is read; the
    file must be an .npz without pickles. Returns the checked fields and its other members as they are."""
    from gib.io import require_file

    p = require_file(path, made_by)
    try:
        declared = npz_declared(p)
        for key, (shape, dtype) in declared.items():
            if dtype.hasobject:
                raise UserError(f"{p}: {key} holds Python objects (a pickle), not an array: not {schema.name}: "
                                f"rerun {made_by}")
            if _declared_bytes(shape, dtype) > MAX_DATASET_BYTES:
                raise UserError(f"{p}: {key} declares shape {shape} ({dtype}), over {MAX_DATASET_BYTES >> 30} GiB: "
                                f"not {schema.name}: rerun {made_by}")
        total = sum(_declared_bytes(*v) for v in declared.values())
        if total > MAX_DATASET_BYTES:
            raise UserError(f"{p}: its members declare {total / 2**30:.0f} GiB in all, over {MAX_DATASET_BYTES >> 30} "
                            f"GiB: not {schema.name}: rerun {made_by}")
        with np.load(p, allow_pickle=False) as f:
            rec = {k: f[k] for k in f.files}
    except UserError:
        raise
    except Exception as e:   # corrupt, not an npz, a pickled member
        raise UserError(f"{p} is not a readable .npz ({e.__class__.__name__}): rerun {made_by}") from None
    return {**rec, **check(schema, rec, str(p), dims=dims, context=context, require=require)}


def read_text(path, what: str, fix: str) -> str:
    p = Path(path)
    try:
        if p.stat().st_size > MAX_TEXT_BYTES:
            raise UserError(f"{p} is {p.stat().st_size >> 20} MiB, not {what}: {fix}")
        return p.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as e:
        raise UserError(f"{p} cannot be read as {what} ({e.__class__.__name__}): {fix}") from None


def load_json_as(schema: Schema, path, require=(), fix=None, context=None) -> dict:
    """A JSON artifact through its schema (NaN, Infinity and a too-deep nesting refused, size bounded)."""
    fix = schema.fix if fix is None else fix
    text = read_text(path, schema.name, fix)   # the size bound and the encoding
    try:
        r = parse_json(text)
    except ValueError as e:
        raise UserError(f"{path} is not {schema.name} ({e.__class__.__name__}: {str(e)[:60]}): {fix}") from None
    if not isinstance(r, dict):
        raise UserError(f"{path} is not {schema.name} (a JSON object): {fix}")
    return {**r, **check(schema, r, str(path), fix=fix, context=context, require=require)}


def check_weights_fit(build, state_dict, label: str, fix: str) -> None:
    """A checkpoint's weights against the network its config builds, built on torch's meta device (no memory):
    the same names and shapes. A config that would build a huge network, or another one than its weights, is
    refused before anything is allocated."""
    import torch

    try:
        with torch.device("meta"):
            want = {k: tuple(v.shape) for k, v in build().state_dict().items()}
    except Exception as e:   # a config no network can be built from
        raise UserError(f"{label}: its config builds no network ({e.__class__.__name__}: {str(e)[:60]}): {fix}") from None
    have = {k: tuple(v.shape) for k, v in state_dict.items() if isinstance(v, torch.Tensor)}
    if want != have:
        odd = sorted(set(want) ^ set(have)) or [k for k in want if want[k] != have[k]]
        raise UserError(f"{label}: its weights do not fit the network its config builds ({odd[0]}: "
                        f"{have.get(odd[0], 'none')} in the file, {want.get(odd[0], 'none')} from the config): {fix}")


# ----------------------------------------------------------------------------
# HDF5: kinds, links and declared sizes, before any data is read
# ----------------------------------------------------------------------------
def check_h5(schema: Schema, g, p, where: str, dims: dict, layout: str = "robomimic layout") -> dict:
    """An HDF5 group against its schema without reading its datasets: every member a group or a dataset as
    the schema says (no soft or external link anywhere), each dataset's dtype and declared shape (dims bound
    across members), no dataset over MAX_DATASET_BYTES; the group's attributes checked and returned."""
    import h5py

    if not isinstance(g, h5py.Group):
        raise UserError(f"{p}: {where} is a dataset, not a group of {schema.name} ({layout})")
    for key in schema.fields:
        if key != "*" and key not in g and not schema.fields[key].optional:
            raise UserError(f"{p}: {where} lacks '{key}' ({schema.name}): {schema.fix}")
    for key in [k for k in schema.fields if k in g] + [k for k in g.keys() if k not in schema.fields]:
        link = g.get(key, getlink=True)
        if isinstance(link, (h5py.SoftLink, h5py.ExternalLink)):
            raise UserError(f"{p}: {where}/{key} is a link ({type(link).__name__}), not data: store the array itself")
        f = schema.fields.get(key, schema.fields.get("*"))
        item = g[key]
        if not isinstance(item, (h5py.Group, h5py.Dataset)):
            raise UserError(f"{p}: {where}/{key} is a {type(item).__name__}, not data ({layout})")
        is_group = isinstance(item, h5py.Group)
        if f is not None and f.kind in ("group", "dataset") and is_group != (f.kind == "group"):
            raise UserError(f"{p}: {where}/{key} is a {'group' if is_group else 'dataset'}, expected a {f.kind} "
                            f"({layout})")
        if is_group:
            sub = f.fields if f is not None and f.fields is not None else Schema(schema.name, schema.fix)
            check_h5(sub, item, p, f"{where}/{key}", dims, layout)
            continue
        if _declared_bytes(item.shape, item.dtype) > MAX_DATASET_BYTES:
            raise UserError(f"{p}: {where}/{key} declares shape {item.shape} ({item.dtype}), over "
                            f"{MAX_DATASET_BYTES >> 30} GiB: not a demonstration array")
        if f is None or f.kind != "dataset":
            continue
        if item.dtype.kind not in f.dtype:
            raise UserError(f"{p}: {where}/{key} holds {item.dtype} values, not numbers: {schema.fix}")
        if f.shape is not None and not _bind_shape(f.shape, item.shape, dims):
            raise UserError(f"{p}: {where}/{key} " + _shape_problem(f.shape, item.shape, dims) + f": {schema.fix}")
    return check_attrs(schema, g.attrs, p, where, dims)


def _shape_problem(spec, shape, dims) -> str:
    """Why a dataset's declared shape does not fit its field, in words."""
    T = dims.get("T")
    if spec[0] == "T" and T is not None and (not shape or shape[0] != T):
        return (f"has {shape[0] if shape else 0} steps but the demo's actions have {T}: every array of a demo "
                "has one row per step")
    if spec[0] == "T" and shape and shape[0] == T:
        return f"has rows of shape {tuple(shape[1:])}, expected {_shape_text(spec[1:], dims)}"
    return f"has shape {tuple(shape)}, expected {_shape_text(spec, dims)}"


def check_attrs(schema: Schema, attrs, p, where, dims) -> dict:
    out = {}
    for key, f in schema.attrs.items():
        if key not in attrs:
            if not f.optional:
                raise UserError(f"{p}: {where} lacks the attribute {key!r} ({schema.name}): {schema.fix}")
            out[key] = copy.deepcopy(f.default)
            continue
        v = attrs[key]
        if f.kind == "str" and isinstance(v, bytes):
            v = v.decode(errors="replace")
        out[key] = check_value(f, v, f"{p}: {where}.attrs[{key!r}]", schema.fix, dims)
    for rule in schema.rules:
        problem = rule(out, {"dims": dims})
        if problem:
            raise UserError(f"{p}: {where}.{problem}: {schema.fix}")
    return out


def read_dataset(f: Field, ds, label, fix, dims):
    """A dataset's data, read, then checked against its field: numbers (whatever else the layout allows there),
    finite, in range."""
    numbers_only = "".join(c for c in f.dtype if c in "iufb")
    return check_value(Field("array", f.shape, f.lo, f.hi, numbers_only, finite=f.finite), ds[()], label, fix, dims)


def check_h5_values(schema: Schema, g, p, where: str, fix: str) -> None:
    """Every dataset under an HDF5 group (its structure checked by check_h5), read one at a time: numbers or
    strings, floats finite, a field's range held (a demo's beta in [0, 1]). For a copy of all of it (the export)."""
    import h5py

    for key in g.keys():
        item = g[key]
        f = schema.fields.get(key, schema.fields.get("*"))
        if isinstance(item, h5py.Group):
            check_h5_values(f.fields if f is not None and f.fields is not None else Schema(schema.name, fix),
                            item, p, f"{where}/{key}", fix)
            continue
        if item.dtype.kind not in "iufbSUO":
            raise UserError(f"{p}: {where}/{key} holds {item.dtype} values: {fix}")
        a = item[()]
        if item.dtype.kind == "f" and not np.isfinite(a).all():
            raise UserError(f"{p}: {where}/{key} holds NaN/Inf: {fix}")
        if f is not None and f.kind == "dataset" and np.size(a) and not (_in(f, np.min(a)) and _in(f, np.max(a))):
            raise UserError(f"{p}: {where}/{key} must be numbers{_range(f)}: {fix}")


# ----------------------------------------------------------------------------
# 03's --bounds CSV: the boundaries a user already has
# ----------------------------------------------------------------------------
def _int_or_text(v: str):
    try:
        return int(v)
    except ValueError:
        return v


def _inside(r, c):
    T = c["lengths"].get(r["demo"])
    if T is not None and not r["start"] <= r["end"] <= T:
        return f"[{r['start']}, {r['end']}) is not inside {r['demo']}'s {T} steps"
    return None


BOUNDS_ROW = Schema("a row of demo,subtask,start,end", "", {
    "demo": Field("str"), "subtask": Field("str"), "start": Field("int", lo=0), "end": Field("int", lo=0),
}, rules=(_inside,))


def read_bounds_csv(path, names, lengths, subtask_names) -> np.ndarray:
    """bounds (N, k, 2) from a CSV with the header `demo,subtask,start,end`, one row per (demo, subtask):
    start and end are steps [start, end) inside the demo. A subtask without a row is absent
    (start == end == T): only the last subtasks of a demo can be left out so; give a missing middle one a row
    with start == end. The rows of a demo must tile its steps (checked by main). Blank lines are skipped."""
    import csv

    index = {n: i for i, n in enumerate(names)}
    col = {n: j for j, n in enumerate(subtask_names)}
    bounds = np.stack([np.full((len(subtask_names), 2), t, dtype=np.int64) for t in lengths])
    seen = set()
    text = read_text(path, "a CSV of demo,subtask,start,end", "give a CSV of demo,subtask,start,end")
    rows = [(n, r) for n, r in enumerate(csv.reader(text.splitlines()), start=1) if any(c.strip() for c in r)]
    if not rows or [c.strip() for c in rows[0][1]] != ["demo", "subtask", "start", "end"]:
        raise UserError(f"--bounds {path}: the first line must be the header demo,subtask,start,end")
    for line, row in rows[1:]:
        where = f"--bounds {path} line {line}"
        if len(row) != 4:
            raise UserError(f"{where}: {len(row)} fields, expected 4 (demo,subtask,start,end)")
        demo, sub, a, b = (c.strip() for c in row)
        r = check(BOUNDS_ROW, dict(demo=demo, subtask=sub, start=_int_or_text(a), end=_int_or_text(b)), where,
                  fix="steps are integers [start, end) inside the demo", context=dict(lengths=dict(zip(names, lengths))))
        a, b = r["start"], r["end"]
        if demo not in index:
            raise UserError(f"{where}: demo {demo!r} is not in the HDF5 (its demos: {names[0]} ...)")
        if sub not in col:
            raise UserError(f"{where}: subtask {sub!r} is not one of {' '.join(subtask_names)} (--subtasks)")
        if (demo, sub) in seen:
            raise UserError(f"{where}: {demo} {sub} is given twice")
        seen.add((demo, sub))
        i = index[demo]
        bounds[i, col[sub]] = (a, b)
    missing = [n for i, n in enumerate(names) if not any((n, s) in seen for s in subtask_names)]
    if missing:
        raise UserError(f"--bounds {path} has no row for {len(missing)} demos ({missing[0]} ...): give every demo's subtasks")
    return bounds


# ----------------------------------------------------------------------------
# the schemas
# ----------------------------------------------------------------------------
def _increasing_ends(r, c):
    ends = r["episode_ends"]
    if np.any(np.diff(ends.astype(np.int64)) < 1):
        return "episode_ends must be increasing integers (one per demo)"
    steps = c["dims"].get("steps")
    if steps is not None and steps != (int(ends[-1]) if len(ends) else 0):
        return f"its {steps} steps do not match episode_ends, which end at {int(ends[-1]) if len(ends) else 0}"
    return None


MASK = Schema("a mask of 04_score.py", "rerun 04_score.py", {
    "demo_names": Field("strings", ("N",)),
    "beta": Field("array", ("N", "k"), 0, 1),                         # Eq. (2): 1 keeps subtask j of demo i
    "episode_ends": Field("array", ("N",), 1, dtype="iu"),
    "step_weight": Field("array", ("steps",), 0, 1, dtype="iuf"),    # beta spread over each subtask's steps
    "method": Field("str"),
    "rho": Field("int", lo=0),
    "scoring": Field("str", optional=True, default=""),
    "variant": Field("str", optional=True, default=""),              # the settings that differ from 04's default
    "scores": Field("array", ("N", "k"), dtype="f", optional=True, finite=False),   # NaN: an absent subtask
}, rules=(_increasing_ends, lambda r, c: None if np.isin(r["beta"], (0, 1)).all() else "beta must be 0 or 1"))

BED = Schema("a BED run of 02_bed.py", "rerun 02_bed.py", {
    "demo_names": Field("strings", ("N",)),
    "w": Field("array", ("N",), 0, 1, dtype="f"),                    # Eq. (3): each demo's weight
    "w_binary": Field("array", ("N",), 0, 1, dtype="iub"),
    "z": Field("array", ("steps", "latent+"), dtype="f"),           # the latent of every step
    "episode_ends": Field("array", ("N",), 1, dtype="iu"),
    "run_id": Field("str", optional=True),
}, rules=(_increasing_ends, lambda r, c: None if np.isin(r["w_binary"], (0, 1)).all() else "w_binary must be 0 or 1"))


def _tiles(r, c):
    B, lengths, names = r["bounds"], c.get("lengths"), c.get("names") or []
    if lengths is None:
        return None
    if len(B) != len(lengths):
        return f"bounds describe {len(B)} demos, the HDF5 holds {len(lengths)}"
    for i, b in enumerate(B):
        if b[0, 0] != 0 or b[-1, 1] != lengths[i] or np.any(b[1:, 0] != b[:-1, 1]) or np.any(b[:, 1] < b[:, 0]):
            return f"the subtasks of {names[i] if i < len(names) else i} do not tile its {lengths[i]} steps (bounds {b.tolist()})"
    return None


SEGMENTS = Schema("subtask bounds of 03_segment.py", "rerun 03_segment.py", {
    "demo_names": Field("strings", ("N",)),
    "k": Field("int", lo=1, dim="k"),
    "subtask_names": Field("strings", ("k",)),
    "bounds": Field("array", ("N", "k", 2), 0, dtype="iu"),          # [start, end) of subtask j inside demo i
}, rules=(_tiles,))

_RATE = dict(lo=0, hi=1, optional=True, null=True)
DETECT = Schema("a detection JSON of 04_score.py", "rerun 04_score.py", {
    "auroc": Field("real", **_RATE),
    "precision_at_rho": Field("real", **_RATE),
    "recall_at_rho": Field("real", **_RATE),
    **{k: Field("real_list", (2,), **_RATE) for k in ("auroc_ci", "precision_at_rho_ci", "recall_at_rho_ci")},
    **{k: Field("int", lo=0, optional=True) for k in ("rho", "n_removed", "n_labelled", "n_bad")},
    "scoring": Field("str", optional=True, null=True),
    "mask": Field("str", optional=True),
    "beta_sha256": Field("str", optional=True),
    "recall_per_error_kind": Field("dict", optional=True, default={}, each=Field("dict", fields=Schema(
        "a recall of one error kind", "rerun 04_score.py",
        {"removed": Field("int", lo=0), "total": Field("int", lo=0)}))),
})

EVAL = Schema("an evaluation of 06_eval.py", "rerun 06_eval.py --policy ...", {
    "subtask_success": Field("real_list", ("k+",), 0, 1),
    "full_task_success": Field("real", lo=0, hi=1),
    "episodes": Field("int", lo=1, dim="episodes"),
    "seed": Field("int"),
    "mask_method": Field("str"),
    "variant": Field("str", optional=True, default=""),
    "subtask_names": Field("str_list", ("k",), optional=True),
    "episode_full_task": Field("int_list", ("episodes",), choices=(0, 1), optional=True, null=True),
    "train_steps": Field("int", lo=1, optional=True),
    "denoiser": Field("str", optional=True),
})

_INT = lambda lo, hi: Field("int", lo=lo, hi=hi)   # noqa: E731
_CONFIG = Schema("a policy config", "retrain it with 05_train_policy.py", {
    "obs_dim": Field("int", lo=1, hi=10**6, dim="obs_dim"), "action_dim": Field("int", lo=1, hi=10**4, dim="action_dim"),
    "obs_horizon": _INT(1, 64), "pred_horizon": _INT(1, 1024), "num_noise_steps": _INT(1, 10**4),
    "num_infer_steps": _INT(1, 10**4), "width": _INT(1, 2**16), "depth": _INT(1, 256), "kernel_size": _INT(1, 63),
    "n_groups": _INT(1, 1024), "step_emb_dim": _INT(2, 2**14), "action_horizon": _INT(1, 1024),
    "denoiser": Field("str", choices=("unet", "mlp")),
    "loss_weight": Field("str", choices=("uniform", "min-snr")),
    "snr_gamma": Field("real", lo=1e-6, hi=1e6),
    "prediction": Field("str", choices=("epsilon", "v")),
    "down_dims": Field("int_list", ("levels+",), 1, 2**14),
    "obs_keys": Field("str_list", optional=True, default=[]),
}, rules=(
    lambda r, c: None if r["kernel_size"] % 2 else f"kernel_size is {r['kernel_size']}, not odd",
    lambda r, c: None if r["action_horizon"] <= r["pred_horizon"] - r["obs_horizon"] + 1 else (
        f"action_horizon is {r['action_horizon']}, over pred_horizon - obs_horizon + 1 "
        "(the executed actions must lie in the chunk)"),
))
_NORM = lambda dim: Field("dict", fields=Schema("a normaliser", "retrain it with 05_train_policy.py", {   # noqa: E731
    "scale": Field("tensor", (dim,)), "offset": Field("tensor", (dim,))}))
_META = Schema("a policy's meta", "retrain it with 05_train_policy.py", {
    "mask_method": Field("str"),
    "variant": Field("str", optional=True, default=""),        # "" in checkpoints before issue #49
    "seed": Field("int", lo=0),
    "env_args": Field("dict", fields=Schema("env_args", "retrain it with 05_train_policy.py", {
        "env_name": Field("str"),
        "env_kwargs": Field("dict", optional=True, default={}, fields=Schema("env_kwargs", "retrain it", {
            "image_size": Field("int", lo=16, hi=1024, optional=True), "horizon": Field("int", lo=1, hi=10**6, optional=True),
            "n_substeps": Field("int", lo=1, hi=1000, optional=True)})),
    })),
    "rho": Field("int", lo=-1, optional=True),
    "step_limit": Field("int", lo=1, optional=True),
    "steps": Field("int", lo=1, optional=True),
    "subtask_names": Field("str_list", optional=True),
    "collection_seeds": Field("int_list", lo=0, optional=True, default=[]),
    "train_flops": Field("int", lo=0, optional=True, null=True),
})
CHECKPOINT = Schema("a checkpoint of 05_train_policy.py", "retrain it with 05_train_policy.py", {
    "config": Field("dict", fields=_CONFIG),
    "meta": Field("dict", fields=_META),
    "obs_norm": _NORM("obs_dim"),
    "act_norm": _NORM("action_dim"),
    "ema_state_dict": Field("dict"),
})
BED_CHECKPOINT = Schema("a BED checkpoint of 02_bed.py", "rerun 02_bed.py", {
    "config": Field("dict", optional=True),    # the encoder's sizes (gib.nets.Encoder); its readers require it
    "encoder": Field("dict", optional=True),   # phi's weights
    "standardiser": Field("dict", optional=True), "normaliser": Field("dict", optional=True),   # the old name
    "run_id": Field("str", optional=True),   # shared with its bed.npz
    "args": Field("dict", optional=True, default={}),
})

# A robomimic HDF5 (README "Artifact contract"): data/demo_<n>, each a group of one demo's arrays.
_DEMO_FIX = "repair that demo or rerun 01_collect.py"
_ANY_T = Field("dataset", ("T", "..."), dtype="iufbSUO")
DEMOS_DATA = Schema("a robomimic data group", "rerun 01_collect.py", attrs={
    "subtask_names": Field("json", inner=Field("str_list", ("k+",)), optional=True),
    "env_args": Field("json", optional=True, default={}, inner=Field("dict", fields=Schema("env_args", "rerun 01_collect.py", {
        "env_name": Field("str", optional=True), "env_kwargs": Field("dict", optional=True, default={})}))),
})
DEMO = Schema("a demo's arrays", _DEMO_FIX, {
    "actions": Field("dataset", ("T+", "A+"), dtype="iuf"),
    "obs": Field("group", fields=Schema("a demo's observations", _DEMO_FIX, {
        # the row widths robomimic's layout fixes for these keys, wherever they appear
        # any other key: any dtype (a string key is left out of the low-dim obs, or refused where it is asked for)
        **{key: Field("dataset", ("T", w), optional=True) for key, w in OBS_WIDTHS.items()}, "*": _ANY_T})),
    "next_obs": Field("group", optional=True, fields=Schema("a demo's next observations", _DEMO_FIX, {"*": _ANY_T})),
    "states": Field("dataset", ("T", "..."), dtype="iuf", optional=True),
    "rewards": Field("dataset", ("T",), dtype="iufb", optional=True),
    "dones": Field("dataset", ("T",), dtype="iufb", optional=True),
    "beta": Field("dataset", ("T",), 0, 1, dtype="iuf", optional=True),     # a curated export's per-step weight
    "datagen_info": Field("group", optional=True, fields=Schema("MimicGen's datagen_info", _DEMO_FIX, {
        "subtask_term_signals": Field("group", optional=True, fields=Schema("subtask signals", _DEMO_FIX, {
            "*": Field("dataset", ("T", "..."), dtype="iufb")}))})),
}, attrs={
    "seed": Field("int", lo=0, optional=True),                                   # the env seed of that demo
    "operator": Field("str", optional=True),
    "gt_subtask_good": Field("array", ("k",), -1, 1, dtype="iu", optional=True),  # labels: for measuring only
    "gt_errors": Field("json", inner=Field("str_list", ("k",)), optional=True),
    # 01's recoveries ([[kind, error step, recovery step]], issue #36): labels, for measuring only
    "gt_recoveries": Field("json", inner=Field("list", each=Field("list")), optional=True),
}, rules=(lambda r, c: None if r["gt_recoveries"] is None or all(
    len(x) == 3 and isinstance(x[0], str) and all(isinstance(s, int) and not isinstance(s, bool) for s in x[1:])
    and 0 <= x[1] <= x[2] <= c["dims"]["T"] for x in r["gt_recoveries"])
    else f"attrs['gt_recoveries'] must list [error kind, error step, recovery step] with 0 <= error step <= recovery "
         f"step <= {c['dims']['T']}",))
