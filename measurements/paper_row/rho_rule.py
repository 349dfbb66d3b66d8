"""The pre-registered comparison (README.md here): |rho - #bad| / #bad and F1 of --rho-rule otsu and tolerance
under the paper's scoring on held-out crowd collections 101-106 (rho_rule.sh's files).
Usage (repository root): .venv/bin/python measurements/paper_row/rho_rule.py [WORKDIR=/tmp/paper_rho]
"""
import json
import sys
from pathlib import Path

W = Path(sys.argv[1] if len(sys.argv) > 1 else "/tmp/paper_rho")
rows = {r: [] for r in ("otsu", "tolerance")}
print("| collection | #bad | otsu rho | otsu F1 | tolerance rho | tolerance F1 | paper AUROC |")
print("|---|---|---|---|---|---|---|")
for s in range(101, 107):
    cells = []
    for r in rows:
        d = json.loads((W / f"crowd_s{s}" / f"detect_{r}.json").read_text())
        p, q = d["precision_at_rho"] or 0.0, d["recall_at_rho"]
        f1 = 2 * p * q / (p + q) if p + q else 0.0
        rows[r].append((abs(d["rho"] - d["n_bad"]) / d["n_bad"], f1))
        cells += [str(d["rho"]), f"{f1:.3f}"]
    print(f"| {s} | {d['n_bad']} | " + " | ".join(cells) + f" | {d['auroc']:.3f} |")
for r, v in rows.items():
    print(f"{r}: mean |rho - #bad| / #bad = {sum(a for a, _ in v) / len(v):.3f}, mean F1 = {sum(f for _, f in v) / len(v):.3f}")
