"""The paper's scoring's policy row beside the default table (README.md here): per seed, mean ± std, and the paired
95% intervals of GiB (the project's scoring) minus it and of it minus every other mask; then each policy's FLOPs
and training time (its checkpoint, where it lies in runs/). Reads evals/ here and ../crowd_default/v_recipe/evals/.
Usage (repository root): .venv/bin/python measurements/paper_row/compare.py > measurements/paper_row/table.md
"""
import json
import re
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, ".")
from gib.stats import paired_bootstrap_diff  # noqa: E402

HERE, V = Path("measurements/paper_row"), Path("measurements/crowd_default/v_recipe/evals")
MASKS = [("gib", "GiB (the project's scoring, the default)"), ("oracle_subtask", "ground-truth subtask mask"),
         ("bed", "BED"), ("oracle", "Oracle (only good)"), ("all", "All data"), ("lof", "LOF"), ("deminf", "DemInf"),
         ("s2i", "S2I")]


def runs(folder, stem):
    out = {}
    for f in sorted(folder.glob(f"eval_{stem}_s*.json")):
        m = re.fullmatch(rf"eval_{stem}_s(\d+)\.json", f.name)
        if m:
            out[int(m.group(1))] = json.loads(f.read_text())
    return out


def fd(a, b):
    common = sorted(set(a) & set(b))
    if not common:
        return "–"
    d = paired_bootstrap_diff(*(np.array([r[s]["episode_full_task"] for s in common], float) for r in (a, b)))
    return f"{d[0]:+.2f} [{d[1]:+.2f}, {d[2]:+.2f}]".replace("-", "−")


def stat(r):
    v = np.array([r[s]["full_task_success"] for s in sorted(r)])
    return f"{v.mean():.2f}" + (f" ± {v.std(ddof=1):.2f}" if len(v) > 1 else ""), " / ".join(f"{x:.2f}" for x in v)


paper = runs(HERE / "evals", "gib_paper")
det = json.loads((HERE / "detect_gib_paper.json").read_text())
print(f"The paper's scoring (`04_score.py --paper`: Eq. 4–6 on BED seed 0, ρ {det['rho']} by Otsu's rule) on crowd "
      f"collection 0 under requirements.lock, 05's default recipe, 100 paired episodes per seed; the other rows are the "
      f"committed default table's (`../crowd_default/v_recipe/`, the same masks bit for bit: its `lock.md`).\n")
mean, per = stat(paper)
subs = np.array([paper[s]["subtask_success"] for s in sorted(paper)])
print(f"**The paper's scoring:** {mean} full task ({per}; seeds {', '.join(map(str, sorted(paper)))}); subtasks "
      + ", ".join(f"{n} {subs[:, j].mean():.2f}" for j, n in enumerate(paper[min(paper)]["subtask_names"])) + ".\n")
print("| mask | full-task success | per seed | mask − the paper's scoring (95% CI) |")
print("|---|---|---|---|")
for m, label in MASKS:
    r = runs(V, m)
    print(f"| {label} | {stat(r)[0]} | {stat(r)[1]} | {fd(r, paper)} |")
print("\nDetection (this mask, `detect_gib_paper.json`): AUROC "
      f"{det['auroc']:.3f} [{det['auroc_ci'][0]:.3f}, {det['auroc_ci'][1]:.3f}], precision {det['precision_at_rho']:.3f}, "
      f"recall {det['recall_at_rho']:.3f}, removed {det['n_removed']} ({det['true_positives']} bad, "
      f"{det['n_removed'] - det['true_positives']} good); by kind: "
      + ", ".join(f"{k} {v['removed']}/{v['total']}" for k, v in sorted(det["recall_per_error_kind"].items())) + ".\n")
if Path("data/mask_gib_paper.npz").is_file() and Path("data/mask_gib.npz").is_file():   # python 04_score.py [--paper]
    from gib.io import load_demos

    good = np.stack([d["gt_subtask_good"] for d in load_demos("data/demos.hdf5", obs_keys=[])["demos"]])
    print("Per subtask (pick / place / close; the labels, measuring only), from `data/mask_gib_paper.npz` and "
          "`data/mask_gib.npz`:\n")
    print("| mask | good subtasks removed | bad subtasks kept |\n|---|---|---|")
    for name, f in (("the paper's GiB", "data/mask_gib_paper.npz"), ("GiB", "data/mask_gib.npz")):
        b = np.load(f)["beta"]
        print(f"| {name} | " + " / ".join(map(str, ((b == 0) & (good == 1)).sum(0))) + " | "
              + " / ".join(map(str, ((b == 1) & (good == 0)).sum(0))) + " |")
    print()
print("| seed | FLOPs (TFLOP) | training (min) | evaluation (s) |")
print("|---|---|---|---|")
for s in sorted(paper):
    e = paper[s]
    ck = Path(f"runs/policy_gib_paper_s{s}.pt")
    minutes = "–"
    if ck.is_file():
        import torch

        minutes = f"{torch.load(ck, weights_only=True)['meta']['train_time_s'] / 60:.1f}"
    print(f"| {s} | {e['train_flops'] / 1e12:.1f} | {minutes} | {e['wall_s']:.0f} |")
