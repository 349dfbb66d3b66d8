"""Artifact I/O shared by the stage scripts.

Every artifact is written atomically: to a temporary file in the same folder,
then renamed over the target, so a crash never leaves half a file and never
destroys the previous version.

Every user-facing problem (missing input, bad flag value) is raised as
`UserError`; `run_cli` turns it into one line on stderr and exit code 2.
"""
from __future__ import annotations

import contextlib
import json
import os
import random
import sys
import tempfile
from pathlib import Path

import numpy as np

# The drawer task's subtasks, in order: the one definition (gib.env.DrawerEnv, 01 and the
# HDF5's default use it; a file's own `subtask_names` attribute wins where it has one).
SUBTASK_NAMES = ["pick", "place", "close"]
# The low-dim observation keys (robomimic names), in the order stages concatenate them.
LOWDIM_KEYS = ["robot0_eef_pos", "robot0_eef_quat", "robot0_gripper_qpos", "robot0_joint_pos", "object"]
IMAGE_KEYS = ["agentview_image", "robot0_eye_in_hand_image"]


class UserError(Exception):
    """A problem the user can fix (named file, named flag). Printed as one line."""


# ----------------------------------------------------------------------------
# command-line plumbing
# ----------------------------------------------------------------------------
def run_cli(main, parser, argv=None):
    """Parse argv, call main(args); turn UserError into a one-line error, exit 2."""
    args = parser.parse_args(argv)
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
# atomic writes
# ----------------------------------------------------------------------------
_UMASK = os.umask(0)
os.umask(_UMASK)


@contextlib.contextmanager
def atomic_path(path):
    """Yield a temporary path beside `path`; rename it over `path` on success.

    On any exception the temporary file is removed and `path` is untouched.
    The temporary name keeps the suffix, so libraries that look at it
    (np.savez, matplotlib) behave as for the real name.
    """
    p = check_writable(path)
    fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=f".{p.stem}.", suffix=f".tmp{p.suffix}")
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o666 & ~_UMASK)  # mkstemp makes 0600; give the usual permissions
        os.replace(tmp, p)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.remove(tmp)
        raise


def save_npz(path, **arrays) -> Path:
    """np.savez_compressed, atomically."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            np.savez_compressed(f, **arrays)
    return Path(path)


def load_npz(path, made_by: str, keys=()) -> dict:
    """Load an .npz artifact into a dict; clear errors if missing or incomplete."""
    p = require_file(path, made_by)
    try:
        with np.load(p, allow_pickle=False) as f:
            out = {k: f[k] for k in f.files}
    except Exception as e:  # corrupt or not an npz
        raise UserError(f"{p} is not a readable .npz ({e.__class__.__name__}): rerun {made_by}") from None
    missing = [k for k in keys if k not in out]
    if missing:
        raise UserError(f"{p} lacks keys {missing}: rerun {made_by}")
    return out


def save_json(path, obj) -> Path:
    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(obj, indent=2, default=_json_default) + "\n")
    return Path(path)


def _json_default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o)}")


def save_torch(path, obj) -> Path:
    import torch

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
def demo_sort_key(name: str) -> int:
    return int(name.split("_")[-1])


def load_demos(path, obs_keys=None, made_by="01_collect.py") -> dict:
    """Read a robomimic-layout HDF5 into memory.

    Returns a dict with
      demo_names  list[str], in demo_0, demo_1, ... order
      demos       list[dict]: actions (T,7), obs {key: (T,...)}, signals {name: (T,)},
                  operator (str or None), gt_subtask_good (k,) or None, gt_errors list or None
      subtask_names list[str], env_args dict
    obs_keys: which obs keys to read (None = all).
    Ground-truth attributes are optional, so GiB runs on any robomimic dataset.
    """
    import h5py

    p = require_file(path, made_by)
    try:
        f = h5py.File(p, "r")
    except OSError:
        raise UserError(f"{p} is not a readable HDF5 file: rerun {made_by}") from None
    with f:
        if "data" not in f:
            raise UserError(f"{p} has no 'data' group: not a robomimic dataset")
        data = f["data"]
        names = sorted([k for k in data.keys() if k.startswith("demo_")], key=demo_sort_key)
        if not names:
            raise UserError(f"{p} holds no demos (data/demo_*): rerun {made_by}")
        subtask_names = json.loads(data.attrs.get("subtask_names", json.dumps(SUBTASK_NAMES)))
        env_args = json.loads(data.attrs.get("env_args", "{}"))
        demos = []
        for n in names:
            g = data[n]
            if "actions" not in g or "obs" not in g:
                raise UserError(f"{p}: data/{n} lacks 'actions' or 'obs'")
            keys = list(g["obs"].keys()) if obs_keys is None else list(obs_keys)
            missing = [k for k in keys if k not in g["obs"]]
            if missing:
                raise UserError(f"{p}: data/{n}/obs lacks {missing}; available: {sorted(g['obs'].keys())}")
            sig = {}
            if "datagen_info/subtask_term_signals" in g:
                sg = g["datagen_info/subtask_term_signals"]
                sig = {s: sg[s][()] for s in sg.keys()}
            demos.append(
                dict(
                    actions=g["actions"][()].astype(np.float32),
                    obs={k: g["obs"][k][()] for k in keys},
                    signals=sig,
                    states=g["states"][()] if "states" in g else None,
                    operator=_attr_str(g.attrs.get("operator")),
                    gt_subtask_good=np.asarray(g.attrs["gt_subtask_good"]) if "gt_subtask_good" in g.attrs else None,
                    gt_errors=json.loads(g.attrs["gt_errors"]) if "gt_errors" in g.attrs else None,
                )
            )
    return dict(demo_names=names, demos=demos, subtask_names=subtask_names, env_args=env_args)


def obs_keys_of(path, made_by="01_collect.py") -> list:
    """The observation keys of the file's first demo (robomimic layout), without reading any data."""
    import h5py

    p = require_file(path, made_by)
    try:
        with h5py.File(p, "r") as f:
            first = sorted((n for n in f["data"].keys() if n.startswith("demo_")), key=demo_sort_key)[0]
            return list(f["data"][first]["obs"].keys())
    except (OSError, KeyError, IndexError):
        raise UserError(f"{p} is not a robomimic HDF5 with data/demo_*/obs: rerun {made_by}") from None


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
