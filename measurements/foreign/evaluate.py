"""GiB's and LOF's detection on the robosuite file, against its separate labels (issue #35).

04 never saw the labels: they lie in labels.json beside the file (make_robosuite.py), and this script is
the only reader. Per method: subtask AUROC, precision and recall at the method's rho, recall per injected
kind, each with its 95% bootstrap interval over demos (gib.detection.detection_metrics, as 04 reports them
on our own data), and GiB - LOF in AUROC, paired over the same resampled demos.

Usage (repository root, this project's venv):
  .venv/bin/python measurements/foreign/evaluate.py DIR      # DIR: demos.hdf5, labels.json, mask_{gib,lof}.npz
writes DIR/detection.json and prints the table.
"""
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, ".")
from gib.detection import detection_metrics, with_ci  # noqa: E402
from gib.io import load_demos, save_json  # noqa: E402
from gib.stats import auroc, demo_bootstrap  # noqa: E402

folder = Path(sys.argv[1])
labels = json.loads((folder / "labels.json").read_text())["demos"]
D = load_demos(folder / "demos.hdf5", obs_keys=[])
names = D["demo_names"]
good = np.array([labels[n]["subtask_good"] for n in names])                   # (N, 2): pick, place
errors = [["" if g else labels[n]["error"] for g in labels[n]["subtask_good"]] for n in names]
out = {}
for m in ("gib", "lof"):
    mask = np.load(folder / f"mask_{m}.npz")
    assert [str(x) for x in mask["demo_names"]] == names
    present = np.isfinite(mask["scores"])
    r = detection_metrics(mask["scores"], mask["beta"], present, good, errors, int(mask["rho"]))
    out[m] = r
    kinds = ", ".join(f"{k} {v['removed']}/{v['total']}" for k, v in r["recall_per_error_kind"].items())
    print(f"{m}: rho {r['rho']}, AUROC {with_ci(r, 'auroc')}, precision {with_ci(r, 'precision_at_rho')}, "
          f"recall {with_ci(r, 'recall_at_rho')}; by kind: {kinds}")
S = {m: np.load(folder / f"mask_{m}.npz")["scores"] for m in ("gib", "lof")}


def diff(idx):
    a, b = (auroc((good[idx] == 0).ravel(), S[m][idx].ravel()) for m in ("gib", "lof"))
    return None if a is None or b is None else a - b


N = len(names)
d, (lo, hi) = diff(np.arange(N)), demo_bootstrap(diff, N)
out["gib_minus_lof_auroc"] = dict(value=d, ci=[lo, hi], how=f"paired bootstrap over {N} demos")
print(f"AUROC GiB - LOF = {d:+.3f} [{lo:+.3f}, {hi:+.3f}] (paired bootstrap over {N} demos)")
n_bad = int((good == 0).sum())
out.update(demos=N, subtasks=int(good.size), bad_subtasks=n_bad,
           kinds={k: sum(v["error"] == k for v in labels.values()) for k in ("miss_retry", "drop", "place_outside")})
save_json(folder / "detection.json", out)
print(f"{N} demos, {good.size} subtasks, {n_bad} bad; wrote {folder / 'detection.json'}")

# the figure: each method's subtasks ranked by score, coloured by the separate labels, rho's cut
import matplotlib.pyplot as plt  # noqa: E402

colour = {"": "0.75", "miss_retry": "tab:orange", "drop": "tab:red", "place_outside": "tab:purple"}
fig, axes = plt.subplots(1, 2, figsize=(11, 3.8))
for ax, m in zip(axes, ("gib", "lof")):
    s = S[m].ravel()
    kind = np.array([e for row in errors for e in row])
    sub = np.tile([0, 1], N)
    order = np.argsort(-s)
    for k, c in colour.items():
        for j, marker in ((0, "o"), (1, "s")):
            ix = [r for r, i in enumerate(order) if kind[i] == k and sub[i] == j]
            ax.scatter(np.array(ix) + 1, s[order][ix], c=c, marker=marker, s=22, edgecolors="k", linewidths=0.3,
                       label=f"{['pick', 'place'][j]}, {k or 'clean'}" if ix else None)
    rho = out[m]["rho"]
    ax.axvline(rho + 0.5, ls="--", c="k")
    ax.set_yscale("log")
    ax.set_title(f"{m.upper()}: AUROC {out[m]['auroc']:.3f}; rho {rho} removes {out[m]['true_positives']} of {n_bad} bad",
                 fontsize=10)
    ax.set_xlabel("rank (1 = most deviating subtask)")
axes[0].set_ylabel("subtask score")
axes[0].legend(fontsize=7, ncol=2)
fig.suptitle(f"robosuite PickPlaceCan, {N} demos: scores against the separate labels (04 never read them)", fontsize=11)
fig.tight_layout()
dest = Path(sys.argv[2]) if len(sys.argv) > 2 else folder / "scores_by_label.png"
fig.savefig(dest, dpi=110)
print(f"wrote {dest}")
