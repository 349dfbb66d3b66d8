"""Stage 04: GiB's Eq. 4-6 and Eq. 2, the baselines' masks, 04's main and flags (gib/scoring.py: test_scoring.py,
gib/detection.py: test_detection.py)."""
import json

import numpy as np
import pytest
from scipy.spatial.distance import mahalanobis as scipy_mahalanobis


from gib import scoring
from gib.io import UserError, load_demos, save_npz

MASK_KEYS = ["beta", "d", "demo_names", "episode_ends", "made_with", "method", "rho", "scores", "scoring", "step_weight",
             "variant"]


@pytest.fixture
def score(stage):
    return stage("04_score")


def oos(score, z, B, wb, starts, cond_max=1e6, aggregate="mean", phases=1, fit="sample", seed=0):
    """gib.scoring.out_of_sample_scores with 04's Eq. 4-6 handed in, as 04 does."""
    scored = score.gib_scores(z, B, wb, starts, cond_max, aggregate, phases, fit, seed)
    return scoring.out_of_sample_scores(z, B, wb, starts, scored, lambda X: score.gaussian_of_good_steps(X, cond_max)[::2],
                                        score.mahalanobis, aggregate, phases)


def lfr(score, z, B, wb, starts, present, cond_max=1e6, **kw):
    """--rho auto --rho-rule tolerance on arrays: gib.scoring.label_free_rho of oos."""
    return scoring.label_free_rho(*oos(score, z, B, wb, starts, cond_max, **kw), present)


def pool_scores(score, runs, B, starts, present, cond_max=1e6, with_rho=True, aggregate="mean", phases=1, fit="sample",
           seed=0):
    """gib.scoring.pooled_scores with 04's Eq. 4-6 handed in, as 04 does."""
    def score_run(z, wb):
        return score.gib_scores(z, B, wb, starts, cond_max, aggregate, phases, fit, seed)

    def out_of_sample(z, wb, scored):
        return scoring.out_of_sample_scores(z, B, wb, starts, scored,
                                            lambda X: score.gaussian_of_good_steps(X, cond_max)[::2],
                                            score.mahalanobis, aggregate, phases)
    return scoring.pooled_scores(runs, present, score_run, out_of_sample, with_rho=with_rho)


def synth_bed(h5, out, d=12, seed=0, w_binary=None):
    """A bed.npz with the exact keys: z a fixed random smooth map of the low-dim state."""
    D = load_demos(h5)
    rng = np.random.default_rng(seed)
    feats = [np.concatenate([dm["obs"]["robot0_eef_pos"], dm["obs"]["object"][:, [0, 1, 2, 7]],
                             10 * dm["obs"]["robot0_gripper_qpos"][:, :1]], 1) for dm in D["demos"]]
    P = rng.normal(size=(feats[0].shape[1], d))
    z = np.concatenate([np.tanh(3 * f @ P) + rng.normal(0, 0.01, (len(f), d)) for f in feats]).astype(np.float32)
    if w_binary is None:
        w_binary = [1 if dm["operator"] == "expert" else 0 for dm in D["demos"]]
    w_binary = np.asarray(w_binary, np.int8)
    save_npz(out, demo_names=np.array(D["demo_names"]), w=(0.05 + 0.9 * w_binary).astype(np.float32),
             w_binary=w_binary, z=z, episode_ends=np.cumsum([len(f) for f in feats]).astype(np.int64))
    return z


@pytest.fixture
def pipeline(tmp_path, stage):
    """demos.hdf5 (8 expert + 4 lay, one incomplete) -> synthetic bed.npz -> env segments.npz."""
    from synthetic import write_synthetic_demos

    h5 = tmp_path / "demos.hdf5"
    demos = write_synthetic_demos(h5, bad_specs=((0,), (1,), (2,), (1,)), incomplete=(3,))
    synth_bed(h5, tmp_path / "bed.npz")
    seg = stage("03_segment")
    seg.main(seg.build_parser().parse_args(["--data", str(h5), "--out", str(tmp_path / "seg.npz"),
                                            "--source", "env", "--figure", ""]))
    return dict(h5=h5, bed=tmp_path / "bed.npz", seg=tmp_path / "seg.npz", demos=demos, tmp=tmp_path)


def run(score, p, method="gib", rho=3, *extra):
    """04 on the pipeline with the PAPER's choices unless extra says otherwise: --scoring paper, one BED
    run (--bed-pool none) and, under --rho auto, the tolerance rule (04's defaults are the crowd's)."""
    out = p["tmp"] / f"mask_{method}.npz"
    paper = ["--scoring", "paper"] + ([] if "--bed-pool" in extra else ["--bed-pool", "none"])
    if rho == "auto" and "--rho-rule" not in extra:
        paper += ["--rho-rule", "tolerance"]
    args = ["--method", method, "--rho", str(rho), "--data", str(p["h5"]), "--bed", str(p["bed"]),
            "--segments", str(p["seg"]), "--out", str(out), "--figures", "", "--deminf-steps", "40", *paper, *extra]
    res = score.main(score.build_parser().parse_args(args))
    return res, dict(np.load(out))


@pytest.mark.parametrize("rho", ["3", "auto"])
def test_paper_flag_is_the_explicit_paper_flags_bit_for_bit(score, pipeline, rho):
    """04 --paper (issue #49) is --scoring paper --bed-pool none: the same mask, array for array, the same report."""
    out = {}
    for name, flags in (("paper", ["--paper"]), ("explicit", ["--scoring", "paper", "--bed-pool", "none"])):
        out[name] = pipeline["tmp"] / f"mask_{name}.npz"
        score.main(score.build_parser().parse_args(
            ["--rho", rho, "--data", str(pipeline["h5"]), "--bed", str(pipeline["bed"]), "--segments", str(pipeline["seg"]),
             "--out", str(out[name]), "--figures", "", *flags]))
    a, b = np.load(out["paper"]), np.load(out["explicit"])
    assert a.files == b.files and str(a["scoring"]).startswith("paper: phases 1, fit sample, aggregate mean")
    for key in a.files:
        assert a[key].dtype == b[key].dtype and a[key].tobytes() == b[key].tobytes(), key
    ra, rb = (json.loads((pipeline["tmp"] / f"detect_{n}.json").read_text()) for n in ("paper", "explicit"))
    assert {k: v for k, v in ra.items() if k != "mask"} == {k: v for k, v in rb.items() if k != "mask"}


# ---------------------------------------------------------------- Eq. 5 and 6
def test_gaussian_and_mahalanobis_match_numpy_and_scipy(score):
    rng = np.random.default_rng(0)
    X = rng.normal(size=(200, 5)) @ rng.normal(size=(5, 5))
    mu, Sigma, Sigma_inv, n_floored = score.gaussian_of_good_steps(X, cond_max=1e6)
    assert np.allclose(mu, X.mean(0))
    assert np.allclose(Sigma, np.cov(X.T, ddof=1))            # Eq. 5's unbiased estimator
    assert n_floored == 0 and np.allclose(Sigma_inv, np.linalg.inv(Sigma))
    Z = rng.normal(size=(7, 5)) * 3
    d = score.mahalanobis(Z, mu, Sigma_inv)
    ref = [scipy_mahalanobis(z, mu, np.linalg.inv(np.cov(X.T, ddof=1))) for z in Z]
    assert np.allclose(d, ref)


def test_singular_sigma_neither_crashes_nor_explodes(score):
    rng = np.random.default_rng(1)
    X = np.zeros((4, 10))                                      # 4 samples in 10 dims, one unit always 0
    X[:, :3] = rng.normal(size=(4, 3))
    mu, Sigma, Sigma_inv, n_floored = score.gaussian_of_good_steps(X, cond_max=1e6)
    assert n_floored >= 7 and np.all(np.isfinite(Sigma_inv))
    z = X[:1] + 1.0                                            # moves along never-varying units too
    d = score.mahalanobis(z, mu, Sigma_inv)
    lam_max = np.linalg.eigvalsh(Sigma).max()
    # bounded by the floor: |z - mu| / sqrt(lam_max / cond_max)
    assert np.isfinite(d).all() and d[0] <= np.linalg.norm(z - mu) / np.sqrt(lam_max / 1e6) + 1e-9
    assert score.mahalanobis(mu[None], mu, Sigma_inv)[0] == pytest.approx(0.0)


# ---------------------------------------------------------------- GiB end to end
def test_planted_outlier_segments_rank_first(score, pipeline):
    res, m = run(score, pipeline, "gib", rho=3)
    demos = pipeline["demos"]
    bad = [(i, j) for i, d in enumerate(demos) for j in range(3) if d["good"][j] == 0]
    assert len(bad) == 4
    s = m["scores"]
    order = np.argsort(-np.nan_to_num(s, nan=-np.inf).reshape(-1))[:4]
    assert sorted(divmod(int(o), 3) for o in order) == sorted(bad)
    assert res["metrics"]["auroc"] == 1.0
    # rho = 3 of 4 bad: the 3 removed are bad -> precision 1, recall 3/4
    assert res["metrics"]["precision_at_rho"] == 1.0 and res["metrics"]["recall_at_rho"] == 0.75


def test_scores_are_mean_d_and_step_weight_is_beta(score, pipeline):
    _, m = run(score, pipeline, "gib", 3, "--scoring", "paper")
    assert str(m["scoring"]) == "paper: phases 1, fit sample, aggregate mean"
    B = np.load(pipeline["seg"])["bounds"]
    ends = m["episode_ends"]
    starts = ends - B[:, -1, 1]
    for i in range(len(B)):
        for j in range(3):
            a, b = starts[i] + B[i, j, 0], starts[i] + B[i, j, 1]
            if b > a:
                assert m["scores"][i, j] == pytest.approx(m["d"][a:b].mean(), rel=1e-5)
                assert np.all(m["step_weight"][a:b] == m["beta"][i, j])
    assert np.all(np.isfinite(m["d"]))                         # every step has a subtask, hence a d


def test_gaussians_use_only_w1_demos(score, pipeline):
    # Eq. 4: X^j only from demos with w = 1. Marking every demo w = 1 changes mu^j,
    # so the scores of clean demos change too.
    _, m1 = run(score, pipeline, "gib", rho=0)
    synth_bed(pipeline["h5"], pipeline["bed"], w_binary=[1] * len(pipeline["demos"]))
    _, m2 = run(score, pipeline, "gib", rho=0)
    assert not np.allclose(m1["scores"][:8], m2["scores"][:8])


def test_absent_subtasks(score, pipeline):
    _, m = run(score, pipeline, "gib", rho=3)
    last = len(pipeline["demos"]) - 1                           # the incomplete lay demo: pick, place only
    assert np.isfinite(m["scores"][last, :2]).all() and np.isnan(m["scores"][last, 2])
    assert m["beta"][last, 2] == 1                              # nothing there; beta 1 keeps Eq. 2's sum
    N, k = m["beta"].shape
    assert m["beta"].sum() == N * k - 3                          # Eq. 2: sum beta = N*k - rho
    n_present = int(np.isfinite(m["scores"]).sum())
    assert n_present == N * k - 1
    with pytest.raises(UserError, match=f"--rho {n_present + 1} exceeds the {n_present} subtasks present"):
        run(score, pipeline, "gib", rho=n_present + 1)


def test_rho_zero_and_rho_all_present(score, pipeline):
    _, m0 = run(score, pipeline, "gib", rho=0)
    assert np.all(m0["beta"] == 1) and np.all(m0["step_weight"] == 1)
    n_present = int(np.isfinite(m0["scores"]).sum())
    _, mall = run(score, pipeline, "gib", rho=n_present)
    present = np.isfinite(mall["scores"])
    assert np.all(mall["beta"][present] == 0) and np.all(mall["step_weight"] == 0)
    with pytest.raises(UserError, match=r"--rho -1 must be in \[0, inf\)"):
        run(score, pipeline, "gib", rho=-1)


def test_segment_of_one_step(score, pipeline):
    seg = dict(np.load(pipeline["seg"]))
    b = seg["bounds"].copy()
    b[0, 0, 1] = 1                                              # demo_0: pick is one step, place starts at 1
    b[0, 1, 0] = 1
    save_npz(pipeline["seg"], **{**seg, "bounds": b})
    _, m = run(score, pipeline, "gib", rho=2)
    assert m["scores"][0, 0] == pytest.approx(m["d"][0])
    assert np.isfinite(m["scores"][0]).all()


# ---------------------------------------------------------------- every method, same contract
@pytest.mark.parametrize("method", ["all", "oracle", "oracle_subtask", "bed", "lof", "deminf", "gib"])
def test_every_method_mask_has_same_keys_and_shapes(score, pipeline, method):
    _, m = run(score, pipeline, method, rho=3)
    _, ref = run(score, pipeline, "all", rho=3) if method != "all" else (None, m)
    assert sorted(m) == MASK_KEYS
    for key in MASK_KEYS:
        assert m[key].shape == ref[key].shape, key
    N = len(pipeline["demos"])
    assert m["scores"].dtype == np.float32 and m["scores"].shape == (N, 3)
    assert m["beta"].dtype == np.int8 and m["step_weight"].dtype == np.float32 and m["d"].dtype == np.float32
    assert m["step_weight"].shape == m["d"].shape == (int(m["episode_ends"][-1]),)
    assert str(m["method"]) == method and int(m["rho"]) == 3
    assert str(m["scoring"]) == ("paper: phases 1, fit sample, aggregate mean" if method == "gib" else "")
    assert np.isnan(m["scores"][N - 1, 2])                       # absent subtask: NaN for every method
    assert np.isnan(m["d"]).all() == (method != "gib")
    assert (pipeline["tmp"] / f"detect_{method}.json").exists()
    lay = [i for i, d in enumerate(pipeline["demos"]) if d["operator"] == "lay"]
    if method == "all":
        assert np.all(m["beta"] == 1)
    if method in ("oracle", "bed"):                               # synthetic bed: w = 0 exactly for lay demos
        assert np.all(m["beta"][lay][np.isfinite(m["scores"][lay])] == 0) and np.all(m["beta"][:8] == 1)
    if method == "oracle_subtask":
        gt = np.stack([d["good"] for d in pipeline["demos"]])
        assert np.array_equal(m["beta"] == 0, gt == 0)
    if method == "lof":
        assert int((m["beta"] == 0).sum()) == 3


# ---------------------------------------------------------------- Eq. 2 and the baselines' removal rules
def test_top_rho_beta_hand_example(score):
    s = np.array([[0.1, 5.0, np.nan], [3.0, 0.2, 0.3]])
    present = np.isfinite(s)
    beta = score.top_rho_beta(s, present, 2)
    assert beta.tolist() == [[1, 0, 1], [0, 1, 1]]


def test_drop_whole_demos_about_rho():
    from gib.baselines import drop_whole_demos

    present = np.array([[1, 1, 1], [1, 0, 0], [1, 1, 1], [1, 1, 1]], bool)
    quality = np.array([0.5, 0.1, 0.2, 0.9])                     # drop order: demo 1 (1), demo 2 (3), demo 0 (3)
    b = drop_whole_demos(quality, present, 4)
    assert (b == 0).sum() == 4 and np.all(b[1, 0] == 0) and np.all(b[2] == 0)
    b = drop_whole_demos(quality, present, 5)              # 4 (1 short) beats 7 (2 over)
    assert (b == 0).sum() == 4
    b = drop_whole_demos(quality, present, 6)              # 7 (1 over) no further than 4 (2 short)
    assert (b == 0).sum() == 7


def test_ksg_matches_gaussian_mutual_information():
    from gib.baselines import ksg_pointwise_mi

    rng = np.random.default_rng(0)
    r = 0.8
    x = rng.normal(size=(3000, 1))
    y = r * x + np.sqrt(1 - r ** 2) * rng.normal(size=(3000, 1))
    assert ksg_pointwise_mi(x, y, n_neighbors=5).mean() == pytest.approx(-0.5 * np.log(1 - r ** 2), abs=0.05)
    assert abs(ksg_pointwise_mi(x, rng.normal(size=(3000, 1)), n_neighbors=5).mean()) < 0.05


# ---------------------------------------------------------------- bad input
def test_missing_or_mismatched_inputs(score, pipeline):
    out = pipeline["tmp"] / "mask_x.npz"
    base = ["--rho", "2", "--data", str(pipeline["h5"]), "--segments", str(pipeline["seg"]), "--out", str(out),
            "--figures", "", "--bed-pool", "none"]
    with pytest.raises(UserError, match="run 02_bed.py first"):
        score.main(score.build_parser().parse_args(base + ["--bed", str(pipeline["tmp"] / "none.npz")]))
    bed = dict(np.load(pipeline["bed"]))
    save_npz(pipeline["bed"], **{**bed, "demo_names": bed["demo_names"][::-1]})
    with pytest.raises(UserError, match="different demos"):
        score.main(score.build_parser().parse_args(base + ["--bed", str(pipeline["bed"])]))
    save_npz(pipeline["bed"], **{**bed, "z": bed["z"][:-1]})
    with pytest.raises(UserError, match="rerun 02_bed.py"):
        score.main(score.build_parser().parse_args(base + ["--bed", str(pipeline["bed"])]))
    assert not out.exists()


def test_no_good_demo_falls_back_without_crashing(score, pipeline):
    synth_bed(pipeline["h5"], pipeline["bed"], w_binary=[0] * len(pipeline["demos"]))   # BED rejected everything
    res, m = run(score, pipeline, "gib", rho=3)
    present = ~np.isnan(m["scores"])
    assert np.isfinite(m["scores"][present]).all() and (m["beta"] == 0).sum() == 3


def test_p90_variant_scores_the_90th_percentile(score, pipeline):
    _, m = run(score, pipeline, "gib", 3, "--aggregate", "p90")
    B = np.load(pipeline["seg"])["bounds"]
    a, b = B[1, 1]
    start = m["episode_ends"][0]
    assert m["scores"][1, 1] == pytest.approx(np.percentile(m["d"][start + a:start + b], 90), rel=1e-5)


def test_sum_variant_scores_the_sum_per_median_good_length(score, pipeline):
    _, m = run(score, pipeline, "gib", 3, "--aggregate", "sum")
    B = np.load(pipeline["seg"])["bounds"]
    ends = m["episode_ends"]
    starts = np.r_[0, ends[:-1]]
    w1 = np.load(pipeline["bed"])["w_binary"] == 1
    L = B[:, 1, 1] - B[:, 1, 0]
    ref = np.median(L[w1 & (L > 0)])                      # the median length of 'place' in the w = 1 demos
    for i in (1, 5):
        a, b = B[i, 1]
        assert m["scores"][i, 1] == pytest.approx(m["d"][starts[i] + a:starts[i] + b].sum() / ref, rel=1e-5)


def test_rho_auto_and_put_back_through_main(score, pipeline):
    """--rho auto stores the rule's rho (label_free_rho on the same inputs) in the mask and the detection
    JSON; --put-back KIND keeps exactly the bad subtasks of that kind in the ground-truth mask."""
    import json

    res, m = run(score, pipeline, "gib", "auto")
    x_rho = int(m["rho"])
    bed, seg = np.load(pipeline["bed"]), np.load(pipeline["seg"])
    ends = bed["episode_ends"]
    starts = np.r_[0, ends[:-1]]
    B = seg["bounds"]
    present = B[:, :, 1] > B[:, :, 0]
    expect, _ = lfr(score, bed["z"].astype(np.float64), B, bed["w_binary"], starts, present, 1e6)
    res_r, m_r = run(score, pipeline, "gib", "auto", "--scoring", "robust")
    expect_r, _ = lfr(score, bed["z"].astype(np.float64), B, bed["w_binary"], starts, present, 1e6,
                                       aggregate="p90", phases=4, fit="mcd", seed=0)
    assert int(m_r["rho"]) == expect_r and res_r["metrics"]["scoring"] == "robust: phases 4, fit mcd, aggregate p90"
    assert 0 < x_rho == expect and int((m["beta"] == 0).sum()) == expect
    _, lm = run(score, pipeline, "lof", "auto")        # LOF's rho came from GiB's scoring: the mask says which
    assert int(lm["rho"]) == expect and str(lm["scoring"]) == "paper: phases 1, fit sample, aggregate mean"
    assert json.loads((pipeline["tmp"] / "detect_gib.json").read_text())["rho"] == expect
    D = load_demos(pipeline["h5"])
    errs = [d["gt_errors"] for d in D["demos"]]
    good = np.array([d["gt_subtask_good"] for d in D["demos"]])
    kind = next(e for row in errs for e in row if e)
    _, pm = run(score, pipeline, "oracle_subtask", 0, "--put-back", kind)
    assert str(pm["method"]) == f"oracle_subtask+{kind}"
    put = np.array([[e == kind for e in row] for row in errs])
    np.testing.assert_array_equal(pm["beta"] == 0, (good == 0) & ~put)
    with pytest.raises(UserError, match="--put-back nope: no bad subtask of that kind"):
        run(score, pipeline, "oracle_subtask", 0, "--put-back", "nope")
    with pytest.raises(UserError, match="--put-back is for --method oracle_subtask"):
        run(score, pipeline, "gib", 3, "--put-back", kind)


def test_no_flags_is_the_crowd_default_and_summarize_needs_reports(score, pipeline, tmp_path):
    """04 with no flags builds the default GiB mask (what make reproduce builds for the crowd): robust
    scoring, the BED runs 02 writes by default pooled, rho by Otsu's rule; missing pool runs are named."""
    from gib.score_cli import resolve_presets

    args = score.build_parser().parse_args([])
    assert (args.method, args.rho, args.paper, args.bed_pool, args.rho_rule) == ("gib", "auto", False, ["auto"], None)
    assert resolve_presets(args) is False
    assert (args.scoring, args.bed_pool, args.rho_rule) == ("robust", ["auto"], "otsu") and scoring.POOL_SEEDS == (1, 2)
    args = score.build_parser().parse_args(["--data", str(pipeline["h5"]), "--bed", str(pipeline["bed"]),
                                            "--segments", str(pipeline["seg"]), "--out", str(tmp_path / "m.npz")])
    with pytest.raises(UserError, match="bed_s1.npz not found: run 02_bed.py"):
        score.main(args)
    with pytest.raises(UserError, match="no detect_<method>.json in"):
        score.main(score.build_parser().parse_args(["--summarize", str(tmp_path)]))


# ---------------------------------------------------------------- --scoring robust (not the paper)
def subtask_steps(pipeline, m, j):
    """The pipeline's latents z, w = 1 flags, bounds, and each demo's rows of subtask j (from mask m)."""
    z = np.load(pipeline["bed"])["z"].astype(np.float64)
    w1 = np.load(pipeline["bed"])["w_binary"] == 1
    B = np.load(pipeline["seg"])["bounds"]
    starts = np.r_[0, m["episode_ends"][:-1]]
    return z, w1, B, [starts[i] + np.arange(B[i, j, 0], B[i, j, 1]) for i in range(len(B))]


def test_phase_gaussians_match_numpy_and_scipy(score, pipeline):
    """--phases 2: each step's d is Eq. 6 to the Gaussian (np.cov) of the w = 1 steps of ITS phase."""
    _, m = run(score, pipeline, "gib", 3, "--scoring", "paper", "--phases", "2")
    z, w1, B, rows = subtask_steps(pipeline, m, j=1)
    half = [(r[:(len(r) + 1) // 2], r[(len(r) + 1) // 2:]) for r in rows]   # phase 0: steps t < T/2
    for b in (0, 1):
        X = z[np.concatenate([h[b] for h, w in zip(half, w1) if w])]
        VI = np.linalg.inv(np.cov(X.T))
        for i in (0, len(B) - 2):                                 # a w = 1 and a w = 0 demo
            t = half[i][b][1]
            assert m["d"][t] == pytest.approx(scipy_mahalanobis(z[t], X.mean(0), VI), rel=1e-4)


def test_mcd_fit_matches_sklearn(score, pipeline):
    """--fit mcd: mu and Sigma are scikit-learn's MinCovDet (random_state = --seed) of the w = 1 steps."""
    from sklearn.covariance import MinCovDet

    _, m = run(score, pipeline, "gib", 3, "--scoring", "paper", "--fit", "mcd")
    z, w1, B, rows = subtask_steps(pipeline, m, j=0)
    X = z[np.concatenate([r for r, w in zip(rows, w1) if w])]
    assert len(X) > 2 * z.shape[1]                                # enough steps: MCD, no fallback
    mcd = MinCovDet(random_state=0).fit(X)
    t = rows[-2][3]
    expect = scipy_mahalanobis(z[t], mcd.location_, np.linalg.inv(mcd.covariance_))
    assert m["d"][t] == pytest.approx(expect, rel=1e-3)
    sample = scipy_mahalanobis(z[t], X.mean(0), np.linalg.inv(np.cov(X.T)))
    assert abs(expect - sample) > 1e-3 * sample                    # the robust fit is not the sample fit


def test_phases_must_be_positive(score, pipeline):
    with pytest.raises(UserError, match=r"--phases 0 must be in \[1, 64\]"):
        run(score, pipeline, "gib", 3, "--phases", "0")


def test_latent_pca_whitens_each_step_by_its_phase_so_its_norm_is_d(score, pipeline, monkeypatch):
    """figures/latent_pca.png's coordinates: |u| of a step equals its Eq. 6 d under --scoring robust
    (each step whitened by its phase's MinCovDet Gaussian); 04 writes the three gib figures."""
    import gib.figures
    from gib.figures import whiten_by_phase

    seen = {}
    real = gib.figures.plot_latent_pca

    def spy(*a, **kw):
        seen.update(kw)
        return real(*a, **kw)

    monkeypatch.setattr(gib.figures, "plot_latent_pca", spy)   # restored even if an assert fails
    figs = pipeline["tmp"] / "figs"
    out = pipeline["tmp"] / "mask_gib.npz"
    score.main(score.build_parser().parse_args(
        ["--method", "gib", "--rho", "3", "--data", str(pipeline["h5"]), "--bed", str(pipeline["bed"]),
         "--segments", str(pipeline["seg"]), "--out", str(out), "--figures", str(figs), "--scoring", "robust",
         "--bed-pool", "none"]))
    assert (figs / "scores_ranked.png").stat().st_size > 0 and (figs / "latent_pca.png").stat().st_size > 0
    # the file names do not depend on which demos a run picks
    assert sorted(f.name for f in figs.glob("mahalanobis_*.png")) == ["mahalanobis_contrast.png", "mahalanobis_expert.png"]
    m = np.load(out)
    z = np.load(pipeline["bed"])["z"].astype(np.float64)
    w_binary = np.load(pipeline["bed"])["w_binary"]
    B = np.load(pipeline["seg"])["bounds"]
    starts = np.r_[0, m["episode_ends"][:-1]]
    _, _, gaussians = score.gib_scores(z, B, w_binary, starts, 1e6, "p90", 4, "mcd", 0)
    step_phase = np.zeros(len(z), int)
    for i in range(len(B)):
        for j in range(3):
            step_phase[starts[i] + B[i, j, 0]:starts[i] + B[i, j, 1]] = scoring.phase_index(B[i, j, 1] - B[i, j, 0], 4)
    np.testing.assert_array_equal(seen["step_phase"], step_phase)   # what 04 hands the figure
    rows = np.concatenate([starts[i] + np.arange(B[i, 1, 0], B[i, 1, 1]) for i in range(len(B))])
    U = whiten_by_phase(z, rows, gaussians[1], step_phase, 1e6)
    np.testing.assert_allclose(np.linalg.norm(U, axis=1), m["d"][rows], rtol=1e-4)


def test_makefile_passes_no_method_flags_for_the_crowd_and_the_papers_for_expert_rich():
    """make's 02 and 04 calls: for the crowd (the default CONFIG) no method flags, so they build what the
    stages' own defaults build (robust scoring, BED seeds 1 and 2 pooled with 0, m 0.3, Otsu's rule); for
    CONFIG=expert-rich the paper's scoring, one BED run, m 0.5 and the tolerance rule (a dry run)."""
    import os
    import shutil
    import subprocess

    from conftest import ROOT

    if shutil.which("make") is None:
        pytest.skip("make is not installed")
    env = {k: v for k, v in os.environ.items() if k not in ("CONFIG", "MAKEFLAGS", "MFLAGS", "MAKELEVEL")}
    for config, prefix in ((None, ""), ("crowd", ""), ("expert-rich", "expert-rich/")):
        out = subprocess.run(["make", "-n", "-B", "-C", str(ROOT), f"{prefix}data/mask_gib.npz"]
                             + ([f"CONFIG={config}"] if config else []), capture_output=True, text=True, env=env)
        assert out.returncode == 0, out.stderr
        lines = out.stdout.replace("\\\n", " ").splitlines()
        score_line = [x for x in lines if "04_score.py --method gib" in x]
        bed_line = [x for x in lines if "02_bed.py" in x]
        assert len(score_line) == 1 and len(bed_line) == 1, out.stdout
        s_args, b_args = score_line[0].split(), bed_line[0].split()
        if prefix:
            assert s_args[s_args.index("--scoring") + 1] == "paper" and s_args[s_args.index("--bed-pool") + 1] == "none"
            assert s_args[s_args.index("--rho-rule") + 1] == "tolerance"
            assert b_args[b_args.index("--m") + 1] == "0.5" and b_args[-1] == "--pool-seeds"
        else:
            for flag in ("--scoring", "--bed-pool", "--rho-rule", "--rho", "--phases", "--fit", "--aggregate"):
                assert flag not in s_args, score_line[0]
            assert "--m" not in b_args and "--pool-seeds" not in b_args, bed_line[0]


# ---------------------------------------------------------------- --bed-pool (not the paper)
def test_bed_pool_through_main(score, pipeline):
    """--bed-pool: GiB's mask and --rho auto come from pooled_scores over --bed and the pool (each run with
    its own w); LOF at --rho auto shares that rho; a fixed --rho ranks by the pooled scores; a pooled run that
    is --bed itself, given twice, the same run under another name, absent, the output, or of other demos is
    refused."""
    import json

    D = load_demos(pipeline["h5"])
    wb1 = np.array([1 if dm["operator"] == "expert" else 0 for dm in D["demos"]], np.int8)
    wb1[np.flatnonzero(wb1)[0]] = 0                   # the pooled run keeps one expert demo fewer
    z1 = synth_bed(pipeline["h5"], pipeline["tmp"] / "bed_s1.npz", seed=1, w_binary=wb1)
    pool = ["--bed-pool", str(pipeline["tmp"] / "bed_s1.npz")]
    res, m = run(score, pipeline, "gib", "auto", *pool)
    bed, seg = np.load(pipeline["bed"]), np.load(pipeline["seg"])
    starts = np.r_[0, bed["episode_ends"][:-1]]
    B = seg["bounds"]
    present = B[:, :, 1] > B[:, :, 0]
    runs = [("a", bed["z"].astype(np.float64), bed["w_binary"].astype(int), None),
            ("b", z1.astype(np.float64), wb1.astype(int), None)]
    expect, rho, _ = pool_scores(score, runs, B, starts, present, 1e6)
    assert int(m["rho"]) == rho and int((m["beta"] == 0).sum()) == rho
    np.testing.assert_allclose(m["scores"][present], expect[present], rtol=1e-5)
    wrong, _, _ = pool_scores(score, [runs[0], ("b", runs[1][1], runs[0][2], None)], B, starts, present, 1e6)
    assert not np.allclose(wrong[present], expect[present])   # the pool's own w matters
    assert "pooled over 2 BED runs" in str(m["scoring"]) and "pooled over 2" in res["metrics"]["scoring"]
    detect = json.loads((pipeline["tmp"] / "detect_gib.json").read_text())
    assert detect["bed_pool"] == [str(pipeline["tmp"] / "bed_s1.npz")]
    _, single = run(score, pipeline, "gib", "auto")
    assert not np.allclose(single["scores"][present], m["scores"][present])
    _, lm = run(score, pipeline, "lof", "auto", *pool)
    assert int(lm["rho"]) == rho
    seen, real = [], scoring.otsu_counts
    scoring.otsu_counts = lambda S, p: seen.append(S) or real(S, p)
    try:
        res_o, om = run(score, pipeline, "gib", "auto", "--rho-rule", "otsu", *pool)   # otsu on the POOLED scores
    finally:
        scoring.otsu_counts = real
    np.testing.assert_allclose(seen[0][present], expect[present], rtol=1e-6)
    assert int(om["rho"]) == scoring.otsu_rho(np.where(present, expect, 1.0), present)
    np.testing.assert_allclose(om["scores"][present], expect[present], rtol=1e-5)
    assert res_o["metrics"]["scoring"].endswith("pooled over 2 BED runs, rho rule otsu")
    _, fixed = run(score, pipeline, "gib", 2, *pool)
    np.testing.assert_array_equal(fixed["beta"], score.top_rho_beta(np.where(present, expect, -np.inf), present, 2))
    s1 = str(pipeline["tmp"] / "bed_s1.npz")
    with pytest.raises(UserError, match="given twice"):
        run(score, pipeline, "gib", "auto", "--bed-pool", str(pipeline["bed"]))
    with pytest.raises(UserError, match="given twice"):
        run(score, pipeline, "gib", "auto", "--bed-pool", s1, s1)
    same = dict(np.load(pipeline["bed"]))
    same["run_id"] = np.array("run-a")
    save_npz(pipeline["tmp"] / "bed_a.npz", **same)
    save_npz(pipeline["tmp"] / "bed_a_copy.npz", **same)
    with pytest.raises(UserError, match="is the same BED run as"):
        out = pipeline["tmp"] / "mask_x.npz"
        score.main(score.build_parser().parse_args([
            "--method", "gib", "--rho", "auto", "--data", str(pipeline["h5"]), "--bed", str(pipeline["tmp"] / "bed_a.npz"),
            "--bed-pool", str(pipeline["tmp"] / "bed_a_copy.npz"), "--segments", str(pipeline["seg"]),
            "--out", str(out), "--figures", ""]))
    with pytest.raises(UserError, match="not found: run 02_bed.py"):
        run(score, pipeline, "gib", "auto", "--bed-pool", str(pipeline["tmp"] / "nope.npz"))
    with pytest.raises(UserError, match="bed-pool"):
        run(score, pipeline, "gib", "auto", "--bed-pool", str(pipeline["tmp"] / "mask_gib.npz"))
    other = dict(np.load(pipeline["tmp"] / "bed_s1.npz"))
    other["demo_names"] = other["demo_names"][::-1]
    save_npz(pipeline["tmp"] / "bed_other.npz", **other)
    with pytest.raises(UserError, match="bed_other.npz"):
        run(score, pipeline, "gib", "auto", "--bed-pool", str(pipeline["tmp"] / "bed_other.npz"))


def test_rho_rule_otsu_through_main(score, pipeline, monkeypatch):
    """--rho auto --rho-rule otsu: rho is otsu_rho of GiB's scores (main calls it with them), the
    same for LOF, the mask says which rule set it; with a fixed --rho the rule is refused."""
    _, m = run(score, pipeline, "gib", "auto", "--rho-rule", "otsu")
    seg = np.load(pipeline["seg"])
    B = seg["bounds"]
    present = B[:, :, 1] > B[:, :, 0]
    expect = scoring.otsu_rho(np.where(present, m["scores"], 1.0), present)
    assert int(m["rho"]) == expect and int((m["beta"] == 0).sum()) == expect and "rho rule otsu" in str(m["scoring"])
    seen = []
    real = scoring.otsu_counts
    monkeypatch.setattr(scoring, "otsu_counts", lambda S, p: seen.append((S, p)) or [c + (j == 0) for j, c in enumerate(real(S, p))])
    _, m1 = run(score, pipeline, "gib", "auto", "--rho-rule", "otsu")   # the rule, not the tolerance, sets rho
    assert int(m1["rho"]) == expect + 1 and len(seen) == 1
    np.testing.assert_allclose(seen[0][0][present], m["scores"][present], rtol=1e-6)
    monkeypatch.setattr(scoring, "otsu_counts", real)
    _, tol = run(score, pipeline, "gib", "auto")
    np.testing.assert_allclose(tol["scores"][present], m["scores"][present])   # the rule changes rho, not the scores
    assert "rho rule" not in str(tol["scoring"])
    _, lm = run(score, pipeline, "lof", "auto", "--rho-rule", "otsu")
    assert int(lm["rho"]) == expect and "rho rule otsu" in str(lm["scoring"])
    with pytest.raises(UserError, match="--rho-rule otsu sets rho under --rho auto"):
        run(score, pipeline, "gib", 3, "--rho-rule", "otsu")


def test_pool_runs_of_other_settings_are_refused(tmp_path):
    """--bed-pool pools runs that differ in their seed only: a stale bed_s1 of another --m is refused."""
    import torch

    from gib.score_cli import check_same_settings

    base = dict(m=0.3, epochs=600, seed=0, out="data/bed.npz", data="d.hdf5", figures="figures", threads=1)
    torch.save({"args": base}, tmp_path / "bed.pt")
    torch.save({"args": {**base, "seed": 1, "out": "data/bed_s1.npz", "pool_seeds": []}}, tmp_path / "bed_s1.pt")
    torch.save({"args": {**base, "seed": 2, "m": 0.5}}, tmp_path / "bed_s2.pt")
    check_same_settings(tmp_path / "bed.npz", tmp_path / "bed_s1.npz")         # only the seed and paths differ
    with pytest.raises(UserError, match="bed_s2.npz was trained with other settings .*m 0.5 vs 0.3"):
        check_same_settings(tmp_path / "bed.npz", tmp_path / "bed_s2.npz")
    check_same_settings(tmp_path / "bed.npz", tmp_path / "none.npz")           # no checkpoint: nothing to compare


def test_no_flags_builds_the_mask_of_makes_explicit_crowd_flags(score, pipeline, tmp_path, monkeypatch):
    """`python 04_score.py` in a folder with data/ from 01-03 and 02's three BED runs builds the same mask
    as the crowd's choices spelt out (robust scoring, the two pool runs, rho by Otsu's rule)."""
    import shutil

    work = tmp_path / "work"
    (work / "data").mkdir(parents=True)
    shutil.copy(pipeline["h5"], work / "data" / "demos.hdf5")
    shutil.copy(pipeline["seg"], work / "data" / "segments.npz")
    for s, name in ((0, "bed.npz"), (1, "bed_s1.npz"), (2, "bed_s2.npz")):
        synth_bed(work / "data" / "demos.hdf5", work / "data" / name, seed=s)
    monkeypatch.chdir(work)
    score.main(score.build_parser().parse_args(["--figures", ""]))
    score.main(score.build_parser().parse_args([
        "--scoring", "robust", "--bed-pool", "data/bed_s1.npz", "data/bed_s2.npz", "--rho", "auto", "--rho-rule", "otsu",
        "--figures", "", "--out", "data/mask_explicit.npz"]))
    a, b = np.load("data/mask_gib.npz"), np.load("data/mask_explicit.npz")
    for k in ("beta", "step_weight", "rho", "scoring"):
        np.testing.assert_array_equal(a[k], b[k])
    np.testing.assert_array_equal(a["scores"], b["scores"])
    assert "pooled over 3 BED runs, rho rule otsu" in str(a["scoring"]) and int(a["rho"]) > 0



def test_malformed_fields_of_segments_and_bed_are_one_line_errors(score, pipeline):
    """k = "three" in segments.npz or a 1-D z in bed.npz: a one-line error naming the file and field, no mask."""
    seg, bed = dict(np.load(pipeline["seg"])), dict(np.load(pipeline["bed"]))
    save_npz(pipeline["seg"], **{**seg, "k": np.array("three")})
    with pytest.raises(UserError, match="seg.npz: k is 'three', expected an integer"):
        run(score, pipeline, "all", 0)
    save_npz(pipeline["seg"], **seg)
    save_npz(pipeline["bed"], **{**bed, "z": bed["z"][:, 0]})
    with pytest.raises(UserError, match=r"bed.npz: z is an array of shape \(\d+,\) and type float32, expected floats of shape \(steps, latent >= 1\)"):
        run(score, pipeline, "all", 0)
    assert not (pipeline["tmp"] / "mask_all.npz").exists()


def test_recoveries_in_the_detect_json_and_keep_recoveries_adds_exactly_their_tails(score, pipeline):
    """04 gib writes where each removed subtask's d(t) comes back (gib.recovery) into its detect JSON;
    --keep-recoveries (off by default) gives exactly those tails weight 1, the rest of the mask unchanged."""
    import json

    from gib.io import demo_starts, save_npz

    # plant a recovery: lay demo 8's pick (its bad subtask) is far off for its first half, then follows an
    # expert's pick latents (nominal) for its second half
    seg, b = np.load(pipeline["seg"]), dict(np.load(pipeline["bed"]))
    st = demo_starts(b["episode_ends"])
    (a0, a1), (e0, e1) = seg["bounds"][8, 0], seg["bounds"][0, 0]
    mid = (a0 + a1) // 2
    b["z"][st[8] + a0: st[8] + mid] += 3.0
    src = np.linspace(st[0] + e0 + (e1 - e0) // 2, st[0] + e1 - 1, a1 - mid).round().astype(int)
    b["z"][st[8] + mid: st[8] + a1] = b["z"][src]
    save_npz(pipeline["bed"], **b)
    res, m = run(score, pipeline, "gib", 3)
    det = json.loads((pipeline["tmp"] / "detect_gib.json").read_text())
    planted = [r for r in det["recoveries"] if r["demo"] == "demo_8" and r["subtask"] == "pick"]
    assert len(planted) == 1 and abs(planted[0]["back"] - mid) <= 3, det["recoveries"]
    run(score, pipeline, "gib", 3, "--keep-recoveries", "--out", str(pipeline["tmp"] / "mask_gib+recoveries.npz"))
    m2 = dict(np.load(pipeline["tmp"] / "mask_gib+recoveries.npz"))
    assert str(m2["method"]) == "gib+recoveries" and np.array_equal(m2["beta"], m["beta"])
    starts = demo_starts(m["episode_ends"])
    names = [str(n) for n in m["demo_names"]]
    expect = m["step_weight"].copy()
    for r in det["recoveries"]:
        i = names.index(r["demo"])
        assert m["beta"][i, ["pick", "place", "close"].index(r["subtask"])] == 0 and r["tail"][0] == r["back"]
        expect[starts[i] + r["tail"][0]: starts[i] + r["tail"][1]] = 1
    assert np.array_equal(m2["step_weight"], expect)


def test_s2i_mask_on_the_synthetic_detours(score, pipeline):
    """04 --method s2i writes the same artifacts as every method; on the synthetic data, whose bad subtasks
    are detours like S2I's own bad views, it ranks them above the good ones."""
    import json

    res, m = run(score, pipeline, "s2i", 4, "--s2i-steps", "150")
    assert str(m["method"]) == "s2i" and int((m["beta"] == 0).sum()) == 4
    det = json.loads((pipeline["tmp"] / "detect_s2i.json").read_text())
    assert det["auroc"] > 0.9, det["auroc"]
