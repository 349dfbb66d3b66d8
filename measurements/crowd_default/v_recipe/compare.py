"""The default table with 05's v-prediction recipe (issue #37) against the earlier recipe's, mask by mask,
#37's four checks on the new table, and issue #10's headroom criterion for the collection. Reads the evaluations
committed here (evals/, the new recipe) and in measurements/crowd_default/ (evals_s<seed>/ and otsu/evals_s<seed>/, the earlier recipe); prints markdown.
Usage (repository root): .venv/bin/python measurements/crowd_default/v_recipe/compare.py > measurements/crowd_default/v_recipe/recipes.md
"""
import csv
import json
import re
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, ".")
from gib.stats import paired_bootstrap_diff  # noqa: E402

M = Path("measurements/crowd_default")
MASKS = ["gib", "oracle_subtask", "bed", "oracle", "all", "lof", "deminf", "s2i"]
LABEL = {"gib": "GiB", "oracle_subtask": "ground-truth subtask mask", "bed": "BED", "oracle": "Oracle (only good)",
         "all": "All data", "lof": "LOF", "deminf": "DemInf", "s2i": "S2I"}
EARLIER_DIR = {m: "otsu/evals_s{s}" if m in ("gib", "lof", "deminf", "s2i") else "evals_s{s}" for m in MASKS}


def load(path):
    r = json.loads(Path(path).read_text())
    return int(r["seed"]), np.asarray(r["episode_full_task"], float), r


def new_runs(m):
    files = [f for f in sorted((M / "v_recipe/evals").glob(f"eval_{m}_s*.json")) if re.fullmatch(rf"eval_{m}_s\d+\.json", f.name)]
    return dict((s, e) for s, e, _ in (load(f) for f in files))


def earlier_runs(m):
    out = {}
    for s in range(5):
        f = M / EARLIER_DIR[m].format(s=s) / f"eval_{m}_s{s}.json"
        if f.exists():
            out[s] = load(f)[1]
    return out


def stat(runs):
    v = np.array([runs[s].mean() for s in sorted(runs)])
    spread = f" ± {v.std(ddof=1):.2f}" if len(v) > 1 else ""
    return v, f"{v.mean():.2f}{spread}", " / ".join(f"{x:.2f}" for x in v)


def diff(a, b):
    common = sorted(set(a) & set(b))
    if not common:
        return None
    return paired_bootstrap_diff(np.stack([a[s] for s in common]), np.stack([b[s] for s in common]))


def fd(d):
    return "–" if d is None else f"{d[0]:+.2f} [{d[1]:+.2f}, {d[2]:+.2f}]"


new = {m: new_runs(m) for m in MASKS}
old = {m: earlier_runs(m) for m in MASKS}
print("Full-task success on crowd collection 0 (rebuilt: rho 75, see ../detection_rebuilt_2026-12-20.md), 100 paired "
      "episodes per training seed. New: 05's default (v-prediction, batch 32, 11900 steps, 11.0 TFLOP). Earlier: "
      "epsilon, batch 128, 12000 steps (44.3 TFLOP), on collection 0 as first built (rho 77). New − earlier is "
      "paired by training seed index and episode (the same initial states); it mixes the recipe with the rebuilt "
      "data's masks.\n")
print("| mask | new recipe | per seed | earlier recipe | per seed | new − earlier (95% CI) |")
print("|---|---|---|---|---|---|")
for m in MASKS:
    if not new[m]:
        print(f"| {LABEL[m]} | not yet run | | {stat(old[m])[1] if old[m] else '–'} | | |")
        continue
    _, sn, pn = stat(new[m])
    _, so, po = stat(old[m]) if old[m] else (None, "–", "")
    print(f"| {LABEL[m]} | {sn} | {pn} | {so} | {po} | {fd(diff(new[m], old[m]))} |")

print("\n#37's checks on the new table (GiB minus each, paired over the seeds both have):\n")
g = new["gib"]
checks = [("GiB − BED > 0 (interval above 0)", "bed", lambda d: d[1] > 0),
          ("GiB − Oracle > 0 (interval above 0)", "oracle", lambda d: d[1] > 0),
          ("GiB − ground-truth mask ≥ −0.05, by its mean", "oracle_subtask", lambda d: d[0] >= -0.05),
          ("GiB − ground-truth mask ≥ −0.05, by its interval's low end (the stricter reading)", "oracle_subtask",
           lambda d: d[1] >= -0.05)]
for text, m, ok in checks:
    d = diff(g, new[m])
    n = len(set(g) & set(new[m]))
    verdict = "–" if d is None else ("holds" if ok(d) else "does not hold")
    print(f"- {text}: {fd(d)} over {n} seeds: **{verdict}**")
gt = new["oracle_subtask"]
if len(gt) > 1:
    v = stat(gt)[0]
    print(f"- ground-truth mask's seed std ≤ 0.06: {v.std(ddof=1):.3f} over {len(v)} seeds: "
          f"**{'holds' if v.std(ddof=1) <= 0.06 else 'does not hold'}**")
best = max(("oracle", "bed"), key=lambda m: np.mean([r.mean() for r in new[m].values()]) if new[m] else -1)
if gt and new[best]:
    dn, do = diff(gt, new[best]), diff(old["oracle_subtask"], old[best])
    print(f"\nIssue #10's headroom criterion for this collection (not one of #37's checks), with the new recipe:\n")
    print(f"- ground-truth mask minus the better of the Oracle and BED (here {LABEL[best]}) at least 0.15, its interval "
          f"above 0: {fd(dn)} over {len(set(gt) & set(new[best]))} seeds: "
          f"**{'holds' if dn[0] >= 0.15 and dn[1] > 0 else 'does not hold'}** (earlier recipe: {fd(do)})")
    if new["oracle"] and new["all"]:
        da, dao = diff(new["oracle"], new["all"]), diff(old["oracle"], old["all"])
        print(f"- All data below the Oracle (Oracle − All data, interval above 0): {fd(da)} over "
              f"{len(set(new['oracle']) & set(new['all']))} seeds: **{'holds' if da[1] > 0 else 'does not hold'}** "
              f"(earlier recipe: {fd(dao)})")
runs = M / "v_recipe/runs.csv"
if runs.exists():
    rows = list(csv.DictReader(runs.open()))
    t = np.array([float(r["train_time_s"]) for r in rows])
    fl = np.array([float(r["train_flops"]) for r in rows])
    print(f"\nTraining ({runs.name}): {len(t)} policies, {t.min() / 60:.1f}–{t.max() / 60:.1f} min each (median "
          f"{np.median(t) / 60:.1f}) beside another training on 2 cores, {np.median(fl) / 1e12:.1f} TFLOP each.")
