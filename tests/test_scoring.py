"""gib/scoring.py, the project's additions to GiB's scoring: the tolerance rule, pooling over BED runs,
Otsu's rule, phases, MinCovDet and the scoring presets (04 hands them its Eq. 5 and 6)."""
import numpy as np
import pytest
from scipy.spatial.distance import mahalanobis as scipy_mahalanobis

from gib import scoring
from test_score import lfr, oos, pool_scores, score  # noqa: F401  (the score fixture and 04's adapters)

def test_label_free_rho_matches_an_independent_computation(score):
    """--rho auto: leave-one-out Eq. 4-6 scores of the w = 1 demos -> median + 3 MAD per subtask ->
    count of present subtasks whose out-of-sample score (leave-one-out for w = 1 demos) is above it;
    recomputed here with np.cov and scipy's Mahalanobis."""
    rng = np.random.default_rng(0)
    N, T, D = 14, 6, 2
    w_binary = np.array([1] * 10 + [0] * 4)
    z = rng.normal(size=(N * T, D))
    z[10 * T:12 * T] += 8.0                     # two w = 0 demos far off in both subtasks
    z[12 * T + 3:13 * T] += 8.0                 # a w = 0 demo off in its second subtask only
    z[0:3] += 2.0                               # a KEPT demo off in its first subtask: it inflates its own fit
    starts = np.arange(N) * T
    B = np.tile(np.array([[0, 3], [3, 6]]), (N, 1, 1))
    present = np.ones((N, 2), bool)
    rho, tol = lfr(score, z, B, w_binary, starts, present, cond_max=1e6)

    def mean_d(rows, fit_rows):
        X = z[fit_rows]
        VI = np.linalg.inv(np.cov(X.T))
        return np.mean([scipy_mahalanobis(r, X.mean(0), VI) for r in z[rows]])

    kept = np.flatnonzero(w_binary == 1)
    expect_tol, n_oos, n_in = [], 0, 0
    for j in range(2):
        rows = [starts[i] + np.arange(B[i, j, 0], B[i, j, 1]) for i in range(N)]
        loo = np.array([mean_d(rows[i], np.concatenate([rows[m] for m in kept if m != i])) for i in kept])
        med = np.median(loo)
        t = med + 3 * 1.4826 * np.median(np.abs(loo - med))
        expect_tol.append(t)
        fit_all = np.concatenate([rows[m] for m in kept])
        in_sample = np.array([mean_d(rows[i], fit_all) for i in range(N)])
        oos = in_sample.copy()
        oos[kept] = loo
        n_oos += int((oos > t).sum())
        n_in += int((in_sample > t).sum())
    np.testing.assert_allclose(tol, expect_tol, rtol=1e-9)
    assert n_oos != n_in          # the planted kept demo hides in-sample: the test tells the two apart
    assert rho == n_oos == 6

def test_scoring_presets_and_overrides(score):
    p = score.build_parser()
    a = p.parse_args(["--rho", "1"])
    assert scoring.resolve_scoring(a) == "robust: phases 4, fit mcd, aggregate p90"     # the default (the crowd's)
    a = p.parse_args(["--rho", "1", "--scoring", "paper"])
    assert scoring.resolve_scoring(a) == "paper: phases 1, fit sample, aggregate mean"
    assert (a.phases, a.fit, a.aggregate) == (1, "sample", "mean")
    a = p.parse_args(["--rho", "1", "--scoring", "robust"])
    assert scoring.resolve_scoring(a) == "robust: phases 4, fit mcd, aggregate p90"
    assert (a.phases, a.fit, a.aggregate) == (4, "mcd", "p90")
    a = p.parse_args(["--rho", "1", "--scoring", "paper", "--phases", "3"])
    assert scoring.resolve_scoring(a) == "custom: phases 3, fit sample, aggregate mean"

def test_phase_index_splits_a_subtask_in_equal_shares(score):
    assert scoring.phase_index(8, 4).tolist() == [0, 0, 1, 1, 2, 2, 3, 3]
    assert scoring.phase_index(5, 2).tolist() == [0, 0, 0, 1, 1]
    assert scoring.phase_index(3, 4).tolist() == [0, 1, 2]          # shorter than the phases: no phase 3
    assert scoring.phase_index(6, 1).tolist() == [0] * 6

def test_phases_find_a_subtask_that_stalls_half_way(score):
    """The case --phases exists for (a partial close): good subtasks move along a path from A to C; a bad
    one moves from A only to the midpoint and stays there. Every state it visits lies on the good path,
    near the centre of the one Gaussian of the paper's scoring, so there it ranks low; with 4 phase
    Gaussians its second half sits where good subtasks never are at that phase of the subtask."""
    rng = np.random.default_rng(0)
    N, T, D = 12, 40, 3
    path = np.linspace(0, 1, T)[:, None] * np.array([4.0, 2.0, 0.0])
    z = np.concatenate([path + rng.normal(0, 0.15, (T, D)) for _ in range(N)])
    bad = 11
    stalled = np.minimum(np.linspace(0, 1, T), 0.5)[:, None] * np.array([4.0, 2.0, 0.0])
    z[bad * T:(bad + 1) * T] = stalled + rng.normal(0, 0.15, (T, D))
    starts = np.arange(N) * T
    B = np.tile(np.array([[0, T]]), (N, 1, 1))
    w_binary = np.array([1] * 8 + [0] * 4)
    _, paper, _ = score.gib_scores(z, B, w_binary, starts, 1e6)
    _, phased, _ = score.gib_scores(z, B, w_binary, starts, 1e6, phases=4)
    assert np.argsort(-paper[:, 0]).tolist().index(bad) >= 3     # the paper: not among the top 3
    assert int(np.argmax(phased[:, 0])) == bad                     # phases: ranked first

def test_label_free_rho_with_mcd_uses_the_w1_demos_own_scores(score):
    """fit = mcd: the tolerance is median + 3 MAD of the w = 1 demos' own (in-sample) scores."""
    rng = np.random.default_rng(1)
    N, T, D = 14, 20, 2
    w_binary = np.array([1] * 10 + [0] * 4)
    z = rng.normal(size=(N * T, D))
    z[12 * T:] += 6.0                                            # two w = 0 demos far off
    starts = np.arange(N) * T
    B = np.tile(np.array([[0, 10], [10, 20]]), (N, 1, 1))
    present = np.ones((N, 2), bool)
    _, s, _ = score.gib_scores(z, B, w_binary, starts, 1e6, fit="mcd")
    rho, tol = lfr(score, z, B, w_binary, starts, present, 1e6, fit="mcd")
    for j in range(2):
        v = s[:10, j]
        assert tol[j] == pytest.approx(np.median(v) + 3 * 1.4826 * np.median(np.abs(v - np.median(v))))
    assert rho == int((s > tol).sum()) and rho >= 4                 # the far demos' 4 subtasks at least

def test_label_free_rho_per_phase_leave_one_out_matches_an_independent_computation(score):
    """--phases 2, sample fit: each w = 1 demo's step d comes from the Gaussian of its phase fitted
    without it (np.cov, scipy); its score is the mean; tolerance median + 3 MAD; rho the count above."""
    rng = np.random.default_rng(3)
    N, T, D = 12, 8, 2
    w_binary = np.array([1] * 9 + [0] * 3)
    z = rng.normal(size=(N * T, D))
    z[9 * T + 4:10 * T] += 5.0                   # a w = 0 demo off in the second half only
    z[2 * T + 6:3 * T] += 3.0                    # a kept demo off at its end
    starts = np.arange(N) * T
    B = np.tile(np.array([[0, T]]), (N, 1, 1))
    present = np.ones((N, 1), bool)
    rho, tol = lfr(score, z, B, w_binary, starts, present, 1e6, phases=2)
    half = lambda i, b: starts[i] + np.arange(b * T // 2, (b + 1) * T // 2)   # noqa: E731
    kept = list(range(9))

    def d_of(i, fit_demos):
        out = []
        for b in (0, 1):
            X = z[np.concatenate([half(m, b) for m in fit_demos])]
            VI = np.linalg.inv(np.cov(X.T))
            out += [scipy_mahalanobis(v, X.mean(0), VI) for v in z[half(i, b)]]
        return np.mean(out)

    loo = np.array([d_of(i, [m for m in kept if m != i]) for i in kept])
    med = np.median(loo)
    t = med + 3 * 1.4826 * np.median(np.abs(loo - med))
    assert tol[0] == pytest.approx(t, rel=1e-9)
    oos = np.r_[loo, [d_of(i, kept) for i in range(9, N)]]
    assert rho == int((oos > t).sum()) >= 1

def test_mcd_falls_back_to_the_sample_fit_where_it_cannot_run(score):
    """MinCovDet needs more than 2 d steps and some spread in over half of them; otherwise Eq. 5's
    sample fit, with a note. Then --rho auto uses leave-one-out scores as for the sample fit."""
    rng = np.random.default_rng(0)
    X = rng.normal(size=(200, 3))
    X[:120] = X[0]                                            # a robot standing still: 120 identical steps
    mu, Sigma, _, _, note = score.fit_gaussian(X, 1e6, "mcd")
    assert "sample fit" in note and np.allclose(mu, X.mean(0)) and np.allclose(Sigma, np.cov(X.T))
    _, _, _, _, note = score.fit_gaussian(X[:6], 1e6, "mcd")
    assert note == "mcd: too few steps, sample fit"
    N, T = 6, 4                                               # 4 kept demos x 2 steps in 4 dims: 8 <= 2 d
    z = rng.normal(size=(N * T, 4))
    z[5 * T:] += 4.0
    starts, B = np.arange(N) * T, np.tile(np.array([[0, 2], [2, 4]]), (N, 1, 1))
    w_binary, present = np.array([1] * 4 + [0] * 2), np.ones((N, 2), bool)
    _, _, g = score.gib_scores(z, B, w_binary, starts, 1e6, fit="mcd")
    assert all("sample fit" in p["note"] and p["fitted_by"] == "sample" for per in g for p in per)
    assert not any(scoring.uses_own_scores(per) for per in g)
    assert (lfr(score, z, B, w_binary, starts, present, 1e6, fit="mcd")[1]
            == pytest.approx(lfr(score, z, B, w_binary, starts, present, 1e6)[1]))

def test_hampel_tolerance_is_median_plus_three_normal_scaled_mads(score):
    """The tolerance of --rho auto against scipy's MAD (scale='normal' is 1/Phi^-1(3/4) = 1.4826)."""
    from scipy.stats import median_abs_deviation
    s = np.array([1.0, 2.0, 2.5, 3.0, 10.0, 40.0])
    expect = np.median(s) + 3 * median_abs_deviation(s, scale="normal")
    assert scoring.hampel_tolerance(s) == pytest.approx(expect, rel=1e-4)
    assert scoring.hampel_tolerance(s, 0.0) == pytest.approx(2.75)

def test_pooled_scores_are_the_mean_log_ratio_to_each_runs_tolerance(score):
    """pooled_scores: the geometric mean over runs of S_r (S_r by Eq. 4-6); rho counts the present
    subtasks whose mean log(O_r / tau_r) > 0, tau_r label_free_rho's tolerance of run r. With one run,
    rho is exactly --rho auto's and the score the paper's."""
    rng = np.random.default_rng(1)
    N, T, D = 14, 6, 2
    starts = np.arange(N) * T
    B = np.tile(np.array([[0, 3], [3, 6]]), (N, 1, 1))
    present = np.ones((N, 2), bool)
    runs = []
    for r, shift in enumerate((8.0, 0.6)):       # run 1 separates the planted demo far less than run 0
        z = rng.normal(size=(N * T, D))
        z[12 * T:13 * T] += shift                # demo 12 (w = 0) off in both subtasks
        z[13 * T + 3:14 * T] += 8.0              # demo 13 (w = 0) off in its second subtask
        w_binary = np.array([1] * 12 + [0] * 2) if r == 0 else np.array([1] * 11 + [0] * 3)
        runs.append((f"run{r}", z, w_binary, None))
    pooled, rho, tau = pool_scores(score, runs, B, starts, present, 1e6)
    logs, logo = [], []
    for (label, z, wb, _), t in zip(runs, tau):
        rho_r, tol_r = lfr(score, z, B, wb, starts, present, 1e6)
        np.testing.assert_allclose(t, tol_r, rtol=1e-12)
        S = score.gib_scores(z, B, wb, starts, 1e6)[1]
        O, _ = oos(score, z, B, wb, starts, 1e6)
        logs.append(np.log(S)); logo.append(np.log(O / tol_r))  # noqa: E702
        one, rho_one, _ = pool_scores(score, [(label, z, wb, None)], B, starts, present, 1e6)
        assert rho_one == rho_r                                    # one run: --rho auto's count
        np.testing.assert_allclose(one, S, rtol=1e-12)
    np.testing.assert_allclose(pooled, np.sqrt(np.exp(logs[0]) * np.exp(logs[1])), rtol=1e-12)
    assert rho == int((((logo[0] + logo[1]) / 2) > 0).sum())
    assert pooled[13, 1] == pooled.max()                           # the far-off subtask ranks first

def test_pooled_rho_lets_a_run_without_a_tolerance_abstain(score):
    """A run with fewer than 3 w = 1 demos in a subtask has no tolerance there: it abstains from that
    subtask's mean (as label_free_rho does not count it); with a fixed rho no tolerance is computed."""
    rng = np.random.default_rng(2)
    N, T, D = 12, 6, 2
    starts = np.arange(N) * T
    B = np.tile(np.array([[0, 3], [3, 6]]), (N, 1, 1))
    B[2:, 1] = [3, 3]                                 # subtask 1 absent after demo 1: only demos 0, 1 have it
    B[2:, 0] = [0, 6]
    present = B[:, :, 1] > B[:, :, 0]
    z = rng.normal(size=(N * T, D))
    z[11 * T:12 * T] += 8.0                           # demo 11 (w = 0) far off in subtask 0
    wb = np.array([1] * 8 + [0] * 4)
    z2 = z + rng.normal(0, 0.01, z.shape)
    rho_1, tol_1 = lfr(score, z, B, wb, starts, present, 1e6)
    assert np.isinf(tol_1[1]) and np.isfinite(tol_1[0])
    _, rho, tau = pool_scores(score, [("a", z, wb, None), ("b", z2, wb, None)], B, starts, present, 1e6)
    assert np.isinf(tau[:, 1]).all() and rho == rho_1 and rho >= 1
    S, none_rho, none_tau = pool_scores(score, [("a", z, wb, None)], B, starts, present, 1e6, with_rho=False)
    assert none_rho is None and none_tau is None
    np.testing.assert_allclose(S[present], score.gib_scores(z, B, wb, starts, 1e6)[1][present], rtol=1e-12)

def test_otsu_upper_count_matches_a_within_class_variance_search(score):
    """Otsu's split maximises the between-class variance, i.e. minimises the summed within-class
    variance: checked against that independent brute-force search, and by hand on a clear case."""
    assert scoring.otsu_upper_count(np.array([0.0, 0.2, 1.0, 10.0, 11.0])) == 2
    assert scoring.otsu_upper_count(np.array([5.0, 5.0, 5.0])) == 0 and scoring.otsu_upper_count(np.array([3.0])) == 0
    rng = np.random.default_rng(0)
    for _ in range(20):
        v = np.r_[rng.normal(0, 1, rng.integers(3, 30)), rng.normal(rng.uniform(1, 6), 1, rng.integers(1, 20))]
        s = np.sort(v)
        within = [len(s[:i]) * s[:i].var() + len(s[i:]) * s[i:].var() for i in range(1, len(s))]
        assert scoring.otsu_upper_count(rng.permutation(v)) == len(s) - (int(np.argmin(within)) + 1)

def test_otsu_rho_sums_each_subtasks_split_of_the_log_scores(score):
    """otsu_rho: per subtask, Otsu on the log scores of its present instances; absent ones are ignored."""
    rng = np.random.default_rng(1)
    good, bad = np.exp(rng.normal(0, 0.2, (20, 3))), np.exp(rng.normal(4, 0.2, (20, 3)))
    n_bad = np.array([3, 7, 0])
    S = good.copy()
    for j, n in enumerate(n_bad):
        S[:n, j] = bad[:n, j]
    present = np.ones_like(S, bool)
    S[19, 1], present[19, 1] = 1e9, False          # an absent subtask's score is never counted
    expect = sum(scoring.otsu_upper_count(np.log(S[present[:, j], j])) for j in range(3))
    assert scoring.otsu_rho(S, present) == expect
    assert scoring.otsu_upper_count(np.log(S[:, 0])) == 3 and scoring.otsu_upper_count(np.log(S[:19, 1])) == 7
    assert scoring.otsu_rho(np.where(present, S, 1.0), present) == expect   # the absent value does not matter
    skew = np.exp(np.array([[0.0], [0.0], [0.0], [5.0], [5.0], [6.0]]))   # the split is of the LOG scores:
    assert scoring.otsu_upper_count(skew[:, 0]) == 1                        # raw, the top value alone
    assert scoring.otsu_rho(skew, np.ones_like(skew, bool)) == 3            # log, the top three
