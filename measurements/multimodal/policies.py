"""The multimodal policies (issue #32): full-task success of each mask and the grasp mode of its successful rollouts.

Usage (repository root): .venv/bin/python measurements/multimodal/policies.py [ROOT] > measurements/multimodal/policies.txt
Reads ROOT/<config>_s0/results/eval_<mask>_s<seed>.json (policies.sh; 06 labels each rollout's grasp mode from its
end-effector path, gib.demonstrators.grasp_mode_of). Per composition and mask: full-task success (mean ± std over
seeds, per seed), the share of successful rollouts picked in mode b (pooled over seeds, 95% bootstrap resampling seeds
and then episodes), and each mask minus the ground-truth mask in success (paired bootstrap, gib.stats).
"""
import glob
import json
import re
import sys

import numpy as np

sys.path.insert(0, ".")
from gib.stats import paired_bootstrap_diff  # noqa: E402

ROOT = sys.argv[1] if len(sys.argv) > 1 else "mm"
MASKS = ("all", "bed", "gib", "oracle_subtask")
rng = np.random.default_rng(0)


def share_b(runs, n_boot=2000):
    """Share of the successful episodes (over all seeds) whose pick was mode b; 95% bootstrap over seeds, then episodes."""
    def share(rs):
        ok = np.concatenate([m[f == 1] for f, m in rs])
        return np.mean(ok == "b") if len(ok) else np.nan
    point = share(runs)
    boot = []
    for _ in range(n_boot):
        rs = [runs[i] for i in rng.integers(0, len(runs), len(runs))]
        rs = [(f[j], m[j]) for f, m in rs for j in [rng.integers(0, len(f), len(f))]]
        boot.append(share(rs))
    lo, hi = np.nanpercentile(boot, [2.5, 97.5])
    return point, lo, hi


for cfg in ("multimodal", "multimodal-unbalanced"):
    runs = {}
    for f in sorted(glob.glob(f"{ROOT}/{cfg}_s0/results/eval_*_s[0-9]*.json")):
        mask, seed = re.search(r"eval_(.+)_s(\d+)\.json$", f).groups()
        r = json.load(open(f))
        runs.setdefault(mask, {})[int(seed)] = (np.array(r["episode_full_task"], float),
                                                np.array(r["episode_grasp_mode"], str))
    print(f"{cfg} (collection 0), full-task success and the successful rollouts' grasp mode")
    for m in MASKS:
        by = runs.get(m, {})
        if not by:
            print(f"  {m:15s} not trained")
            continue
        v = [by[s][0].mean() for s in sorted(by)]
        p, lo, hi = share_b([by[s] for s in sorted(by)])
        line = (f"  {m:15s} {np.mean(v):.2f} ± {np.std(v, ddof=1) if len(v) > 1 else float('nan'):.2f}  "
                + " / ".join(f"s{s} {by[s][0].mean():.2f}" for s in sorted(by))
                + f"   mode b share of successes {p:.2f} [{lo:.2f}, {hi:.2f}]")
        shared = sorted(set(by) & set(runs.get("oracle_subtask", {})))
        if m != "oracle_subtask" and shared:
            d, dlo, dhi = paired_bootstrap_diff(np.array([by[s][0] for s in shared]),
                                                np.array([runs["oracle_subtask"][s][0] for s in shared]))
            line += f"   minus ground truth {d:+.2f} [{dlo:+.2f}, {dhi:+.2f}]"
        print(line)
