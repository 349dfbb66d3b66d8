"""Stage 04: score every subtask and choose which to keep (beta of Eq. 2), GiB or a baseline.

Paper: section "Identifying Good Subtasks in Demonstrations" (paragraphs "Subtask
Evaluation" and "Scoring Subtasks", Eq. 4, 5, 6) and the problem formulation
(Eq. 2). GiB models, for each subtask j, the latents of the GOOD demonstrations
(BED's w_i = 1) as a Gaussian N(mu^j, Sigma^j); every latent step gets its
Mahalanobis distance d to its subtask's Gaussian; a subtask's score is the mean
d over its steps; the rho highest-scoring subtasks get beta_ij = 0, all others 1.

--method picks the mask (all applied the same way, as in the paper):
  gib             Eq. 4-6 + Eq. 2 (this file).
  all             keep every subtask ("All data").
  oracle          keep only expert demos ("Oracle", "Only Good").
  oracle_subtask  drop exactly the ground-truth bad subtasks (GiB's upper bound; not in the paper).
  bed             drop every subtask of demos with w_binary = 0 (BED, stage 02).
  lof             LocalOutlierFactor per subtask, top rho dropped (gib/baselines.py).
  deminf          DemInf: VAE + KSG mutual information per demo, lowest demos dropped
                  until about rho subtasks are gone (gib/baselines.py).

Conventions (see "Deviation" comments):
  - Absent subtasks (an incomplete demo; start == end in segments.npz) have no steps.
    Their score is NaN, they are never ranked, rho counts PRESENT subtasks only, and
    their beta is 1 (nothing is removed; this keeps Eq. 2's sum N*k - rho exact).
  - step_weight[t] is the beta of the subtask step t belongs to; the segments tile
    every demo, so every step has exactly one.

Reads:  data/demos.hdf5 (01_collect.py), data/bed.npz (02_bed.py), data/segments.npz (03_segment.py)
Writes: data/mask_<method>.npz  demo_names (N,) str, scores (N,k) float32 (higher = worse,
                                NaN where absent), beta (N,k) int8, step_weight (sum T_i,) float32,
                                episode_ends (N,) int64, d (sum T_i,) float32 (per-step
                                Mahalanobis; NaN for methods other than gib), rho (int), method (str)
        data/detect_<method>.json  detection metrics where the HDF5 has ground truth
        figures/scores_ranked.png, figures/latent_pca.png, figures/mahalanobis_<demo>.png (gib)

Example:
    python 04_score.py --method gib --rho 40 --data data/demos.hdf5 --bed data/bed.npz \\
        --segments data/segments.npz --out data/mask_gib.npz
"""
from __future__ import annotations

import argparse
from collections import defaultdict
from pathlib import Path

import numpy as np

from gib.io import (LOWDIM_KEYS, UserError, check_demo_names, check_writable, load_demos, load_npz,
                    run_cli, save_figure, save_json, save_npz, seed_everything)

METHODS = ["gib", "all", "oracle", "oracle_subtask", "bed", "lof", "deminf"]


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        description="Stage 04: GiB subtask scores (Eq. 4-6) and the beta mask of Eq. 2, or a baseline's mask.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--method", default="gib", choices=METHODS, help="which mask to make")
    p.add_argument("--rho", type=int, required=True, help="number of subtasks to remove (Eq. 2)")
    p.add_argument("--data", default="data/demos.hdf5", help="demonstrations (01_collect.py)")
    p.add_argument("--bed", default="data/bed.npz", help="BED latents z and weights w (02_bed.py)")
    p.add_argument("--segments", default="data/segments.npz", help="subtask bounds (03_segment.py)")
    p.add_argument("--out", default=None, help="output mask; default data/mask_<method>.npz")
    p.add_argument("--detect-out", default=None,
                   help="detection metrics JSON; default detect_<out stem minus 'mask_'>.json beside --out")
    p.add_argument("--figures", default="figures", help="folder for the gib figures ('' to skip them)")
    p.add_argument("--plot-demos", default="auto",
                   help="comma-separated demo names for figures/mahalanobis_<demo>.png, or 'auto'")
    p.add_argument("--cond-max", type=float, default=1e6,
                   help="gib: cap on the condition number of Sigma^j (eigenvalues floored at max/cond-max)")
    p.add_argument("--aggregate", default="mean", choices=["mean", "p90"],
                   help="gib: a subtask's score is the mean d over its steps (the paper) or, as a variant "
                        "that is NOT the paper, the 90th percentile")
    p.add_argument("--lof-neighbors", type=int, default=20, help="lof: n_neighbors")
    p.add_argument("--lof-features", default="latent", choices=["latent", "state"],
                   help="lof: per-subtask mean of the BED latents z, or of the standardised low-dim observations")
    p.add_argument("--deminf-steps", type=int, default=1000, help="deminf: VAE training steps")
    p.add_argument("--deminf-chunk", type=int, default=8, help="deminf: action chunk length H")
    p.add_argument("--seed", type=int, default=0, help="seed (deminf's VAEs)")
    return p


# ----------------------------------------------------------------------------
# inputs: three artifacts that must describe the same demos
# ----------------------------------------------------------------------------
def load_inputs(args):
    # only deminf needs observations; the others need lengths and ground truth
    needs_obs = args.method == "deminf" or (args.method == "lof" and args.lof_features == "state")
    D = load_demos(args.data, obs_keys=_lowdim_keys(args.data) if needs_obs else [])
    bed = load_npz(args.bed, "02_bed.py", keys=["demo_names", "w", "w_binary", "z", "episode_ends"])
    seg = load_npz(args.segments, "03_segment.py", keys=["demo_names", "bounds", "k", "subtask_names"])
    names = D["demo_names"]
    check_demo_names(names, bed["demo_names"], args.data, args.bed)
    check_demo_names(names, seg["demo_names"], args.data, args.segments)
    T = np.array([len(d["actions"]) for d in D["demos"]], dtype=np.int64)
    ends = np.cumsum(T)
    if len(bed["episode_ends"]) != len(T) or np.any(bed["episode_ends"] != ends) or len(bed["z"]) != ends[-1]:
        raise UserError(f"{args.bed} latents do not match the demo lengths in {args.data}: rerun 02_bed.py")
    B = np.asarray(seg["bounds"], dtype=np.int64)
    k = int(seg["k"])
    if B.shape != (len(T), k, 2):
        raise UserError(f"{args.segments} bounds have shape {B.shape}, expected ({len(T)}, {k}, 2): rerun 03_segment.py")
    for i, n in enumerate(names):
        b = B[i]
        if b[0, 0] != 0 or b[-1, 1] != T[i] or np.any(b[1:, 0] != b[:-1, 1]) or np.any(b[:, 1] < b[:, 0]):
            raise UserError(f"{args.segments}: the subtasks of {n} do not tile its {T[i]} steps "
                            f"(bounds {b.tolist()}): rerun 03_segment.py")
    return D, bed, B, k, [str(s) for s in seg["subtask_names"]], T


def _lowdim_keys(path):
    import h5py
    from gib.io import require_file

    require_file(path, "01_collect.py")
    try:
        with h5py.File(path, "r") as f:
            first = sorted(k for k in f["data"].keys() if k.startswith("demo_"))[0]
            have = set(f["data"][first]["obs"].keys())
    except (OSError, KeyError, IndexError):
        raise UserError(f"{path} is not a robomimic HDF5 with data/demo_*/obs: rerun 01_collect.py") from None
    keys = [k for k in LOWDIM_KEYS if k in have]
    if not keys:
        raise UserError(f"{path} has none of the low-dim obs keys {LOWDIM_KEYS} that deminf embeds")
    return keys


# ----------------------------------------------------------------------------
# GiB: Eq. 4, 5, 6
# ----------------------------------------------------------------------------
def gaussian_of_good_steps(X: np.ndarray, cond_max: float):
    """Eq. 5: mu^j and the unbiased Sigma^j of the set X^j; returns (mu, Sigma, Sigma_inv, n_floored)."""
    mu = X.mean(axis=0)                                          # Eq. (5), mu^j
    Sigma = (X - mu).T @ (X - mu) / (len(X) - 1)                 # Eq. (5), Sigma^j (unbiased)
    # Deviation: Sigma^j can be singular or ill-conditioned (fewer good steps than
    # latent dimensions, a latent unit that never varies in good demos). Its
    # eigenvalues are floored at max_eigenvalue / cond_max before inverting, so d
    # stays finite and bounded; a well-conditioned Sigma^j is inverted exactly.
    lam, V = np.linalg.eigh(Sigma)
    top = max(float(lam.max()), 1e-12)
    floor = top / cond_max
    n_floored = int(np.sum(lam < floor))
    Sigma_inv = (V / np.maximum(lam, floor)) @ V.T
    return mu, Sigma, Sigma_inv, n_floored


def mahalanobis(z: np.ndarray, mu: np.ndarray, Sigma_inv: np.ndarray) -> np.ndarray:
    """Eq. 6: d(z_t, mu^j, Sigma^j) = sqrt((z_t - mu^j)^T (Sigma^j)^-1 (z_t - mu^j)), for every row z_t."""
    diff = z - mu
    return np.sqrt(np.maximum(np.einsum("td,de,te->t", diff, Sigma_inv, diff), 0.0))


def gib_scores(z, B, w_binary, starts, cond_max, aggregate="mean"):
    """Per-step d (sum T_i,) and subtask scores (N, k): the mean d over the subtask's steps.

    aggregate="p90" scores by the 90th percentile of d instead (not the paper; see --aggregate).
    """
    N, k, _ = B.shape
    d = np.full(len(z), np.nan)
    scores = np.full((N, k), np.nan)
    gaussians = []
    for j in range(k):
        rows = [np.arange(starts[i] + B[i, j, 0], starts[i] + B[i, j, 1]) for i in range(N)]
        # Eq. (4): X^j = { z_t^{i,j} | i = 1..N, t = 1..T_i^j, w[i] = 1 }
        good = [r for i, r in enumerate(rows) if w_binary[i] == 1]
        X = z[np.concatenate(good)] if good else np.zeros((0, z.shape[1]))
        note = ""
        if len(X) < 2:
            # Deviation: no good demo has subtask j (or only one step of it): fall back
            # to all demos' steps of subtask j, and to the identity covariance if
            # even that has fewer than two steps. Why: Eq. (4)'s X^j is then empty and
            # Eq. (5) undefined (e.g. BED rejected every demo); scoring must still run.
            X = z[np.concatenate(rows)] if any(len(r) for r in rows) else X
            note = "fallback: all demos"
        if len(X) >= 2:
            mu, Sigma, Sigma_inv, n_floored = gaussian_of_good_steps(X, cond_max)
        else:
            mu = X.mean(0) if len(X) else np.zeros(z.shape[1])
            Sigma, Sigma_inv, n_floored, note = np.eye(z.shape[1]), np.eye(z.shape[1]), 0, "identity covariance"
        gaussians.append(dict(mu=mu, Sigma=Sigma, n=len(X), n_floored=n_floored, note=note,
                              cond=float(np.linalg.cond(Sigma))))
        for i in range(N):
            if len(rows[i]):
                d[rows[i]] = mahalanobis(z[rows[i]], mu, Sigma_inv)   # Eq. (6)
                if aggregate == "mean":
                    scores[i, j] = d[rows[i]].mean()                 # "averaging across the subtask"
                else:
                    scores[i, j] = np.percentile(d[rows[i]], 90)     # Deviation (opt-in): a high quantile
    return d, scores, gaussians


# ----------------------------------------------------------------------------
# Eq. 2: beta from the scores
# ----------------------------------------------------------------------------
def top_rho_beta(scores: np.ndarray, present: np.ndarray, rho: int) -> np.ndarray:
    """beta_ij = 0 for the rho present subtasks with the highest scores, 1 otherwise.

    Ties are broken by (demo, subtask) order. With absent subtasks kept at 1,
    sum(beta) = N*k - rho, Eq. (2)'s constraint.
    """
    beta = np.ones(scores.shape, dtype=np.int8)
    flat = np.flatnonzero(present.reshape(-1))
    order = flat[np.argsort(-scores.reshape(-1)[flat], kind="stable")]
    beta.reshape(-1)[order[:rho]] = 0
    return beta


def drop_whole_demos(demo_quality: np.ndarray, present: np.ndarray, rho: int) -> np.ndarray:
    """Drop the lowest-quality demos (all their present subtasks) until about rho subtasks are gone.

    A demo is dropped while that brings the number removed no further from rho
    than stopping would.
    """
    beta = np.ones(present.shape, dtype=np.int8)
    removed = 0
    for i in np.argsort(demo_quality, kind="stable"):
        n = int(present[i].sum())
        if removed >= rho or (removed + n - rho) > (rho - removed):
            break
        beta[i, present[i]] = 0
        removed += n
    return beta


# ----------------------------------------------------------------------------
# detection metrics against the HDF5's ground truth
# ----------------------------------------------------------------------------
def detection_metrics(scores, beta, present, gt_good, gt_errors, rho):
    """AUROC of scores vs bad subtasks, precision and recall of beta = 0 (at rho), recall per error kind.

    Only subtasks that are present in the segmentation and have a label (gt 0 or 1) count.
    """
    from sklearn.metrics import roc_auc_score

    labelled = present & (gt_good >= 0)
    bad = labelled & (gt_good == 0)
    removed = present & (beta == 0)
    y, s = bad[labelled].astype(int), scores[labelled]
    ok = np.isfinite(s)
    auroc = float(roc_auc_score(y[ok], s[ok])) if ok.any() and 0 < y[ok].sum() < ok.sum() else None
    tp = int((removed & bad).sum())
    n_removed_labelled = int((removed & labelled).sum())
    per_kind = defaultdict(lambda: [0, 0])
    for i, j in zip(*np.nonzero(bad)):
        kind = gt_errors[i][j] or "unnamed"
        per_kind[kind][0] += int(removed[i, j])
        per_kind[kind][1] += 1
    return dict(
        rho=int(rho), n_present=int(present.sum()), n_labelled=int(labelled.sum()), n_bad=int(bad.sum()),
        n_removed=int(removed.sum()), true_positives=tp, auroc=auroc,
        precision_at_rho=tp / n_removed_labelled if n_removed_labelled else None,
        recall_at_rho=tp / int(bad.sum()) if bad.any() else None,
        recall_per_error_kind={k: dict(removed=v[0], total=v[1], recall=v[0] / v[1]) for k, v in sorted(per_kind.items())},
    )


def print_metrics(method, m):
    f = lambda v: "  n/a" if v is None else f"{v:5.3f}"
    print(f"\ndetection against ground truth ({m['n_labelled']} labelled subtasks, {m['n_bad']} bad):")
    print(f"  {'method':<15} {'AUROC':>6} {'P@rho':>6} {'R@rho':>6} {'removed':>8} {'rho':>4}")
    print(f"  {method:<15} {f(m['auroc']):>6} {f(m['precision_at_rho']):>6} {f(m['recall_at_rho']):>6} "
          f"{m['n_removed']:>8} {m['rho']:>4}")
    if m["recall_per_error_kind"]:
        print("  recall per error kind: " + ", ".join(
            f"{k} {v['removed']}/{v['total']}" for k, v in m["recall_per_error_kind"].items()))


# ----------------------------------------------------------------------------
# figures (the paper's Fig. 2 and Fig. 4 on our data, and the ranking itself)
# ----------------------------------------------------------------------------
GT_COLOR = {1: "tab:green", 0: "tab:red", -1: "0.6"}
GT_LABEL = {1: "good (ground truth)", 0: "bad (ground truth)", -1: "no label"}
GT_SHORT = {1: "good", 0: "bad", -1: "no label"}


def plot_scores_ranked(path, scores, beta, present, gt_good, subtask_names, rho, auroc, method):
    import matplotlib.pyplot as plt

    ii, jj = np.nonzero(present)
    order = np.argsort(-scores[ii, jj], kind="stable")
    ii, jj = ii[order], jj[order]
    markers = ["o", "s", "^", "D", "v", "P", "X"]
    fig, ax = plt.subplots(figsize=(10, 4.5))
    rank = np.arange(1, len(ii) + 1)
    for j, name in enumerate(subtask_names):
        for g in (1, 0, -1):
            sel = (jj == j) & (gt_good[ii, jj] == g)
            if sel.any():
                ax.scatter(rank[sel], scores[ii[sel], jj[sel]], c=GT_COLOR[g], marker=markers[j % 7], s=22,
                           edgecolors="k", linewidths=0.3, label=f"{name}, {GT_LABEL[g]}")
    if rho > 0:
        ax.axvline(rho + 0.5, color="k", ls="--", lw=1.2)
        ax.text(rho + 0.5, ax.get_ylim()[1], f"  rho = {rho}: left of the line beta = 0", va="top", fontsize=9)
    ax.set_yscale("log")
    ax.set_xlabel("rank (1 = most deviating subtask)")
    ax.set_ylabel("subtask score: mean Mahalanobis d")
    a = "n/a" if auroc is None else f"{auroc:.3f}"
    ax.set_title(f"{method}: every present subtask ranked by its score (AUROC vs ground truth {a})")
    ax.legend(fontsize=7, ncol=3, loc="upper right", bbox_to_anchor=(1.0, 0.9))
    fig.tight_layout()
    save_figure(fig, path)


def plot_latent_pca(path, z, B, starts, gt_good, gaussians, subtask_names, cond_max, seed=0):
    """Latents of each subtask whitened by its good-demo Gaussian, on their top two principal axes.

    u = Lambda^-1/2 V^T (z - mu^j) makes N(mu^j, Sigma^j) the unit normal, so |u| = d of
    Eq. 6. The two axes shown are the principal axes of u over ALL demos' steps of the
    subtask (no ground truth used): where the data spread beyond the good demos' Gaussian.
    """
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.ticker import FuncFormatter

    N, k, _ = B.shape
    rng = np.random.default_rng(seed)
    fig, axes = plt.subplots(1, k, figsize=(5.2 * k, 4.8))
    axes = np.atleast_1d(axes)
    for j, ax in enumerate(axes):
        g = gaussians[j]
        lam, V = np.linalg.eigh(g["Sigma"])
        W = V / np.sqrt(np.maximum(lam, max(float(lam.max()), 1e-12) / cond_max))   # whitening, same floor as Eq. 6
        rows = {lab: [np.arange(starts[i] + B[i, j, 0], starts[i] + B[i, j, 1]) for i in range(N) if gt_good[i, j] == lab]
                for lab in (1, -1, 0)}
        rows = {lab: np.concatenate(r) if r else np.zeros(0, int) for lab, r in rows.items()}
        allrows = np.concatenate(list(rows.values()))
        if not len(allrows):
            continue
        U = (z[allrows] - g["mu"]) @ W
        P = np.linalg.svd(U - U.mean(0), full_matrices=False)[2][:2].T               # top two principal axes
        for lab, cap, alpha, size in ((0, 2000, 0.45, 5), (-1, 1500, 0.45, 5), (1, 4000, 0.3, 4)):  # good on top
            r = rows[lab]
            if not len(r):
                continue
            if len(r) > cap:
                r = rng.choice(r, cap, replace=False)
            Q = ((z[r] - g["mu"]) @ W) @ P
            ax.scatter(Q[:, 0], Q[:, 1], s=size, alpha=alpha, c=GT_COLOR[lab], rasterized=True, linewidths=0)
        t = np.linspace(0, 2 * np.pi, 200)
        for rad in (1, 2, 3):
            ax.plot(rad * np.cos(t), rad * np.sin(t), "k-" if rad == 1 else "k:", lw=1)
        ax.plot(0, 0, "k+", ms=12, mew=2)
        ax.set_xscale("symlog", linthresh=3)
        ax.set_yscale("symlog", linthresh=3)
        ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
        ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_title(f"subtask '{subtask_names[j]}' (Gaussian from {g['n']} steps of w = 1 demos)", fontsize=10)
        ax.set_xlabel("whitened principal axis 1 (symlog)")
        ax.set_ylabel("whitened principal axis 2 (symlog)")
        handles = [Line2D([], [], ls="", marker="o", color=GT_COLOR[lab], label=f"steps of {GT_LABEL[lab]} subtasks")
                   for lab in (1, 0, -1) if len(rows[lab])]
        handles += [Line2D([], [], ls="", marker="+", color="k", ms=8, mew=2, label="mu^j"),
                    Line2D([], [], color="k", label="1 sigma of N(mu^j, Sigma^j)"),
                    Line2D([], [], color="k", ls=":", label="2, 3 sigma")]
        ax.legend(handles=handles, fontsize=7, loc="best")
    fig.suptitle("BED latents z of each subtask, whitened by its good-demo Gaussian (Eq. 5): "
                 "distance from the centre is the Mahalanobis d of Eq. 6", fontsize=11)
    fig.tight_layout()
    save_figure(fig, path)


def plot_mahalanobis_demo(path, name, i, d, B, starts, scores, beta, gt_good, gt_errors, subtask_names, operator, cut):
    import matplotlib.pyplot as plt

    k = B.shape[1]
    T = B[i, -1, 1]
    di = d[starts[i]:starts[i] + T]
    fig, ax = plt.subplots(figsize=(10, 3.8))
    for j in range(k):
        s, e = B[i, j]
        if e <= s:
            continue
        g = int(gt_good[i, j])
        ax.axvspan(s, e, color=GT_COLOR[g], alpha=0.15)
        ax.hlines(scores[i, j], s, e, colors="k", linestyles=":", lw=1.5)
        err = f"\n{gt_errors[i][j]}" if gt_errors[i][j] else ""
        ax.text((s + e) / 2, 0.98, f"{subtask_names[j]}: score {scores[i, j]:.2f}\n"
                f"GiB: beta = {beta[i, j]} ({'kept' if beta[i, j] else 'dropped'})\n"
                f"truth: {GT_SHORT[g]}{err}", transform=ax.get_xaxis_transform(), ha="center",
                va="top", fontsize=8)
        if s > 0:
            ax.axvline(s, color="tab:red", ls="--", lw=1.2)
    ax.plot(np.arange(T), di, color="tab:blue", lw=1.2, label="d(z_t, mu^j, Sigma^j), Eq. 6")
    ax.plot([], [], "k:", label="subtask score (mean d)")
    if cut is not None:
        ax.axhline(cut, color="0.35", ls="-.", lw=1, label="rho cut: scores above it get beta = 0")
    ax.plot([], [], color="tab:red", ls="--", label="subtask boundary")
    ax.set_yscale("log")
    ax.set_ylim(top=ax.get_ylim()[1] * 6)
    ax.set_xlabel("step")
    ax.set_ylabel("Mahalanobis distance d")
    ax.set_title(f"{name} ({operator}): distance of each latent step to its subtask's good-demo Gaussian "
                 f"(background: ground truth)", fontsize=9)
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    save_figure(fig, path)


def pick_plot_demos(spec, names, scores, gt_good, operators):
    """'auto': the demo with the clearest good-vs-bad contrast (like the paper's Fig. 2) and a typical expert."""
    if spec != "auto":
        want = [s.strip() for s in spec.split(",") if s.strip()]
        unknown = [w for w in want if w not in names]
        if unknown:
            raise UserError(f"--plot-demos: {unknown} not in the dataset (names like {names[0]})")
        return [names.index(w) for w in want]
    picks = []
    contrast = [np.nanmax(np.where(gt_good[i] == 0, scores[i], np.nan)) - np.nanmin(np.where(gt_good[i] == 1, scores[i], np.nan))
                if (gt_good[i] == 0).any() and (gt_good[i] == 1).any() and np.isfinite(scores[i]).sum() >= 2 else -np.inf
                for i in range(len(names))]
    if np.isfinite(np.max(contrast)):
        picks.append(int(np.argmax(contrast)))
    experts = [i for i, o in enumerate(operators) if o == "expert"]
    if experts:
        m = np.nanmean(scores[experts], axis=1)
        picks.append(experts[int(np.argsort(m)[len(m) // 2])])
    if not picks:
        picks.append(int(np.nanargmax(np.nanmean(scores, axis=1))))
    return picks


# ----------------------------------------------------------------------------
def main(args):
    out = Path(args.out or f"data/mask_{args.method}.npz")
    stem = out.stem[5:] if out.stem.startswith("mask_") else out.stem
    detect_out = Path(args.detect_out or out.parent / f"detect_{stem}.json")
    if args.cond_max <= 1:
        raise UserError(f"--cond-max {args.cond_max} must be > 1")
    check_writable(out)
    check_writable(detect_out)
    if args.figures and args.method == "gib":
        check_writable(Path(args.figures) / "scores_ranked.png")
    seed_everything(args.seed)

    D, bed, B, k, subtask_names, T = load_inputs(args)
    names, demos = D["demo_names"], D["demos"]
    N = len(names)
    ends = np.cumsum(T).astype(np.int64)
    starts = ends - T
    present = B[:, :, 1] > B[:, :, 0]
    n_present = int(present.sum())
    if args.rho < 0:
        raise UserError(f"--rho {args.rho} must be >= 0")
    if args.rho > n_present:
        raise UserError(f"--rho {args.rho} exceeds the {n_present} subtasks present "
                        f"({N} demos x {k} subtasks, {N * k - n_present} absent)")
    z = np.asarray(bed["z"], dtype=np.float64)
    w_binary = np.asarray(bed["w_binary"]).astype(int)
    has_gt = all(d["gt_subtask_good"] is not None and len(d["gt_subtask_good"]) == k for d in demos)
    gt_good = np.stack([np.asarray(d["gt_subtask_good"], int) for d in demos]) if has_gt else np.full((N, k), -1)
    gt_errors = [list(d["gt_errors"] or [""] * k) for d in demos] if has_gt else [[""] * k] * N
    operators = [d["operator"] for d in demos]
    if args.method in ("oracle", "oracle_subtask"):
        if args.method == "oracle" and any(o not in ("expert", "lay") for o in operators):
            raise UserError(f"--method oracle needs the 'operator' attribute of every demo in {args.data}")
        if args.method == "oracle_subtask" and not has_gt:
            raise UserError(f"--method oracle_subtask needs gt_subtask_good on every demo in {args.data}")

    d = np.full(len(z), np.nan)
    gaussians = None
    if args.method == "gib":
        d, scores, gaussians = gib_scores(z, B, w_binary, starts, args.cond_max, args.aggregate)
        beta = top_rho_beta(scores, present, args.rho)                    # Eq. (2)
        print(f"GiB: Gaussians from the {int(w_binary.sum())}/{N} demos with w = 1 (latent d = {z.shape[1]})")
        for j, g in enumerate(gaussians):
            print(f"  {subtask_names[j]:<8} |X^j| = {g['n']:>6}  cond(Sigma^j) = {g['cond']:.3g}  "
                  f"eigenvalues floored: {g['n_floored']} {g['note']}")
    elif args.method == "all":
        scores = np.zeros((N, k))
        beta = np.ones((N, k), np.int8)
    elif args.method == "oracle":
        lay = np.array([o == "lay" for o in operators])
        scores = np.repeat(lay[:, None].astype(float), k, 1)
        beta = np.repeat((~lay)[:, None].astype(np.int8), k, 1)
    elif args.method == "oracle_subtask":
        scores = (gt_good == 0).astype(float)
        beta = np.where(gt_good == 0, 0, 1).astype(np.int8)
    elif args.method == "bed":
        scores = np.repeat(1.0 - np.asarray(bed["w"], float)[:, None], k, 1)     # higher = worse
        beta = np.repeat((w_binary == 1)[:, None].astype(np.int8), k, 1)
    elif args.method == "lof":
        from gib.baselines import lof_scores
        # Deviation: the paper does not say what LOF sees. Here: one fixed-size feature per
        # subtask, the mean over its steps of the BED latents (--lof-features latent, the same
        # z GiB uses: only the detector differs) or of the standardised low-dim observations
        # (--lof-features state, a detector on the raw data); one LOF per subtask j.
        if args.lof_features == "latent":
            x = z
        else:
            x = np.concatenate([np.concatenate([np.asarray(dm["obs"][key], np.float64).reshape(len(dm["actions"]), -1)
                                                for key in sorted(dm["obs"])], 1) for dm in demos])
            x = (x - x.mean(0)) / (x.std(0) + 1e-8)
        scores = np.full((N, k), np.nan)
        for j in range(k):
            ix = np.flatnonzero(present[:, j])
            feats = np.stack([x[starts[i] + B[i, j, 0]:starts[i] + B[i, j, 1]].mean(0) for i in ix]) if len(ix) else None
            if len(ix):
                scores[ix, j] = lof_scores(feats, args.lof_neighbors)
        beta = top_rho_beta(scores, present, args.rho)
    elif args.method == "deminf":
        from gib.baselines import deminf_demo_scores
        states = [np.concatenate([np.asarray(dm["obs"][key], np.float32).reshape(len(dm["actions"]), -1)
                                  for key in sorted(dm["obs"])], 1) for dm in demos]
        # Deviation: DemInf embeds low-dim states only (the default dataset has no images).
        quality, _ = deminf_demo_scores(states, [dm["actions"] for dm in demos], H=args.deminf_chunk,
                                        vae_steps=args.deminf_steps, seed=args.seed)
        scores = np.repeat(-quality[:, None], k, 1)                       # higher = worse
        beta = drop_whole_demos(quality, present, args.rho)
    else:  # pragma: no cover (argparse choices)
        raise UserError(f"unknown --method {args.method}")

    scores = np.where(present, scores, np.nan).astype(np.float32)
    beta = np.where(present, beta, 1).astype(np.int8)      # absent subtasks: beta 1, no steps (see docstring)
    step_weight = np.zeros(int(ends[-1]), np.float32)
    for i in range(N):
        for j in range(k):
            step_weight[starts[i] + B[i, j, 0]:starts[i] + B[i, j, 1]] = beta[i, j]

    print(f"{args.method}: removed {int((present & (beta == 0)).sum())} of {n_present} present subtasks "
          f"(rho = {args.rho}); {int(step_weight.sum())}/{len(step_weight)} steps kept")
    metrics = None
    if has_gt:
        metrics = detection_metrics(scores, beta, present, gt_good, gt_errors, args.rho)
        metrics.update(method=args.method, data=str(args.data), segments=str(args.segments))
        print_metrics(args.method, metrics)
    else:
        print("no ground truth in the HDF5 (gt_subtask_good): detection metrics skipped")

    if args.figures and args.method == "gib":
        fig_dir = Path(args.figures)
        plot_scores_ranked(fig_dir / "scores_ranked.png", scores, beta, present, gt_good, subtask_names,
                           args.rho, metrics["auroc"] if metrics else None, "GiB")
        plot_latent_pca(fig_dir / "latent_pca.png", z, B, starts, gt_good, gaussians, subtask_names, args.cond_max)
        ranked = np.sort(scores[present])[::-1]
        cut = float((ranked[args.rho - 1] + ranked[args.rho]) / 2) if 0 < args.rho < len(ranked) else None
        for i in pick_plot_demos(args.plot_demos, names, scores, gt_good, operators):
            plot_mahalanobis_demo(fig_dir / f"mahalanobis_{names[i]}.png", names[i], i, d, B, starts, scores, beta,
                                  gt_good, gt_errors, subtask_names, operators[i], cut)
        print(f"wrote figures in {fig_dir}/: scores_ranked.png, latent_pca.png, mahalanobis_<demo>.png")

    save_npz(out, demo_names=np.array(names, dtype=str), scores=scores, beta=beta, step_weight=step_weight,
             episode_ends=ends, d=d.astype(np.float32), rho=np.int64(args.rho), method=np.array(args.method))
    if metrics is not None:
        save_json(detect_out, metrics)
    print(f"wrote {out}" + (f" and {detect_out}" if metrics is not None else ""))
    return dict(scores=scores, beta=beta, step_weight=step_weight, d=d, metrics=metrics)


if __name__ == "__main__":
    run_cli(main, build_parser())
