"""Where the label-free rho stops under --scoring robust (issue #13/#10): per subtask j, the tolerance
of label_free_rho (median + 3 MAD of the w = 1 demos' scores), how many present subtasks lie above it
(what rho counts), and where the bad subtasks of each kind lie against it and in Eq. 2's global
ranking. Labels measure only.
Usage (repository root): .venv/bin/python measurements/scoring_robust/explore/rho_rule.py DEMOS BED SEGMENTS
"""
import sys
import numpy as np
from sklearn.metrics import roc_auc_score
sys.path.insert(0, '.'); sys.path.insert(0, 'measurements/scoring_crowd')
import variants as V  # noqa: E402  (registers 04_score.py as the module "sc")
import sc  # noqa: E402

demos, bed, segments = sys.argv[1:4]
class A: pass  # noqa: E701
a = A(); a.data = demos; a.bed = bed; a.segments = segments; a.method = "gib"; a.lof_features = "latent"  # noqa: E702
x = sc.load_inputs(a)
P = dict(phases=4, fit="mcd", aggregate="p90")
scored = sc.gib_scores(x.z, x.B, x.w_binary, x.starts, V.COND_MAX, P["aggregate"], P["phases"], P["fit"], 0)
rho, tol = sc.label_free_rho(x.z, x.B, x.w_binary, x.starts, x.present, V.COND_MAX, 3.0, P["aggregate"],
                             P["phases"], P["fit"], 0, scored)
S = np.where(x.present, scored[1], -np.inf)
order = np.argsort(-S, axis=None)
rank = np.empty(S.size, int); rank[order] = np.arange(1, S.size + 1); rank = rank.reshape(S.shape)  # noqa: E702
lab = x.present & (x.gt_good >= 0); bad = lab & (x.gt_good == 0)  # noqa: E702
print(f"{demos}: rho auto = {rho}, bad = {bad.sum()}, present = {x.present.sum()}")
for j, name in enumerate(x.subtask_names):
    above = x.present[:, j] & (S[:, j] > tol[j])
    good = lab[:, j] & ~bad[:, j]
    print(f"  {name:6s} tol {tol[j]:7.2f}  above tol {above.sum():3d} (bad {int((above & bad[:, j]).sum())}, "
          f"good {int((above & good).sum())})  bad {int(bad[:, j].sum())}  "
          f"good scores: median {np.median(S[good, j]):.2f} max {S[good, j].max():.2f}")
    kinds = sorted({x.gt_errors[i][j] for i in range(len(x.names)) if bad[i, j]})
    for e in kinds:
        ii = [i for i in range(len(x.names)) if bad[i, j] and x.gt_errors[i][j] == e]
        s = S[ii, j]; r = rank[ii, j]  # noqa: E702
        print(f"    {e:15s} n={len(ii):2d} above tol {int((s > tol[j]).sum()):2d}  score/tol "
              f"{np.min(s / tol[j]):.2f}-{np.max(s / tol[j]):.2f}  global rank {r.min()}-{r.max()}  "
              f"w=1 among them {int(x.w_binary[ii].sum())}  AUROC against this subtask's good "
              f"{roc_auc_score(np.r_[np.zeros(good.sum()), np.ones(len(ii))], np.r_[S[good, j], s]):.3f}")
