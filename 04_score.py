"""Stage 04: score every subtask and choose which to keep (beta of Eq. 2), GiB or a baseline.

Paper: section "Identifying Good Subtasks in Demonstrations" (paragraphs "Subtask Evaluation" and
"Scoring Subtasks", Eq. 4, 5, 6) and the problem formulation (Eq. 2). For each subtask j, GiB models
the latents of the GOOD demonstrations (BED's w_i = 1) as a Gaussian N(mu^j, Sigma^j) (Eq. 4, 5);
every latent step gets its Mahalanobis distance d to its subtask's Gaussian (Eq. 6); a subtask's
score is the mean d over its steps; the rho highest-scoring subtasks get beta_ij = 0, all others 1
(Eq. 2).

This file holds the paper's method; `--paper` runs exactly that (`--scoring paper --bed-pool none`). The
default run, the crowd's, adds three of the project's own, chosen on held-out collections (gib/scoring.py,
each called here at a line marked "Deviation"): --scoring robust (4 phase Gaussians per subtask, fitted by
MinCovDet, a subtask's score the 90th percentile of its d), --bed-pool auto (scores pooled over 02's three BED
runs) and --rho auto (rho by Otsu's split of each subtask's scores; an integer fixes it, as the paper does).
Flags and input checks: gib/score_cli.py; detection against the labels (measuring only): gib/detection.py.

--method picks the mask (all applied the same way, as in the paper's Table II): gib (Eq. 4-6 + Eq. 2);
all (keep everything, "All data"); oracle (only the demos whose every subtask is labelled good, "Only Good");
oracle_subtask (drop exactly the labelled bad subtasks; GiB's upper bound, not in the paper); bed (drop the
demos with w_binary = 0); lof (LOF per subtask, top rho dropped), deminf (the worst demos until about rho
subtasks are gone; gib/baselines.py); s2i (a few labelled good demos' contrastive vote; gib/s2i.py).

Conventions: an absent subtask (an incomplete demo; start == end in segments.npz) has no steps,
its score is NaN, it is never ranked, rho counts PRESENT subtasks only and its beta is 1 (nothing
is removed; this keeps Eq. 2's sum N*k - rho exact). step_weight[t] is the beta of the subtask that
step t belongs to.

Reads:  data/demos.hdf5 (01), data/bed.npz and the pool runs data/bed_s1.npz, data/bed_s2.npz (02),
        data/segments.npz (03)
Writes: data/mask_<method>[_<variant>].npz (README's artifact contract; the name follows every non-default
        setting, gib/names.py), data/detect_<...>.json (where the HDF5 has labels), --export HDF5 (gib/export.py),
        figures/scores_ranked.png, latent_pca.png, mahalanobis_contrast.png and _expert.png (gib)

Example:
    python 04_score.py                        # the default GiB mask: data/mask_gib.npz
    python 04_score.py --paper --rho 40       # the paper, exactly: data/mask_gib_paper_rho40.npz
    python 04_score.py --rho 40               # the project's scoring at a fixed rho: data/mask_gib_rho40.npz
    python 04_score.py --method lof           # a baseline, removing as many subtasks as GiB: data/mask_lof.npz
"""
from __future__ import annotations

import numpy as np

from gib import recovery, scoring
from gib.detection import detection_report
from gib.io import (UserError, check_free_space, is_lay, require_finite, run_cli, save_json, save_npz,
                    seed_everything, subtask_rows)
from gib.score_cli import Inputs, build_parser as cli_parser, load_inputs, load_pool, print_gaussians, validate


# ----------------------------------------------------------------------------
# GiB: Eq. (4), (5), (6) and the subtask score
# ----------------------------------------------------------------------------
def floored_inverse(Sigma: np.ndarray, cond_max: float):
    """(Sigma^-1 with Sigma's eigenvalues floored at max_eigenvalue / cond_max, number floored)."""
    # Deviation: Sigma^j can be singular or ill-conditioned (fewer good steps than latent dimensions,
    # a latent unit that never varies in good demos). Its eigenvalues are floored at
    # max_eigenvalue / cond_max before inverting, so d stays finite and bounded; a well-conditioned
    # Sigma^j is inverted exactly.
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


def fit_gaussian(X, cond_max, fit="sample", seed=0):
    """Eq. 5 on the set X: the paper's sample estimate (fit="sample") or, NOT the paper, MinCovDet
    (fit="mcd", gib.scoring.mcd_fit; it falls back to the sample estimate where MCD cannot fit).
    Returns (mu, Sigma, Sigma_inv, n_floored, note)."""
    if fit not in ("sample", "mcd"):
        raise ValueError(f"unknown fit {fit!r}: sample or mcd")
    if fit == "mcd":  # Deviation (--fit mcd, part of --scoring robust): gib/scoring.py
        mu, Sigma, note = scoring.mcd_fit(X, seed)
        if mu is not None:
            return (mu, Sigma, *floored_inverse(Sigma, cond_max), "")
        return (*gaussian_of_good_steps(X, cond_max), note)
    return (*gaussian_of_good_steps(X, cond_max), "")


def mahalanobis(z: np.ndarray, mu: np.ndarray, Sigma_inv: np.ndarray) -> np.ndarray:
    """Eq. 6: d(z_t, mu^j, Sigma^j) = sqrt((z_t - mu^j)^T (Sigma^j)^-1 (z_t - mu^j)), for every row z_t."""
    # Eq. (6)
    diff = z - mu
    return np.sqrt(np.maximum(np.einsum("td,de,te->t", diff, Sigma_inv, diff), 0.0))


def gib_scores(z, B, w_binary, starts, cond_max, aggregate="mean", phases=1, fit="sample", seed=0):
    """Per-step d (sum T_i,) and subtask scores (N, k) by Eq. 4-6; the defaults are the paper's scoring.

    z (sum T_i, latent_dim) the BED latents, B (N, k, 2) the subtask bounds, w_binary (N,) BED's w.
    The paper (phases=1, fit="sample", aggregate="mean"): one Gaussian per subtask j from the w = 1
    demos' steps, a subtask's score the mean d over its steps. --scoring robust (gib/scoring.py):
    one Gaussian per phase b of subtask j, fitted by MinCovDet, a subtask's score the p90 of its d.
    Returns (d, scores, gaussians): gaussians[j][b] describes the Gaussian of phase b of subtask j.
    """
    N, k, _ = B.shape
    latent_dim = z.shape[1]
    d = np.full(len(z), np.nan)
    scores = np.full((N, k), np.nan)
    gaussians = []
    for j in range(k):
        rows = [np.r_[subtask_rows(starts, B, i, j)] for i in range(N)]     # z_t^{i,j}, t = 1..T_i^j
        phase = [scoring.phase_index(len(r), phases) for r in rows]   # Deviation (--phases): all 0 for the paper
        gaussians.append([])
        for b in range(phases):
            prow = [r[ph == b] for r, ph in zip(rows, phase)]
            # Eq. (4): X^j = { z_t^{i,j} | i = 1..N, t = 1..T_i^j, w[i] = 1 }  (of phase b)
            good = [r for i, r in enumerate(prow) if w_binary[i] == 1]
            X = z[np.concatenate(good)] if good else np.zeros((0, latent_dim))
            note = ""
            if len(X) < 2:
                # Deviation: no good demo has subtask j (or only one step of it): fall back to all
                # demos' steps of subtask j, and to the identity covariance if even that has fewer than
                # two steps. Eq. (4)'s X^j is then empty and Eq. (5) undefined (e.g. BED rejected every
                # demo); scoring must still run.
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
                # the paper: "averaging across the subtask" (aggregate="mean"); p90 and sum: gib/scoring.py
                scores[i, j] = scoring.aggregate_d(d[rows[i]], aggregate, ref_len)
    return d, scores, gaussians


# ----------------------------------------------------------------------------
# Eq. (2): beta from the scores
# ----------------------------------------------------------------------------
def top_rho_beta(scores: np.ndarray, present: np.ndarray, rho: int) -> np.ndarray:
    """Eq. 2: beta_ij = 0 for the rho present subtasks with the highest scores, 1 otherwise.

    Ties are broken by (demo, subtask) order. With absent subtasks kept at 1, sum(beta) = N*k - rho,
    Eq. (2)'s constraint.
    """
    beta = np.ones(scores.shape, dtype=np.int8)
    flat = np.flatnonzero(present.reshape(-1))
    order = flat[np.argsort(-scores.reshape(-1)[flat], kind="stable")]
    beta.reshape(-1)[order[:rho]] = 0
    return beta


def step_weights(beta, B, starts, ends):
    """Eq. 2 per step: step_weight[t] = beta of the subtask step t belongs to (the segments tile every demo)."""
    N, k = beta.shape
    step_weight = np.zeros(int(ends[-1]), np.float32)
    for i in range(N):
        for j in range(k):
            step_weight[subtask_rows(starts, B, i, j)] = beta[i, j]
    return step_weight


# ----------------------------------------------------------------------------
# the paper's scores, computed once per run, and handed to gib/scoring.py's additions
# ----------------------------------------------------------------------------
def gib_scored(x: Inputs, args, z=None, w_binary=None):
    """gib_scores of one BED run (--bed's by default) with the resolved scoring, computed once per run."""
    z, w_binary = (x.z, x.w_binary) if z is None else (z, w_binary)
    key = (id(z), args.phases, args.fit, args.aggregate, args.cond_max, args.seed)
    if key not in x.cache:
        x.cache[key] = gib_scores(z, x.B, w_binary, x.starts, args.cond_max, args.aggregate, args.phases,
                                  args.fit, args.seed)
    return x.cache[key]


def out_of_sample(x: Inputs, args, z, w_binary, scored):
    """gib.scoring.out_of_sample_scores with this file's Eq. 5 (the sample fit) and Eq. 6."""
    return scoring.out_of_sample_scores(
        z, x.B, w_binary, x.starts, scored, lambda X: gaussian_of_good_steps(X, args.cond_max)[::2],
        mahalanobis, args.aggregate, args.phases)


def gib_pooled(x: Inputs, args, with_rho=True):
    """gib.scoring.pooled_scores over --bed and --bed-pool: (scores, rho, tau)."""
    runs = [(args.bed, x.z, x.w_binary, gib_scored(x, args))] + [(p, z, wb, None) for p, z, wb in x.pool]
    return scoring.pooled_scores(runs, x.present, lambda z, wb: gib_scored(x, args, z, wb),
                                 lambda z, wb, s: out_of_sample(x, args, z, wb, s), with_rho=with_rho)


def choose_rho(x: Inputs, args) -> int:
    """--rho auto: a label-free rule on GiB's scores, the same rho for every method (gib.scoring.choose_rho).
    Deviation: the paper tunes rho on policy success (its rho figure); this needs neither labels nor policies."""
    return scoring.choose_rho(x, args, lambda: gib_scored(x, args), lambda with_rho: gib_pooled(x, args, with_rho),
                              lambda scored: out_of_sample(x, args, x.z, x.w_binary, scored))


# ----------------------------------------------------------------------------
# the masks: GiB and each baseline, one function per --method
# ----------------------------------------------------------------------------
def mask_gib(x: Inputs, args):
    """GiB: Eq. 4-6 on BED's latents, then Eq. 2's top-rho cut (on the pooled scores with --bed-pool)."""
    d, scores, gaussians = gib_scored(x, args)
    own_scores = scores
    if x.pool:
        scores = gib_pooled(x, args, with_rho=False)[0]                   # Deviation: gib/scoring.py
    beta = top_rho_beta(scores, x.present, args.rho)                          # Eq. (2)
    print_gaussians(x, args, gaussians)
    return dict(scores=scores, beta=beta, d=d, gaussians=gaussians, own_scores=own_scores)


def mask_all(x: Inputs, args):
    """All data: keep every subtask."""
    return dict(scores=np.zeros(x.present.shape), beta=np.ones(x.present.shape, np.int8))


def mask_oracle(x: Inputs, args):
    """Oracle ("Only Good", the paper's Table II): keep every demo whose every subtask is labelled good
    (no bad, no never-attempted subtask), drop the rest whole. Without labels: the expert demos."""
    if x.has_gt:
        keep = (x.gt_good == 1).all(1)
    elif all(o == "expert" or is_lay(o) for o in x.operators):
        print(f"oracle: {args.data} has no gt_subtask_good; keeping the expert demos")
        keep = np.array([o == "expert" for o in x.operators])
    else:
        raise UserError(f"--method oracle needs gt_subtask_good (or the 'operator' attribute) on every demo "
                        f"in {args.data}")
    k = x.present.shape[1]
    return dict(scores=np.repeat((~keep)[:, None].astype(float), k, 1),
                beta=np.repeat(keep[:, None].astype(np.int8), k, 1))


def mask_oracle_subtask(x: Inputs, args):
    """Drop exactly the ground-truth bad subtasks (GiB's upper bound; not in the paper). --put-back KIND
    (the harm study) keeps that kind's bad subtasks, so a policy shows what the kind costs."""
    if not x.has_gt:
        raise UserError(f"--method oracle_subtask needs gt_subtask_good on every demo in {args.data}")
    bad = x.gt_good == 0
    if args.put_back:
        kinds = {e for row in x.gt_errors for e in row if e}
        if args.put_back not in kinds:
            raise UserError(f"--put-back {args.put_back}: no bad subtask of that kind in {args.data} "
                            f"(kinds present: {', '.join(sorted(kinds)) or 'none'})")
        bad = bad & ~np.array([[e == args.put_back for e in row] for row in x.gt_errors], bool)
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


def mask_s2i(x: Inputs, args):
    """S2I (gib/s2i.py): a contrastive segment embedding from a few a-priori good demos, a distance-weighted
    vote per subtask, then Eq. 2's top-rho cut."""
    from gib.s2i import draw_good_demos, s2i_subtask_scores

    # S2I's requirement, not GiB's: its good set is drawn from the error-free demos by label
    error_free = (x.gt_good == 1).all(1) if x.has_gt else None
    if error_free is None or error_free.sum() < args.s2i_good:
        n = 0 if error_free is None else int(error_free.sum())
        raise UserError(f"--method s2i needs {args.s2i_good} error-free demos (by label, gt_subtask_good) for its "
                        f"a-priori good set; {args.data} has {n}: lower --s2i-good")
    good = draw_good_demos(error_free, args.s2i_good)
    print(f"s2i: a-priori good set {[x.names[i] for i in good]} (drawn from {int(error_free.sum())} error-free demos)")
    scores = s2i_subtask_scores(x.demos, x.B, good, steps=args.s2i_steps, seed=args.seed)
    return dict(scores=scores, beta=top_rho_beta(np.nan_to_num(scores, nan=-1.0), x.present, args.rho))


MASKS = {"gib": mask_gib, "all": mask_all, "oracle": mask_oracle, "oracle_subtask": mask_oracle_subtask,
         "bed": mask_bed, "lof": mask_lof, "deminf": mask_deminf, "s2i": mask_s2i}


# ----------------------------------------------------------------------------
# the stage
# ----------------------------------------------------------------------------
def main(args):
    if args.summarize:   # a report, not a stage run (gib/report.py)
        from gib.report import write_detection_summary

        return write_detection_summary(args.summarize)
    name, out, detect_out, figs = validate(args)
    args.out = out
    uses_scores = args.method == "gib" or args.rho == "auto"
    print(f"04_score.py {name}: " + ("" if not uses_scores else ("the paper's GiB, " if args.paper else "NOT the paper: ")
          + f"scoring {args.scoring_label}, {1 + len(args.bed_pool)} BED run{'s' * bool(args.bed_pool)}, ")
          + f"rho {args.rho if args.rho != 'auto' else 'auto (' + args.rho_rule + ' rule)'} -> {out}")
    seed_everything(args.seed)

    x = load_inputs(args)
    x.pool = load_pool(args, x)
    if x.pool:
        args.scoring_label += f", pooled over {1 + len(x.pool)} BED runs"
    N, k = x.present.shape
    n_present = int(x.present.sum())
    args.rho_was_auto = args.rho == "auto"
    if args.rho_was_auto:
        args.rho = choose_rho(x, args)
        if args.rho_rule == "otsu":
            args.scoring_label += ", rho rule otsu"
    # the scoring this mask depends on: GiB's own, or, for another method, the one that set --rho auto
    scoring_used = args.scoring_label if args.method == "gib" or args.rho_was_auto else ""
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
    step_weight = step_weights(beta, x.B, x.starts, x.ends)                   # Eq. (2), per step
    recs = None
    if args.method == "gib":   # where a removed subtask's d(t) comes back after its peak (gib/recovery.py, no labels)
        recs = recovery.recoveries(d, x.B, x.starts, x.w_binary, beta, x.present)
        if args.keep_recoveries:
            # Deviation (--keep-recoveries, off by default): the recovered tail of a removed subtask is kept
            # with weight 1; its error part stays at 0 (issue #36)
            step_weight = recovery.keep_recovered_tails(step_weight, recs, x.starts)
        print(f"gib: d(t) comes back to its nominal level in {len(recs)} of the {int((x.present & (beta == 0)).sum())}"
              f" removed subtasks" + (" (their tails kept)" if args.keep_recoveries else ""))

    if args.export:
        from gib.export import check_export_source, check_exports_something, source_bytes

        check_exports_something(step_weight, args.export, args.data)
        check_export_source(args.data, x.names, x.ends)   # every item it copies, before the mask is written
        check_free_space(args.export, source_bytes(args.data))   # room for the export, too
    print(f"{args.method}: removed {int((x.present & (beta == 0)).sum())} of {n_present} present subtasks "
          f"(rho = {args.rho}); {int(step_weight.sum())}/{len(step_weight)} steps kept")
    # labels measure the mask; they never make it (None without labels)
    metrics = detection_report(x, args, name, scores, beta, recs, scoring_used)
    if figs:
        from gib.figures import save_score_figures

        save_score_figures(figs, x, m, args, metrics)

    save_npz(out, nan_ok=("scores", "d"), demo_names=np.array(x.names, dtype=str), scores=scores, beta=beta,
             step_weight=step_weight, episode_ends=x.ends, d=d.astype(np.float32), rho=np.int64(args.rho),
             method=np.array(name), scoring=np.array(scoring_used), variant=np.array(args.variant))
    if metrics is not None:
        save_json(detect_out, metrics)
    print(f"wrote {out}" + (f" and {detect_out}" if metrics is not None else ""))
    if args.export:   # the curated data set for another learner (gib/export.py; not the paper)
        from gib.export import export_curated

        c = export_curated(args.data, args.export, x.names, step_weight, x.ends, f"{name} ({out})", beta, scores,
                           x.subtask_names)
        print(f"wrote {args.export}: {c['demos']} demos cut from {c['from_demos']} of {N}, {c['steps']} steps "
              f"(the mask keeps {int((step_weight > 0).sum())}); {args.data} was only read")
    return dict(scores=scores, beta=beta, step_weight=step_weight, d=d, metrics=metrics)


def build_parser():
    return cli_parser(list(MASKS))


if __name__ == "__main__":
    run_cli(main, build_parser())
