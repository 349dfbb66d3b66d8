"""The policy-recipe study (issue #37): full-task success against training compute for cheaper recipes of
05's Diffusion Policy, on held-out crowd collection 101, masks All data and the ground-truth subtask mask.

Reads  measurements/policy_recipe/eval_<recipe>_<mask>_s<seed>.json   (06's evaluations, 100 paired episodes)
       measurements/policy_recipe/runs.csv                            (per policy: steps, batch, FLOPs, train time)
       measurements/learning_curve_crowd/eval_unet_<mask>_n<steps>_s<seed>.json   (the earlier default recipe)
Writes measurements/policy_recipe/table.md and pareto.png (success against TFLOP per policy).

The earlier default recipe at its plateau = its 12000- and 24000-step policies (06's rule puts the plateau at 12000 for
both masks; 24000 - 12000 is -0.02 / -0.01, docs/learning_curve_crowd.md). A candidate's difference to it
is paired by episode (the same 100 env seeds and sampler noise for every policy) with the training seeds
of each side resampled on their own: a 95% bootstrap over (candidate seeds, plateau seeds, episodes).
Usage (repository root): .venv/bin/python measurements/policy_recipe/recipe.py
"""
import csv
import glob
import json
import re
import sys

import numpy as np

sys.path.insert(0, ".")
from gib.stats import bootstrap_mean  # noqa: E402

HERE = "measurements/policy_recipe"
LC = "measurements/learning_curve_crowd"
MASKS = {"all": "All data", "oracle_subtask": "ground-truth subtask mask"}
EARLIER_FLOPS = 3.69e9            # FLOPs per training step of the earlier default recipe (learning_curve_crowd/flops.py)
RECIPES = {                      # recipe tag -> (label, 05 flags)
    "b32": ("batch 32, 12000 steps", "--batch-size 32"),
    "b16": ("batch 16, 12000 steps", "--batch-size 16"),
    "b64n6000": ("batch 64, 6000 steps", "--batch-size 64 --steps 6000"),
    "b64": ("batch 64, 12000 steps", "--batch-size 64"),
    "mlp512n6800": ("MLP 512 x 3, batch 128, 6800 steps", "--denoiser mlp --width 512 --steps 6800"),
    "u16n11000": ("U-Net 16-32-64, batch 128, 11000 steps", "--down-dims 16 32 64 --steps 11000"),
    "u3264k3n10600": ("U-Net 32-64, kernel 3, batch 128, 10600 steps", "--down-dims 32 64 --kernel-size 3 --steps 10600"),
    "b32snr": ("batch 32, min-SNR weighting, 11900 steps", "--batch-size 32 --loss-weight min-snr --steps 11900"),
    "b32v": ("**05's default since #37**: batch 32, v-prediction, 11900 steps", "--batch-size 32 --prediction v --steps 11900"),
    "vn2980": ("v-prediction, batch 128, 2980 steps", "--prediction v --steps 2980"),
    "b32vn6000": ("batch 32, v-prediction, 6000 steps (half of 05's default)", "--batch-size 32 --prediction v --steps 6000"),
}


def episodes(path):
    return np.array(json.load(open(path))["episode_full_task"], float)


def two_sided_diff(a, b, n_boot=10_000, seed=0):
    """mean(a) - mean(b), a (Sa, E) and b (Sb, E) paired by episode column; seeds resampled per side."""
    rng = np.random.default_rng(seed)
    Sa, E = a.shape
    Sb = b.shape[0]
    reps = np.empty(n_boot)
    for i in range(n_boot):
        e = rng.integers(0, E, E)
        reps[i] = a[rng.integers(0, Sa, Sa)][:, e].mean() - b[rng.integers(0, Sb, Sb)][:, e].mean()
    lo, hi = np.quantile(reps, [0.025, 0.975])
    return a.mean() - b.mean(), lo, hi


def main():
    runs = {(r["recipe"], r["mask"], int(r["seed"])): r for r in csv.DictReader(open(f"{HERE}/runs.csv"))}
    cand = {}
    for f in glob.glob(f"{HERE}/eval_*_s*.json"):
        tag, mask, s = re.match(r".*/eval_(.+?)_(all|oracle_subtask)_s(\d+)\.json$", f).groups()
        cand.setdefault((tag, mask), {})[int(s)] = episodes(f)
    lc = {}
    for f in glob.glob(f"{LC}/eval_unet_*_n*_s*.json"):
        mask, n, s = re.match(r".*eval_unet_(.+)_n(\d+)_s(\d+)\.json$", f).groups()
        lc.setdefault((mask, int(n)), {})[int(s)] = episodes(f)
    plateau = {m: np.array([v for n in (12000, 24000) for _, v in sorted(lc[(m, n)].items())]) for m in MASKS}
    lines = ["| recipe (05 flags) | TFLOP per policy | train time beside another (min) | mask | success per seed "
             "| mean [95%] | minus the earlier recipe's plateau [95%] |", "|---|---|---|---|---|---|---|"]
    for m, label in MASKS.items():
        p = plateau[m]
        mean, lo, hi = bootstrap_mean(p)
        per = " / ".join(f"{x.mean():.2f}" for x in p)
        lines.append(f"| earlier default: U-Net 32-64-128, epsilon, batch 128, 12000 and 24000 steps | 44.3 / 88.6 | 37-93 | {label} "
                     f"| {per} | {mean:.2f} [{lo:.2f}, {hi:.2f}] | – |")
    points = []
    for (tag, m), by_seed in sorted(cand.items(), key=lambda kv: (list(RECIPES).index(kv[0][0]), kv[0][1])):
        a = np.array([by_seed[s] for s in sorted(by_seed)])
        rs = [runs[(tag, m, s)] for s in sorted(by_seed)]
        tflop = float(rs[0]["train_flops"]) / 1e12
        mins = "/".join(f"{float(r['train_time_s']) / 60:.0f}" for r in rs)
        mean, lo, hi = bootstrap_mean(a)
        d, dlo, dhi = two_sided_diff(a, plateau[m])
        per = " / ".join(f"{x.mean():.2f}" for x in a)
        name, flags = RECIPES[tag]
        lines.append(f"| {name} (`{flags}`) | {tflop:.1f} | {mins} | {MASKS[m]} | {per} | {mean:.2f} [{lo:.2f}, "
                     f"{hi:.2f}] | {d:+.2f} [{dlo:+.2f}, {dhi:+.2f}] |")
        points.append((tag, m, tflop, mean, lo, hi))
    text = ("Full-task success on held-out crowd collection 101, 100 paired episodes per policy. TFLOP: "
            "FlopCounterMode over one training step x steps (05's own count). Difference: paired by episode, "
            "seeds of each side resampled (recipe.py).\n\n" + "\n".join(lines) + "\n")
    open(f"{HERE}/table.md", "w").write(text)
    print(text)
    plot(points, lc)


def plot(points, lc):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 5.5), sharey=True)
    for ax, (m, label) in zip(axes, MASKS.items()):
        ns = sorted(n for mm, n in lc if mm == m)
        xs = [EARLIER_FLOPS * n / 1e12 for n in ns]
        st = [bootstrap_mean(np.array(list(lc[(m, n)].values()))) for n in ns]
        ax.errorbar(xs, [s[0] for s in st], yerr=[[s[0] - s[1] for s in st], [s[2] - s[0] for s in st]],
                    fmt="o-", color="k", capsize=3, label="earlier default (epsilon, batch 128), 3000-24000 steps")
        for tag, mm, tf, mean, lo, hi in points:
            if mm == m:
                i = list(RECIPES).index(tag)
                # the 11 TFLOP candidates would sit on one vertical line: recipe i is drawn at 1.03^(i - n/2) x its TFLOP
                ax.errorbar([tf * 1.03 ** (i - len(RECIPES) / 2)], [mean], yerr=[[mean - lo], [hi - mean]], ls="none",
                            capsize=3, color=f"C{i % 10}", marker="sDo^v"[i // 10], label=RECIPES[tag][0].replace("**", ""))
        ax.axvline(11.1, color="grey", ls=":", lw=1)
        ax.set_xscale("log")
        ax.set_xlabel("training compute per policy (TFLOP, log)")
        ax.set_title(label)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("full-task success (100 episodes)")
    handles, labels = axes[1].get_legend_handles_labels()
    for h, l in zip(*axes[0].get_legend_handles_labels()):
        if l not in labels:
            handles.append(h)
            labels.append(l)
    fig.legend(handles, labels, fontsize=7, loc="lower center", ncol=3)
    fig.suptitle("Recipes per unit of compute, held-out crowd collection 101\n(dotted: a quarter of the earlier "
                 "default's TFLOP; each candidate drawn a few % apart in x, so that they do not overlap)", fontsize=10)
    fig.tight_layout(rect=(0, 0.2, 1, 1))
    fig.savefig(f"{HERE}/pareto.png", dpi=120)
    print(f"wrote {HERE}/pareto.png")


if __name__ == "__main__":
    main()
