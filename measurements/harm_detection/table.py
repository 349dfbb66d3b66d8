"""table.md of measurements/harm_detection/run.sh: per collection, before (paper scoring, m 0.5), robust
scoring at m 0.3 on one BED run, pooled over three, and pooled with --rho-rule otsu (the crowd's defaults now), GiB's rho, GiB's and LOF's subtask AUROC and each method's removals by error kind
at GiB's label-free rho, from 04's detect JSONs. Usage: python measurements/harm_detection/table.py WORKDIR"""
import json
import sys

W = sys.argv[1]
KINDS = ["partial_close", "placed_outside", "dropped", "pushed_object", "missed_grasp", "hesitation"]
print("GiB and LOF at GiB's label-free rho (measurements/harm_detection/run.sh). Before: `--scoring paper` at "
      "BED m = 0.5, BED seed 0; robust: `--scoring robust` at m = 0.3, BED seed 0; pooled: robust at m = 0.3 with "
      "`--bed-pool` over BED seeds 0, 1, 2, at the tolerance rule's rho; otsu: pooled, at `--rho-rule otsu`'s rho (the crowd's defaults now). LOF sees BED seed 0's latents. Error-kind "
      "columns: bad subtasks of that kind removed by GiB, by LOF, of those present. AUROC intervals: 95% bootstrap "
      "over demos, scores fixed.\n")
print("| collection | scoring, m | rho / #bad | GiB AUROC | LOF AUROC | GiB above LOF | "
      + " | ".join(f"{k}: GiB, LOF" for k in KINDS) + " |")
print("|---" * (6 + len(KINDS)) + "|")
for s in ("0", "101", "102", "103"):
    for sc, m, how, label in (("paper", "0.5", "one", "before: paper, m 0.5"), ("robust", "0.3", "one", "robust, m 0.3"),
                              ("robust", "0.3", "pooled", "pooled: robust, m 0.3, 3 BED runs"),
                              ("robust", "0.3", "otsu", "otsu: pooled, rho rule otsu")):
        O = f"{W}/crowd_s{s}/m{m}/harmdet_{sc}_{how}"
        g, l = (json.load(open(f"{O}/detect_{meth}.json")) for meth in ("gib", "lof"))
        rk = lambda d, k: d["recall_per_error_kind"].get(k, dict(removed=0, total=0))  # noqa: E731
        cells = [f"{rk(g, k)['removed']}, {rk(l, k)['removed']} of {rk(g, k)['total']}" for k in KINDS]
        name = "default 0" if s == "0" else f"held-out {s}"
        print(f"| {name} | {label} | {g['rho']} / {g['n_bad']} | {g['auroc']:.3f} [{g['auroc_ci'][0]:.3f}, "
              f"{g['auroc_ci'][1]:.3f}] | {l['auroc']:.3f} [{l['auroc_ci'][0]:.3f}, {l['auroc_ci'][1]:.3f}] | "
              f"{'yes' if g['auroc'] > l['auroc'] else 'no'} | " + " | ".join(cells) + " |")
