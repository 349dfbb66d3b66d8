"""0 expert + 60 lay, rate 0.5, held-out collections: GiB (mean / sum) and LOF detection for each BED m.
Labels only to measure. Prints per collection, m, method: BED kept set, AUROC, recall at rho = n_bad,
rho auto and its P/R/F1, recall per error kind at rho auto."""
import sys, os
import numpy as np
sys.path.insert(0, "/work/main/measurements/label_free")
from robust_fit import S, measure  # 04_score loaded through tests/conftest.py
seeds = [int(s) for s in sys.argv[1:]] or [101, 102, 103]
rows = []
for s in seeds:
    D = f"/work/exp/r05/s{s}"
    for m in ("0.3", "0.4", "0.5"):  # 0.4 exists for collection 101 only
        bed = f"{D}/bed_m{m}.npz"
        if not os.path.exists(bed):
            continue
        for meth, agg in (("gib", "mean"), ("gib", "sum"), ("lof", "mean")):
            a = S.build_parser().parse_args(["--method", meth, "--rho", "1", "--data", f"{D}/demos.hdf5", "--bed", bed,
                                             "--segments", f"{D}/segments.npz", "--aggregate", agg])
            x = S.load_inputs(a)
            if meth == "gib":
                _, sc, _ = S.gib_scores(x.z, x.B, x.w_binary, x.starts, a.cond_max, agg)
            else:
                sc = S.MASKS["lof"](x, a)["scores"]
            au, rec, _ = measure(x, sc)
            rho, _ = S.label_free_rho(x.z, x.B, x.w_binary, x.starts, x.present, a.cond_max, aggregate=agg)
            beta = S.top_rho_beta(sc, x.present, rho)
            d = S.detection_metrics(sc, beta, x.present, x.gt_good, x.gt_errors, rho)  # 04's own metrics
            p, r = d["precision_at_rho"], d["recall_at_rho"]
            kinds = {k: (v["removed"], v["total"]) for k, v in d["recall_per_error_kind"].items()}
            demo_bad = (x.gt_good == 0).any(1)
            name = f"{meth}-{agg}" if meth == "gib" else meth
            print(f"s{s} m={m} {name:8s} kept {int(x.w_binary.sum()):2d} (with errors {int((demo_bad & (x.w_binary == 1)).sum()):2d}, "
                  f"error-free rejected {int((~demo_bad & (x.w_binary == 0)).sum())}/{int((~demo_bad).sum())}) AUROC {au:.3f} R@n_bad {rec:.3f} "
                  f"| rho auto {rho:3d}/{d['n_bad']}: P {p:.2f} R {r:.2f} F1 {2*p*r/max(1e-9,p+r):.2f} | "
                  + " ".join(f"{k}:{a}/{b}" for k, (a, b) in sorted(kinds.items())), flush=True)
            rows.append((s, m, name, au, rec, 2 * p * r / max(1e-9, p + r)))
print()
import collections
agg = collections.defaultdict(list)
for s, m, name, au, rec, f1 in rows:
    agg[(m, name)].append((au, rec, f1))
for (m, name), v in sorted(agg.items()):
    v = np.array(v)
    print(f"m={m} {name:8s} n={len(v)} mean AUROC {v[:,0].mean():.3f} mean R@n_bad {v[:,1].mean():.3f} mean F1@auto {v[:,2].mean():.3f}")
