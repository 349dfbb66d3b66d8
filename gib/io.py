"""Artifact I/O shared by the stage scripts.

Every artifact is written atomically: to a temporary file in the same folder,
then renamed over the target, so a crash never leaves half a file and never
destroys the previous version.

Every user-facing problem (missing input, bad flag value) is raised as
`UserError`; `run_cli` turns it into one line on stderr and exit code 2.

The validation path every stage takes before any work (README "Reliability"):
  check_range      each flag's range (a one-line error naming the valid range)
  check_paths      every output differs from every input and from every other output
                   (resolved: symlinks, ./ and hard links count) and can be written
  load_demos       the dataset: demo names parse, actions and every obs/* of a demo have the
                   same length, the JSON attributes parse, the numbers read are finite
  load_npz(finite=...)  the named arrays of an input artifact are finite
  check_field      one typed field read from an HDF5 attribute, an .npz, a checkpoint's config
                   or meta, or a JSON: type, shape, range and finiteness (load_mask: a mask's fields)
and before every atomic rename: save_npz, save_torch and save_json refuse non-finite
numbers (require_finite), so a NaN result never replaces a good artifact.
"""
from __future__ import annotations

import argparse
import contextlib
import errno
import json
import math
import numbers
import os
import random
import re
import sys
import tempfile
from pathlib import Path

import numpy as np

from gib.provenance import made_with, made_with_json

# The drawer task's subtasks, in order: the one definition (gib.env.DrawerEnv, 01 and the
# HDF5's default use it; a file's own `subtask_names` attribute wins where it has one).
SUBTASK_NAMES = ["pick", "place", "close"]
# The drawer task's env name in env_args, and its action size (gib.env.DrawerEnv: 3 position, 3 rotation, 1 gripper).
DRAWER_ENV, DRAWER_ACTION_DIM = "GiBDrawer", 7
# The low-dim observation keys (robomimic names), in the order stages concatenate them.
LOWDIM_KEYS = ["robot0_eef_pos", "robot0_eef_quat", "robot0_gripper_qpos", "robot0_joint_pos", "object"]
IMAGE_KEYS = ["agentview_image", "robot0_eye_in_hand_image"]
# Row widths that robomimic's layout fixes for these keys (checked by load_demos wherever they appear).
OBS_WIDTHS = {"robot0_eef_pos": 3, "robot0_eef_quat": 4, "robot0_gripper_qpos": 2}


def beta_digest(beta) -> str:
    """A fingerprint of a mask's beta: 04's detect_<m>.json carries it, so a table never pairs a
    detection report with a mask from another run (a kill between 04's two writes)."""
    import hashlib

    return hashlib.sha256(np.ascontiguousarray(beta, dtype=np.int8).tobytes()).hexdigest()[:16]


def load_detect_report(path, method: str, need=()) -> dict:
    """04's detect_<method>.json, checked: a JSON object with the keys `need`, a recall_per_error_kind of
    {kind: {removed, total, ...}}, and, when it names its mask's beta fingerprint and that mask lies
    beside it, the same beta (a kill between 04's two writes must not pair a report with another run's
    mask; reports without a fingerprint, from older 04, pass). One-line UserError otherwise."""
    path = Path(path)
    fix = f"rerun 04_score.py --method {method}"
    try:
        r = read_json(path)
    except (OSError, ValueError) as e:
        raise UserError(f"{path}: not a detection JSON ({e.__class__.__name__}: {e}): {fix}") from None
    per = r.get("recall_per_error_kind", {}) if isinstance(r, dict) else None
    if (not isinstance(per, dict) or any(k not in r for k in need)
            or any(not isinstance(v, dict) or not {"removed", "total"} <= set(v) for v in per.values())):
        raise UserError(f"{path}: not a detection JSON of 04_score.py"
                        + (f" (needs {', '.join(need)})" if need else "") + f": {fix}")
    for key in ("auroc", "precision_at_rho", "recall_at_rho"):   # a rate in [0, 1], or null where undefined
        v = r.get(key)
        if v is not None and not (is_number(v) and 0 <= v <= 1):
            raise UserError(f"{path}: {key} is {v!r}, not a rate in [0, 1] or null: {fix}")
    for key in ("rho", "n_removed", "n_labelled", "n_bad"):
        if key in r and not (isinstance(r[key], int) and not isinstance(r[key], bool) and r[key] >= 0):
            raise UserError(f"{path}: {key} is {r[key]!r}, not a count: {fix}")
    for key in ("auroc_ci", "precision_at_rho_ci", "recall_at_rho_ci"):   # [low, high] rates, or null
        v = r.get(key)
        if v is not None and not (isinstance(v, list) and len(v) == 2 and all(is_number(x) and 0 <= x <= 1 for x in v)):
            raise UserError(f"{path}: {key} is {str(v)[:40]!r}, not a [low, high] pair of rates or null: {fix}")
    if r.get("scoring") is not None and not isinstance(r["scoring"], str):
        raise UserError(f"{path}: scoring is {str(r['scoring'])[:40]!r}, not a string or null: {fix}")
    mask_path = path.parent / r.get("mask", f"mask_{method}.npz")
    if "beta_sha256" in r and mask_path.is_file():
        try:
            with np.load(mask_path) as z:
                same = beta_digest(z["beta"]) == r["beta_sha256"]
        except (OSError, ValueError, KeyError):
            same = False
        if not same:
            raise UserError(f"{path} does not describe {mask_path} (another run's beta): {fix}")
    return r


def _refuse_constant(name):
    raise ValueError(f"{name} is not a finite number")


def read_json(path):
    """json.loads of a file, refusing NaN and Infinity (which Python's json accepts by default) and a nesting too
    deep for the parser (a ValueError, not a RecursionError)."""
    try:
        return json.loads(Path(path).read_text(), parse_constant=_refuse_constant)
    except RecursionError:
        raise ValueError("nested too deep to be one of this project's JSON files") from None


def is_number(v) -> bool:
    """A finite int or float, not a bool."""
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def is_lay(operator) -> bool:
    """A non-expert operator: 'lay' (the expert-rich set's one pool) or 'lay_1' ... 'lay_5' (the crowd's users)."""
    return isinstance(operator, str) and (operator == "lay" or re.fullmatch(r"lay_\d+", operator) is not None)


class UserError(Exception):
    """A problem the user can fix (named file, named flag). Printed as one line."""


# ----------------------------------------------------------------------------
# command-line plumbing
# ----------------------------------------------------------------------------
class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """--help with each flag's default, except where there is none to show (None) or its help says it."""

    def _get_help_string(self, action):
        text, default = action.help or "", action.default
        if default is None or default is False or "(default" in text or "default:" in text or default == argparse.SUPPRESS:
            return text
        if isinstance(default, (list, tuple)):   # as it is typed: --pool-seeds 1 2
            return text + " (default: " + (" ".join(map(str, default)).replace("%", "%%") or "none") + ")"
        return super()._get_help_string(action)


def one_line_errors(parser):
    """argparse's own errors (an unknown choice, 'ten' for an int) as one line, like a UserError's."""
    def error(message):
        parser.exit(2, f"{parser.prog}: error: {message} (see --help)\n")
    parser.error = error
    return parser


def run_cli(main, parser, argv=None):
    """Parse argv, call main(args); turn UserError into a one-line error, exit 2."""
    args = one_line_errors(parser).parse_args(argv)
    try:
        main(args)
    except UserError as e:
        prog = os.path.basename(sys.argv[0]) if sys.argv and sys.argv[0] else parser.prog
        print(f"{prog}: error: {e}", file=sys.stderr)
        sys.exit(2)
    except KeyboardInterrupt:
        print("interrupted; artifacts already written are intact", file=sys.stderr)
        sys.exit(130)


def seed_everything(seed: int) -> None:
    """Seed python, numpy and torch (if imported) for a deterministic stage."""
    check_range("seed", seed, 0, 2**32 - 1)
    random.seed(seed)
    np.random.seed(seed)
    try:
        import torch

        torch.manual_seed(seed)
        torch.use_deterministic_algorithms(True, warn_only=True)
    except ImportError:  # pragma: no cover
        pass


def require_file(path, made_by: str) -> Path:
    """Return Path(path) or raise 'X not found: run <made_by> first'."""
    p = Path(path)
    if p.is_dir():
        raise UserError(f"{p} is a folder, not a file: pass the file {made_by} wrote")
    if not p.is_file():
        raise UserError(f"{p} not found: run {made_by} first")
    return p


def check_writable(path) -> Path:
    """Fail early (before any work) if `path` cannot be written."""
    p = Path(path)
    parent = p.parent if str(p.parent) else Path(".")
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise UserError(f"cannot create folder {parent} for {p}: {e.strerror}") from None
    if p.is_dir():
        raise UserError(f"{p} is a folder: pass a file path")
    if not os.access(parent, os.W_OK):
        raise UserError(f"{parent} is not writable: choose another output path for {p.name}")
    return p


# ----------------------------------------------------------------------------
# the validation path: flags, paths, finite numbers
# ----------------------------------------------------------------------------
def check_range(flag: str, value, lo=None, hi=None, lo_open=False, hi_open=False, what=""):
    """Raise '--flag V must be in [lo, hi]' unless lo <= value <= hi (strict where *_open).

    flag: the argparse dest or the flag ('batch_size' or '--batch-size'). A float must also be
    finite (NaN compares false with every bound, so it would pass a bare comparison).
    """
    name = flag if flag.startswith("-") else "--" + flag.replace("_", "-")
    ok = isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value)
    if ok and lo is not None:
        ok = value > lo if lo_open else value >= lo
    if ok and hi is not None:
        ok = value < hi if hi_open else value <= hi
    if not ok:
        left = "(" if lo_open or lo is None else "["
        right = ")" if hi_open or hi is None else "]"
        rng = f"{left}{'-inf' if lo is None else _num(lo)}, {'inf' if hi is None else _num(hi)}{right}"
        raise UserError(f"{name} {value} must be in {rng}" + (f" ({what})" if what else ""))
    return value


def check_field(value, where: str, kind: str, lo=None, hi=None, shape=None, choices=None, fix=""):
    """One field read from a file, checked; returns it as a plain value (an array for kind 'array').

    where: the file and the field ('m.npz: rho'); fix: what to do (e.g. 'rerun 04_score.py').
    kind: 'int' (an integer, 0-d arrays included, not a bool), 'real' (a finite number), 'str',
    'dict', 'str_list' (a list of strings) or 'array' (numbers of the given shape, None = any size;
    floats finite). lo / hi bound a number or every entry of an array; choices, a str's values.
    A bad field: one-line UserError naming the file, the field, what it holds and what it must be.
    """
    def bad(expected):
        shown = repr(value.tolist() if isinstance(value, np.ndarray) and value.size <= 4 else value)
        if isinstance(value, np.ndarray) and value.size > 4:
            shown = f"an array of shape {value.shape} and type {value.dtype}"
        raise UserError(f"{where} is {shown[:60]}, expected {expected}" + (f": {fix}" if fix else ""))

    rng = ("" if lo is None and hi is None else
           f" in [{'-inf' if lo is None else _num(lo)}, {'inf' if hi is None else _num(hi)}]")
    if kind in ("int", "real", "str") and isinstance(value, np.ndarray) and value.shape == ():
        value = value.item()
    if isinstance(value, np.generic):
        value = value.item()
    if kind == "int":
        if isinstance(value, bool) or not isinstance(value, numbers.Integral):
            bad("an integer" + rng)
        value = int(value)
    elif kind == "real":
        if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
            bad("a finite number" + rng)
        value = float(value)
    elif kind == "str":
        if not isinstance(value, str) or (choices is not None and value not in choices):
            bad("a string" + (f" among {list(choices)}" if choices is not None else ""))
        return value
    elif kind == "dict":
        if not isinstance(value, dict):
            bad("a mapping (a JSON object)")
        return value
    elif kind == "str_list":
        if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
            bad("a list of strings")
        return list(value)
    elif kind == "array":
        a = np.asarray(value) if not isinstance(value, np.ndarray) else value
        want = "numbers of shape (" + ", ".join("n" if d is None else str(d) for d in shape or ()) + ")" + rng
        if a.dtype.kind not in "iufb" or (shape is not None and (a.ndim != len(shape) or any(
                d is not None and d != n for d, n in zip(shape, a.shape)))):
            bad(want)
        if a.dtype.kind == "f" and not np.isfinite(a).all():
            bad("finite " + want)
        if a.size and ((lo is not None and a.min() < lo) or (hi is not None and a.max() > hi)):
            bad(want)
        return a
    else:   # pragma: no cover
        raise ValueError(kind)
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        bad(("an integer" if kind == "int" else "a number") + rng)
    return value


MASK_FIX = "rerun 04_score.py"


def load_mask(path) -> dict:
    """04's mask_<method>.npz, every field checked (check_field): demo_names (N,) strings, beta (N, k) in
    {0, 1}, step_weight (sum T_i,) in [0, 1], episode_ends (N,) increasing positive integers that end at
    len(step_weight), method a string, rho a count, scoring (optional) a string. Plain values returned."""
    m = load_npz(path, "04_score.py", ("demo_names", "beta", "step_weight", "episode_ends", "method", "rho"))
    f = lambda key: f"{path}: {key}"   # noqa: E731
    if m["demo_names"].dtype.kind != "U" or m["demo_names"].ndim != 1:
        check_field(m["demo_names"], f("demo_names"), "str_list", fix=MASK_FIX)
    N = len(m["demo_names"])
    out = dict(m, demo_names=[str(n) for n in m["demo_names"]])
    out["beta"] = check_field(m["beta"], f("beta"), "array", 0, 1, shape=(N, None), fix=MASK_FIX)
    ends = check_field(m["episode_ends"], f("episode_ends"), "array", 1, shape=(N,), fix=MASK_FIX)
    if ends.dtype.kind not in "iu" or np.any(np.diff(ends) < 1):
        raise UserError(f"{path}: episode_ends must be increasing integers (one per demo): {MASK_FIX}")
    out["episode_ends"] = ends.astype(np.int64)
    out["step_weight"] = check_field(m["step_weight"], f("step_weight"), "array", 0, 1,
                                     shape=(int(ends[-1]) if N else 0,), fix=MASK_FIX).astype(np.float32)
    out["method"] = check_field(m["method"], f("method"), "str", fix=MASK_FIX)
    out["rho"] = check_field(m["rho"], f("rho"), "int", 0, fix=MASK_FIX)
    out["scoring"] = check_field(m["scoring"], f("scoring"), "str", fix=MASK_FIX) if "scoring" in m else ""
    # the settings that differ from 04's default run (gib.names), "" for the default and for older masks
    out["variant"] = check_field(m["variant"], f("variant"), "str", fix=MASK_FIX) if "variant" in m else ""
    return out


def _num(x) -> str:
    return f"{x:g}" if isinstance(x, float) else str(x)


def _same_file(a: Path, b: Path) -> bool:
    if os.path.realpath(a) == os.path.realpath(b):
        return True
    try:
        return os.path.samefile(a, b)      # hard links
    except OSError:
        return False


def check_paths(inputs: dict, outputs: dict) -> dict:
    """Before any work: no output is an input or another output, and every output can be written.

    inputs, outputs: {label (the flag, e.g. '--data'): path or None}; None and '' are skipped, except
    an empty --out (a stage's one required output), which is refused.
    Paths are compared resolved (symlinks, './', '..') and by inode (hard links), so
    `--out data/demos.hdf5` and `--out ./data/../data/demos.hdf5` both count as the input.
    Returns {label: Path} of the outputs.
    """
    for label in ("--out",):
        if outputs.get(label) == "":
            raise UserError(f"{label} is empty: give a file path")
    ins = {k: Path(v) for k, v in inputs.items() if v not in (None, "")}
    outs = {k: Path(v) for k, v in outputs.items() if v not in (None, "")}
    for ko, o in outs.items():
        for ki, i in ins.items():
            if _same_file(o, i):
                raise UserError(f"{ko} {o} is also the input {ki} {i}: writing it would destroy the input; "
                                "choose another output path")
    labels = list(outs)
    for a in range(len(labels)):
        for b in range(a + 1, len(labels)):
            if _same_file(outs[labels[a]], outs[labels[b]]):
                raise UserError(f"{labels[a]} and {labels[b]} are the same file {outs[labels[a]]}: "
                                "give them different paths")
    for label, o in outs.items():
        if "figure" in label.lower():
            check_figure_format(label, o)
        check_writable(o)
    return outs


FIGURE_FORMATS = (".png", ".pdf", ".svg", ".svgz", ".jpg", ".jpeg", ".eps", ".ps", ".tif", ".tiff", ".webp")


def check_figure_format(label, path) -> Path:
    """Before any work: a figure path ends in a format matplotlib writes (else one line, nothing written)."""
    p = Path(path)
    if p.suffix.lower() not in FIGURE_FORMATS:
        raise UserError(f"{label} {p}: matplotlib cannot write a {p.suffix or 'suffix-less'} figure; "
                        f"end it in {', '.join(FIGURE_FORMATS[:3])} or another of {' '.join(FIGURE_FORMATS[3:])}")
    return p


def _non_finite(x):
    """Number of non-finite entries of a float array/tensor/number; 0 for anything else."""
    if isinstance(x, bool) or x is None:
        return 0
    if isinstance(x, numbers.Real):
        return 0 if math.isfinite(x) else 1
    if isinstance(x, np.ndarray):
        if x.dtype.kind in "fc":
            return int(x.size - np.count_nonzero(np.isfinite(x)))
        return 0
    mod = type(x).__module__
    if mod.startswith("torch"):
        import torch

        if isinstance(x, torch.Tensor) and (x.is_floating_point() or x.is_complex()):
            return int(x.numel() - torch.isfinite(x).sum().item())
    return 0


def _walk(obj, prefix=""):
    """(name, leaf) for every leaf of nested dicts/lists/tuples (torch modules: their state_dict)."""
    if hasattr(obj, "state_dict") and callable(obj.state_dict) and not isinstance(obj, dict):
        obj = obj.state_dict()
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _walk(v, f"{prefix}.{k}" if prefix else str(k))
    elif isinstance(obj, (list, tuple)) and not (obj and isinstance(obj[0], str)):
        for i, v in enumerate(obj):
            yield from _walk(v, f"{prefix}[{i}]")
    else:
        yield prefix, obj


def require_finite(obj, what, fix: str, skip=()) -> None:
    """Raise a one-line UserError if any float in obj (array, tensor, number, or nested
    dicts/lists of them, or a torch module) is NaN or Inf. skip: top-level keys not checked."""
    for name, leaf in _walk(obj):
        if name.split(".")[0].split("[")[0] in skip:
            continue
        n = _non_finite(leaf)
        if n:
            raise UserError(f"{what}: {name or 'value'} has {n} NaN/Inf value{'s' * (n > 1)}: {fix}")


# ----------------------------------------------------------------------------
# atomic writes
# ----------------------------------------------------------------------------
_UMASK = os.umask(0)
os.umask(_UMASK)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:      # another user's process
        return True
    return True


def remove_stale_temps(p: Path) -> list:
    """Remove the temporary files that a killed writer of `p` left beside it (atomic_path names them
    .<stem>.<pid>.<random>.tmp<suffix>; a file is stale when its process no longer runs)."""
    pat = re.compile(re.escape(f".{p.stem}.") + r"(\d+)\.[^.]+" + re.escape(f".tmp{p.suffix}") + "$")
    removed = []
    with contextlib.suppress(OSError):
        for name in os.listdir(p.parent if str(p.parent) else "."):
            m = pat.match(name)
            if m and int(m.group(1)) != os.getpid() and not _alive(int(m.group(1))):
                with contextlib.suppress(OSError):
                    os.remove(p.parent / name)
                    removed.append(name)
    return removed


def check_free_space(path, need_bytes: int) -> None:
    """Before writing: the folder of `path` has room for need_bytes (an upper bound of what will be written) and a
    margin, else a one-line refusal (a full disk mid-write can crash HDF5 rather than raise)."""
    import shutil

    parent = Path(path).parent if str(Path(path).parent) else Path(".")
    try:
        free = shutil.disk_usage(parent if parent.exists() else Path(".")).free
    except OSError:
        return
    need = int(need_bytes * 1.1) + (1 << 20)
    if free < need:
        raise UserError(f"not enough disk space to write {path}: {free >> 20} MiB free in {parent}, about {need >> 20} MiB "
                        "needed; free some space and rerun (the previous file, if any, is left as it was)")


@contextlib.contextmanager
def atomic_path(path, need_bytes: int = 0):
    """Yield a temporary path beside `path`; rename it over `path` on success.

    On any exception the temporary file is removed and `path` is untouched; a temporary file that a
    killed writer (kill -9) left behind is removed by the next write of the same path.
    The temporary name keeps the suffix, so libraries that look at it
    (np.savez, matplotlib) behave as for the real name.
    """
    p = check_writable(path)
    remove_stale_temps(p)
    check_free_space(p, need_bytes)
    fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=f".{p.stem}.{os.getpid()}.", suffix=f".tmp{p.suffix}")
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o666 & ~_UMASK)  # mkstemp makes 0600; give the usual permissions
        os.replace(tmp, p)
    except BaseException as e:
        with contextlib.suppress(FileNotFoundError):
            os.remove(tmp)
        if isinstance(e, OSError) and e.errno in (errno.ENOSPC, errno.EDQUOT):
            raise UserError(f"no space left to write {p} ({e.strerror}): free some disk space and rerun; "
                            "the previous file, if any, is left as it was") from None
        raise


def _refusing(path) -> str:
    return f"not writing {path} (the previous file, if any, is left as it was)"


def save_npz(path, nan_ok=(), **arrays) -> Path:
    """np.savez_compressed, atomically. Refuses (before writing) a float array with NaN/Inf,
    except the keys in nan_ok, whose NaN marks 'no value' by the artifact's contract."""
    require_finite(arrays, f"refusing to write {path}", _refusing(path) + "; check the inputs for NaN/Inf",
                   skip=nan_ok)
    arrays.setdefault("made_with", np.array(made_with_json()))   # the versions and lock (gib/provenance.py)
    with atomic_path(path, sum(np.asarray(a).nbytes for a in arrays.values())) as tmp:
        with open(tmp, "wb") as f:
            np.savez_compressed(f, **arrays)
    return Path(path)


def load_npz(path, made_by: str, keys=(), finite=()) -> dict:
    """Load an .npz artifact into a dict; clear errors if missing, incomplete, or if an array
    named in `finite` holds NaN/Inf."""
    p = require_file(path, made_by)
    try:
        with np.load(p, allow_pickle=False) as f:
            out = {k: f[k] for k in f.files}
    except Exception as e:  # corrupt or not an npz
        raise UserError(f"{p} is not a readable .npz ({e.__class__.__name__}): rerun {made_by}") from None
    missing = [k for k in keys if k not in out]
    if missing:
        raise UserError(f"{p} lacks keys {missing}: rerun {made_by}")
    require_finite({k: out[k] for k in finite if k in out}, str(p), f"rerun {made_by}")
    return out


def save_json(path, obj) -> Path:
    """JSON, atomically; NaN/Inf (which JSON cannot hold) refuse the write. An object gets `made_with`."""
    if isinstance(obj, dict) and "made_with" not in obj:
        obj = {**obj, "made_with": made_with()}
    try:
        text = json.dumps(obj, indent=2, default=_json_default, allow_nan=False) + "\n"
    except ValueError:
        require_finite(obj, f"refusing to write {path}", _refusing(path))
        raise
    with atomic_path(path, len(text.encode())) as tmp:
        tmp.write_text(text)
    return Path(path)


def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o)}")


def save_torch(path, obj) -> Path:
    """torch.save, atomically; refuses (before writing) a checkpoint with a NaN/Inf weight or number."""
    import torch

    require_finite(obj, f"refusing to write {path}", _refusing(path) + "; the training diverged or "
                   "its inputs hold NaN/Inf")
    if isinstance(obj, dict) and "made_with" not in obj:
        obj = {**obj, "made_with": made_with()}
    with atomic_path(path) as tmp:
        torch.save(obj, tmp)
    return Path(path)


def save_figure(fig, path, dpi=120) -> Path:
    """Save a matplotlib figure atomically and close it."""
    import matplotlib.pyplot as plt

    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, bbox_inches="tight")
    plt.close(fig)
    return Path(path)


# ----------------------------------------------------------------------------
# the demonstration HDF5 (robomimic layout; see README "Artifact contract")
# ----------------------------------------------------------------------------
DEMO_NAME = re.compile(r"demo_(\d+)$")


def demo_sort_key(name: str) -> int:
    return int(name.split("_")[-1])


def _open_h5(p: Path, made_by: str):
    import h5py

    try:
        return h5py.File(p, "r")
    except OSError:
        raise UserError(f"{p} is not a readable HDF5 file (or is truncated): rerun {made_by}") from None


def _demo_names(p: Path, f, made_by: str) -> list:
    """data/demo_<n> in numeric order; any other data/demo* name, or two names for one n, is an error."""
    if "data" not in f or not hasattr(f["data"], "keys"):
        raise UserError(f"{p} has no 'data' group: not a robomimic dataset")
    keys = list(f["data"].keys())
    bad = [k for k in keys if k.startswith("demo") and not DEMO_NAME.match(k)]
    if bad:
        raise UserError(f"{p}: data/{bad[0]} is not named demo_<integer>: rename it (robomimic layout)")
    names = sorted([k for k in keys if DEMO_NAME.match(k)], key=demo_sort_key)
    nums = [demo_sort_key(n) for n in names]
    dup = sorted({n for n in nums if nums.count(n) > 1})
    if dup:
        raise UserError(f"{p}: several demos are numbered {dup[0]} (e.g. demo_1 and demo_01): rename them")
    if not names:
        raise UserError(f"{p} holds no demos (data/demo_*): rerun {made_by}")
    return names


def _json_attr(p: Path, attrs, key: str, default, kind, where="data", strings=True):
    """attrs[key] parsed as JSON of type kind (default when absent); one-line error otherwise."""
    if key not in attrs:
        return default
    raw = _attr_str(attrs[key])
    try:
        v = json.loads(raw)
    except (json.JSONDecodeError, TypeError):
        raise UserError(f"{p}: the attribute {where}.attrs[{key!r}] is not JSON ({raw[:40]!r}): "
                        "fix it or rerun 01_collect.py") from None
    if not isinstance(v, kind) or (kind is list and strings and not all(isinstance(x, str) for x in v)):
        what = ("list of strings" if strings else "list") if kind is list else "object"
        raise UserError(f"{p}: the attribute {where}.attrs[{key!r}] must be a JSON {what}, not {raw[:40]!r}")
    return v


MAX_DATASET_BYTES = 2**33   # 8 GiB: a declared shape beyond it is a lie or a mistake, refused before any read


DEMO_GROUPS, DEMO_DATASETS = ("obs", "next_obs", "datagen_info"), ("actions", "states", "rewards", "dones", "beta")


def _check_structure(p: Path, where: str, g):
    """A demo's layout as robomimic's: data/demo_<n> a group; actions, states, rewards, dones, beta datasets; obs,
    next_obs and datagen_info groups, obs/*, next_obs/* and the subtask signals datasets; no soft or external link; no
    dataset declaring more than MAX_DATASET_BYTES (its declared shape, before anything is read)."""
    import h5py

    if not isinstance(g, h5py.Group):
        raise UserError(f"{p}: {where} is a dataset, not a group of a demo's arrays (robomimic layout)")

    def walk(group, at, inside):
        for key in group.keys():
            link = group.get(key, getlink=True)
            if isinstance(link, (h5py.SoftLink, h5py.ExternalLink)):
                raise UserError(f"{p}: {at}/{key} is a link ({type(link).__name__}), not data: store the array itself")
            item = group[key]
            is_group = isinstance(item, h5py.Group)
            want = ("group" if at == where and key in DEMO_GROUPS else
                    "dataset" if (at == where and key in DEMO_DATASETS) or inside in ("obs", "next_obs")
                    or at.endswith("/subtask_term_signals") else None)
            if want and is_group != (want == "group"):
                raise UserError(f"{p}: {at}/{key} is a {'group' if is_group else 'dataset'}, expected a {want} "
                                "(robomimic layout)")
            if is_group:
                walk(item, f"{at}/{key}", key if at == where else inside)
            elif float(np.prod(item.shape, dtype=np.float64)) * item.dtype.itemsize > MAX_DATASET_BYTES:
                raise UserError(f"{p}: {at}/{key} declares shape {item.shape} ({item.dtype}), over "
                                f"{MAX_DATASET_BYTES >> 30} GiB: not a demonstration array")

    walk(g, where, "")


def _check_demo(p: Path, n: str, g, k: int) -> int:
    """The shapes of one demo, read without its data: T >= 1 actions (T, A), every obs/* and
    subtask signal of length T, gt labels of length k. Returns T."""
    _check_structure(p, f"data/{n}", g)
    if "actions" not in g or "obs" not in g:
        raise UserError(f"{p}: data/{n} lacks 'actions' or 'obs'")
    a = g["actions"]
    if len(a.shape) != 2 or a.shape[0] < 1 or a.shape[1] < 1:
        raise UserError(f"{p}: data/{n}/actions has shape {a.shape}, expected (T >= 1, action_dim >= 1)")
    T = int(a.shape[0])
    if a.dtype.kind not in "iuf":
        raise UserError(f"{p}: data/{n}/actions holds {a.dtype} values, not numbers: repair that demo or rerun 01_collect.py")
    for key in g["obs"].keys():
        s = g["obs"][key].shape
        if len(s) < 1 or s[0] != T:
            raise UserError(f"{p}: data/{n}/obs/{key} has {s[0] if s else 0} steps but data/{n}/actions has {T}: "
                            "every obs key and the actions must have one row per step")
        if g["obs"][key].dtype.kind not in "iufb":
            raise UserError(f"{p}: data/{n}/obs/{key} holds {g['obs'][key].dtype} values, not numbers: "
                            "repair that demo or rerun 01_collect.py")
        if key in OBS_WIDTHS and s[1:] != (OBS_WIDTHS[key],):
            raise UserError(f"{p}: data/{n}/obs/{key} has rows of shape {s[1:]}, expected ({OBS_WIDTHS[key]},) "
                            "(robomimic's layout of that key)")
    if "seed" in g.attrs:
        check_field(g.attrs["seed"], f"{p}: data/{n}.attrs['seed']", "int", 0,
                    fix="the env seed of that demo (01_collect.py writes it); fix or delete the attribute")
    if "datagen_info/subtask_term_signals" in g:
        sg = g["datagen_info/subtask_term_signals"]
        for key in sg.keys():
            if sg[key].shape[:1] != (T,):
                raise UserError(f"{p}: data/{n}/datagen_info/subtask_term_signals/{key} has shape {sg[key].shape}, "
                                f"expected ({T},)")
    if "gt_subtask_good" in g.attrs:
        good = np.asarray(g.attrs["gt_subtask_good"])
        if good.shape != (k,) or not np.isin(good, (-1, 0, 1)).all():
            raise UserError(f"{p}: data/{n}.attrs['gt_subtask_good'] is {good.tolist()}, expected {k} values in "
                            "{-1, 0, 1} (one per subtask)")
    return T


def load_demos(path, obs_keys=None, made_by="01_collect.py") -> dict:
    """Read a robomimic-layout HDF5 into memory, checked (README "Reliability").

    Returns a dict with
      demo_names  list[str], in demo_0, demo_1, ... order
      demos       list[dict]: actions (T, A), obs {key: (T,...)}, signals {name: (T,)},
                  operator (str or None), gt_subtask_good (k,) or None, gt_errors list or None
      subtask_names list[str] (the file's attribute, else the drawer task's), has_subtask_names bool,
      env_args dict
    obs_keys: which obs keys to read (None = all).
    Ground-truth attributes are optional, so GiB runs on any robomimic dataset.
    Checked, with a one-line UserError: the file opens and reads (not truncated); demo names are
    demo_<integer>; the JSON attributes parse and have their types; in every demo the actions and
    every obs/* have the same number of rows T >= 1, and the same trailing shapes in every demo;
    the actions and every float obs read are finite.
    """
    p = require_file(path, made_by)
    f = _open_h5(p, made_by)
    try:
        with f:
            return _read_demos(p, f, obs_keys, made_by)
    except (OSError, KeyError, ValueError, RuntimeError, TypeError) as e:
        raise UserError(f"{p} cannot be read ({e.__class__.__name__}: {str(e)[:60]}): the file is damaged "
                        f"or truncated; rerun {made_by}") from None


def _read_demos(p, f, obs_keys, made_by):
    names = _demo_names(p, f, made_by)
    data = f["data"]
    subtask_names = _json_attr(p, data.attrs, "subtask_names", list(SUBTASK_NAMES), list)
    if not subtask_names or len(set(subtask_names)) != len(subtask_names):
        raise UserError(f"{p}: data.attrs['subtask_names'] {subtask_names} must be distinct names, at least one")
    env_args = _json_attr(p, data.attrs, "env_args", {}, dict)
    k = len(subtask_names)
    demos, shapes = [], {}
    for n in names:
        g = data[n]
        _check_demo(p, n, g, k)
        keys = list(g["obs"].keys()) if obs_keys is None else list(obs_keys)
        missing = [key for key in keys if key not in g["obs"]]
        if missing:
            raise UserError(f"{p}: data/{n}/obs lacks {missing}; available: {sorted(g['obs'].keys())}")
        for key, ds in [("actions", g["actions"])] + [(f"obs/{key}", g["obs"][key]) for key in keys]:
            first = shapes.setdefault(key, (n, ds.shape[1:]))
            if ds.shape[1:] != first[1]:
                raise UserError(f"{p}: data/{n}/{key} has rows of shape {ds.shape[1:]} but data/{first[0]}/{key} "
                                f"has {first[1]}: every demo must have the same layout")
        sig = {}
        if "datagen_info/subtask_term_signals" in g:
            sg = g["datagen_info/subtask_term_signals"]
            sig = {s: sg[s][()] for s in sg.keys()}
        gt_errors = _json_attr(p, g.attrs, "gt_errors", None, list, where=f"data/{n}")
        if gt_errors is not None and len(gt_errors) != k:
            raise UserError(f"{p}: data/{n}.attrs['gt_errors'] has {len(gt_errors)} entries, expected {k} (one per subtask)")
        d = dict(
            actions=g["actions"][()].astype(np.float32),
            obs={key: g["obs"][key][()] for key in keys},
            signals=sig,
            states=g["states"][()] if "states" in g else None,
            operator=_attr_str(g.attrs.get("operator")),
            seed=int(g.attrs["seed"]) if "seed" in g.attrs else None,   # the env seed (checked in _check_demo)
            gt_subtask_good=np.asarray(g.attrs["gt_subtask_good"]) if "gt_subtask_good" in g.attrs else None,
            gt_errors=gt_errors,
            # 01's recoveries ([[kind, error step, recovery step]], issue #36): labels, for measuring only
            gt_recoveries=_json_attr(p, g.attrs, "gt_recoveries", None, list, where=f"data/{n}", strings=False),
        )
        rec, T = d["gt_recoveries"], len(d["actions"])
        if rec is not None and not all(isinstance(r, list) and len(r) == 3 and isinstance(r[0], str) and all(
                isinstance(x, int) and not isinstance(x, bool) and 0 <= x <= T for x in r[1:]) for r in rec):
            raise UserError(f"{p}: data/{n}.attrs['gt_recoveries'] must list [error kind, error step, recovery step] "
                            f"with steps in [0, {T}]: fix it or rerun 01_collect.py")
        require_finite({"actions": d["actions"], **{f"obs/{key}": v for key, v in d["obs"].items()}},
                       f"{p}: data/{n}", "the dataset holds NaN/Inf; drop or repair that demo, or rerun " + made_by)
        demos.append(d)
    return dict(demo_names=names, demos=demos, subtask_names=subtask_names, env_args=env_args,
                has_subtask_names="subtask_names" in data.attrs)


def obs_keys_of(path, made_by="01_collect.py") -> list:
    """The observation keys of the file's first demo (robomimic layout), without reading any data."""
    return list(obs_layout_of(path, made_by))


def obs_layout_of(path, made_by="01_collect.py") -> dict:
    """{obs key: (row shape, dtype kind)} of the file's first demo, without reading any data."""
    p = require_file(path, made_by)
    f = _open_h5(p, made_by)
    try:
        with f:
            first = _demo_names(p, f, made_by)[0]     # first: its one-line errors (no 'data' group, ...)
            _check_structure(p, f"data/{first}", f["data"][first])
            if "obs" not in f["data"][first]:
                raise UserError(f"{p}: data/{first} lacks 'obs'")
            g = f["data"][first]["obs"]
            return {k: (tuple(g[k].shape[1:]), g[k].dtype.kind) for k in g.keys()}
    except (OSError, KeyError, IndexError, ValueError, RuntimeError, TypeError):
        raise UserError(f"{p} is not a robomimic HDF5 with data/demo_*/obs (or is truncated): rerun {made_by}") from None


def lowdim_keys(path, requested=None, made_by="01_collect.py"):
    """The low-dim obs keys a stage reads from a file, and what it leaves out (never silently: the stages
    print both). A low-dim key is numeric with one row of numbers per step ((T,) or (T, n)); cameras and
    other arrays are left out.

    requested None: every low-dim key of the file, this project's LOWDIM_KEYS first in their order, then
    the others sorted (so a file of 01_collect.py gives exactly LOWDIM_KEYS, and a robosuite file its
    own keys, e.g. object-state). requested a list (--obs-keys): those, checked to be low-dim keys of the file.
    Returns (keys, {left-out key: why}); keys may be empty (a file of cameras only): the caller refuses.
    """
    layout = obs_layout_of(path, made_by)
    why = {k: ("not numbers" if kind not in "iufb" else f"rows of shape {shape}, not a vector (a camera?)")
           for k, (shape, kind) in layout.items() if kind not in "iufb" or len(shape) > 1}
    low = [k for k in layout if k not in why]
    if requested is not None:
        bad = [k for k in requested if k not in low]
        if bad:
            raise UserError(f"--obs-keys {' '.join(bad)}: not a low-dim obs key of {path} "
                            f"(low-dim keys there: {' '.join(low) or 'none'})")
        if not requested:
            raise UserError(f"--obs-keys names no key: give at least one of {' '.join(low)}")
        keys = list(dict.fromkeys(requested))
        return keys, {**{k: "not in --obs-keys" for k in low if k not in keys}, **why}
    return [k for k in LOWDIM_KEYS if k in low] + sorted(k for k in low if k not in LOWDIM_KEYS), why


def describe_keys(keys, left_out) -> str:
    """One line for a stage's log: which obs keys it uses and which it leaves out, and why."""
    out = "; left out: " + ", ".join(f"{k} ({w})" for k, w in left_out.items()) if left_out else "; none left out"
    return f"low-dim obs used: {' '.join(keys)}{out}"


def _attr_str(v):
    if v is None:
        return None
    return v.decode() if isinstance(v, bytes) else str(v)


# ----------------------------------------------------------------------------
# where a demo's and a subtask's rows are (the stages concatenate every demo's steps)
# ----------------------------------------------------------------------------
def episode_ends(lengths) -> np.ndarray:
    """Cumulative ends: demo i is rows [ends[i-1], ends[i])."""
    return np.cumsum(np.asarray(lengths, dtype=np.int64)).astype(np.int64)


def demo_starts(ends) -> np.ndarray:
    """First row of each demo, from the episode ends: demo i is rows [starts[i], ends[i])."""
    ends = np.asarray(ends, dtype=np.int64)
    return np.concatenate([[0], ends[:-1]]).astype(np.int64)


def subtask_rows(starts, bounds, i: int, j: int) -> slice:
    """The rows of subtask j of demo i: bounds (N, k, 2) holds [start, end) inside each demo."""
    return slice(int(starts[i] + bounds[i, j, 0]), int(starts[i] + bounds[i, j, 1]))


def signal_bounds(signals: dict, subtask_names, T: int) -> np.ndarray:
    """Subtask bounds (k, 2) [start, end) from MimicGen-style subtask signals (0/1 per step).

    Subtask j is [end_{j-1}, first t >= end_{j-1} with signals[name_j][t] == 1, plus 1).
    The last subtask always runs to T (what follows its completion is still its data);
    a subtask whose signal never fires takes the rest of the demo, and the ones after
    it are absent (start == end == T). The segments tile [0, T).
    """
    k = len(subtask_names)
    bounds = np.full((k, 2), T, dtype=np.int64)
    start = 0
    for j, name in enumerate(subtask_names):
        if start >= T:
            break
        s = np.asarray(signals[name]).reshape(-1)[:T]
        fired = np.flatnonzero(s[start:] > 0)
        end = T if (len(fired) == 0 or j == k - 1) else start + int(fired[0]) + 1
        bounds[j] = (start, end)
        start = end
    return bounds


def check_demo_names(names_a, names_b, file_a, file_b):
    """Two artifacts must describe the same demos in the same order."""
    a, b = [str(x) for x in names_a], [str(x) for x in names_b]
    if a != b:
        raise UserError(f"{file_a} and {file_b} describe different demos ({len(a)} vs {len(b)}): "
                        f"rerun the stages after 01_collect.py on the same dataset")
