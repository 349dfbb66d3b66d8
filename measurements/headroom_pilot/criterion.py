"""The headroom study's criterion for one composition: python criterion.py RESULTS_DIR

Prints, over the training seeds all four masks share, the ground-truth subtask mask minus
max(Oracle, BED) (the stronger of the two by mean full-task success) and All data minus the
Oracle, each with its paired bootstrap interval (gib.stats: seeds and episodes resampled).
The criterion: the first >= 0.15 with its interval above 0, and the second below 0.
"""
import json
import re
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
from gib.stats import paired_bootstrap_diff  # noqa: E402

d = Path(sys.argv[1])
masks = ["oracle_subtask", "oracle", "bed", "all"]
runs = {m: {} for m in masks}
for p in d.glob("eval_*_s*.json"):
    m, s = re.fullmatch(r"eval_(.+)_s(\d+)", p.stem).groups()  # (eval_oracle_s* would also match oracle_subtask)
    if m in runs:
        runs[m][int(s)] = json.loads(p.read_text())["episode_full_task"]
seeds = sorted(set.intersection(*(set(r) for r in runs.values())))
X = {m: np.array([runs[m][s] for s in seeds], float) for m in masks}
for m in masks:
    print(f"{m:15s} {X[m].mean():.3f}  per seed " + " / ".join(f"{v:.2f}" for v in X[m].mean(1)))
strong = max(["oracle", "bed"], key=lambda m: X[m].mean())
g, lo, hi = paired_bootstrap_diff(X["oracle_subtask"], X[strong])
a, alo, ahi = paired_bootstrap_diff(X["all"], X["oracle"])
print(f"seeds {seeds}; ground truth - max(Oracle, BED) = ground truth - {strong}: {g:+.2f} [{lo:+.2f}, {hi:+.2f}]")
print(f"All data - Oracle: {a:+.2f} [{alo:+.2f}, {ahi:+.2f}]")
met = g >= 0.15 and lo > 0 and a < 0
print("criterion met" if met else "criterion NOT met", f"(gap >= 0.15: {g >= 0.15}, interval above 0: {lo > 0}, "
      f"All below Oracle: {a < 0}{', though its interval holds 0' if a < 0 <= ahi else ''})")
