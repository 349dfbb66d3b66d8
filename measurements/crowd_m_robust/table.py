"""detection.txt -> table.md: GiB (--scoring robust, label-free rho) for each BED m on held-out crowd
collections, with F1 at rho and the mean F1 over collections (the criterion that chose the crowd's m).
Usage (repository root): python measurements/crowd_m_robust/table.py [NAME=detection] [BED_SEED=0]
(NAME.txt -> NAME.md; table.md for detection.txt; BED_SEED: the 02 --seed that run.sh used, for the header)"""
import re
import sys
from collections import defaultdict

NAME = sys.argv[1] if len(sys.argv) > 1 else "detection"
BED_SEED = sys.argv[2] if len(sys.argv) > 2 else "0"

rows = defaultdict(dict)
for line in open(f"measurements/crowd_m_robust/{NAME}.txt"):
    s, m = re.match(r"s(\d+) m=([\d.]+)", line).groups()
    out = {"kept": re.search(r"kept +(\d+) \(with errors +(\d+)", line).groups()}
    for meth in ("gib", "lof", "deminf"):
        part = line.split(f"| {meth} ")[1].split(" |")[0]
        rho, nbad = re.search(r"rho (\d+)/(\d+)", part).groups()
        auc, p, r = (float(g) for g in re.search(r"AUROC ([\d.]+) P ([\d.]+) R ([\d.]+)", part).groups())
        out[meth] = dict(rho=rho, nbad=nbad, auc=auc, p=p, r=r, f1=2 * p * r / (p + r) if p + r else 0.0,
                         pc=re.search(r"partia=(\d+)/(\d+)", part).groups(),
                         hes=re.search(r"hesita=(\d+)/(\d+)", part).groups())
    rows[float(m)][int(s)] = out

seeds = sorted({s for v in rows.values() for s in v})
lines = ["GiB (`--scoring robust`, label-free rho) on held-out crowd collections " + " / ".join(map(str, seeds))
         + f" for each BED m (02 --m, seed {BED_SEED}); LOF's AUROC beside it. Labels measure only. "
         "Made by measurements/crowd_m_robust/run.sh and table.py.", "",
         "| m | demos kept (with errors) | rho auto / #bad | GiB AUROC | LOF AUROC | GiB precision at rho "
         "| GiB recall at rho | GiB F1 at rho | mean F1 | partial closes found | hesitations found |",
         "|---|---|---|---|---|---|---|---|---|---|---|"]
for m in sorted(rows):
    v = [rows[m][s] for s in seeds]

    def per(f):
        return " / ".join(f(x) for x in v)

    def found(key):
        return f"{sum(int(x['gib'][key][0]) for x in v)}/{sum(int(x['gib'][key][1]) for x in v)}"

    cells = [str(m), per(lambda x: f"{x['kept'][0]} ({x['kept'][1]})"),
             per(lambda x: f"{x['gib']['rho']}/{x['gib']['nbad']}"),
             per(lambda x: f"{x['gib']['auc']:.3f}"), per(lambda x: f"{x['lof']['auc']:.3f}"),
             per(lambda x: f"{x['gib']['p']:.2f}"), per(lambda x: f"{x['gib']['r']:.2f}"),
             per(lambda x: f"{x['gib']['f1']:.2f}"), f"{sum(x['gib']['f1'] for x in v) / len(v):.3f}",
             found("pc"), found("hes")]
    lines.append("| " + " | ".join(cells) + " |")
open(f"measurements/crowd_m_robust/{'table' if NAME == 'detection' else NAME}.md", "w").write("\n".join(lines) + "\n")
print("\n".join(lines))
