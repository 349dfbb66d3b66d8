import sys
import numpy as np
sys.path.insert(0, "/work/exp/robust")
from study import S, measure
for cfg, pre in (("crowd", "s"), ("expert-rich", "er_s")):
    for s in (101, 102, 103):
        D = f"/work/exp/heldout/{cfg}/s{s}"
        bed = f"/work/exp/m_study/{pre}{s}_m0.5/bed.npz"
        a = S.build_parser().parse_args(["--method", "lof", "--rho", "1", "--data", f"{D}/demos.hdf5", "--bed", bed,
                                         "--segments", f"{D}/segments.npz"])
        x = S.load_inputs(a)
        _, g, _ = S.gib_scores(x.z, x.B, x.w_binary, x.starts, a.cond_max)
        l = S.MASKS["lof"](x, a)["scores"]
        ag, rg, kg = measure(x, g); al, rl, kl = measure(x, l)
        print(f"{cfg} s{s} m=0.5  GiB AUROC {ag:.3f} recall {rg:.2f} | LOF AUROC {al:.3f} recall {rl:.2f} | partial_close GiB {kg.get('partial_close')} LOF {kl.get('partial_close')} | hesitation GiB {kg.get('hesitation')} LOF {kl.get('hesitation')}")
