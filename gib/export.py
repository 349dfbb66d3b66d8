"""04_score.py --export: the curated data set, as a robomimic-layout HDF5 that any learner can train on.

NOT the paper, which trains its own policy on the beta mask (Eq. 2); this hands the same selection to
someone else's learner (robomimic's BC or Diffusion Policy, anything that reads robomimic HDF5; issue #35,
docs/own_data.md). The input file is opened read-only and never written.

What is written:
  data/demo_<m>   one per maximal run of kept steps (step_weight > 0) of a source demo, in source order:
                  every dataset of the source demo with one row per step (obs/*, next_obs/*, actions, rewards,
                  dones, states, ...) sliced to the run [start, end); other datasets copied whole;
                  beta (end - start,) float32: the mask's step weight on those steps (for learners that take
                  sample weights; 1 for every mask 04 makes, as removed steps are not exported), times the
                  source demo's own beta where it has one (a curated file curated again);
                  attrs: the source demo's attributes but its labels (gt_*, events: they describe the whole
                  source demo), num_samples, source_demo, source_start, source_end
  data.attrs      the source's (env_args among them), total (the exported steps), gib_source, gib_mask
  mask/<key>      every filter key of the source (mask/train, mask/valid, ...), with the names of the new demos
                  cut from its demos
A demo with every step removed writes no demo; one with nothing removed is copied whole.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from gib.provenance import made_with_json

from gib.io import UserError, atomic_path, demo_starts

LABEL_ATTRS = ("events",)          # besides every gt_* attribute: source-demo labels, not carried


def kept_runs(weights) -> list:
    """The maximal runs [start, end) of steps with weight > 0."""
    keep = np.asarray(weights) > 0
    edges = np.flatnonzero(np.diff(np.concatenate([[0], keep.astype(np.int8), [0]])))
    return [(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2])]


def _copy_sliced(src_group, dst_group, T, a, b):
    """Every dataset under src_group (recursively): sliced to rows [a, b) where it has T rows, else copied."""
    for key, item in src_group.items():
        if key == "beta" and src_group.name.count("/") == 2:   # a demo's own beta (a curated file again): see below
            continue
        if hasattr(item, "keys"):
            _copy_sliced(item, dst_group.require_group(key), T, a, b)
        else:   # the source's compression kept (gzip cameras stay small)
            kw = dict(compression=item.compression, compression_opts=item.compression_opts) if item.compression else {}
            dst_group.create_dataset(key, data=item[a:b] if item.shape[:1] == (T,) else item[()], **kw)


def export_curated(src, dst, names, step_weight, ends, mask_label, beta=None, scores=None, subtask_names=()) -> dict:
    """Write the curated copy of src (see the module docstring) to dst, atomically. Returns counts. A LeRobot
    folder's copy is a LeRobot folder (gib.lerobot.export_lerobot; beta, scores and subtask_names: its report)."""
    from gib import lerobot

    if lerobot.is_lerobot(src):
        c = lerobot.export_lerobot(src, dst, names, step_weight, ends, mask_label, beta, scores, subtask_names)
        return dict(demos=c["episodes"], from_demos=c["from_episodes"], steps=c["frames"])
    import h5py

    starts = demo_starts(ends)
    new_of, n_steps = {}, 0
    with h5py.File(src, "r") as fi, atomic_path(dst, Path(src).stat().st_size) as tmp:   # at most the source
        with h5py.File(tmp, "w") as fo:
            data = fo.create_group("data")
            for k, v in fi["data"].attrs.items():
                data.attrs[k] = v
            data.attrs["made_with"] = made_with_json()   # this export's versions and lock (gib/provenance.py)
            for i, name in enumerate(names):
                w = np.asarray(step_weight[starts[i]:ends[i]], dtype=np.float32)
                g = fi["data"][name]
                T = len(w)
                for a, b in kept_runs(w):
                    new = f"demo_{sum(len(v) for v in new_of.values())}"
                    o = data.create_group(new)
                    _copy_sliced(g, o, T, a, b)
                    src_beta = g["beta"][()][a:b] if "beta" in g and g["beta"].shape == (T,) else 1.0
                    o.create_dataset("beta", data=(w[a:b] * src_beta).astype(np.float32))
                    for k, v in g.attrs.items():
                        if not (k.startswith("gt_") or k in LABEL_ATTRS):
                            o.attrs[k] = v
                    o.attrs.update(num_samples=b - a, source_demo=name, source_start=a, source_end=b)
                    new_of.setdefault(name, []).append(new)
                    n_steps += b - a
            if not new_of:
                raise UserError(f"--export {dst}: the mask keeps no step of {src}, so there is nothing to export "
                                "(a mask that removes less, e.g. a smaller --rho)")
            data.attrs.update(total=n_steps, gib_source=str(src), gib_mask=mask_label)
            for key, ds in (fi["mask"].items() if "mask" in fi else []):
                if hasattr(ds, "keys"):
                    continue
                src_names = [n.decode() if isinstance(n, bytes) else str(n) for n in ds[()]]
                kept = [m for n in src_names for m in new_of.get(n, [])]
                fo.create_dataset(f"mask/{key}", data=np.array(kept, dtype="S"))
    return dict(demos=sum(len(v) for v in new_of.values()), from_demos=len(new_of), steps=n_steps)


def check_export_source(src, names, ends):
    """Before 04 writes anything: every dataset the export will copy from src, read through the demo's schema
    (gib.schema.check_h5_values): numbers or strings, floats finite, a demo's own beta in [0, 1]; a one-line
    UserError naming it otherwise (issue #50: the export used to write the mask first and copy NaN). Links,
    group/dataset swaps and shapes were refused when 04 read the file (gib.schema.check_h5)."""
    import h5py

    from gib import lerobot
    from gib.schema import DEMO, check_h5_values

    fix = f"repair {src} (or export from a file without it); nothing was written"
    if lerobot.is_lerobot(src):
        return lerobot.check_export_source(src, fix)
    with h5py.File(src, "r") as f:
        for name in names:
            check_h5_values(DEMO, f["data"][name], f"--export: {src}", f"data/{name}", fix)


def check_exports_something(step_weight, dst, src):
    """Before 04 writes anything: a mask that keeps no step exports nothing (one line, nothing written)."""
    if not (np.asarray(step_weight) > 0).any():
        raise UserError(f"--export {dst}: the mask keeps no step of {src}, so there is nothing to export "
                        "(a mask that removes less, e.g. a smaller --rho); nothing was written")


def check_export_path(path, data_path):
    """Before any work: --export names an .hdf5/.h5 file for a robomimic source (robomimic's readers look at
    nothing else), a folder outside the source for a LeRobot folder (the copy is a LeRobot folder too)."""
    from gib import lerobot

    if path is None:
        return None
    p = Path(path)
    if lerobot.is_lerobot(data_path):
        if path == "" or p.suffix.lower() in (".hdf5", ".h5"):
            raise UserError(f"--export {path!r}: the curated copy of the LeRobot folder {data_path} is a LeRobot "
                            "folder: give a folder path (not .hdf5)")
        if Path(data_path).resolve() in (p.resolve(), *p.resolve().parents):
            raise UserError(f"--export {path} lies inside the input {data_path}: writing it would change the input; "
                            "choose a folder outside it")
        if p.exists() or p.is_symlink():
            raise UserError(f"--export {path} exists: give a new folder (an export never replaces a folder; remove "
                            "an earlier export yourself)")
        return p
    if path == "" or p.suffix.lower() not in (".hdf5", ".h5"):
        raise UserError(f"--export {path!r}: give a .hdf5 path for the curated copy of {data_path}")
    return p


def source_bytes(src) -> int:
    """The bytes of the source file or folder: the room an export needs at most."""
    p = Path(src)
    return sum(q.stat().st_size for q in p.rglob("*") if q.is_file()) if p.is_dir() else p.stat().st_size
