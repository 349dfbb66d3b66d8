"""The detection-by-mode table of every multimodal collection (issue #32), from evaluate.py's by_mode.json.
Usage (repository root): .venv/bin/python measurements/multimodal/summarize.py ROOT > measurements/multimodal/detection.md
ROOT holds one folder per collection, <config>_s<seed>/ (measurements/multimodal/run.sh).
"""
import json
import sys
from pathlib import Path

root = Path(sys.argv[1])


def f(r, k, digits=2):
    v, ci = r.get(k), r.get(k + "_ci")
    if v is None:
        return "–"
    return f"{v:.{digits}f}" + (f" [{ci[0]:.{digits}f}, {ci[1]:.{digits}f}]" if ci else "")


print("# Detection by grasp mode (issue #32)\n")
print("Made by `measurements/multimodal/run.sh` and `summarize.py`. Each collection: `01_collect.py --config "
      "<config> --seed <seed>`, then 02, 03 and 04 with every default. *Good removed*: the share of the "
      "good subtasks (labels) that the mask removes, in the demos of each grasp mode, with a 95% bootstrap "
      "interval over that mode's demos; b − a resamples each mode's demos apart. The mode is a way to pick, "
      "so *picks* is the column that matters. AUROC: 04's, with its 95% bootstrap over demos.\n")
for d in sorted(p for p in root.iterdir() if (p / "by_mode.json").is_file()):
    o = json.loads((d / "by_mode.json").read_text())
    print(f"## {d.name}\n")
    print(f"{o['demos']} demos: mode a {o['modes']['a']}, mode b {o['modes']['b']}; good picks a {o['good_picks']['a']}, "
          f"b {o['good_picks']['b']}; good subtasks a {o['good_subtasks']['a']}, b {o['good_subtasks']['b']}.\n")
    print("| method | ρ | removed | AUROC | good picks removed, a | b | b − a | all good subtasks removed, a | b | b − a "
          "| recall by kind |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for m, r in o["methods"].items():
        kinds = ", ".join(f"{k} {v}" for k, v in sorted(r["recall_per_kind"].items()))
        print(f"| {m} | {r['rho'] if m != 'bed' else '–'} | {r['n_removed']} | {f(r, 'auroc', 3)} | {f(r, 'fp_pick_a')} | "
              f"{f(r, 'fp_pick_b')} | {f(r, 'fp_pick_b_minus_a')} | {f(r, 'fp_all_a')} | {f(r, 'fp_all_b')} | "
              f"{f(r, 'fp_all_b_minus_a')} | {kinds} |")
    print()
