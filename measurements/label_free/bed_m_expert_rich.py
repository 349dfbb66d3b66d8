import sys, os
import numpy as np
sys.path.insert(0, "/work/exp/robust")
from study import S, measure
for s in (101, 102, 103):
    D = f"/work/exp/heldout/expert-rich/s{s}"
    for m in ("0.5", "0.6"):
        bed = f"{D}/bed.npz" if m == "0.6" else f"/work/exp/m_study/er_s{s}_m{m}/bed.npz"
        for agg in ("mean", "sum"):
            a = S.build_parser().parse_args(["--method", "gib", "--rho", "1", "--data", f"{D}/demos.hdf5", "--bed", bed,
                                             "--segments", f"{D}/segments.npz", "--aggregate", agg])
            x = S.load_inputs(a)
            _, sc, _ = S.gib_scores(x.z, x.B, x.w_binary, x.starts, a.cond_max, agg)
            au, rec, kinds = measure(x, sc)
            rho, _ = S.label_free_rho(x.z, x.B, x.w_binary, x.starts, x.present, a.cond_max, aggregate=agg)
            lab = x.present & (x.gt_good >= 0); bad = lab & (x.gt_good == 0)
            beta = S.top_rho_beta(sc, x.present, rho); rem = (beta == 0) & lab
            tp = (rem & bad).sum(); p = tp / max(1, rem.sum()); r = tp / bad.sum()
            demo_bad = (x.gt_good == 0).any(1)
            print(f"s{s} m={m} {agg:4s} kept {int(x.w_binary.sum()):2d} (bad demos kept {int((demo_bad & (x.w_binary == 1)).sum()):2d}, "
                  f"good rejected {int((~demo_bad & (x.w_binary == 0)).sum())}) AUROC {au:.3f} recall@n_bad {rec:.3f} "
                  f"| rho auto {rho:3d} / n_bad {int(bad.sum())}: P {p:.2f} R {r:.2f} F1 {2*p*r/max(1e-9,p+r):.2f}", flush=True)
