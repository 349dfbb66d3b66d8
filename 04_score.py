"""Stage 04: score every subtask and choose which to keep (beta of Eq. 2), GiB or a baseline.

Paper: section "Identifying Good Subtasks in Demonstrations" (paragraphs "Subtask
Evaluation" and "Scoring Subtasks", Eq. 4, 5, 6) and the problem formulation
(Eq. 2). GiB models, for each subtask j, the latents of the GOOD demonstrations
(BED's w_i = 1) as a Gaussian N(mu^j, Sigma^j); every latent step gets its
Mahalanobis distance d to its subtask's Gaussian; a subtask's score is the mean
d over its steps; the rho highest-scoring subtasks get beta_ij = 0, all others 1.

--scoring paper (the default) is exactly that. --scoring robust is NOT the paper (README
"Scoring"): each subtask's steps are cut into 4 phases of equal duration with one Gaussian
each (--phases 4), each Gaussian is fitted by scikit-learn's MinCovDet, robust to the bad
steps among the w = 1 demos (--fit mcd), and a subtask's score is the 90th percentile of its
d (--aggregate p90). It is for data where good demos are scarce and BED must keep demos with
errors (the Makefile uses it for the crowd, its default data set): on held-out crowd collections it lifts GiB's
AUROC from 0.86-0.91 to 0.97-0.99 and finds the partial closes, the error that costs the
policy most, which the paper's scoring misses; on held-out expert-rich collections, whose
w = 1 set is clean, it is worse (0.85-0.97 against 0.97-0.98).

--bed-pool (NOT the paper; README "Pooling BED runs") pools GiB's scores and --rho auto's count
over several BED runs of the same demos (02_bed.py with other seeds): which bad subtasks GiB finds
depends on BED's seed where BED must keep demos with errors.

--rho auto sets rho without labels: by default (--rho-rule tolerance, label_free_rho) from a
tolerance on the w = 1 demos' scores; with --rho-rule otsu (NOT the paper; README "The crowd's rho
rule"; the Makefile's crowd) from Otsu's split of each subtask's log scores (otsu_rho).

--method picks the mask (all applied the same way, as in the paper):
  gib             Eq. 4-6 + Eq. 2 (this file).
  all             keep every subtask ("All data").
  oracle          keep only the demos whose every subtask is labelled good ("Oracle", "Only
                  Good": no bad and no never-attempted subtask; in the expert-rich set these
                  are the expert demos).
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

Reads:  data/demos.hdf5 (01_collect.py), data/bed.npz (02_bed.py), data/segments.npz (03_segment.py),
        and with --bed-pool more BED runs (e.g. data/bed_s1.npz, data/bed_s2.npz: 02 --seed 1, 2)
Writes: data/mask_<method>.npz  demo_names (N,) str, scores (N,k) float32 (higher = worse,
                                NaN where absent), beta (N,k) int8, step_weight (sum T_i,) float32,
                                episode_ends (N,) int64, d (sum T_i,) float32 (per-step
                                Mahalanobis; NaN for methods other than gib), rho (int), method (str),
                                scoring (str: gib's --scoring with its phases, fit and aggregate, which
                                also sets rho under --rho auto; "" for another method with a fixed rho)
        data/detect_<method>.json  detection metrics where the HDF5 has ground truth
        figures/scores_ranked.png, figures/latent_pca.png, figures/mahalanobis_<demo>.png (gib)

Example:
    python 04_score.py --method gib --rho 40     # the paper's Eq. 4-6 on data/, rho fixed (overwrites
    #                                              data/mask_gib.npz and 04's figures; --out and --figures '' keep them)
    # what make reproduce runs on the crowd (the default data set):
    python 04_score.py --method gib --rho auto --rho-rule otsu --scoring robust --data data/demos.hdf5 \\
        --bed data/bed.npz --bed-pool data/bed_s1.npz data/bed_s2.npz --segments data/segments.npz \\
        --out data/mask_gib.npz
"""
from __future__ import annotations

import argparse
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gib.io import (LOWDIM_KEYS, UserError, atomic_path, beta_digest, check_demo_names, check_paths,
                    check_range, demo_starts, episode_ends, is_lay, load_demos, load_detect_report, load_npz,
                    obs_keys_of, require_finite, run_cli, save_json, save_npz, seed_everything, subtask_rows)
from gib.stats import auroc as stats_auroc, demo_bootstrap


# ----------------------------------------------------------------------------
# GiB: Eq. (4), (5), (6) and the subtask score
# ----------------------------------------------------------------------------
def floored_inverse(Sigma: np.ndarray, cond_max: float):
    """(Sigma^-1 with Sigma's eigenvalues floored at max_eigenvalue / cond_max, number floored)."""
    # Deviation: Sigma^j can be singular or ill-conditioned (fewer good steps than
    # latent dimensions, a latent unit that never varies in good demos). Its
    # eigenvalues are floored at max_eigenvalue / cond_max before inverting, so d
    # stays finite and bounded; a well-conditioned Sigma^j is inverted exactly.
    lam, V = np.linalg.eigh(Sigma)
    top = max(float(lam.max()), 1e-12)
    floor = top / cond_max
    return (V / np.maximum(lam, floor)) @ V.T, int(np.sum(lam < floor))


def gaussian_of_good_steps(X: np.ndarray, cond_max: float):
    """Eq. 5: mu^j and the unbiased Sigma^j of the set X^j; returns (mu, Sigma, Sigma_inv, n_floored)."""
    mu = X.mean(axis=0)                                          # Eq. (5), mu^j
    Sigma = (X - mu).T @ (X - mu) / (len(X) - 1)                 # Eq. (5), Sigma^j (unbiased)
    Sigma_inv, n_floored = floored_inverse(Sigma, cond_max)
    return mu, Sigma, Sigma_inv, n_floored


def robust_gaussian_of_good_steps(X: np.ndarray, cond_max: float, seed: int = 0):
    """Eq. 5 fitted robustly (--fit mcd, not the paper): scikit-learn's MinCovDet location and covariance.

    Returns (mu, Sigma, Sigma_inv, n_floored, note); with too few steps for MCD (at most twice the
    latent size) it falls back to Eq. 5's sample estimate.
    """
    import warnings

    from sklearn.covariance import MinCovDet

    # Deviation (--fit mcd, part of --scoring robust; the paper: the sample estimate).
    # Where good data is scarce, BED must keep demos with errors (at m = 0.5 in the crowd, 11-19 of
    # the 25-27 it keeps), and their bad steps enter Eq. 4's X^j and widen Sigma^j. MinCovDet fits
    # mu and Sigma on the most concentrated half of X^j and reweights, so those steps count little.
    if len(X) <= 2 * X.shape[1]:
        return (*gaussian_of_good_steps(X, cond_max), "mcd: too few steps, sample fit")
    with warnings.catch_warnings():
        # FastMCD's C-steps on latents with near-constant units: harmless numerical notes
        warnings.filterwarnings("ignore", message="Determinant has increased")
        warnings.filterwarnings("ignore", message="The covariance matrix associated to your dataset is not full rank")
        try:
            mcd = MinCovDet(random_state=seed).fit(X)
        except ValueError:  # over half the steps identical (a robot standing still): no spread to fit
            return (*gaussian_of_good_steps(X, cond_max), "mcd: degenerate support, sample fit")
    Sigma = mcd.covariance_
    Sigma_inv, n_floored = floored_inverse(Sigma, cond_max)
    return mcd.location_, Sigma, Sigma_inv, n_floored, ""


def mahalanobis(z: np.ndarray, mu: np.ndarray, Sigma_inv: np.ndarray) -> np.ndarray:
    """Eq. 6: d(z_t, mu^j, Sigma^j) = sqrt((z_t - mu^j)^T (Sigma^j)^-1 (z_t - mu^j)), for every row z_t."""
    diff = z - mu
    return np.sqrt(np.maximum(np.einsum("td,de,te->t", diff, Sigma_inv, diff), 0.0))


def phase_index(T: int, phases: int) -> np.ndarray:
    """(T,) the phase b = floor(phases * t / T) of each step t of a T-step subtask (--phases)."""
    return np.minimum(np.arange(T) * phases // max(T, 1), phases - 1)


def step_phases(B, starts, phases) -> np.ndarray:
    """(sum T_i,) the phase of every step within its subtask (phase_index), all demos in order."""
    N, k, _ = B.shape
    out = np.zeros(int(starts[-1] + B[-1, -1, 1]), int)
    for i in range(N):
        for j in range(k):
            out[subtask_rows(starts, B, i, j)] = phase_index(int(B[i, j, 1] - B[i, j, 0]), phases)
    return out


def fit_gaussian(X, cond_max, fit="sample", seed=0):
    """Eq. 5 on the set X: the paper's sample estimate (fit="sample") or MinCovDet (fit="mcd")."""
    if fit == "sample":
        return (*gaussian_of_good_steps(X, cond_max), "")
    if fit == "mcd":
        return robust_gaussian_of_good_steps(X, cond_max, seed)
    raise ValueError(f"unknown fit {fit!r}: sample or mcd")


def gib_scores(z, B, w_binary, starts, cond_max, aggregate="mean", phases=1, fit="sample", seed=0):
    """Per-step d (sum T_i,) and subtask scores (N, k) by Eq. 4-6; the defaults are the paper's scoring.

    z (sum T_i, latent_dim) the BED latents, B (N, k, 2) the subtask bounds, w_binary (N,) BED's w.
    The paper (phases=1, fit="sample", aggregate="mean"): one Gaussian per subtask j from the w = 1
    demos' steps, a subtask's score the mean d over its steps. Not the paper (--scoring robust):
    phases > 1 fits one Gaussian per phase of subtask j (its steps cut into `phases` equal parts of
    its duration), fit="mcd" fits it robustly, aggregate="p90" or "sum" score by other statistics of d.
    Returns (d, scores, gaussians): gaussians[j][b] describes the Gaussian of phase b of subtask j.
    """
    N, k, _ = B.shape
    latent_dim = z.shape[1]
    d = np.full(len(z), np.nan)
    scores = np.full((N, k), np.nan)
    gaussians = []
    for j in range(k):
        rows = [np.r_[subtask_rows(starts, B, i, j)] for i in range(N)]     # z_t^{i,j}, t = 1..T_i^j
        # Deviation (--phases, not the paper; 1 = the paper): a subtask is a path, and one Gaussian
        # over all its steps calls every state on that path normal, in any order. A partial close
        # visits only states a good close passes through (a half-open drawer), yet ends where no good
        # close ends. One Gaussian per phase (an equal share of the subtask's duration) sees where on
        # the path a state belongs. Chosen on held-out crowd collections (README "Scoring").
        phase = [phase_index(len(r), phases) for r in rows]
        gaussians.append([])
        for b in range(phases):
            prow = [r[ph == b] for r, ph in zip(rows, phase)]
            # Eq. (4): X^j = { z_t^{i,j} | i = 1..N, t = 1..T_i^j, w[i] = 1 }  (of phase b)
            good = [r for i, r in enumerate(prow) if w_binary[i] == 1]
            X = z[np.concatenate(good)] if good else np.zeros((0, latent_dim))
            note = ""
            if len(X) < 2:
                # Deviation: no good demo has subtask j (or only one step of it): fall back
                # to all demos' steps of subtask j, and to the identity covariance if
                # even that has fewer than two steps. Why: Eq. (4)'s X^j is then empty and
                # Eq. (5) undefined (e.g. BED rejected every demo); scoring must still run.
                X = z[np.concatenate(prow)] if any(len(r) for r in prow) else X
                note = "fallback: all demos"
            if len(X) >= 2:
                mu, Sigma, Sigma_inv, n_floored, fit_note = fit_gaussian(X, cond_max, fit, seed)   # Eq. (5)
                note = ", ".join(n for n in (note, fit_note) if n)
                fitted_by = "mcd" if fit == "mcd" and not fit_note else "sample"  # MCD notes only its fallbacks
            else:
                mu = X.mean(0) if len(X) else np.zeros(latent_dim)
                Sigma, Sigma_inv, n_floored, note = np.eye(latent_dim), np.eye(latent_dim), 0, "identity covariance"
                fitted_by = "identity"
            gaussians[j].append(dict(mu=mu, Sigma=Sigma, n=len(X), n_floored=n_floored, note=note,
                                     fitted_by=fitted_by, cond=float(np.linalg.cond(Sigma))))
            for r in prow:
                if len(r):
                    d[r] = mahalanobis(z[r], mu, Sigma_inv)                   # Eq. (6)
        lengths = [len(r) for i, r in enumerate(rows) if w_binary[i] == 1 and len(r)]
        ref_len = float(np.median(lengths)) if lengths else 1.0
        for i in range(N):
            if len(rows[i]):
                scores[i, j] = aggregate_d(d[rows[i]], aggregate, ref_len)
    return d, scores, gaussians


def aggregate_d(d, aggregate="mean", ref_len=1.0):
    """A subtask's score from its steps' Eq. 6 distances d.

    mean: the paper ("averaging across the subtask"). Opt-in variants, NOT the paper (--aggregate):
    p90, the 90th percentile; sum, the sum of d over the subtask's steps divided by ref_len (the
    median length of subtask j in the w = 1 demos, so subtasks of different lengths rank on one
    scale). A retry or a hesitation adds abnormal steps that the mean dilutes and the sum counts.
    """
    if aggregate == "mean":
        return float(d.mean())                 # "averaging across the subtask"
    # Deviation (p90 is part of --scoring robust; sum is opt-in; README "Scoring"): the
    # paper averages; p90 and sum weigh a subtask's abnormal steps more, which the mean dilutes.
    if aggregate == "p90":
        return float(np.percentile(d, 90))
    if aggregate == "sum":
        return float(d.sum() / ref_len)
    raise ValueError(f"unknown aggregate {aggregate!r}: mean, p90 or sum")


# ----------------------------------------------------------------------------
# Eq. (2): beta from the scores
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


def uses_own_scores(per_phase) -> bool:
    """True where MinCovDet fitted every phase of a subtask, so that --rho auto takes the w = 1
    demos' own scores for it (out_of_sample_scores); False where any phase used the sample fit."""
    return all(g["fitted_by"] == "mcd" for g in per_phase)


def out_of_sample_scores(z, B, w_binary, starts, cond_max, aggregate="mean", phases=1, fit="sample",
                         seed=0, scored=None):
    """Every present subtask's score from Gaussians it did not help fit: the leave-one-demo-out
    score for a w = 1 demo, the ordinary Eq. 6 score for a w = 0 demo (never in the fit).
    With fit="mcd" the w = 1 demos' own scores stand in for the leave-one-out ones: MinCovDet is
    fitted on the most concentrated half of the steps, so an outlying demo does not vouch for itself
    anyway, and one MCD fit per left-out demo would cost N times as much. A subtask where any phase
    was not fitted by MCD (too few steps: the sample fit or the identity; uses_own_scores) gets
    leave-one-out scores, as with fit="sample". Returns (scores (N, k), reference (N, k) bool: the
    w = 1 demos whose scores set each subtask's tolerance; a subtask with fewer than 3 of them has none)."""
    N, k, _ = B.shape
    d, scores, gaussians = scored or gib_scores(z, B, w_binary, starts, cond_max, aggregate, phases, fit, seed)
    out_of_sample = scores.copy()
    reference = np.zeros((N, k), bool)
    for j in range(k):
        rows = [np.r_[subtask_rows(starts, B, i, j)] for i in range(N)]
        kept = [i for i in range(N) if w_binary[i] == 1 and len(rows[i])]
        if len(kept) < 3:
            continue  # too few kept demos to estimate a tolerance: no subtask j counts toward rho
        reference[kept, j] = True
        if uses_own_scores(gaussians[j]):
            continue  # the own scores stand
        phase = [phase_index(len(r), phases) for r in rows]
        for i in kept:
            di = d[rows[i]].copy()  # a phase no other kept demo reaches keeps its in-sample d
            for b in range(phases):
                X = z[np.concatenate([rows[m][phase[m] == b] for m in kept if m != i])]
                if len(X) < 2:
                    continue
                mu, _, Sigma_inv, _ = gaussian_of_good_steps(X, cond_max)                  # Eq. (5)
                di[phase[i] == b] = mahalanobis(z[rows[i][phase[i] == b]], mu, Sigma_inv)   # Eq. (6)
            ref_len = float(np.median([len(rows[m]) for m in kept if m != i]))
            out_of_sample[i, j] = aggregate_d(di, aggregate, ref_len)
    return out_of_sample, reference


def hampel_tolerance(s: np.ndarray, n_mad: float = 3.0) -> float:
    """Hampel's outlier rule: median + n_mad * MAD of s (the MAD scaled to a std, x 1.4826)."""
    med = np.median(s)
    return float(med + n_mad * 1.4826 * np.median(np.abs(s - med)))


def label_free_rho(z, B, w_binary, starts, present, cond_max, n_mad=3.0, aggregate="mean", phases=1,
                   fit="sample", seed=0, scored=None):
    """--rho auto: how many subtasks to remove, from the data alone (no labels, no policy).

    Deviation: the paper tunes rho on policy success (Fig. 5), which needs a trained policy per
    rho and held-out data. Here each subtask j gets a tolerance from the demos BED kept: every
    w = 1 demo is scored by Eq. 4-6 Gaussians fitted *without* it (leave one demo out, so a demo
    does not vouch for itself; out_of_sample_scores, which says what MCD does instead), and the
    tolerance is median + n_mad * MAD (scaled to a std) of those scores: Hampel's outlier rule,
    n_mad = 3. rho is the number of present subtasks, of any demo, whose out-of-sample score lies
    above their subtask's tolerance. rho is a count only: Eq. 2 then removes the rho
    highest-scoring subtasks. Returns (rho, tolerance per subtask; inf where too few w = 1 demos).
    scored: gib_scores' result on the same arguments, if already computed.
    """
    out_of_sample, reference = out_of_sample_scores(z, B, w_binary, starts, cond_max, aggregate, phases,
                                                    fit, seed, scored)
    tol = hampel_tolerances(out_of_sample, reference, n_mad)
    rho = int(((out_of_sample > tol[None, :]) & present).sum())
    return rho, tol


def hampel_tolerances(out_of_sample, reference, n_mad=3.0) -> np.ndarray:
    """(k,) each subtask's tolerance: hampel_tolerance of its reference demos' out-of-sample scores
    (inf where it has none)."""
    return np.array([hampel_tolerance(out_of_sample[reference[:, j], j], n_mad) if reference[:, j].any()
                     else np.inf for j in range(reference.shape[1])])


# ----------------------------------------------------------------------------
# GiB pooled over BED runs (--bed-pool; not the paper)
# ----------------------------------------------------------------------------
def pooled_scores(runs, B, starts, present, cond_max, n_mad=3.0, aggregate="mean", phases=1, fit="sample",
                  seed=0, with_rho=True):
    """GiB's subtask scores and --rho auto's count, pooled over R BED runs of the same demos.

    Deviation (--bed-pool, not the paper, which trains BED once). BED's w and phi change with its
    seed, and with them which bad subtasks GiB finds: on the default crowd collection 5, 11 and 15
    of the 15 partial closes at BED seeds 0, 1 and 2. Each run r (its latents z_r and w = 1 set)
    gives Eq. 4-6 scores S_r and label_free_rho's out-of-sample scores O_r and tolerances tau_r.
    rho counts the present subtasks whose mean over r of log(O_r / tau_r) is above 0 (each run's
    tolerance puts its scores on one scale): with one run, exactly --rho auto's count. Eq. 2 then
    removes the rho subtasks of highest pooled score, the geometric mean over r of S_r[i, j] (in
    the scores' own unit; with one run, the paper's score). Chosen on held-out crowd collections
    101-106 (README "Pooling BED runs").

    A run with no tolerance for subtask j (fewer than 3 of its w = 1 demos have it) abstains from
    that subtask's mean, as label_free_rho does not count it; a subtask no run has a tolerance for
    does not count toward rho.

    runs: [(label, z_r, w_binary_r, scored_r or None)], scored_r gib_scores' result for run r.
    with_rho: False for a fixed --rho (only the scores are needed; no out-of-sample fits).
    Returns (scores (N, k), rho or None, tau (R, k) or None).
    """
    log_S, log_O, taus = [], [], []
    for label, z, w_binary, scored in runs:
        scored = scored or gib_scores(z, B, w_binary, starts, cond_max, aggregate, phases, fit, seed)
        log_S.append(np.log(np.maximum(scored[1], 1e-300)))
        if with_rho:
            O, reference = out_of_sample_scores(z, B, w_binary, starts, cond_max, aggregate, phases, fit, seed,
                                                scored)
            tau = hampel_tolerances(O, reference, n_mad)
            has = np.isfinite(tau) & (tau > 0)                       # this run's subtasks with a tolerance
            log_O.append(np.log(np.maximum(O, 1e-300)) - np.log(np.where(has, tau, np.nan))[None, :])
            taus.append(tau)
    scores = np.exp(np.mean(log_S, axis=0))
    if not with_rho:
        return scores, None, None
    log_O = np.array(log_O)                                          # (R, N, k), NaN where a run abstains
    voting = np.isfinite(log_O)
    mean_log_O = np.where(voting.any(axis=0), np.nansum(log_O, axis=0) / np.maximum(voting.sum(axis=0), 1), -np.inf)
    rho = int(((mean_log_O > 0) & present).sum())
    return scores, rho, np.array(taus)


# ----------------------------------------------------------------------------
# --rho auto --rho-rule otsu: rho from the scores' own distribution (not the paper)
# ----------------------------------------------------------------------------
def otsu_upper_count(v: np.ndarray) -> int:
    """Size of the upper class of Otsu's split of the values v: the cut of the sorted v that
    maximises the between-class variance n_lo * n_hi * (mean_hi - mean_lo)^2 (0 for fewer than 2
    values or all equal)."""
    v = np.sort(np.asarray(v, dtype=np.float64))
    if len(v) < 2 or v[-1] == v[0]:
        return 0
    n = len(v)
    c = np.cumsum(v)
    i = np.arange(1, n)                              # the lower class is v[:i]
    mean_lo, mean_hi = c[:-1] / i, (c[-1] - c[:-1]) / (n - i)
    between = i * (n - i) * (mean_hi - mean_lo) ** 2
    return int(n - i[np.argmax(between)])


def otsu_rho(scores: np.ndarray, present: np.ndarray) -> int:
    """--rho auto with --rho-rule otsu: how many subtasks to remove, from the scores alone.

    Deviation (not the paper, which tunes rho on policy success, Fig. 5): for each subtask j,
    Otsu's threshold splits the log scores of its present instances into two classes; rho is the
    sum over j of the upper classes' sizes. It reads only the scores' distribution, not the
    w = 1 demos' tolerance of label_free_rho, which stops short where many of those demos share
    one error (on the default crowd collection 6 of the 14 have a bad close). rho is a count
    only: Eq. 2 then removes the rho highest-scoring subtasks over all j. In plain words: each
    subtask's sorted log scores are cut where they best separate into a low and a high group, and
    rho counts the high groups. Otsu always splits (a subtask with two present instances always
    gives one), so on data with no bad subtask it still removes a high group. Scores must be
    positive (GiB's Mahalanobis scores are); one near zero would dominate its subtask's log
    scale. Chosen on held-out crowd collections 101-114 by |rho - #bad| / #bad, against
    label_free_rho and four other label-free rules (README "The crowd's rho rule";
    measurements/rho_rule/).
    """
    log_S = np.log(np.maximum(np.asarray(scores, dtype=np.float64), 1e-300))
    return int(sum(otsu_upper_count(log_S[present[:, j], j]) for j in range(present.shape[1])))


# ----------------------------------------------------------------------------
# the masks: GiB and each baseline, one function per --method
# ----------------------------------------------------------------------------
@dataclass
class Inputs:
    """The three input artifacts, checked to describe the same demos (see load_inputs)."""
    names: list            # demo names, (N,)
    demos: list            # gib.io.load_demos' per-demo dicts (obs only where a method needs them)
    z: np.ndarray          # (sum T_i, latent_dim) BED latents, float64
    w: np.ndarray          # (N,) BED's w
    w_binary: np.ndarray   # (N,) BED's rounded w, int
    B: np.ndarray          # (N, k, 2) subtask bounds [start, end) inside each demo
    starts: np.ndarray     # (N,) each demo's first row (gib.io.demo_starts)
    ends: np.ndarray       # (N,) episode ends
    present: np.ndarray    # (N, k) bool: the subtask has steps
    subtask_names: list
    operators: list        # "expert" / "lay" / "lay_1".. / None per demo
    has_gt: bool           # every demo has gt_subtask_good
    gt_good: np.ndarray    # (N, k) 1 good, 0 bad, -1 never attempted (all -1 without ground truth)
    gt_errors: list        # (N, k) error kind names, "" where none
    cache: dict = field(default_factory=dict)   # gib_scored's results
    bed_run_id: str | None = None               # --bed's run_id (02), where it has one
    pool: list = field(default_factory=list)    # --bed-pool: [(path, z, w_binary)] of the other BED runs


SCORINGS = {  # --scoring: GiB's subtask scoring, as a preset of --phases, --fit and --aggregate
    "paper": dict(phases=1, fit="sample", aggregate="mean"),   # Eq. 4-6 exactly as in the paper
    "robust": dict(phases=4, fit="mcd", aggregate="p90"),      # not the paper: README "Scoring"
}


def resolve_scoring(args):
    """Fill --phases, --fit and --aggregate from the --scoring preset where not given; return its label."""
    for key, value in SCORINGS[args.scoring].items():
        if getattr(args, key) is None:
            setattr(args, key, value)
    custom = any(getattr(args, key) != v for key, v in SCORINGS[args.scoring].items())
    return (f"{'custom' if custom else args.scoring}: phases {args.phases}, fit {args.fit}, "
            f"aggregate {args.aggregate}")


def gib_scored(x: Inputs, args):
    """gib_scores on x with the resolved scoring, computed once per run (--rho auto needs it too)."""
    key = (args.phases, args.fit, args.aggregate, args.cond_max, args.seed)
    if key not in x.cache:
        x.cache[key] = gib_scores(x.z, x.B, x.w_binary, x.starts, args.cond_max, args.aggregate,
                                  args.phases, args.fit, args.seed)
    return x.cache[key]


def gib_pooled(x: Inputs, args, with_rho=True):
    """pooled_scores over --bed and --bed-pool, computed once per run: (scores, rho, tau); with_rho=False
    (a fixed --rho) skips the out-of-sample fits, unless --rho auto's pooling already ran."""
    base = ("pooled", tuple(p for p, _, _ in x.pool), args.phases, args.fit, args.aggregate, args.cond_max, args.seed)
    if (*base, True) in x.cache:   # --rho auto's pooling holds the scores too
        return x.cache[(*base, True)]
    key = (*base, with_rho)
    if key not in x.cache:
        runs = [(args.bed, x.z, x.w_binary, gib_scored(x, args))] + [(p, z, wb, None) for p, z, wb in x.pool]
        x.cache[key] = pooled_scores(runs, x.B, x.starts, x.present, args.cond_max, aggregate=args.aggregate,
                                     phases=args.phases, fit=args.fit, seed=args.seed, with_rho=with_rho)
    return x.cache[key]


def mask_gib(x: Inputs, args):
    """GiB: Eq. 4-6 on BED's latents, then Eq. 2's top-rho cut (on the pooled scores with --bed-pool)."""
    d, scores, gaussians = gib_scored(x, args)
    own_scores = scores
    if x.pool:
        scores = gib_pooled(x, args, with_rho=False)[0]   # the scores of --rho auto's pooling where it ran
    beta = top_rho_beta(scores, x.present, args.rho)                          # Eq. (2)
    print(f"GiB ({args.scoring_label}): Gaussians from the {int(x.w_binary.sum())}/{len(x.names)} demos "
          f"with w = 1 (latent size {x.z.shape[1]})" + (f"; pooled with {len(x.pool)} more BED runs, w = 1 demos "
          + ", ".join(str(int(wb.sum())) for _, _, wb in x.pool) if x.pool else ""))
    for j, per_phase in enumerate(gaussians):
        for b, g in enumerate(per_phase):
            where = x.subtask_names[j] + (f" {b + 1}/{len(per_phase)}" if len(per_phase) > 1 else "")
            print(f"  {where:<12} |X^j| = {g['n']:>6}  cond(Sigma^j) = {g['cond']:.3g}  "
                  f"eigenvalues floored: {g['n_floored']} {g['note']}")
    return dict(scores=scores, beta=beta, d=d, gaussians=gaussians, own_scores=own_scores)


def mask_all(x: Inputs, args):
    """All data: keep every subtask."""
    N, k = x.present.shape
    return dict(scores=np.zeros((N, k)), beta=np.ones((N, k), np.int8))


def mask_oracle(x: Inputs, args):
    """Oracle ("Only Good", the paper's Table II): keep every demo whose every subtask is labelled good
    (no bad, no never-attempted subtask), drop the rest whole.

    Every subtask of a kept demo was attempted and labelled good (an error-free lay demo is kept);
    without ground-truth labels, the expert demos (the 'operator' attribute) are kept instead.
    """
    k = x.present.shape[1]
    if x.has_gt:
        keep = (x.gt_good == 1).all(1)
    elif all(o == "expert" or is_lay(o) for o in x.operators):
        print(f"oracle: {args.data} has no gt_subtask_good; keeping the expert demos")
        keep = np.array([o == "expert" for o in x.operators])
    else:
        raise UserError(f"--method oracle needs gt_subtask_good (or the 'operator' attribute) on every demo "
                        f"in {args.data}")
    return dict(scores=np.repeat((~keep)[:, None].astype(float), k, 1),
                beta=np.repeat(keep[:, None].astype(np.int8), k, 1))


def mask_oracle_subtask(x: Inputs, args):
    """Drop exactly the ground-truth bad subtasks (GiB's upper bound; not in the paper).

    --put-back KIND (the harm study, `make harm`): keep the bad subtasks of that error kind, so a
    policy trained on the mask shows what that kind of error costs.
    """
    if not x.has_gt:
        raise UserError(f"--method oracle_subtask needs gt_subtask_good on every demo in {args.data}")
    bad = x.gt_good == 0
    if args.put_back:
        kinds = {e for row in x.gt_errors for e in row if e}
        if args.put_back not in kinds:
            raise UserError(f"--put-back {args.put_back}: no bad subtask of that kind in {args.data} "
                            f"(kinds present: {', '.join(sorted(kinds)) or 'none'})")
        put_back = np.array([[e == args.put_back for e in row] for row in x.gt_errors], bool)
        bad = bad & ~put_back
    return dict(scores=bad.astype(float), beta=np.where(bad, 0, 1).astype(np.int8))


def mask_bed(x: Inputs, args):
    """BED: drop every subtask of the demos with w_binary = 0 (stage 02)."""
    k = x.present.shape[1]
    return dict(scores=np.repeat(1.0 - np.asarray(x.w, float)[:, None], k, 1),      # higher = worse
                beta=np.repeat((x.w_binary == 1)[:, None].astype(np.int8), k, 1))


def mask_lof(x: Inputs, args):
    """LOF per subtask on each subtask's mean feature (gib/baselines.py), then Eq. 2's top-rho cut."""
    from gib.baselines import lof_subtask_scores, standardised_states

    feats = x.z if args.lof_features == "latent" else standardised_states(x.demos)
    scores = lof_subtask_scores(feats, x.starts, x.B, args.lof_neighbors)
    return dict(scores=scores, beta=top_rho_beta(scores, x.present, args.rho))


def mask_deminf(x: Inputs, args):
    """DemInf: mutual-information quality per demo (gib/baselines.py); the worst demos go, ~rho subtasks."""
    from gib.baselines import deminf_demo_scores, drop_whole_demos, flat_states

    # Deviation: DemInf embeds low-dim states only (the default dataset has no images).
    quality, _ = deminf_demo_scores([flat_states(dm, np.float32) for dm in x.demos],
                                    [dm["actions"] for dm in x.demos], H=args.deminf_chunk,
                                    vae_steps=args.deminf_steps, seed=args.seed)
    k = x.present.shape[1]
    return dict(scores=np.repeat(-quality[:, None], k, 1), beta=drop_whole_demos(quality, x.present, args.rho))


MASKS = {"gib": mask_gib, "all": mask_all, "oracle": mask_oracle, "oracle_subtask": mask_oracle_subtask,
         "bed": mask_bed, "lof": mask_lof, "deminf": mask_deminf}
METHODS = list(MASKS)


def step_weights(beta, B, starts, ends):
    """step_weight[t] = beta of the subtask step t belongs to (the segments tile every demo)."""
    N, k = beta.shape
    step_weight = np.zeros(int(ends[-1]), np.float32)
    for i in range(N):
        for j in range(k):
            step_weight[subtask_rows(starts, B, i, j)] = beta[i, j]
    return step_weight


# ----------------------------------------------------------------------------
# detection metrics against the HDF5's ground truth
# ----------------------------------------------------------------------------
def detection_metrics(scores, beta, present, gt_good, gt_errors, rho):
    """AUROC of scores vs bad subtasks, precision and recall of beta = 0 (at rho), recall per error kind,
    and a 95% interval for each of the three (gib.stats.demo_bootstrap: the demos resampled).

    Only subtasks that are present in the segmentation and have a label (gt 0 or 1) count.
    """
    labelled = present & (gt_good >= 0)
    bad = labelled & (gt_good == 0)
    removed = present & (beta == 0)
    finite = labelled & np.isfinite(scores)
    hit, removed_labelled = removed & bad, removed & labelled

    # each statistic on the demos idx: all of them for the value, resampled ones for its interval
    def auroc_of(idx):
        return stats_auroc(bad[idx][finite[idx]], scores[idx][finite[idx]])

    def precision_of(idx):
        n = removed_labelled[idx].sum()
        return float(hit[idx].sum() / n) if n else None

    def recall_of(idx):
        n = bad[idx].sum()
        return float(hit[idx].sum() / n) if n else None

    per_kind = defaultdict(lambda: [0, 0])
    for i, j in zip(*np.nonzero(bad)):
        kind = gt_errors[i][j] or "unnamed"
        per_kind[kind][0] += int(removed[i, j])
        per_kind[kind][1] += 1
    every = np.arange(len(scores))
    out = dict(rho=int(rho), n_present=int(present.sum()), n_labelled=int(labelled.sum()), n_bad=int(bad.sum()),
               n_removed=int(removed.sum()), true_positives=int(hit.sum()))
    for name, stat in (("auroc", auroc_of), ("precision_at_rho", precision_of), ("recall_at_rho", recall_of)):
        out[name], out[name + "_ci"] = stat(every), demo_bootstrap(stat, len(scores))
    out["ci"] = "95% bootstrap over demos, 2000 resamples"
    out["recall_per_error_kind"] = {k: dict(removed=v[0], total=v[1], recall=v[0] / v[1])
                                    for k, v in sorted(per_kind.items())}
    return out


def with_ci(m, key) -> str:
    """'0.912 [0.871, 0.950]': a detection metric and its 95% interval over demos ('–' if undefined;
    the point alone for a report written before 04 gave intervals)."""
    v, ci = m.get(key), m.get(key + "_ci")
    if v is None:
        return "–"
    return f"{v:.3f}" + (f" [{ci[0]:.3f}, {ci[1]:.3f}]" if ci else "")


def print_metrics(method, m):
    print(f"\ndetection against ground truth ({m['n_labelled']} labelled subtasks, {m['n_bad']} bad; "
          f"[95% bootstrap interval over demos]):")
    print(f"  {method}: rho {m['rho']}, removed {m['n_removed']}, AUROC {with_ci(m, 'auroc')}, "
          f"precision at rho {with_ci(m, 'precision_at_rho')}, recall at rho {with_ci(m, 'recall_at_rho')}")
    if m["recall_per_error_kind"]:
        print("  recall per error kind: " + ", ".join(
            f"{k} {v['removed']}/{v['total']}" for k, v in m["recall_per_error_kind"].items()))


METHOD_LABELS = {"all": "All data", "oracle": "Oracle (only good demos)", "oracle_subtask": "Oracle (subtask)",
                 "bed": "BED (whole demos with w = 0)", "deminf": "DemInf (whole demos, ~rho subtasks)",
                 "lof": "LOF (per-subtask mean latent)", "gib": "GiB (Eq. 4-6)"}


RHO_METHODS = {"gib", "lof", "deminf"}  # the masks that remove about rho subtasks; the others ignore it


def summarize_detection(folder: Path) -> str:
    """One table of folder/detect_<method>.json for each of 04's methods: AUROC, precision and recall
    at rho, and the recall of every error kind (bad subtasks removed / bad subtasks of that kind)."""
    files = {m: folder / f"detect_{m}.json" for m in METHOD_LABELS if (folder / f"detect_{m}.json").is_file()}
    if not files:
        raise UserError(f"no detect_<method>.json in {folder}: run 04_score.py --method <m> --rho <rho> first")
    need = ("rho", "auroc", "precision_at_rho", "recall_at_rho", "n_removed", "n_labelled", "n_bad")
    runs = {name: load_detect_report(f, name, need) for name, f in files.items()}
    order = list(runs)  # METHOD_LABELS' order: the baselines, then GiB
    kinds = sorted({k for r in runs.values() for k in r.get("recall_per_error_kind", {})})
    head = ["method", "rho", "subtask AUROC", "precision at rho", "recall at rho", "removed"] + kinds
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for m in order:
        r = runs[m]
        per = r.get("recall_per_error_kind", {})
        rho = str(r["rho"]) if m in RHO_METHODS else "–"  # the other masks do not use rho
        label = METHOD_LABELS.get(m, m)
        if m == "gib" and r.get("scoring") and not r["scoring"].startswith("paper"):
            label = f"GiB [{r['scoring']}]"  # not the paper's Eq. 4-6 scoring
        cells = [label, rho, with_ci(r, "auroc"), with_ci(r, "precision_at_rho"), with_ci(r, "recall_at_rho"),
                 str(r["n_removed"])] + [f"{per[k]['removed']}/{per[k]['total']}" if k in per else "–" for k in kinds]
        lines.append("| " + " | ".join(cells) + " |")
    any_run = runs[order[0]]
    text = (f"Detection of bad subtasks ({folder}; {any_run['n_labelled']} labelled present subtasks, "
            f"{any_run['n_bad']} bad). In brackets: 95% bootstrap interval over demos (2000 resamples of "
            f"the demos, the scores and rho fixed: neither BED's seed nor another collection is in it, and a "
            f"rate of 0 or 1 gets a zero-width interval). Error-kind columns: bad subtasks of that kind "
            f"removed / present.\n\n"
            + "\n".join(lines) + "\n")
    return text


# ----------------------------------------------------------------------------
# inputs: three artifacts that must describe the same demos
# ----------------------------------------------------------------------------
def load_inputs(args) -> Inputs:
    needs_obs = args.method == "deminf" or (args.method == "lof" and args.lof_features == "state")
    obs_keys = []
    if needs_obs:
        obs_keys = [key for key in LOWDIM_KEYS if key in obs_keys_of(args.data)]
        if not obs_keys:
            raise UserError(f"{args.data} has none of the low-dim obs keys {LOWDIM_KEYS} that {args.method} embeds")
    D = load_demos(args.data, obs_keys=obs_keys)
    names, demos = D["demo_names"], D["demos"]
    T = np.array([len(dm["actions"]) for dm in demos], dtype=np.int64)
    ends = episode_ends(T)
    bed = load_bed_run(args.bed, args.data, names, ends)
    seg = load_npz(args.segments, "03_segment.py", keys=["demo_names", "bounds", "k", "subtask_names"])
    check_demo_names(names, seg["demo_names"], args.data, args.segments)
    B = np.asarray(seg["bounds"], dtype=np.int64)
    N, k = len(T), int(seg["k"])
    if B.shape != (N, k, 2):
        raise UserError(f"{args.segments} bounds have shape {B.shape}, expected ({N}, {k}, 2): rerun 03_segment.py")
    for i, n in enumerate(names):
        b = B[i]
        if b[0, 0] != 0 or b[-1, 1] != T[i] or np.any(b[1:, 0] != b[:-1, 1]) or np.any(b[:, 1] < b[:, 0]):
            raise UserError(f"{args.segments}: the subtasks of {n} do not tile its {T[i]} steps "
                            f"(bounds {b.tolist()}): rerun 03_segment.py")
    has_gt = all(dm["gt_subtask_good"] is not None and len(dm["gt_subtask_good"]) == k for dm in demos)
    return Inputs(
        bed_run_id=str(bed["run_id"]) if "run_id" in bed else None,
        names=names, demos=demos, z=np.asarray(bed["z"], dtype=np.float64), w=np.asarray(bed["w"]),
        w_binary=np.asarray(bed["w_binary"]).astype(int), B=B, starts=demo_starts(ends), ends=ends,
        present=B[:, :, 1] > B[:, :, 0], subtask_names=[str(s) for s in seg["subtask_names"]],
        operators=[dm["operator"] for dm in demos], has_gt=has_gt,
        gt_good=np.stack([np.asarray(dm["gt_subtask_good"], int) for dm in demos]) if has_gt else np.full((N, k), -1),
        gt_errors=[list(dm["gt_errors"] or [""] * k) for dm in demos] if has_gt else [[""] * k] * N)


def load_bed_run(path, data_path, names, ends) -> dict:
    """One 02_bed.py run (--bed or a --bed-pool member), checked against the demos of data_path."""
    bed = load_npz(path, "02_bed.py", keys=["demo_names", "w", "w_binary", "z", "episode_ends"], finite=["w", "z"])
    check_bed_pair_of(path, bed)
    if not np.isin(bed["w_binary"], (0, 1)).all() or np.any((bed["w"] < 0) | (bed["w"] > 1)):
        raise UserError(f"{path}: w must lie in [0, 1] and w_binary in {{0, 1}}: rerun 02_bed.py")
    check_demo_names(names, bed["demo_names"], data_path, path)
    if len(bed["episode_ends"]) != len(ends) or np.any(bed["episode_ends"] != ends) or len(bed["z"]) != ends[-1]:
        raise UserError(f"{path} latents do not match the demo lengths in {data_path}: rerun 02_bed.py")
    return bed


def load_pool(args, x: Inputs) -> list:
    """--bed-pool's BED runs, each checked as --bed is (load_bed_run), none the same run twice:
    [(path, z, w_binary)]."""
    pool, run_ids = [], {x.bed_run_id: str(args.bed)} if x.bed_run_id else {}
    for path in args.bed_pool or []:
        if Path(path).resolve() == Path(args.bed).resolve() or any(Path(path).resolve() == Path(p).resolve() for p, _, _ in pool):
            raise UserError(f"--bed-pool {path} is given twice (or is --bed itself): pool different BED runs")
        bed = load_bed_run(path, args.data, x.names, x.ends)
        run_id = str(bed["run_id"]) if "run_id" in bed else None
        if run_id in run_ids:
            raise UserError(f"--bed-pool {path} is the same BED run as {run_ids[run_id]} (run_id "
                            f"{run_id[:12]}): pool runs of different 02_bed.py --seed")
        if run_id:
            run_ids[run_id] = str(path)
        pool.append((str(path), np.asarray(bed["z"], dtype=np.float64), np.asarray(bed["w_binary"]).astype(int)))
    return pool


def check_bed_pair_of(bed_path, bed):
    """Where 02's checkpoint lies beside --bed, it must come from the same run as --bed (run id).
    Without it the latents alone are used (a bed.npz made by other means has no checkpoint)."""
    from gib.nets import bed_checkpoint_run_id, check_bed_pair

    pt = Path(bed_path).with_suffix(".pt")
    if pt.is_file():
        npz_id = str(bed["run_id"]) if "run_id" in bed else None
        check_bed_pair(bed_path, npz_id, bed_checkpoint_run_id(pt), pt)


# ----------------------------------------------------------------------------
# the stage
# ----------------------------------------------------------------------------
def rho_arg(v: str):
    if v == "auto":
        return v
    try:
        return int(v)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{v!r} is neither an integer nor 'auto'") from None


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        description="Stage 04: GiB subtask scores (Eq. 4-6) and the beta mask of Eq. 2, or a baseline's mask.",
        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--method", default="gib", choices=METHODS, help="which mask to make")
    p.add_argument("--rho", type=rho_arg, default=None,
                   help="number of subtasks to remove (Eq. 2), or 'auto': a label-free rule, needing no labels "
                        "and no policy (--rho-rule says which); required unless --summarize")
    p.add_argument("--rho-rule", default="tolerance", choices=["tolerance", "otsu"],
                   help="--rho auto's rule: 'tolerance' counts the subtasks above a tolerance from the w = 1 "
                        "demos' out-of-sample scores (label_free_rho); 'otsu' (the Makefile's crowd; README "
                        "\"The crowd's rho rule\") sums the upper classes of Otsu's split of each subtask's log "
                        "scores (otsu_rho: robust to w = 1 demos that share an error, but always removes some)")
    p.add_argument("--summarize", metavar="DIR", default=None,
                   help="instead of scoring: tabulate DIR/detect_<method>.json of every method (with the "
                        "recall of each error kind) into DIR/detection.md")
    p.add_argument("--data", default="data/demos.hdf5", help="demonstrations (01_collect.py)")
    p.add_argument("--bed", default="data/bed.npz", help="BED latents z and weights w (02_bed.py)")
    p.add_argument("--bed-pool", nargs="+", metavar="BED", default=None,
                   help="gib and --rho auto: more BED runs of the same demos (02_bed.py with other --seed); "
                        "GiB's scores and rho are pooled over --bed and these (pooled_scores; NOT the paper, "
                        "README 'Pooling BED runs'; the Makefile's crowd pools seeds 0, 1, 2). The other "
                        "methods and the figures' latents use --bed")
    p.add_argument("--segments", default="data/segments.npz", help="subtask bounds (03_segment.py)")
    p.add_argument("--out", default=None, help="output mask; default data/mask_<method>.npz")
    p.add_argument("--detect-out", default=None,
                   help="detection metrics JSON; default detect_<out stem minus 'mask_'>.json beside --out")
    p.add_argument("--figures", default="figures", help="folder for the gib figures ('' to skip them)")
    p.add_argument("--plot-demos", default="auto",
                   help="comma-separated demo names for figures/mahalanobis_<demo>.png, or 'auto'")
    p.add_argument("--cond-max", type=float, default=1e6,
                   help="gib: cap on the condition number of Sigma^j (eigenvalues floored at max/cond-max)")
    p.add_argument("--scoring", default="paper", choices=list(SCORINGS),
                   help="gib: 'paper' is Eq. 4-6 exactly (one Gaussian per subtask, sample mean and "
                        "covariance, a subtask's score its mean d); 'robust' (NOT the paper; README "
                        "'Scoring'; for data where BED must keep demos with errors, e.g. the crowd) is "
                        "--phases 4 --fit mcd --aggregate p90. The three flags below override the preset")
    p.add_argument("--phases", type=int, default=None,
                   help="gib: Gaussians per subtask, one per equal share of its duration (1 = the paper)")
    p.add_argument("--fit", default=None, choices=["sample", "mcd"],
                   help="gib: Eq. 5's mu and Sigma as the sample mean and covariance (the paper) or "
                        "scikit-learn's MinCovDet (robust to the bad steps among the w = 1 demos)")
    p.add_argument("--aggregate", default=None, choices=["mean", "p90", "sum"],
                   help="gib: a subtask's score is the mean d over its steps (the paper) or, as variants "
                        "that are NOT the paper, the 90th percentile or the sum over its steps per "
                        "median good-subtask length (aggregate_d)")
    p.add_argument("--put-back", metavar="KIND", default=None,
                   help="oracle_subtask: keep the bad subtasks of this error kind (the harm study, make harm); "
                        "the mask's method becomes oracle_subtask+KIND")
    p.add_argument("--lof-neighbors", type=int, default=20, help="lof: n_neighbors")
    p.add_argument("--lof-features", default="latent", choices=["latent", "state"],
                   help="lof: per-subtask mean of the BED latents z, or of the standardised low-dim observations")
    p.add_argument("--deminf-steps", type=int, default=1000, help="deminf: VAE training steps")
    p.add_argument("--deminf-chunk", type=int, default=8, help="deminf: action chunk length H")
    p.add_argument("--seed", type=int, default=0, help="seed (deminf's VAEs, gib's MinCovDet)")
    return p


def save_figures(fig_dir: Path, x: Inputs, m: dict, args, metrics):
    """The gib figures: the ranking, the whitened latents (Fig. 4) and d over chosen demos (Fig. 2)."""
    from gib.figures import pick_plot_demos, plot_latent_pca, plot_mahalanobis_demo, plot_scores_ranked

    scores, beta = m["scores"], m["beta"]
    score_label = {"mean": "mean Mahalanobis d", "p90": "90th percentile of Mahalanobis d",
                   "sum": "sum of d / median good length"}[args.aggregate]
    pool = f", {1 + len(x.pool)} BED runs pooled" if x.pool else ""
    rule = f", rho by the {args.rho_rule} rule" if args.rho_was_auto else ", rho fixed"
    plot_scores_ranked(fig_dir / "scores_ranked.png", scores, beta, x.present, x.gt_good, x.subtask_names,
                       args.rho, metrics["auroc"] if metrics else None, f"GiB ({args.scoring}{pool}{rule})",
                       score_label + (" (geometric mean of the runs)" if x.pool else ""))
    plot_latent_pca(fig_dir / "latent_pca.png", x.z, x.B, x.starts, x.gt_good, m["gaussians"], x.subtask_names,
                    args.cond_max, step_phase=step_phases(x.B, x.starts, args.phases))
    ranked = np.sort(scores[x.present])[::-1]
    cut = float((ranked[args.rho - 1] + ranked[args.rho]) / 2) if 0 < args.rho < len(ranked) else None
    # with --bed-pool, d and the scores drawn over it are --bed's run alone (beta is the pool's), so no cut line
    d_scores, cut = (m["own_scores"], None) if x.pool else (scores, cut)
    for i in pick_plot_demos(args.plot_demos, x.names, scores, x.gt_good, x.operators):
        plot_mahalanobis_demo(fig_dir / f"mahalanobis_{x.names[i]}.png", x.names[i], i, m["d"], x.B, x.starts,
                              d_scores, beta, x.gt_good, x.gt_errors, x.subtask_names, x.operators[i], cut,
                              score_label=score_label + (" of --bed's run; beta from the pool" if x.pool else ""))
    print(f"wrote figures in {fig_dir}/: scores_ranked.png, latent_pca.png, mahalanobis_<demo>.png")


def main(args):
    if args.summarize:
        folder = Path(args.summarize)
        text = summarize_detection(folder)
        with atomic_path(folder / "detection.md") as tmp:
            Path(tmp).write_text(text)
        print(text + f"\nwrote {folder / 'detection.md'}")
        return text
    if args.rho is None:
        raise UserError("--rho is required: the number of subtasks to remove (e.g. --rho 40)")
    if args.put_back and args.method != "oracle_subtask":
        raise UserError(f"--put-back is for --method oracle_subtask (the harm study), not {args.method}")
    name = args.method + (f"+{args.put_back}" if args.put_back else "")  # the mask's method
    out = Path(args.out or f"data/mask_{name}.npz")
    stem = out.stem[5:] if out.stem.startswith("mask_") else out.stem
    detect_out = Path(args.detect_out or out.parent / f"detect_{stem}.json")
    check_range("cond_max", args.cond_max, 1.0, lo_open=True)
    if args.rho != "auto":
        check_range("rho", args.rho, 0, what="the number of subtasks to remove")
        if args.rho_rule != "tolerance":
            raise UserError(f"--rho-rule {args.rho_rule} sets rho under --rho auto; it cannot change --rho {args.rho}")
    args.scoring_label = resolve_scoring(args)
    check_range("phases", args.phases, 1)
    check_range("lof_neighbors", args.lof_neighbors, 1)
    check_range("deminf_steps", args.deminf_steps, 1)
    check_range("deminf_chunk", args.deminf_chunk, 1)
    figs = Path(args.figures) if args.figures and args.method == "gib" else None
    pt = Path(args.bed).with_suffix(".pt")
    check_paths({"--data": args.data, "--bed": args.bed, "--segments": args.segments,
                 "the checkpoint beside --bed": pt if pt.is_file() else None,
                 **{f"--bed-pool {p}": p for p in args.bed_pool or []}},
                {"--out": out, "--detect-out": detect_out, "--figures scores_ranked.png": figs and figs / "scores_ranked.png",
                 "--figures latent_pca.png": figs and figs / "latent_pca.png"})
    seed_everything(args.seed)

    x = load_inputs(args)
    x.pool = load_pool(args, x)
    if x.pool:
        args.scoring_label += f", pooled over {1 + len(x.pool)} BED runs"
    N, k = x.present.shape
    n_present = int(x.present.sum())
    rho_was_auto = args.rho_was_auto = args.rho == "auto"
    if rho_was_auto and args.rho_rule == "otsu":  # the same rule for every method: GiB's scores set rho
        S = gib_pooled(x, args, with_rho=False)[0] if x.pool else gib_scored(x, args)[1]
        require_finite(S[x.present], "GiB's scores of present subtasks (--rho-rule otsu)",
                       f"not writing {out} (the previous file, if any, is left as it was); check {args.bed}")
        args.rho = otsu_rho(S, x.present)
        args.scoring_label += ", rho rule otsu"
        print(f"--rho auto --rho-rule otsu ({args.scoring_label}): rho = {args.rho} (the upper classes of "
              f"Otsu's split of each subtask's log scores: " + ", ".join(
                  f"{n} {otsu_upper_count(np.log(np.maximum(S[x.present[:, j], j], 1e-300)))}"
                  for j, n in enumerate(x.subtask_names)) + ")")
    elif rho_was_auto and x.pool:  # pooled_scores' count: present subtasks above their tolerance on average
        _, args.rho, tau = gib_pooled(x, args)
        print(f"--rho auto ({args.scoring_label}): rho = {args.rho} (present subtasks whose out-of-sample "
              f"score is above their tolerance on average over the runs, mean log(score / tolerance) > 0; "
              f"tolerances per run: " + "; ".join(", ".join(f"{n} {t:.2f}" for n, t in zip(x.subtask_names, row))
                                                  for row in tau) + ")")
    elif rho_was_auto:  # the same rule for every method, so masks of one data set share their rho
        scored = gib_scored(x, args)
        args.rho, tol = label_free_rho(x.z, x.B, x.w_binary, x.starts, x.present, args.cond_max,
                                       aggregate=args.aggregate, phases=args.phases, fit=args.fit, seed=args.seed,
                                       scored=scored)
        gaussians = scored[2]
        print(f"--rho auto ({args.scoring_label}): rho = {args.rho} (present subtasks whose out-of-sample score "
              f"is above their tolerance, median + 3 MAD of the w = 1 demos' scores, own or leave-one-out: " +
              ", ".join(f"{n} {t:.2f} ({'own' if uses_own_scores(g) else 'leave-one-out'})"
                        for n, t, g in zip(x.subtask_names, tol, gaussians)) + ")")
    # the scoring this mask depends on: GiB's own, or, for another method, the one that set --rho auto
    scoring = args.scoring_label if args.method == "gib" or rho_was_auto else ""
    if args.rho > n_present:
        raise UserError(f"--rho {args.rho} exceeds the {n_present} subtasks present "
                        f"({N} demos x {k} subtasks, {N * k - n_present} absent)")

    m = MASKS[args.method](x, args)
    # absent subtasks: score NaN, beta 1, no steps (see the docstring)
    scores = m["scores"] = np.where(x.present, m["scores"], np.nan).astype(np.float32)
    beta = m["beta"] = np.where(x.present, m["beta"], 1).astype(np.int8)
    d = m["d"] if m.get("d") is not None else np.full(len(x.z), np.nan)
    require_finite(scores[x.present], f"{args.method}: the scores of present subtasks",
                   f"not writing {out} (the previous file, if any, is left as it was); check {args.bed}")
    step_weight = step_weights(beta, x.B, x.starts, x.ends)

    print(f"{args.method}: removed {int((x.present & (beta == 0)).sum())} of {n_present} present subtasks "
          f"(rho = {args.rho}); {int(step_weight.sum())}/{len(step_weight)} steps kept")
    metrics = None
    if x.has_gt:
        metrics = detection_metrics(scores, beta, x.present, x.gt_good, x.gt_errors, args.rho)
        metrics.update(method=name, data=str(args.data), segments=str(args.segments), mask=out.name,
                       beta_sha256=beta_digest(beta), scoring=scoring or None, bed=str(args.bed),
                       bed_pool=[p for p, _, _ in x.pool] if scoring and x.pool else None)
        print_metrics(name, metrics)
    else:
        print("no ground truth in the HDF5 (gt_subtask_good): detection metrics skipped")
    if args.figures and args.method == "gib":
        save_figures(Path(args.figures), x, m, args, metrics)

    save_npz(out, nan_ok=("scores", "d"), demo_names=np.array(x.names, dtype=str), scores=scores, beta=beta, step_weight=step_weight,
             episode_ends=x.ends, d=d.astype(np.float32), rho=np.int64(args.rho), method=np.array(name),
             scoring=np.array(scoring))
    if metrics is not None:
        save_json(detect_out, metrics)
    print(f"wrote {out}" + (f" and {detect_out}" if metrics is not None else ""))
    return dict(scores=scores, beta=beta, step_weight=step_weight, d=d, metrics=metrics)


if __name__ == "__main__":
    run_cli(main, build_parser())
