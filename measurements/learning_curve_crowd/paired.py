"""Paired differences between training budgets on the crowd learning curve (issue #37): for each mask,
success at budget n minus success at 12000 steps, a paired bootstrap over the training seeds both
budgets share and the 100 episodes (the same starts and sampler noise for every policy).
Usage (repository root): .venv/bin/python measurements/learning_curve_crowd/paired.py
"""
import glob
import json
import re
import sys

import numpy as np

sys.path.insert(0, ".")
from gib.stats import paired_bootstrap_diff  # noqa: E402

HERE = "measurements/learning_curve_crowd"
runs = {}
for f in glob.glob(f"{HERE}/eval_unet_*_n*_s*.json"):
    mask, n, s = re.match(r".*eval_unet_(.+)_n(\d+)_s(\d+)\.json$", f).groups()
    runs.setdefault(mask, {}).setdefault(int(n), {})[int(s)] = np.array(json.load(open(f))["episode_full_task"], float)
REF = 12000
print(f"full-task success at n steps minus at {REF} (paired bootstrap over shared seeds and episodes, 95%)")
for mask, by_n in sorted(runs.items()):
    for n in sorted(by_n):
        per_seed = " / ".join(f"s{s} {by_n[n][s].mean():.2f}" for s in sorted(by_n[n]))
        line = f"{mask:15s} n {n:>5}: {per_seed}"
        shared = sorted(set(by_n[n]) & set(by_n.get(REF, {})))
        if n != REF and shared:
            d, lo, hi = paired_bootstrap_diff(np.array([by_n[n][s] for s in shared]),
                                              np.array([by_n[REF][s] for s in shared]))
            line += f"   n - {REF}: {d:+.2f} [{lo:+.2f}, {hi:+.2f}] (seeds {', '.join(map(str, shared))})"
        print(line)
