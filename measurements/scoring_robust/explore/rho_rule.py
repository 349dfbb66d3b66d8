"""Where the label-free rho stops under --scoring robust (issue #13/#10): per subtask j, the tolerance
of label_free_rho (median + 3 MAD of the w = 1 demos' scores), how many present subtasks lie above it
(what rho counts), how many of BED's w = 1 demos have it good or bad, where the bad subtasks of each
kind lie against it and in Eq. 2's global ranking, and what Eq. 2 removes at rho auto and at rho = #bad.
Labels measure only.
Usage (repository root): .venv/bin/python measurements/scoring_robust/explore/rho_rule.py DEMOS BED SEGMENTS
"""
import sys
import numpy as np
from sklearn.metrics import roc_auc_score
sys.path.insert(0, '.'); sys.path.insert(0, 'measurements/scoring_crowd'); sys.path.insert(0, 'measurements/scoring_robust/explore')
import variants as V  # noqa: E402  (it imports measurements/stage04.py, 04's functions as the module "sc")
import sc  # noqa: E402
import common as C  # noqa: E402

demos, bed, segments = sys.argv[1:4]
x = C.inputs_at(sc, demos, bed, segments)
P = sc.SCORINGS["robust"]
scored = sc.gib_scores(x.z, x.B, x.w_binary, x.starts, V.COND_MAX, P["aggregate"], P["phases"], P["fit"], 0)
rho, tol = sc.label_free_rho(x.z, x.B, x.w_binary, x.starts, x.present, V.COND_MAX, 3.0, P["aggregate"],
                             P["phases"], P["fit"], 0, scored)
S = np.where(x.present, scored[1], -np.inf)
order = np.argsort(-S, axis=None)
rank = np.empty(S.size, int); rank[order] = np.arange(1, S.size + 1); rank = rank.reshape(S.shape)  # noqa: E702
_, lab, bad = C.labels(x)
print(f"{demos}: rho auto = {rho}, bad = {bad.sum()}, present = {x.present.sum()}")
for j, name in enumerate(x.subtask_names):
    above = x.present[:, j] & (S[:, j] > tol[j])
    good = lab[:, j] & ~bad[:, j]
    w1 = x.present[:, j] & (x.w_binary == 1)
    print(f"  {name:6s} tol {tol[j]:7.2f}  above tol {above.sum():3d} (bad {int((above & bad[:, j]).sum())}, "
          f"good {int((above & good).sum())})  bad {int(bad[:, j].sum())}  "
          f"good scores: median {np.median(S[good, j]):.2f} max {S[good, j].max():.2f}  "
          f"BED's w = 1 demos: {int((w1 & good).sum())} good, {int((w1 & bad[:, j]).sum())} bad")
    kinds = sorted({x.gt_errors[i][j] for i in range(len(x.names)) if bad[i, j]})
    for e in kinds:
        ii = [i for i in range(len(x.names)) if bad[i, j] and x.gt_errors[i][j] == e]
        s = S[ii, j]; r = rank[ii, j]  # noqa: E702
        print(f"    {e:15s} n={len(ii):2d} above tol {int((s > tol[j]).sum()):2d}  score/tol "
              f"{np.min(s / tol[j]):.2f}-{np.max(s / tol[j]):.2f}  global rank {r.min()}-{r.max()}  "
              f"w=1 among them {int(x.w_binary[ii].sum())}  AUROC against this subtask's good "
              f"{roc_auc_score(np.r_[np.zeros(good.sum()), np.ones(len(ii))], np.r_[S[good, j], s]):.3f}  "
              f"good at or above its lowest score {int((S[good, j] >= s.min()).sum())}/{int(good.sum())}")
for r in (rho, int(bad.sum())):
    rem = x.present & (sc.top_rho_beta(S, x.present, r) == 0)
    print(f"  Eq. 2 at rho {r}: removes {int((rem & lab & ~bad).sum())} good subtasks and "
          f"{int(sum(rem[i, j] for i, j in zip(*np.nonzero(bad)) if x.gt_errors[i][j] == 'partial_close'))} partial closes")
