"""Stages 05 and 06: Eq. (2) sample weighting, checkpoint, batched rollouts, summary table, rho sweep."""
import json
import os
from pathlib import Path

import numpy as np
import pytest
import torch

from gib.io import UserError, load_demos, save_npz


pytestmark = pytest.mark.usefixtures("torch_one_thread")


def segment_rows(demo):
    """Subtask index of each step from the term signals: a subtask ends at its first signal."""
    T = len(demo["actions"])
    seg = np.zeros(T, int)
    for j, s in enumerate(["pick", "place"]):
        sig = demo["signals"][s]
        seg[(np.argmax(sig > 0) if sig.any() else T) + 1:] = j + 1
    return seg


def write_mask(h5, path, beta_fn, method="test", scoring=""):
    """A mask in the 04_score.py contract, beta from beta_fn(demo) -> (k,)."""
    D = load_demos(h5)
    N = len(D["demos"])
    beta = np.array([beta_fn(d) for d in D["demos"]], np.int8)
    sw = np.concatenate([b[segment_rows(d)].astype(np.float32) for b, d in zip(beta, D["demos"])])
    ends = np.cumsum([len(d["actions"]) for d in D["demos"]])
    save_npz(path, demo_names=np.array(D["demo_names"]), scores=np.zeros(beta.shape), beta=beta, step_weight=sw,
             episode_ends=ends, d=np.zeros(len(sw)), rho=np.int64((beta == 0).sum()), method=np.array(method),
             scoring=np.array(scoring))
    return sw


def train_args(stage, data, mask, out, steps=3, seed=0, extra=()):
    return stage("05_train_policy").build_parser().parse_args(
        ["--data", str(data), "--mask", str(mask), "--out", str(out), "--steps", str(steps), "--seed", str(seed),
         "--width", "32", "--depth", "1", "--down-dims", "16", "32", "--batch-size", "32", "--device", "cpu",
         "--warmup", "2", *extra])


# ----------------------------------------------------------------------------
# 05
# ----------------------------------------------------------------------------
def test_window_indices_by_hand(stage):
    wi = stage("05_train_policy").window_indices
    state, obs, act = wi(np.array([3, 5]), To=2, Tp=4)
    np.testing.assert_array_equal(state, [0, 1, 2, 3, 4])
    np.testing.assert_array_equal(obs, [[0, 0], [0, 1], [1, 2], [3, 3], [3, 4]])
    np.testing.assert_array_equal(act, [[0, 0, 1, 2], [0, 1, 2, 2], [1, 2, 2, 2], [3, 3, 4, 4], [3, 4, 4, 4]])


def test_beta_zero_samples_never_drawn_and_normaliser_fit_on_kept_data(stage, synth_h5, tmp_path):
    from gib.diffusion import load_policy

    mod = stage("05_train_policy")
    # oracle-like mask: the planted bad subtasks get beta = 0
    sw = write_mask(synth_h5, tmp_path / "m.npz", lambda d: np.where(d["gt_subtask_good"] == 0, 0, 1),
                    scoring="robust: phases 4, fit mcd, aggregate p90")
    mod.main(train_args(stage, synth_h5, tmp_path / "m.npz", tmp_path / "p.pt"))
    pol, meta = load_policy(tmp_path / "p.pt")
    assert meta["n_samples_kept"] == int((sw > 0).sum()) < meta["n_samples_total"] == len(sw)
    # clean synthetic demos never rotate (action dims 3..5 are 0); the planted bad subtasks do.
    # With them masked, those dims are constant in the kept data -> scale 1 (no spread to normalise).
    np.testing.assert_allclose(pol.act_norm.scale[3:6].numpy(), 1.0)
    write_mask(synth_h5, tmp_path / "all.npz", lambda d: np.ones(3))
    mod.main(train_args(stage, synth_h5, tmp_path / "all.npz", tmp_path / "pa.pt"))
    pol_all, meta_all = load_policy(tmp_path / "pa.pt")
    assert meta_all["n_samples_kept"] == meta_all["n_samples_total"]
    # the detours of the bad subtasks move the hand up to +0.25 m in y: the observation range shows
    # them only when they are kept (eef y is observation dim 1)
    hi_masked = pol.obs_norm.unnormalize(torch.ones(pol.cfg.obs_dim))[1].item()
    hi_all = pol_all.obs_norm.unnormalize(torch.ones(pol.cfg.obs_dim))[1].item()
    assert hi_masked < 0.2 < 0.25 < hi_all, (hi_masked, hi_all)
    assert meta["mask_method"] == "test" and meta["seed"] == 0 and meta["step_limit"] > 0
    assert meta["mask_scoring"] == "robust: phases 4, fit mcd, aggregate p90" and meta_all["mask_scoring"] == ""


def test_training_is_deterministic_for_a_seed(stage, synth_h5, tmp_path):
    mod = stage("05_train_policy")
    write_mask(synth_h5, tmp_path / "m.npz", lambda d: np.ones(3))
    outs = []
    for name, seed in (("a", 1), ("b", 1), ("c", 2)):
        mod.main(train_args(stage, synth_h5, tmp_path / "m.npz", tmp_path / f"{name}.pt", seed=seed))
        outs.append(torch.load(tmp_path / f"{name}.pt", weights_only=True)["ema_state_dict"])
    for k in outs[0]:
        torch.testing.assert_close(outs[0][k], outs[1][k])
    assert any(not torch.equal(outs[0][k], outs[2][k]) for k in outs[0])


def test_learning_rate_warms_up_then_decays_to_zero_by_a_cosine(stage, synth_h5, tmp_path, monkeypatch):
    """Diffusion Policy's schedule, recorded through the optimiser: linear warm-up, cosine to 0."""
    mod = stage("05_train_policy")
    write_mask(synth_h5, tmp_path / "m.npz", lambda d: np.ones(3))
    lrs = []
    real_step = torch.optim.AdamW.step

    def spy(self, *a, **k):
        lrs.append(self.param_groups[0]["lr"])
        return real_step(self, *a, **k)

    monkeypatch.setattr(torch.optim.AdamW, "step", spy)
    mod.main(train_args(stage, synth_h5, tmp_path / "m.npz", tmp_path / "p.pt", steps=40, extra=["--warmup", "4", "--lr", "0.01"]))
    n = np.arange(40)
    hand = 0.01 * np.minimum(1.0, (n + 1) / 5) * 0.5 * (1 + np.cos(np.pi * n / 40))
    np.testing.assert_allclose(lrs, hand, rtol=1e-9)


@pytest.mark.parametrize("denoiser", ["mlp", "unet"])
def test_both_denoisers_train_and_reload(stage, synth_h5, tmp_path, denoiser):
    from gib.diffusion import ConditionalUnet1D, MLPDenoiser, load_policy

    mod = stage("05_train_policy")
    write_mask(synth_h5, tmp_path / "m.npz", lambda d: np.ones(3))
    mod.main(train_args(stage, synth_h5, tmp_path / "m.npz", tmp_path / "p.pt", extra=["--denoiser", denoiser]))
    pol, meta = load_policy(tmp_path / "p.pt")
    assert pol.cfg.denoiser == denoiser
    assert isinstance(pol.net, {"mlp": MLPDenoiser, "unet": ConditionalUnet1D}[denoiser])


def test_kernel_size_loss_weight_and_prediction_reach_the_unet_and_its_checkpoint(stage, synth_h5, tmp_path):
    from gib.diffusion import load_policy

    write_mask(synth_h5, tmp_path / "m.npz", lambda d: np.ones(3))
    stage("05_train_policy").main(train_args(stage, synth_h5, tmp_path / "m.npz", tmp_path / "p.pt",
                                             extra=["--kernel-size", "3", "--loss-weight", "min-snr",
                                                    "--prediction", "v"]))
    pol, _ = load_policy(tmp_path / "p.pt")
    assert pol.cfg.loss_weight == "min-snr" and pol.cfg.prediction == "v"
    assert stage("06_eval").denoiser_label(pol.cfg) == "unet 16-32 k3 v-pred min-snr"
    convs = [m for m in pol.net.modules() if isinstance(m, torch.nn.Conv1d) and m.kernel_size[0] > 1]
    assert pol.cfg.kernel_size == 3 and convs and all(m.kernel_size == (3,) for m in convs)


@pytest.mark.parametrize("flags, msg", [
    (["--batch-size", "0"], "--batch-size 0 must be in .1, "),
    (["--lr", "-1"], "--lr -1.0 must be a positive number"),
    (["--down-dims", "0"], "--down-dims .0. must be 1 to 8 channel widths"),
    (["--denoiser", "unet", "--down-dims", "3"], "GroupNorm needs every width divisible by 8"),
    (["--width", "0"], "--width 0 must be in .1, "),
    (["--kernel-size", "4"], "--kernel-size 4 must be odd"),
    (["--device", "tpu"], "--device 'tpu': use auto, cpu or cuda"),
])
def test_flag_ranges_are_one_line_errors(stage, synth_h5, tmp_path, flags, msg):
    mod = stage("05_train_policy")
    write_mask(synth_h5, tmp_path / "m.npz", lambda d: np.ones(3))
    args = train_args(stage, synth_h5, tmp_path / "m.npz", tmp_path / "p.pt")
    args = mod.build_parser().parse_args([*sum(([f"--{k.replace('_', '-')}", *map(str, v if isinstance(v, list) else [v])]
                                               for k, v in vars(args).items() if v not in ([], None)), []), *flags])
    with pytest.raises(UserError, match=msg):
        mod.main(args)
    assert not (tmp_path / "p.pt").exists()


def test_cuda_without_cuda_is_a_one_line_error():
    from gib.diffusion import resolve_device

    if torch.cuda.is_available():
        pytest.skip("this machine has CUDA")
    with pytest.raises(UserError, match="no CUDA device"):
        resolve_device("cuda")


def test_bad_inputs_are_one_line_user_errors(stage, synth_h5, tmp_path):
    mod = stage("05_train_policy")
    with pytest.raises(UserError, match="not found: run 04_score.py"):
        mod.main(train_args(stage, synth_h5, tmp_path / "missing.npz", tmp_path / "p.pt"))
    write_mask(synth_h5, tmp_path / "zero.npz", lambda d: np.zeros(3))
    with pytest.raises(UserError, match="keeps no step"):
        mod.main(train_args(stage, synth_h5, tmp_path / "zero.npz", tmp_path / "p.pt"))
    # a mask of another dataset
    from synthetic import write_synthetic_demos

    other = tmp_path / "other.hdf5"
    write_synthetic_demos(other, n_good=5)
    write_mask(other, tmp_path / "other.npz", lambda d: np.ones(3))
    with pytest.raises(UserError, match="different demos"):
        mod.main(train_args(stage, synth_h5, tmp_path / "other.npz", tmp_path / "p.pt"))
    assert not (tmp_path / "p.pt").exists()


# ----------------------------------------------------------------------------
# 06
# ----------------------------------------------------------------------------
def test_ordered_progress_counts_a_subtask_only_after_the_previous(stage):
    P = stage("06_eval").OrderedProgress(["pick", "place", "close"])
    P.update({"pick": 0, "place": 1, "close": 1})  # place/close before pick: nothing
    assert P.done() == [False, False, False]
    P.update({"pick": 1, "place": 0, "close": 0})
    assert P.done() == [True, False, False]
    P.update({"pick": 0, "place": 0, "close": 1})  # close before place: not counted
    assert P.done() == [True, False, False]
    P.update({"pick": 0, "place": 1, "close": 0})
    P.update({"pick": 0, "place": 0, "close": 1})
    assert P.done() == [True, True, True]


def test_eval_seeds_skip_collection_seeds(stage):
    es = stage("06_eval").eval_seeds
    assert es(3, set()) == [10000, 10001, 10002]
    assert es(3, {10001, 5}) == [10000, 10002, 10003]


def test_train_then_evaluate_round_trip(stage, tmp_path):
    """Tiny real data from 01, a few gradient steps, 2 batched episodes in the MuJoCo task."""
    collect = stage("01_collect")
    h5 = tmp_path / "demos.hdf5"
    collect.main(collect.build_parser().parse_args(
        ["--config", "expert-rich", "--n-expert", "3", "--n-lay", "1", "--seed", "0", "--out", str(h5), "--figures", ""]))
    write_mask(h5, tmp_path / "mask_gib.npz", lambda d: np.where(d["gt_subtask_good"] == 0, 0, 1), method="gib")
    stage("05_train_policy").main(train_args(stage, h5, tmp_path / "mask_gib.npz", tmp_path / "p.pt", steps=5, seed=3))
    ev = stage("06_eval")
    out = tmp_path / "eval_gib_s3.json"
    gif = tmp_path / "roll.gif"
    ev.main(ev.build_parser().parse_args(["--policy", str(tmp_path / "p.pt"), "--episodes", "2", "--out", str(out),
                                          "--max-steps", "24", "--video", str(gif), "--ddim-steps", "2"]))
    r = json.loads(out.read_text())
    for k in ("subtask_success", "full_task_success", "episodes", "seed", "mask_method"):
        assert k in r
    assert r["episodes"] == 2 and r["seed"] == 3 and r["mask_method"] == "gib"
    assert len(r["subtask_success"]) == 3 and all(v in (0.0, 0.5, 1.0) for v in r["subtask_success"])
    assert r["full_task_success"] in (0.0, 0.5, 1.0) and r["max_steps"] == 24
    assert 1 <= r["mean_episode_steps"] <= 24
    # the rollouts use seeds outside the collection's
    import h5py

    with h5py.File(h5) as f:
        used = {int(g.attrs["seed"]) for g in f["data"].values()}
    assert r["eval_seeds"][0] not in used and r["eval_seeds"][0] >= 10_000
    assert gif.read_bytes()[:6] in (b"GIF87a", b"GIF89a")

    # a checkpoint's mask_method is data, never a path (issue #50): 06's default --out follows the policy's file name
    import torch

    ck = torch.load(tmp_path / "p.pt", weights_only=True)
    ck["meta"]["mask_method"] = "/../../../ESCAPED"
    (tmp_path / "w" / "runs").mkdir(parents=True)
    torch.save(ck, tmp_path / "w" / "runs" / "policy_x_s3.pt")
    cwd = os.getcwd()
    try:
        os.chdir(tmp_path / "w")
        ev.main(ev.build_parser().parse_args(["--policy", "runs/policy_x_s3.pt", "--episodes", "1", "--max-steps", "4",
                                              "--ddim-steps", "2"]))
    finally:
        os.chdir(cwd)
    assert json.loads((tmp_path / "w/results/eval_x_s3_episodes1_max-steps4_ddim-steps2.json").read_text())["episodes"] == 1
    assert not [f for f in tmp_path.parent.rglob("*ESCAPED*")] and not Path("/ESCAPED_s3.json").exists()


def test_episode_outcome_does_not_depend_on_the_number_of_episodes(stage, tmp_path):
    """Episode i starts from the same state, draws the same sampler noise and so ends in the same state,
    whether 5 or 60 episodes run (60 spans two evaluation blocks)."""
    from gib.diffusion import load_policy

    collect = stage("01_collect")
    h5 = tmp_path / "demos.hdf5"
    collect.main(collect.build_parser().parse_args(
        ["--config", "expert-rich", "--n-expert", "2", "--n-lay", "1", "--seed", "0", "--out", str(h5), "--figures", ""]))
    write_mask(h5, tmp_path / "m.npz", lambda d: np.ones(3))
    stage("05_train_policy").main(train_args(stage, h5, tmp_path / "m.npz", tmp_path / "p.pt", steps=5))
    ev = stage("06_eval")
    pol, meta = load_policy(tmp_path / "p.pt")
    seeds = ev.eval_seeds(60, set())
    few = ev.rollout(pol, meta, seeds[:5], 16, torch.device("cpu"), ddim_steps=2)
    many = ev.rollout(pol, meta, seeds, 16, torch.device("cpu"), ddim_steps=2)
    for a, b in zip(few, many):
        np.testing.assert_array_equal(a, b[:5])
    final = many[3]
    # the final states differ between episodes (the test would pass trivially if nothing moved)
    assert len({tuple(np.round(x, 6)) for x in final[:5]}) == 5
    # an episode of the second block, run alone, ends where it ended among 60
    alone = ev.rollout(pol, meta, [seeds[55]], 16, torch.device("cpu"), ddim_steps=2)
    for a, b in zip(alone, many):
        np.testing.assert_array_equal(a[0], b[55])


def fake_eval(path, method, seed, sub, full, episodes=50, per_episode=None, **extra):
    path.parent.mkdir(parents=True, exist_ok=True)
    r = dict(subtask_success=sub, full_task_success=full, episodes=episodes, seed=seed,
             mask_method=method, subtask_names=["pick", "place", "close"], **extra)
    if per_episode is not None:
        r["episode_full_task"] = [int(x) for x in per_episode]
    path.write_text(json.dumps(r))


def test_summary_table_format(stage, tmp_path):
    ev = stage("06_eval")
    d = tmp_path / "results"
    gib = [([0.9, 0.8, 0.7], 0.6), ([0.8, 0.8, 0.6], 0.5), ([1.0, 0.9, 0.8], 0.7)]
    E = 10
    for s, (sub, full) in enumerate(gib):
        fake_eval(d / f"eval_gib_s{s}.json", "gib", s, sub, full, episodes=E, per_episode=np.arange(E) < full * E)
    # All data fails every episode that GiB solves minus one: the paired difference is known exactly per seed
    for s, (_, full) in enumerate(gib):
        fake_eval(d / f"eval_all_s{s}.json", "all", s, [0.5, 0.4, 0.3], full - 0.1, episodes=E,
                  per_episode=np.arange(E) < full * E - 1)
    fake_eval(d / "eval_lof_s0.json", "lof", 0, [0.5, 0.4, 0.3], 0.2)  # an old evaluation: no per-episode outcomes
    # a variant of BED (another m): its own row, labelled after its base method, sorted right after it
    fake_eval(d / "eval_bed@m 0.5_s0.json", "bed@m 0.5", 0, [0.5, 0.4, 0.3], 0.4)
    (d / "notes.json").write_text("{}")  # not an eval_*_s*.json: ignored
    fig = tmp_path / "figures" / "success.png"
    ev.main(ev.build_parser().parse_args(["--summarize", str(d), "--figure", str(fig)]))
    lines = (d / "table.md").read_text().splitlines()
    header = next(i for i, l in enumerate(lines) if l.startswith("| Method"))
    assert lines[header] == ("| Method | Pick | Place | Close | Full task | Full task per seed | GiB − method (95% CI) "
                             "| Seeds | Episodes/seed |")
    assert lines[header + 1] == "|---|---|---|---|---|---|---|---|---|"
    body = lines[header + 2:lines.index("", header)]
    assert "requirements.lock" in lines[-1]    # the table says which lock made its inputs (none here)
    rows = {r.split("|")[1].strip(): [c.strip() for c in r.strip("|").split("|")] for r in body}
    assert list(rows) == ["All data", "BED masked (m 0.5)", "LOF masked", "GiB masked"]  # paper order
    vals = np.array([s + [f] for s, f in gib])
    g = rows["GiB masked"]
    for c in range(4):
        assert g[1 + c] == f"{vals[:, c].mean():.2f} ± {vals[:, c].std(ddof=1):.2f}"
    assert g[5] == "0.60 / 0.50 / 0.70" and g[6] == "(reference)" and g[7] == "3 (0, 1, 2)" and g[8] == "10"
    # GiB - All: +1 in one episode of 10 per seed, 0 elsewhere; never negative, so the interval is in [0, 1]
    import re

    m = re.fullmatch(r"\+0\.10 \[([+-]\d\.\d\d), ([+-]\d\.\d\d)\]", rows["All data"][6])
    assert m and 0.0 <= float(m.group(1)) < 0.10 < float(m.group(2)) <= 1.0, rows["All data"][6]
    assert rows["LOF masked"][6] == "–" and rows["LOF masked"][5] == "0.20"
    assert fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_harm_table_compares_with_the_reference_and_shows_detection(stage, tmp_path):
    """make harm's table: --reference oracle_subtask; each 'oracle_subtask+KIND' row shows the drop
    (reference minus row) and, from the detect JSONs, how many bad subtasks of KIND each detector removes."""
    ev = stage("06_eval")
    d = tmp_path / "harm"
    E = 10
    for s in (0, 1):
        fake_eval(d / f"eval_oracle_subtask_s{s}.json", "oracle_subtask", s, [1, 1, 0.9], 0.9, episodes=E,
                  per_episode=np.arange(E) < 9)
        # putting back the partial closes costs exactly 3 of 10 episodes in every seed
        fake_eval(d / f"eval_oracle_subtask+partial_close_s{s}.json", "oracle_subtask+partial_close", s,
                  [1, 1, 0.6], 0.6, episodes=E, per_episode=np.arange(E) < 6)
    det = tmp_path / "data"
    det.mkdir()
    for m, (a, b) in (("gib", (1, 10)), ("lof", (4, 10))):
        (det / f"detect_{m}.json").write_text(json.dumps({"recall_per_error_kind": {
            "partial_close": {"removed": a, "total": b, "recall": a / b}}}))
    ev.main(ev.build_parser().parse_args(["--summarize", str(d), "--reference", "oracle_subtask", "--detect", str(det),
                                          "--figure", str(tmp_path / "harm.png")]))
    lines = (d / "table.md").read_text().splitlines()
    header = next(ln for ln in lines if ln.startswith("| Method"))
    assert "Oracle (subtask) − method (95% CI)" in header and header.endswith("GiB / LOF / DemInf removed of that kind |")
    row = next(ln for ln in lines if ln.startswith("| GT mask, partial_close put back"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    import re

    m = re.fullmatch(r"\+0\.30 \[([+-]\d\.\d\d), ([+-]\d\.\d\d)\]", cells[6])   # reference minus row
    assert m and 0.0 <= float(m.group(1)) < 0.30 < float(m.group(2)) <= 1.0, cells[6]  # never negative per episode
    assert cells[-1] == "1/10 / 4/10 / –"              # GiB, LOF, DemInf (no detect_deminf.json)
    with pytest.raises(UserError, match="--reference lof: no evaluation in .* has that mask"):
        ev.main(ev.build_parser().parse_args(["--summarize", str(d), "--reference", "lof",
                                              "--figure", str(tmp_path / "x.png")]))


def test_summary_figure_never_overwrites_an_evaluation(stage, tmp_path):
    ev = stage("06_eval")
    d = tmp_path / "results"
    fake_eval(d / "eval_gib_s0.json", "gib", 0, [0.9, 0.8, 0.7], 0.6)
    before = (d / "eval_gib_s0.json").read_bytes()
    with pytest.raises(UserError, match="eval_gib_s0.json"):
        ev.main(ev.build_parser().parse_args(["--summarize", str(d), "--figure", str(d / "eval_gib_s0.json")]))
    assert (d / "eval_gib_s0.json").read_bytes() == before and not (d / "table.md").exists()


def test_paired_bootstrap_known_answers():
    from gib.stats import paired_bootstrap_diff

    ones, zeros = np.ones((3, 20)), np.zeros((3, 20))
    assert paired_bootstrap_diff(ones, zeros) == (1.0, 1.0, 1.0)
    assert paired_bootstrap_diff(zeros, zeros) == (0.0, 0.0, 0.0)
    # one seed, independent fair coins: the interval is the normal one, mean +- 1.96 sd / sqrt(E)
    rng = np.random.default_rng(0)
    a = rng.integers(0, 2, (1, 4000))
    b = np.zeros_like(a)
    m, lo, hi = paired_bootstrap_diff(a, b, n_boot=4000)
    se = a.std() / np.sqrt(a.size)
    assert m == pytest.approx(a.mean())
    assert lo == pytest.approx(m - 1.96 * se, abs=0.004) and hi == pytest.approx(m + 1.96 * se, abs=0.004)
    # seeds that disagree widen the interval: seed 0 always +1, seed 1 always 0, so the mean of a
    # resample of 2 seeds is 0, 0.5 or 1 (probabilities 1/4, 1/2, 1/4) and the 95% interval is [0, 1]
    a2 = np.stack([np.ones(50), np.zeros(50)])
    assert paired_bootstrap_diff(a2, np.zeros_like(a2)) == (0.5, 0.0, 1.0)
    # pairing: a = b + noise shared by both cancels exactly
    shared = rng.integers(0, 2, (3, 50)).astype(float)
    assert paired_bootstrap_diff(shared, shared) == (0.0, 0.0, 0.0)
    with pytest.raises(ValueError):
        paired_bootstrap_diff(np.ones((2, 3)), np.ones((2, 4)))


def test_learning_curve_figure_and_plateau_rule(stage, tmp_path, capsys):
    ev = stage("06_eval")
    d = tmp_path / "lc"
    E = 100
    # oracle: 0.3, 0.8, 0.9, 0.92 -> budgets 4000 and 8000 hold the best mean in their interval
    for m, rates in (("oracle", (0.3, 0.8, 0.9, 0.92)), ("all", (0.1, 0.3, 0.5, 0.52))):
        for n, r in zip((1000, 2000, 4000, 8000), rates):
            for s in range(3):
                fake_eval(d / f"eval_{m}_n{n}_s{s}.json", m, s, [1.0, 1.0, 1.0], r, episodes=E,
                          per_episode=np.arange(E) < r * E, train_steps=n, denoiser="unet 32-64-128")
    out = tmp_path / "lc.png"
    res = ev.main(ev.build_parser().parse_args(["--learning-curve", str(d), "--out", str(out)]))
    assert res["chosen"] == 4000 and res["reached"]
    assert "smallest budget on the plateau of every unet 32-64-128 curve: 4000 steps" in capsys.readouterr().out
    # a curve still rising at its largest budget has not reached its plateau, whatever the rule picks
    for s in range(3):
        fake_eval(d / f"eval_oracle_n16000_s{s}.json", "oracle", s, [1.0, 1.0, 1.0], 1.0, episodes=E,
                  per_episode=np.ones(E), train_steps=16000, denoiser="unet 32-64-128")
    res = ev.main(ev.build_parser().parse_args(["--learning-curve", str(d), "--out", str(out)]))
    assert res["chosen"] == 16000 and not res["reached"]
    assert "plateau not reached" in capsys.readouterr().out
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_summary_and_sweep_errors(stage, tmp_path):
    ev = stage("06_eval")
    (tmp_path / "empty").mkdir()
    with pytest.raises(UserError, match="no .*eval_"):
        ev.main(ev.build_parser().parse_args(["--summarize", str(tmp_path / "empty")]))
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "eval_x_s0.json").write_text("{\"seed\": 0}")
    with pytest.raises(UserError, match=r"eval_x_s0.json lacks keys \['subtask_success'.*\(an evaluation of 06_eval.py\)"):
        ev.main(ev.build_parser().parse_args(["--summarize", str(tmp_path / "bad"), "--figure", str(tmp_path / "f.png")]))
    with pytest.raises(UserError, match="give one of"):
        ev.main(ev.build_parser().parse_args(["--summarize", str(tmp_path / "bad"), "--rho-sweep", str(tmp_path)]))
    assert ev.build_parser().parse_args([]).policy is None and ev.DEFAULT_POLICY == "runs/policy_gib_s0.pt"
    with pytest.raises(UserError, match="not found: run 05|an evaluation is a .json file"):   # no mode: evaluate
        ev.main(ev.build_parser().parse_args(["--out", str(tmp_path / "rho_sweep.png")]))
    with pytest.raises(UserError, match="not found: run 05"):
        ev.main(ev.build_parser().parse_args(["--policy", str(tmp_path / "nope.pt")]))


def test_rho_sweep_figure(stage, tmp_path, capsys):
    ev = stage("06_eval")
    d = tmp_path / "rho"
    for rho, full in ((0, [0.2, 0.3]), (20, [0.5, 0.6]), (40, [0.7, 0.8]), (60, [0.4, 0.4])):
        for s, f in enumerate(full):
            fake_eval(d / f"eval_gib_rho{rho}_s{s}.json", "gib", s, [0.9, 0.8, 0.7], f)
    out = tmp_path / "rho_sweep.png"
    ev.main(ev.build_parser().parse_args(["--rho-sweep", str(d), "--out", str(out)]))
    text = capsys.readouterr().out
    assert "rho  40: full-task success 0.75 over 2 seed(s)" in text
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_rho_sweep_marks_default_rho_and_detection(stage, tmp_path, capsys, monkeypatch):
    """--detect: GiB's default rho and the number of bad subtasks from detect_gib.json, and each
    rho's precision / recall from detect_gib_rho<r>.json, read back as written."""
    from gib import report

    ev = stage("06_eval")
    drawn = {}
    real_plot = report.plot_rho_sweep
    monkeypatch.setattr(report, "plot_rho_sweep", lambda *a: (drawn.update(marks=a[5]), real_plot(*a)))
    d, det = tmp_path / "rho", tmp_path / "data"
    det.mkdir()
    for rho, full in ((0, 0.3), (30, 0.6), (90, 0.9)):
        fake_eval(d / f"eval_gib_rho{rho}_s0.json", "gib", 0, [0.9, 0.8, 0.7], full)
    per = {"dropped": {"removed": 1, "total": 2}}
    (det / "detect_gib.json").write_text(json.dumps({"rho": 53, "n_bad": 82, "recall_per_error_kind": per}))
    (det / "detect_gib_rho30.json").write_text(json.dumps(
        {"rho": 30, "precision_at_rho": 1.0, "recall_at_rho": 0.366, "recall_per_error_kind": per}))
    (det / "detect_gib_rho0.json").write_text(json.dumps(   # nothing removed: precision undefined (None)
        {"rho": 0, "precision_at_rho": None, "recall_at_rho": 0.0, "recall_per_error_kind": per}))
    out = tmp_path / "rho_sweep.png"
    ev.main(ev.build_parser().parse_args(["--rho-sweep", str(d), "--out", str(out), "--detect", str(det)]))
    text = capsys.readouterr().out
    assert "GiB's default rho: 53" in text and "bad subtasks (labels): 82" in text
    assert "rho  30: full-task success 0.60 over 1 seed(s); precision 1.00, recall 0.37" in text
    assert "rho   0: full-task success 0.30 over 1 seed(s); precision –, recall 0.00" in text
    assert drawn["marks"] == {"GiB's default rho": 53, "bad subtasks (labels)": 82}   # drawn, not only printed
    assert "rho  90: full-task success 0.90 over 1 seed(s)\n" in text   # no detect_gib_rho90.json: no detection
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    (det / "detect_gib.json").unlink()
    with pytest.raises(UserError, match="detect_gib.json not found: run 04_score.py --method gib on labelled data"):
        ev.main(ev.build_parser().parse_args(["--rho-sweep", str(d), "--out", str(out), "--detect", str(det)]))


def test_method_sort_key_orders_variants_numerically(stage):
    """Table order: METHOD_ORDER first, a variant right after its method, numbers inside names by value."""
    from gib.report import method_sort_key

    names = ["gib@rho 120", "lof", "gib@rho 30", "gib", "all", "gib@rho 53", "oracle_subtask+dropped"]
    got = sorted(names, key=method_sort_key)
    assert got.index("all") < got.index("lof") < got.index("gib")
    assert [n for n in got if n.startswith("gib@")] == ["gib@rho 30", "gib@rho 53", "gib@rho 120"]
    assert got.index("gib") < got.index("gib@rho 30")


def test_a_checkpoint_of_todays_recipe_still_loads_and_evaluates(stage, tmp_path):
    """tests/fixtures/policy_unet_2026-12-20.pt was written by 05 at commit 10a750f (2026-12-20): today's
    recipe (U-Net, Tp 16, To 2, kernel 5, epsilon prediction) shrunk to widths 8-16 and 3 steps, trained on a
    3-demo collection of 01 (expert-rich, seed 0). Whatever the recipe becomes, 06 must still read it. Made by
    01_collect.py --config expert-rich --n-expert 2 --n-lay 1 --seed 0 --out demos.hdf5 --figures '', a mask of
    ones (write_mask, method 'all') and 05_train_policy.py --steps 3 --warmup 1 --down-dims 8 16 --batch-size 8
    --threads 1."""
    from gib.diffusion import load_policy

    src = Path(__file__).parent / "fixtures" / "policy_unet_2026-12-20.pt"
    pol, meta = load_policy(src)
    assert pol.cfg.denoiser == "unet" and pol.cfg.down_dims == (8, 16) and pol.cfg.kernel_size == 5
    # written before --prediction and --loss-weight existed: it must read as epsilon and uniform, whatever the defaults
    assert pol.cfg.prediction == "epsilon" and pol.cfg.loss_weight == "uniform"
    assert meta["steps"] == 3 and meta["mask_method"] == "all"
    ev = stage("06_eval")
    out = tmp_path / "eval_all_s0.json"
    ev.main(ev.build_parser().parse_args(["--policy", str(src), "--episodes", "1", "--out", str(out),
                                          "--max-steps", "10", "--ddim-steps", "2"]))
    r = json.loads(out.read_text())
    assert r["episodes"] == 1 and r["train_steps"] == 3 and r["denoiser"] == "unet 8-16"
