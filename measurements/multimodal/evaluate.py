"""Detection by grasp mode on one multimodal collection (issue #32): does a mask remove the good subtasks of one
mode more than the other's?

Usage (repository root): .venv/bin/python measurements/multimodal/evaluate.py DIR
DIR holds 01's demos.hdf5 (--config multimodal or multimodal-unbalanced), 02's bed.npz, 03's segments.npz and
04's mask_<m>.npz and detect_<m>.json for m in gib, bed, lof, deminf. Writes DIR/by_mode.json and
DIR/latents_by_mode.png; prints one line per method.

Per method:
  - AUROC, precision and recall at its rho, recall per error kind: 04's detect JSON (95% bootstrap over demos);
  - the share of GOOD subtasks removed in each mode (false positives by mode), over every subtask and over the
    picks alone (the mode is a way to pick; place and close do not differ), each with a 95% bootstrap over that
    mode's demos, and mode b minus mode a with a bootstrap that resamples each mode's demos apart.
The labels and the modes measure only: no mask reads them.
"""
import json
import sys
from pathlib import Path

import h5py
import numpy as np

sys.path.insert(0, ".")
from gib.io import load_demos, save_json  # noqa: E402

METHODS = ("gib", "bed", "lof", "deminf")
folder = Path(sys.argv[1])
D = load_demos(folder / "demos.hdf5", obs_keys=[])
good = np.stack([np.asarray(d["gt_subtask_good"]) for d in D["demos"]])       # (N, 3): 1, 0, -1
N = len(good)
# the attribute, and the same read from the end-effector path (gib.demonstrators.grasp_mode_of) on every good pick
from gib.demonstrators import grasp_close_step, grasp_mode_of  # noqa: E402

read = []
with h5py.File(folder / "demos.hdf5", "r") as f:
    mode = np.array([f["data"][n].attrs["grasp_mode"] for n in D["demo_names"]]).astype(str)
    for i, n in enumerate(D["demo_names"]):
        if good[i, 0] == 1:
            g = f["data"][n]
            pick_end = int(np.argmax(g["datagen_info/subtask_term_signals/pick"][()] > 0))
            close = grasp_close_step(g["actions"][:, 6], pick_end)
            read.append(grasp_mode_of(g["obs/robot0_eef_pos"][()], g["obs/object"][:, :3], close) == mode[i])
print(f"grasp_mode_of agrees with the grasp_mode attribute on {sum(read)} of {len(read)} good picks")
rng = np.random.default_rng(0)


def fp_share(removed, ix, cols):
    g = good[ix][:, cols] == 1
    return float(removed[ix][:, cols][g].mean()) if g.any() else None


def interval(stat, ixs, n_boot=2000):
    """stat over demo index sets ixs (one per mode), each resampled with replacement apart."""
    reps = []
    for _ in range(n_boot):
        v = stat(*[rng.choice(ix, len(ix)) for ix in ixs])
        if v is not None:
            reps.append(v)
    return [float(np.quantile(reps, 0.025)), float(np.quantile(reps, 0.975))] if reps else None


out = dict(folder=str(folder), demos=N, mode_read_from_path=f"{sum(read)}/{len(read)}", modes={m: int((mode == m).sum()) for m in ("a", "b")},
           good_picks={m: int((good[mode == m, 0] == 1).sum()) for m in ("a", "b")},
           good_subtasks={m: int((good[mode == m] == 1).sum()) for m in ("a", "b")}, methods={})
ia, ib = np.flatnonzero(mode == "a"), np.flatnonzero(mode == "b")
for meth in METHODS:
    mask = np.load(folder / f"mask_{meth}.npz")
    det = json.loads((folder / f"detect_{meth}.json").read_text())
    removed = np.asarray(mask["beta"]) == 0
    r = dict(rho=int(mask["rho"]), n_removed=det["n_removed"], auroc=det["auroc"], auroc_ci=det["auroc_ci"],
             precision=det["precision_at_rho"], recall=det["recall_at_rho"],
             recall_per_kind={k: f"{v['removed']}/{v['total']}" for k, v in det["recall_per_error_kind"].items()})
    for name, cols in (("all", [0, 1, 2]), ("pick", [0])):
        for m, ix in (("a", ia), ("b", ib)):
            r[f"fp_{name}_{m}"] = fp_share(removed, ix, cols)
            r[f"fp_{name}_{m}_ci"] = interval(lambda i, c=cols: fp_share(removed, i, c), [ix])
        diff = (lambda a, b, c=cols: None if fp_share(removed, a, c) is None or fp_share(removed, b, c) is None
                else fp_share(removed, b, c) - fp_share(removed, a, c))
        r[f"fp_{name}_b_minus_a"] = diff(ia, ib)
        r[f"fp_{name}_b_minus_a_ci"] = interval(diff, [ia, ib])
    out["methods"][meth] = r

    def f(k):
        v, ci = r[k], r.get(k + "_ci")
        return "–" if v is None else f"{v:.2f}" + (f" [{ci[0]:.2f}, {ci[1]:.2f}]" if ci else "")

    print(f"{meth:7s} rho {r['rho']:3d} AUROC {r['auroc']:.3f} [{r['auroc_ci'][0]:.3f}, {r['auroc_ci'][1]:.3f}]  "
          f"good picks removed: a {f('fp_pick_a')}, b {f('fp_pick_b')}, b - a {f('fp_pick_b_minus_a')}; "
          f"all good subtasks: a {f('fp_all_a')}, b {f('fp_all_b')}, b - a {f('fp_all_b_minus_a')}")
save_json(folder / "by_mode.json", out)

# ---- the latents (Fig. 4's analogue): pick steps of BED's z, PCA, coloured by mode and by error
import matplotlib.pyplot as plt  # noqa: E402

z = np.load(folder / "bed.npz")["z"].astype(np.float64)
B = np.load(folder / "segments.npz")["bounds"]
ends = np.cumsum([len(d["actions"]) for d in D["demos"]])
starts = np.r_[0, ends[:-1]]
rows, dm = [], []
for i in range(N):
    a, b = B[i, 0]
    rows.append(np.arange(starts[i] + a, starts[i] + b))
    dm.append(np.full(b - a, i))
rows, dm = np.concatenate(rows), np.concatenate(dm)
X = z[rows] - z[rows].mean(0)
_, _, Vt = np.linalg.svd(X, full_matrices=False)
P = X @ Vt[:2].T
gib = np.load(folder / "mask_gib.npz")
fig, ax = plt.subplots(1, 2, figsize=(11, 4.4))
err = np.array([(D["demos"][i]["gt_errors"] or [""] * 3)[0] for i in dm])
ok = good[dm, 0] == 1
for m, c in (("a", "tab:blue"), ("b", "tab:orange")):
    sel = ok & (mode[dm] == m)
    kept = sel & (gib["beta"][dm, 0] == 1)
    ax[0].scatter(P[kept, 0], P[kept, 1], s=3, c=c, alpha=0.5, label=f"mode {m}, good pick, GiB keeps")
    ax[0].scatter(P[sel & ~kept, 0], P[sel & ~kept, 1], s=6, c=c, marker="x", alpha=0.8,
                  label=f"mode {m}, good pick, GiB removes")
ax[0].set_title(f"good picks by grasp mode ({out['modes']['a']} demos in a, {out['modes']['b']} in b)", fontsize=10)
ax[1].scatter(P[ok, 0], P[ok, 1], s=3, c="0.8", label="good pick")
for k, c in zip(sorted(set(err[~ok]) - {""}), ("tab:red", "tab:purple", "tab:green", "tab:brown")):
    sel = ~ok & (err == k)
    ax[1].scatter(P[sel, 0], P[sel, 1], s=4, c=c, label=k)
ax[1].set_title("every pick by its error (ground truth)", fontsize=10)
for a in ax:
    a.set_xlabel("PC 1 of BED's z (pick steps)")
    a.legend(fontsize=7, markerscale=3)
ax[0].set_ylabel("PC 2")
fig.suptitle(f"{folder.name}: BED latents of the pick subtask", fontsize=11)
fig.tight_layout()
fig.savefig(folder / "latents_by_mode.png", dpi=100)
print(f"wrote {folder / 'by_mode.json'} and {folder / 'latents_by_mode.png'}")
