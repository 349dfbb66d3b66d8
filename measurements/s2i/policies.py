"""S2I's policy row on collection 0 (issue #33) beside the crowd default's masks, 12000 steps, 100 paired episodes.

Usage (repository root): .venv/bin/python measurements/s2i/policies.py > measurements/s2i/policies.txt
Reads the crowd default's evaluations (measurements/crowd_default/): otsu/evals_s<seed>/eval_{s2i,gib,lof,deminf}_s<seed>.json
(S2I, LOF and DemInf at GiB's rho 77) and evals_s<seed>/eval_{all,oracle,oracle_subtask,bed}_s<seed>.json.
Differences: a paired bootstrap over the seeds both masks share and the episodes (gib.stats).
"""
import glob
import json
import re
import sys

import numpy as np

sys.path.insert(0, ".")
from gib.stats import paired_bootstrap_diff  # noqa: E402

C = "measurements/crowd_default"
files = {"s2i": f"{C}/otsu/evals_s*/eval_s2i_s[0-9]*.json", "gib": f"{C}/otsu/evals_s*/eval_gib_s[0-9]*.json",
         "oracle_subtask": f"{C}/evals_s*/eval_oracle_subtask_s[0-9]*.json", "bed": f"{C}/evals_s*/eval_bed_s[0-9]*.json",
         "oracle": f"{C}/evals_s*/eval_oracle_s[0-9]*.json", "all": f"{C}/evals_s*/eval_all_s[0-9]*.json",
         "lof": f"{C}/otsu/evals_s*/eval_lof_s[0-9]*.json", "deminf": f"{C}/otsu/evals_s*/eval_deminf_s[0-9]*.json"}
runs, starts = {}, set()
for mask, pattern in files.items():
    for f in sorted(glob.glob(pattern)):
        r = json.load(open(f))
        seed = int(re.search(r"_s(\d+)\.json$", f).group(1))
        runs.setdefault(mask, {})[seed] = (np.array(r["episode_full_task"], float), r["subtask_success"])
        starts.add(tuple(r["episode_env_seeds"]))
assert len(starts) == 1, "the evaluations are not paired (different episode seeds)"
print("full-task success, collection 0 (the crowd default), 12000 steps, 100 paired episodes per seed")
for mask, by in runs.items():
    v = [by[s][0].mean() for s in sorted(by)]
    sub = np.mean([by[s][1] for s in sorted(by)], axis=0)
    print(f"  {mask:15s} {np.mean(v):.2f} ± {np.std(v, ddof=1) if len(v) > 1 else float('nan'):.2f}   "
          + " / ".join(f"s{s} {by[s][0].mean():.2f}" for s in sorted(by))
          + f"   (pick / place / close {sub[0]:.2f} / {sub[1]:.2f} / {sub[2]:.2f})")
print("paired differences (95% bootstrap over shared seeds and episodes):")
for a in ("gib", "oracle_subtask", "bed", "oracle", "all", "lof", "deminf"):
    shared = sorted(set(runs.get(a, {})) & set(runs.get("s2i", {})))
    if shared:
        d, lo, hi = paired_bootstrap_diff(np.array([runs[a][s][0] for s in shared]),
                                          np.array([runs["s2i"][s][0] for s in shared]))
        print(f"  {a} - s2i: {d:+.2f} [{lo:+.2f}, {hi:+.2f}] (seeds {', '.join(map(str, shared))})")
