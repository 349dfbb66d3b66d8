"""The multimodal policies (issue #32): full-task success of each mask and the grasp mode of its successful rollouts.

Usage (repository root): .venv/bin/python measurements/multimodal/policies.py [ROOT] > measurements/multimodal/policies.txt
Reads ROOT/<config>_s0/results/eval_<mask>_s<seed>.json (policies.sh; 06 labels each rollout's grasp mode from its
end-effector path, gib.demonstrators.grasp_mode_of). Per composition and mask:
  - full-task success (mean ± std over seeds, per seed);
  - the successful rollouts' grasp modes, pooled over seeds: the share in mode b of those picked in a mode, and the
    share picked in neither (a direct approach); 95% bootstrap resampling seeds and then episodes;
  - each mask minus the ground-truth mask, and GiB minus each mask, in success (paired bootstrap over the seeds both
    have, then episodes: gib.stats);
  - where ROOT holds the collection's demos.hdf5 and masks, the share of mode b among the picks each mask trains on:
    the reference for the rollouts' share (a policy that keeps both modes picks in b about as often as its data).
"""
import functools
import glob
import json
import re
import sys

from pathlib import Path

import h5py
import numpy as np

sys.path.insert(0, ".")
from gib.io import load_demos  # noqa: E402
from gib.stats import paired_bootstrap_diff  # noqa: E402

ROOT = sys.argv[1] if len(sys.argv) > 1 else "mm"
MASKS = ("all", "bed", "gib", "oracle_subtask")
rng = np.random.default_rng(0)


def mode_shares(runs, n_boot=2000):
    """Of the successful episodes (over all seeds): the share picked in mode b among those picked in a mode (b / (a + b),
    the number to hold against the training picks' share), and the share picked in neither (a direct approach, which
    no multimodal demo makes; 06 writes ""). Each with a 95% bootstrap over seeds, then episodes."""
    def shares(rs):
        ok = np.concatenate([m[f == 1] for f, m in rs])
        moded = ok[ok != ""]
        return (np.mean(moded == "b") if len(moded) else np.nan, np.mean(ok == "") if len(ok) else np.nan)
    point = shares(runs)
    boot = []
    for _ in range(n_boot):
        rs = [runs[i] for i in rng.integers(0, len(runs), len(runs))]
        rs = [(f[j], m[j]) for f, m in rs for j in [rng.integers(0, len(f), len(f))]]
        boot.append(shares(rs))
    lo, hi = np.nanpercentile(np.array(boot, float), [2.5, 97.5], axis=0)
    return [(point[q], lo[q], hi[q]) for q in range(2)]


@functools.lru_cache(maxsize=None)
def pick_labels(folder):
    """Each demo's pick label (1 good, 0 bad, -1 absent) and grasp mode: read once per collection."""
    D = load_demos(Path(folder) / "demos.hdf5", obs_keys=[])
    good = np.array([np.asarray(d["gt_subtask_good"])[0] for d in D["demos"]])
    with h5py.File(Path(folder) / "demos.hdf5", "r") as h:
        mode = np.array([h["data"][n].attrs["grasp_mode"] for n in D["demo_names"]]).astype(str)
    return good, mode


def kept_picks(folder, mask):
    """The picks a mask trains on, by mode (the demos' grasp_mode attribute): (mode b among them, all of them,
    mode b among the kept good ones, the kept good ones), or None where ROOT lacks the collection's files."""
    f = Path(folder)
    if not (f / "demos.hdf5").exists() or not (f / f"mask_{mask}.npz").exists():
        return None
    good, mode = pick_labels(folder)
    kept = (np.asarray(np.load(f / f"mask_{mask}.npz")["beta"])[:, 0] == 1) & (good >= 0)
    return (int((kept & (mode == "b")).sum()), int(kept.sum()),
            int((kept & (good == 1) & (mode == "b")).sum()), int((kept & (good == 1)).sum()))


for cfg in ("multimodal", "multimodal-unbalanced"):
    runs = {}
    for f in sorted(glob.glob(f"{ROOT}/{cfg}_s0/results/eval_*_s[0-9]*.json")):
        mask, seed = re.search(r"eval_(.+)_s(\d+)\.json$", f).groups()
        r = json.load(open(f))
        runs.setdefault(mask, {})[int(seed)] = (np.array(r["episode_full_task"], float),
                                                np.array(r["episode_grasp_mode"], str))
    print(f"{cfg} (collection 0), full-task success and the successful rollouts' grasp mode")
    for m in MASKS:
        by = runs.get(m, {})
        if not by:
            print(f"  {m:15s} not trained")
            continue
        v = [by[s][0].mean() for s in sorted(by)]
        (p, lo, hi), (pn, nlo, nhi) = mode_shares([by[s] for s in sorted(by)])
        line = (f"  {m:15s} {np.mean(v):.2f} ± {np.std(v, ddof=1) if len(v) > 1 else float('nan'):.2f}  "
                + " / ".join(f"s{s} {by[s][0].mean():.2f}" for s in sorted(by))
                + f"   successes picked in b, of those in a mode: {p:.2f} [{lo:.2f}, {hi:.2f}]"
                + f"; in neither: {pn:.2f} [{nlo:.2f}, {nhi:.2f}]")
        shared = sorted(set(by) & set(runs.get("oracle_subtask", {})))
        if m != "oracle_subtask" and shared:
            d, dlo, dhi = paired_bootstrap_diff(np.array([by[s][0] for s in shared]),
                                                np.array([runs["oracle_subtask"][s][0] for s in shared]))
            line += f"   minus ground truth {d:+.2f} [{dlo:+.2f}, {dhi:+.2f}]"
        shared = sorted(set(by) & set(runs.get("gib", {})))
        if m != "gib" and shared:
            d, dlo, dhi = paired_bootstrap_diff(np.array([runs["gib"][s][0] for s in shared]),
                                                np.array([by[s][0] for s in shared]))
            line += f"   GiB minus it {d:+.2f} [{dlo:+.2f}, {dhi:+.2f}]"
        k = kept_picks(f"{ROOT}/{cfg}_s0", m)
        if k:
            line += f"   trained on picks in mode b: {k[0]}/{k[1]} = {k[0] / k[1]:.2f} (good ones {k[2]}/{k[3]})"
        print(line)
