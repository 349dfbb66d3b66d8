"""The project's additions to GiB's scoring (04_score.py): what each changes relative to the paper.

04_score.py holds the paper's method: Eq. 4 (the set X^j of the w = 1 demos' latents), Eq. 5
(its Gaussian), Eq. 6 (the Mahalanobis distance), a subtask's score as the mean distance, and the
top-rho cut of Eq. 2. Everything here is NOT the paper. Each part names the study that chose it
(docs/<study>.md); the crowd, the default data set, uses all of them, and `04_score.py --scoring
paper --rho <N> --bed-pool none` switches every one of them off.

  --scoring robust     phases (phase_index), a robust fit (mcd_fit), the 90th percentile of d
                       (aggregate_d)                                           docs/scoring.md
  --bed-pool           GiB's scores and rho pooled over several BED runs (pooled_scores)
                                                                               docs/pooling.md
  --rho auto           rho without labels or policies: Otsu's split of each subtask's scores
                       (otsu_rho, the default rule) or a tolerance from the w = 1 demos'
                       out-of-sample scores (label_free_rho)        docs/rho_rule.md, docs/label_free_rho.md

None of these re-implements an equation: where one needs Eq. 5 or Eq. 6 (leave-one-out fits) or
the whole of Eq. 4-6 (another BED run), 04 hands its own functions in.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from gib.io import require_finite, subtask_rows

SCORINGS = {  # --scoring: GiB's subtask scoring, as a preset of --phases, --fit and --aggregate
    "paper": dict(phases=1, fit="sample", aggregate="mean"),   # Eq. 4-6 exactly as in the paper
    "robust": dict(phases=4, fit="mcd", aggregate="p90"),      # not the paper: docs/scoring.md
}
DEFAULT_SCORING = "robust"   # the crowd's (docs/scoring.md); the expert-rich set uses "paper"
RHO_RULES = ("otsu", "tolerance")   # --rho auto's rules; the first is the default (docs/rho_rule.md)
PAPER_RHO_RULE = "otsu"   # --paper's rule under --rho auto (measurements/paper_row/README.md)
POOL_SEEDS = (1, 2)   # 02_bed.py's --pool-seeds and 04_score.py's --bed-pool auto (docs/pooling.md)


def resolve_scoring(args):
    """Fill --phases, --fit and --aggregate from the --scoring preset where not given; return its label."""
    args.scoring = args.scoring or DEFAULT_SCORING
    for key, value in SCORINGS[args.scoring].items():
        if getattr(args, key) is None:
            setattr(args, key, value)
    custom = any(getattr(args, key) != v for key, v in SCORINGS[args.scoring].items())
    return (f"{'custom' if custom else args.scoring}: phases {args.phases}, fit {args.fit}, "
            f"aggregate {args.aggregate}")


def bed_run_path(bed, seed: int) -> Path:
    """Where 02_bed.py writes its run of --pool-seeds `seed` beside --out `bed`: data/bed.npz -> data/bed_s1.npz."""
    bed = Path(bed)
    return bed.with_name(f"{bed.stem}_s{seed}{bed.suffix}")


# ----------------------------------------------------------------------------
# --scoring robust: phases, MinCovDet, p90 (docs/scoring.md)
# ----------------------------------------------------------------------------
def phase_index(T: int, phases: int) -> np.ndarray:
    """(T,) the phase b = floor(phases * t / T) of each step t of a T-step subtask (--phases).

    Deviation (--phases, not the paper; 1 = the paper): a subtask is a path, and one Gaussian over
    all its steps calls every state on that path normal, in any order. A partial close visits only
    states a good close passes through (a half-open drawer), yet ends where no good close ends. One
    Gaussian per phase (an equal share of the subtask's duration) sees where on the path a state
    belongs. Chosen on held-out crowd collections (docs/scoring.md).
    """
    return np.minimum(np.arange(T) * phases // max(T, 1), phases - 1)


def step_phases(B, starts, phases) -> np.ndarray:
    """(sum T_i,) the phase of every step within its subtask (phase_index), all demos in order."""
    N, k, _ = B.shape
    out = np.zeros(int(starts[-1] + B[-1, -1, 1]), int)
    for i in range(N):
        for j in range(k):
            out[subtask_rows(starts, B, i, j)] = phase_index(int(B[i, j, 1] - B[i, j, 0]), phases)
    return out


def mcd_fit(X: np.ndarray, seed: int = 0):
    """Eq. 5's mu and Sigma fitted robustly (--fit mcd): scikit-learn's MinCovDet.

    Deviation (--fit mcd, part of --scoring robust; the paper: the sample estimate). Where good data
    is scarce, BED must keep demos with errors (at m = 0.5 in the crowd, 11-19 of the 25-27 it
    keeps), and their bad steps enter Eq. 4's X^j and widen Sigma^j. MinCovDet fits mu and Sigma
    on the most concentrated half of X^j and reweights, so those steps count little.
    Returns (mu, Sigma, "") or, with too few steps for MCD (at most twice the latent size) or no
    spread to fit, (None, None, note): the caller then uses Eq. 5's sample estimate.
    """
    import warnings

    from sklearn.covariance import MinCovDet

    if len(X) <= 2 * X.shape[1]:
        return None, None, "mcd: too few steps, sample fit"
    with warnings.catch_warnings():
        # FastMCD's C-steps on latents with near-constant units: harmless numerical notes
        warnings.filterwarnings("ignore", message="Determinant has increased")
        warnings.filterwarnings("ignore", message="The covariance matrix associated to your dataset is not full rank")
        try:
            mcd = MinCovDet(random_state=seed).fit(X)
        except ValueError:  # over half the steps identical (a robot standing still): no spread to fit
            return None, None, "mcd: degenerate support, sample fit"
    return mcd.location_, mcd.covariance_, ""


def aggregate_d(d, aggregate="mean", ref_len=1.0):
    """A subtask's score from its steps' Eq. 6 distances d.

    mean: the paper ("averaging across the subtask"). Opt-in variants, NOT the paper (--aggregate):
    p90, the 90th percentile; sum, the sum of d over the subtask's steps divided by ref_len (the
    median length of subtask j in the w = 1 demos, so subtasks of different lengths rank on one
    scale). A retry or a hesitation adds abnormal steps that the mean dilutes and the sum counts.
    """
    if aggregate == "mean":
        return float(d.mean())                 # "averaging across the subtask"
    # Deviation (p90 is part of --scoring robust; sum is opt-in; docs/scoring.md): the
    # paper averages; p90 and sum weigh a subtask's abnormal steps more, which the mean dilutes.
    if aggregate == "p90":
        return float(np.percentile(d, 90))
    if aggregate == "sum":
        return float(d.sum() / ref_len)
    raise ValueError(f"unknown aggregate {aggregate!r}: mean, p90 or sum")


# ----------------------------------------------------------------------------
# --rho auto --rho-rule tolerance (docs/label_free_rho.md)
# ----------------------------------------------------------------------------
def uses_own_scores(per_phase) -> bool:
    """True where MinCovDet fitted every phase of a subtask, so that the tolerance takes the w = 1
    demos' own scores for it (out_of_sample_scores); False where any phase used the sample fit."""
    return all(g["fitted_by"] == "mcd" for g in per_phase)


def out_of_sample_scores(z, B, w_binary, starts, scored, refit, distance, aggregate="mean", phases=1):
    """Every present subtask's score from Gaussians it did not help fit: the leave-one-demo-out
    score for a w = 1 demo, the ordinary Eq. 6 score for a w = 0 demo (never in the fit).

    scored: 04's gib_scores (d, scores, gaussians) on these arguments; refit(X) -> (mu, Sigma_inv),
    04's Eq. 5 sample fit; distance(z, mu, Sigma_inv), 04's Eq. 6.
    With fit="mcd" the w = 1 demos' own scores stand in for the leave-one-out ones: MinCovDet is
    fitted on the most concentrated half of the steps, so an outlying demo does not vouch for itself
    anyway, and one MCD fit per left-out demo would cost N times as much. A subtask where any phase
    was not fitted by MCD (too few steps: the sample fit or the identity; uses_own_scores) gets
    leave-one-out scores, as with fit="sample". Returns (scores (N, k), reference (N, k) bool: the
    w = 1 demos whose scores set each subtask's tolerance; a subtask with fewer than 3 of them has none)."""
    N, k, _ = B.shape
    d, scores, gaussians = scored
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
                mu, Sigma_inv = refit(X)                                            # Eq. (5)
                di[phase[i] == b] = distance(z[rows[i][phase[i] == b]], mu, Sigma_inv)   # Eq. (6)
            ref_len = float(np.median([len(rows[m]) for m in kept if m != i]))
            out_of_sample[i, j] = aggregate_d(di, aggregate, ref_len)
    return out_of_sample, reference


def hampel_tolerance(s: np.ndarray, n_mad: float = 3.0) -> float:
    """Hampel's outlier rule: median + n_mad * MAD of s (the MAD scaled to a std, x 1.4826)."""
    med = np.median(s)
    return float(med + n_mad * 1.4826 * np.median(np.abs(s - med)))


def hampel_tolerances(out_of_sample, reference, n_mad=3.0) -> np.ndarray:
    """(k,) each subtask's tolerance: hampel_tolerance of its reference demos' out-of-sample scores
    (inf where it has none)."""
    return np.array([hampel_tolerance(out_of_sample[reference[:, j], j], n_mad) if reference[:, j].any()
                     else np.inf for j in range(reference.shape[1])])


def label_free_rho(out_of_sample, reference, present, n_mad=3.0):
    """--rho auto --rho-rule tolerance: how many subtasks to remove, from the data alone.

    Deviation: the paper tunes rho on policy success (Fig. 5), which needs a trained policy per
    rho and held-out data. Here each subtask j gets a tolerance from the demos BED kept: every
    w = 1 demo is scored by Eq. 4-6 Gaussians fitted *without* it (leave one demo out, so a demo
    does not vouch for itself; out_of_sample_scores, which says what MCD does instead), and the
    tolerance is median + n_mad * MAD (scaled to a std) of those scores: Hampel's outlier rule,
    n_mad = 3. rho is the number of present subtasks, of any demo, whose out-of-sample score lies
    above their subtask's tolerance. rho is a count only: Eq. 2 then removes the rho
    highest-scoring subtasks. The expert-rich set's rule (docs/label_free_rho.md).
    Returns (rho, tolerance per subtask; inf where too few w = 1 demos).
    """
    tol = hampel_tolerances(out_of_sample, reference, n_mad)
    rho = int(((out_of_sample > tol[None, :]) & present).sum())
    return rho, tol


# ----------------------------------------------------------------------------
# --bed-pool: GiB pooled over BED runs (docs/pooling.md)
# ----------------------------------------------------------------------------
def pooled_scores(runs, present, score_run, out_of_sample, n_mad=3.0, with_rho=True):
    """GiB's subtask scores and the tolerance rule's count, pooled over R BED runs of the same demos.

    Deviation (--bed-pool, not the paper, which trains BED once). BED's w and phi change with its
    seed, and with them which bad subtasks GiB finds: on the default crowd collection 5, 11 and 15
    of the 15 partial closes at BED seeds 0, 1 and 2. Each run r (its latents z_r and w = 1 set)
    gives Eq. 4-6 scores S_r and label_free_rho's out-of-sample scores O_r and tolerances tau_r.
    rho counts the present subtasks whose mean over r of log(O_r / tau_r) is above 0 (each run's
    tolerance puts its scores on one scale): with one run, exactly label_free_rho's count. Eq. 2 then
    removes the rho subtasks of highest pooled score, the geometric mean over r of S_r[i, j] (in
    the scores' own unit; with one run, the paper's score). Chosen on held-out crowd collections
    101-106 (docs/pooling.md).

    A run with no tolerance for subtask j (fewer than 3 of its w = 1 demos have it) abstains from
    that subtask's mean, as label_free_rho does not count it; a subtask no run has a tolerance for
    does not count toward rho.

    runs: [(label, z_r, w_binary_r, scored_r or None)], scored_r 04's gib_scores for run r.
    score_run(z, w_binary) -> scored: 04's gib_scores; out_of_sample(z, w_binary, scored) ->
    (O, reference): out_of_sample_scores with 04's Eq. 5 and 6.
    with_rho: False where rho comes from elsewhere (only the scores are needed; no out-of-sample fits).
    Returns (scores (N, k), rho or None, tau (R, k) or None).
    """
    log_S, log_O, taus = [], [], []
    for label, z, w_binary, scored in runs:
        scored = scored or score_run(z, w_binary)
        log_S.append(np.log(np.maximum(scored[1], 1e-300)))
        if with_rho:
            O, reference = out_of_sample(z, w_binary, scored)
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
# --rho auto --rho-rule otsu, the default rule (docs/rho_rule.md)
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


def otsu_counts(scores: np.ndarray, present: np.ndarray) -> list:
    """Per subtask j, the size of the upper class of Otsu's split of its present log scores."""
    log_S = np.log(np.maximum(np.asarray(scores, dtype=np.float64), 1e-300))
    return [otsu_upper_count(log_S[present[:, j], j]) for j in range(present.shape[1])]


def otsu_rho(scores: np.ndarray, present: np.ndarray) -> int:
    """--rho auto with --rho-rule otsu (the default): how many subtasks to remove, from the scores alone.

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
    label_free_rho and four other label-free rules (docs/rho_rule.md; measurements/rho_rule/).
    """
    return int(sum(otsu_counts(scores, present)))


# ----------------------------------------------------------------------------
# --rho auto, as 04 runs it
# ----------------------------------------------------------------------------
def choose_rho(x, args, scored_fn, pooled_fn, out_of_sample_fn) -> int:
    """04's --rho auto: args.rho_rule on GiB's scores, logged. 04 hands in its own Eq. 4-6: scored_fn() (the
    scores of --bed), pooled_fn(with_rho) (pooled_scores over --bed-pool) and out_of_sample_fn(scored)."""
    names = x.subtask_names
    if args.rho_rule == "otsu":
        S = pooled_fn(False)[0] if x.pool else scored_fn()[1]
        require_finite(S[x.present], "GiB's scores of present subtasks (--rho-rule otsu)",
                       f"not writing {args.out} (the previous file, if any, is left as it was); check {args.bed}")
        counts = otsu_counts(S, x.present)
        print(f"--rho auto --rho-rule otsu ({args.scoring_label}): rho = {sum(counts)} (the upper classes of "
              f"Otsu's split of each subtask's log scores: " + ", ".join(f"{n} {c}" for n, c in zip(names, counts)) + ")")
        return int(sum(counts))
    if x.pool:  # pooled_scores' count: present subtasks above their tolerance on average
        _, rho, tau = pooled_fn(True)
        print(f"--rho auto ({args.scoring_label}): rho = {rho} (present subtasks whose out-of-sample score is "
              f"above their tolerance on average over the runs; tolerances per run: "
              + "; ".join(", ".join(f"{n} {t:.2f}" for n, t in zip(names, row)) for row in tau) + ")")
        return rho
    scored = scored_fn()
    rho, tol = label_free_rho(*out_of_sample_fn(scored), x.present)
    print(f"--rho auto ({args.scoring_label}): rho = {rho} (present subtasks whose out-of-sample score is above "
          f"their tolerance, median + 3 MAD of the w = 1 demos' scores, own or leave-one-out: " +
          ", ".join(f"{n} {t:.2f} ({'own' if uses_own_scores(g) else 'leave-one-out'})"
                    for n, t, g in zip(names, tol, scored[2])) + ")")
    return rho
