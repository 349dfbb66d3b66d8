"""Why the paper's scoring misses partial closes (crowd 101): Eq. 6's d over each close subtask in chunks of
10 steps (leave-one-out for w = 1 demos), partial against good closes; and how well the drawer opening
(obs 'object'[7]) is linearly decodable from BED's z (R^2 of a least-squares fit over all steps).
Usage (repository root): .venv/bin/python measurements/scoring_robust/explore/why.py DIR  (e.g. the c101 folder)"""
import sys
import numpy as np
sys.path.insert(0, '.'); sys.path.insert(0, 'measurements/scoring_crowd'); sys.path.insert(0, 'measurements/scoring_robust/explore')
import variants as V  # noqa: E402  (it imports measurements/stage04.py, 04's functions as the module "sc")
import sc  # noqa: E402
import common as C  # noqa: E402

D = sys.argv[1]
x, din, dout = V.step_distances(D)
j = 2
rows = []
for i in range(len(x.names)):
    lab = x.gt_errors[i][j] or ("good" if x.gt_good[i, j] == 1 else "never")
    if not x.present[i, j] or lab not in ("partial_close", "good"):
        continue
    d = dout.get((i, j), din[i, j])
    rows.append((lab, int(x.w_binary[i]), [d[a:a + 10].mean() for a in range(0, len(d), 10)]))
for lab, w, ch in sorted(rows, key=lambda r: r[0]):
    print(f"{lab:13s} w={w} T~{10 * len(ch):3d}  " + " ".join(f"{c:4.1f}" for c in ch))
for lab in ("good", "partial_close"):
    last = [r[2][-1] for r in rows if r[0] == lab]
    print(f"{lab}: mean d of the last chunk {np.mean(last):.2f} (range {min(last):.1f}-{max(last):.1f}), n = {len(last)}")
xs = C.inputs(sc, D, "lof", "state")  # with the obs, for the drawer opening
y = np.concatenate([dm["obs"]["object"][:, 7] for dm in xs.demos])
Z = np.c_[xs.z, np.ones(len(xs.z))]
coef, *_ = np.linalg.lstsq(Z, y, rcond=None)
print(f"drawer opening from z, linear least squares over {len(y)} steps: R^2 = {1 - (y - Z @ coef).var() / y.var():.3f}")
