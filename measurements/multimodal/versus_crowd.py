"""What the second grasp mode costs GiB: the crowd collection of the same seed (same users, same planned errors,
one way to pick) against its multimodal twin (issue #32).

Usage (repository root): .venv/bin/python measurements/multimodal/versus_crowd.py CROWD_DIR MM_DIR
Each DIR holds demos.hdf5 and 04's default mask_gib.npz. 01 draws the grasp modes from a generator of their own,
so the two collections share their users, plans and episode seeds; only the pick's approach differs. Paired by
demo: the same resampled demos for both (95% bootstrap over demos, 2000 resamples).
"""
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, ".")
from gib.io import load_demos  # noqa: E402
from gib.stats import auroc, demo_bootstrap  # noqa: E402

dirs = [Path(a) for a in sys.argv[1:3]]
G, E, S, R = [], [], [], []
for d in dirs:
    D = load_demos(d / "demos.hdf5", obs_keys=[])
    m = np.load(d / "mask_gib.npz")
    G.append(np.stack([np.asarray(x["gt_subtask_good"]) for x in D["demos"]]))
    E.append([x["gt_errors"] for x in D["demos"]])
    S.append(m["scores"])
    R.append(np.asarray(m["beta"]) == 0)
same = [i for i in range(len(G[0])) if E[0][i] == E[1][i]]
print(f"{dirs[0].name} vs {dirs[1].name}: {len(same)} of {len(G[0])} demos with the same labelled errors (paired on these)")
idx_all = np.array(same)


def pick_stats(k, idx):
    g, s, r = G[k][idx, 0], S[k][idx, 0], R[k][idx, 0]
    lab = g >= 0
    bad = g == 0
    return dict(auroc=auroc(bad[lab], s[lab]), recall=float(r[bad].mean()) if bad.any() else None,
                fp=float(r[g == 1].mean()) if (g == 1).any() else None)


for key in ("auroc", "recall", "fp"):
    vals = [pick_stats(k, idx_all)[key] for k in (0, 1)]

    def diff(i, key=key):
        a, b = pick_stats(1, idx_all[i])[key], pick_stats(0, idx_all[i])[key]
        return None if a is None or b is None else a - b
    lo_hi = demo_bootstrap(diff, len(idx_all))
    name = {"auroc": "pick AUROC", "recall": "pick errors removed", "fp": "good picks removed"}[key]
    print(f"  {name:20s} crowd {vals[0]:.3f}  multimodal {vals[1]:.3f}  multimodal - crowd {vals[1] - vals[0]:+.3f} "
          f"[{lo_hi[0]:+.3f}, {lo_hi[1]:+.3f}]")
for kind in ("missed_grasp", "pushed_object", "hesitation"):
    for k, lab in ((0, "crowd"), (1, "multimodal")):
        n = [i for i in same if E[k][i] and E[k][i][0] == kind]
        print(f"  pick {kind:14s} {lab:10s} removed {int(R[k][n, 0].sum())}/{len(n)}")
