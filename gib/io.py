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
  gib/schema.py    every artifact read through its one schema: each field's kind, dtype, shape, range and
                   finiteness, sizes bounded before a read (load_demos, load_mask, load_detect_report here)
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
import shutil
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
    """04's detect_<method>.json through its schema (gib.schema.DETECT), with the keys `need`; and, when it names
    its mask's beta fingerprint and that mask lies beside it, the same beta (a kill between 04's two writes must
    not pair a report with another run's mask; reports without a fingerprint, from older 04, pass)."""
    from gib.schema import DETECT, load_json_as

    path = Path(path)
    fix = f"rerun 04_score.py --method {method}"
    r = load_json_as(DETECT, path, require=need, fix=fix)
    mask_path = path.parent / Path(r.get("mask") or f"mask_{method}.npz").name
    if "beta_sha256" in r and mask_path.is_file():
        try:
            same = beta_digest(load_mask(mask_path)["beta"]) == r["beta_sha256"]
        except UserError:
            same = False
        if not same:
            raise UserError(f"{path} does not describe {mask_path} (another run's beta): {fix}")
    return r


def _refuse_constant(name):
    raise ValueError(f"{name} is not a finite number")


def parse_json(text: str):
    """json.loads, refusing NaN and Infinity (which Python's json accepts by default) and a nesting too deep for
    the parser (a ValueError, not a RecursionError)."""
    try:
        return json.loads(text, parse_constant=_refuse_constant)
    except RecursionError:
        raise ValueError("nested too deep to be one of this project's JSON files") from None


def read_json(path):
    """parse_json of a file's UTF-8 text."""
    return parse_json(Path(path).read_text(encoding="utf-8-sig"))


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


def require_data(path, made_by: str = "01_collect.py") -> Path:
    """--data: a robomimic HDF5 file, or a LeRobotDataset v3.0 folder (gib/lerobot.py)."""
    from gib import lerobot

    return Path(path) if lerobot.is_lerobot(path) else require_file(path, made_by)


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
    ok = isinstance(value, numbers.Real) and not isinstance(value, bool) and (isinstance(value, numbers.Integral)
                                                                           or math.isfinite(value))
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


def load_mask(path) -> dict:
    """04's mask_<method>.npz through its schema (gib.schema.MASK): demo_names (N,) strings, beta (N, k) in
    {0, 1}, step_weight (sum T_i,) in [0, 1], episode_ends (N,) increasing, method, rho a count, scoring and
    variant strings ("" where older masks lack them). Plain values returned."""
    from gib.schema import MASK, load_npz_as

    m = load_npz_as(MASK, path, "04_score.py")
    return dict(m, demo_names=[str(n) for n in m["demo_names"]], episode_ends=m["episode_ends"].astype(np.int64),
                step_weight=m["step_weight"].astype(np.float32))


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
        return 0 if isinstance(x, numbers.Integral) or math.isfinite(x) else 1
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
                    q = p.parent / name
                    shutil.rmtree(q) if q.is_dir() and not q.is_symlink() else os.remove(q)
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
def atomic_path(path, need_bytes: int = 0, folder: bool = False):
    """Yield a temporary path beside `path`; rename it over `path` on success.

    On any exception the temporary file is removed and `path` is untouched; a temporary file that a
    killed writer (kill -9) left behind is removed by the next write of the same path.
    The temporary name keeps the suffix, so libraries that look at it
    (np.savez, matplotlib) behave as for the real name. folder: a temporary folder, for an output that is
    a folder (a LeRobotDataset), renamed to `path`, which must not exist (the caller checks).
    """
    p = check_writable(path)
    remove_stale_temps(p)
    check_free_space(p, need_bytes)
    make = tempfile.mkdtemp if folder else tempfile.mkstemp
    tmp = make(dir=p.parent, prefix=f".{p.stem}.{os.getpid()}.", suffix=f".tmp{p.suffix}")
    tmp = tmp if folder else (os.close(tmp[0]), tmp[1])[1]
    try:
        yield Path(tmp)
        os.chmod(tmp, (0o777 if folder else 0o666) & ~_UMASK)  # mkstemp makes 0600; give the usual permissions
        if folder and (p.exists() or p.is_symlink()):   # appeared while this ran: never replace a folder
            raise UserError(f"{p} appeared while it was being written: nothing was replaced; rerun with a new path")
        os.replace(tmp, p)
    except BaseException as e:
        with contextlib.suppress(FileNotFoundError):
            shutil.rmtree(tmp) if folder else os.remove(tmp)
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


def load_demos(path, obs_keys=None, made_by="01_collect.py") -> dict:
    """Read a robomimic-layout HDF5 (or a LeRobotDataset v3.0 folder: gib/lerobot.py) into memory, checked.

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
    from gib import lerobot

    if lerobot.is_lerobot(path):   # a LeRobotDataset v3.0 folder (gib/lerobot.py)
        return lerobot.load_demos(path, obs_keys)
    p = require_file(path, made_by)
    f = _open_h5(p, made_by)
    try:
        with f:
            return _read_demos(p, f, obs_keys, made_by)
    except (OSError, KeyError, ValueError, RuntimeError, TypeError) as e:
        raise UserError(f"{p} cannot be read ({e.__class__.__name__}: {str(e)[:60]}): the file is damaged "
                        f"or truncated; rerun {made_by}") from None


def _read_demos(p, f, obs_keys, made_by):
    from gib.schema import DEMO, DEMOS_DATA, check_attrs, check_h5, read_dataset

    SIGNAL = DEMO.fields["datagen_info"].fields.fields["subtask_term_signals"].fields.fields["*"]

    names = _demo_names(p, f, made_by)
    data = f["data"]
    dims = {}
    top = check_attrs(DEMOS_DATA, data.attrs, p, "data", dims)   # binds k where the file names its subtasks
    subtask_names = top["subtask_names"] or list(SUBTASK_NAMES)
    if len(set(subtask_names)) != len(subtask_names):
        raise UserError(f"{p}: data.attrs['subtask_names'] {subtask_names} must be distinct names")
    k = len(subtask_names)
    demos, shapes = [], {}
    for n in names:
        g, at = data[n], {"k": k}   # T and A are bound per demo; k by the file
        attrs = check_h5(DEMO, g, p, f"data/{n}", at)
        keys = list(g["obs"].keys()) if obs_keys is None else list(obs_keys)
        missing = [key for key in keys if key not in g["obs"]]
        if missing:
            raise UserError(f"{p}: data/{n}/obs lacks {missing}; available: {sorted(g['obs'].keys())}")
        for key, ds in [("actions", g["actions"])] + [(f"obs/{key}", g["obs"][key]) for key in keys]:
            first = shapes.setdefault(key, (n, ds.shape[1:]))
            if ds.shape[1:] != first[1]:
                raise UserError(f"{p}: data/{n}/{key} has rows of shape {ds.shape[1:]} but data/{first[0]}/{key} "
                                f"has {first[1]}: every demo must have the same layout")
        fix = "drop or repair that demo, or rerun " + made_by
        sg = g["datagen_info/subtask_term_signals"] if "datagen_info/subtask_term_signals" in g else {}
        demos.append(dict(
            actions=read_dataset(DEMO.fields["actions"], g["actions"], f"{p}: data/{n}/actions", fix, at).astype(np.float32),
            obs={key: read_dataset(DEMO.fields["obs"].fields.fields.get(key, DEMO.fields["obs"].fields.fields["*"]),
                                   g["obs"][key], f"{p}: data/{n}/obs/{key}", fix, at) for key in keys},
            signals={s: read_dataset(SIGNAL, sg[s], f"{p}: data/{n}/datagen_info/subtask_term_signals/{s}", fix, at)
                     for s in sg.keys()},
            states=read_dataset(DEMO.fields["states"], g["states"], f"{p}: data/{n}/states", fix, at)
            if "states" in g else None,
            operator=attrs["operator"], seed=attrs["seed"],
            gt_subtask_good=attrs["gt_subtask_good"], gt_errors=attrs["gt_errors"],
            gt_recoveries=attrs["gt_recoveries"]))   # labels (issue #36): for measuring only
    return dict(demo_names=names, demos=demos, subtask_names=subtask_names, env_args=top["env_args"],
                has_subtask_names="subtask_names" in data.attrs)


def obs_keys_of(path, made_by="01_collect.py") -> list:
    """The observation keys of the file's first demo (robomimic layout), without reading any data."""
    return list(obs_layout_of(path, made_by))


def obs_layout_of(path, made_by="01_collect.py") -> dict:
    """{obs key: (row shape, dtype kind)} of the file's first demo (its layout checked), without reading any data."""
    from gib import lerobot
    from gib.schema import DEMO, check_h5

    if lerobot.is_lerobot(path):
        return lerobot.feature_layout(lerobot.read_info(path))
    p = require_file(path, made_by)
    f = _open_h5(p, made_by)
    try:
        with f:
            first = _demo_names(p, f, made_by)[0]     # first: its one-line errors (no 'data' group, ...)
            check_h5(DEMO, f["data"][first], p, f"data/{first}", {})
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
