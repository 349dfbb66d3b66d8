"""--keep-recoveries' policies (issue #36): GiB with and without the recovered tails, beside All data, on held-out
crowd collection 101 at 05's default recipe (12000 steps), 100 paired episodes each.
Usage (repository root): .venv/bin/python measurements/recovery/policies.py > measurements/recovery/policies.txt
Reads measurements/recovery/policies/eval_{gib,gibkr}_s<seed>.json (trained for this study: 05's defaults with
--threads 1, two at once) and All data's and the ground-truth mask's 12000-step evaluations of the crowd learning
curve (measurements/learning_curve_crowd/eval_unet_{all,oracle_subtask}_n12000_s<seed>.json, the same collection).
Differences: a paired bootstrap over the seeds both masks share and the episodes (gib.stats).
"""
import glob
import json
import re
import sys

import numpy as np

sys.path.insert(0, ".")
from gib.stats import paired_bootstrap_diff  # noqa: E402

files = {"gib": "measurements/recovery/policies/eval_gib_s*.json",
         "gib+recoveries": "measurements/recovery/policies/eval_gibkr_s*.json",
         "all": "measurements/learning_curve_crowd/eval_unet_all_n12000_s*.json",
         "oracle_subtask": "measurements/learning_curve_crowd/eval_unet_oracle_subtask_n12000_s*.json"}
runs, starts = {}, set()
for mask, pattern in files.items():
    for f in sorted(glob.glob(pattern)):
        r = json.load(open(f))
        seed = int(re.search(r"_s(\d+)\.json$", f).group(1))
        runs.setdefault(mask, {})[seed] = np.array(r["episode_full_task"], float)
        starts.add(tuple(r["episode_env_seeds"]))
assert len(starts) == 1, "the evaluations are not paired (different episode seeds)"
print("full-task success, held-out crowd collection 101, 12000 steps, 100 paired episodes per seed")
for mask, by in runs.items():
    v = [by[s].mean() for s in sorted(by)]
    print(f"  {mask:15s} {np.mean(v):.2f} ± {np.std(v, ddof=1) if len(v) > 1 else float('nan'):.2f}   "
          + " / ".join(f"s{s} {by[s].mean():.2f}" for s in sorted(by)))
print("paired differences (95% bootstrap over shared seeds and episodes):")
for a, b in (("gib+recoveries", "gib"), ("gib", "all"), ("gib+recoveries", "all"), ("gib", "oracle_subtask"),
             ("gib+recoveries", "oracle_subtask")):
    shared = sorted(set(runs.get(a, {})) & set(runs.get(b, {})))
    if shared:
        d, lo, hi = paired_bootstrap_diff(np.array([runs[a][s] for s in shared]), np.array([runs[b][s] for s in shared]))
        print(f"  {a} - {b}: {d:+.2f} [{lo:+.2f}, {hi:+.2f}] (seeds {', '.join(map(str, shared))})")
