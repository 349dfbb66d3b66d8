"""Aggregation of Eq. 6's per-step d over a subtask: mean (paper), p90, max, mean of the top 25%,
sum / median expert length (length-aware). Held-out seeds; labels only to measure."""
import sys, glob
import numpy as np
sys.path.insert(0, "/work/exp/robust")
from study import S, measure
res = {}
for D in sorted(glob.glob(sys.argv[1])):
    a = S.build_parser().parse_args(["--method", "gib", "--rho", "1", "--data", f"{D}/demos.hdf5", "--bed", f"{D}/bed.npz",
                                     "--segments", f"{D}/segments.npz"])
    x = S.load_inputs(a)
    d, base, _ = S.gib_scores(x.z, x.B, x.w_binary, x.starts, a.cond_max)
    N, k, _ = x.B.shape
    L = np.array([[x.B[i, j, 1] - x.B[i, j, 0] for j in range(k)] for i in range(N)], float)
    w1 = x.w_binary == 1
    medL = np.array([np.median(L[w1 & x.present[:, j], j]) for j in range(k)])
    aggs = {"mean": np.mean, "p90": lambda v: np.percentile(v, 90), "max": np.max,
            "top25": lambda v: np.sort(v)[-max(1, len(v) // 4):].mean(), "p75": lambda v: np.percentile(v, 75)}
    for name, f in list(aggs.items()) + [("sum/medlen", None), ("mean*len/medlen", None)]:
        sc = np.full((N, k), np.nan)
        for i in range(N):
            for j in range(k):
                r = np.r_[S.subtask_rows(x.starts, x.B, i, j)]
                if len(r):
                    if name == "sum/medlen": sc[i, j] = d[r].sum() / medL[j]
                    elif name == "mean*len/medlen": sc[i, j] = d[r].mean() * np.sqrt(len(r) / medL[j])
                    else: sc[i, j] = f(d[r])
        au, rec, kinds = measure(x, sc)
        res.setdefault(name, []).append((au, rec, kinds.get("partial_close", [0, 0]), kinds.get("hesitation", [0, 0])))
        print(f"{D.split('heldout/')[-1]:22s} {name:16s} AUROC {au:.3f} recall {rec:.3f} " +
              " ".join(f"{kk}:{a_}/{b_}" for kk, (a_, b_) in sorted(kinds.items())), flush=True)
print()
for name, r in res.items():
    print(f"{name:16s} AUROC {np.mean([q[0] for q in r]):.3f} recall {np.mean([q[1] for q in r]):.3f} "
          f"partial_close {sum(q[2][0] for q in r)}/{sum(q[2][1] for q in r)} hesitation {sum(q[3][0] for q in r)}/{sum(q[3][1] for q in r)}")
