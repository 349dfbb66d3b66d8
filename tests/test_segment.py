"""Stage 03: subtask segmentation (heuristic cues and env signals)."""
import h5py
import numpy as np
import pytest

from gib.io import UserError, load_demos, signal_bounds


@pytest.fixture
def seg(stage):
    return stage("03_segment")


def run(seg, *argv):
    return seg.main(seg.build_parser().parse_args(list(argv)))


def test_signal_bounds_hand_example():
    names = ["pick", "place", "close"]
    T = 12
    sig = {"pick": np.zeros(T), "place": np.zeros(T), "close": np.zeros(T)}
    sig["pick"][3:6] = 1            # first fires at 3 -> pick = [0, 4)
    sig["place"][1] = 1             # fires before pick ends: ignored
    sig["place"][8:] = 1            # -> place = [4, 9)
    sig["close"][10] = 1            # last subtask runs to T whatever its signal
    b = signal_bounds(sig, names, T)
    assert b.tolist() == [[0, 4], [4, 9], [9, 12]]


def test_signal_bounds_incomplete_demo_has_absent_subtasks():
    names = ["pick", "place", "close"]
    T = 10
    sig = {n: np.zeros(T) for n in names}
    sig["pick"][4:] = 1             # place never fires: it takes the tail, close is absent
    b = signal_bounds(sig, names, T)
    assert b.tolist() == [[0, 5], [5, 10], [10, 10]]
    sig["pick"][:] = 0              # pick never fires: the whole demo is pick
    assert signal_bounds(sig, names, T).tolist() == [[0, 10], [10, 10], [10, 10]]


def _traj(z, w):
    z = np.asarray(z, float)
    pos = np.stack([np.zeros_like(z), np.zeros_like(z), z], 1)
    return pos, np.asarray(w, float)


def test_heuristic_grasp_lift_release(seg):
    #            0     1     2     3     4     5     6     7     8     9
    z = [0.10, 0.05, 0.02, 0.02, 0.03, 0.06, 0.08, 0.08, 0.08, 0.08]
    w = [0.08, 0.08, 0.08, 0.04, 0.04, 0.04, 0.04, 0.08, 0.08, 0.00]
    pos, width = _traj(z, w)
    b = seg.heuristic_bounds(pos, width, open_width=0.064, empty_width=0.005, lift=0.03)
    # closes at t=3 (z=0.02); z >= 0.05 first at t=5 -> pick = [0, 6); release at t=7 -> place = [6, 8);
    # the fingers shut again at t=9 (the push) -> close = [8, 10)
    assert b.tolist() == [[0, 6], [6, 8], [8, 10]]


def test_heuristic_gave_up_after_release_has_no_close_unless_rule_rest(seg):
    # the same grasp, lift and release, then the demo ends with the fingers open (a drop or a
    # place outside left as it is): close was never attempted, place takes the tail
    z = [0.10, 0.05, 0.02, 0.02, 0.03, 0.06, 0.08, 0.08, 0.08, 0.08]
    w = [0.08, 0.08, 0.08, 0.04, 0.04, 0.04, 0.04, 0.08, 0.08, 0.08]
    pos, width = _traj(z, w)
    assert seg.heuristic_bounds(pos, width, 0.064, 0.005, 0.03).tolist() == [[0, 6], [6, 10], [10, 10]]
    # the first script called the two steps after the release "close" (a stub)
    assert seg.heuristic_bounds(pos, width, 0.064, 0.005, 0.03, close_rule="rest").tolist() == \
        [[0, 6], [6, 8], [8, 10]]


def test_heuristic_missed_grasp_is_not_a_pick_and_regrasp_stays_in_place(seg):
    # missed grasp: fingers shut empty (width 0.001) and lift; then a real grasp, lift,
    # a drop in transport (release), a re-pick and the final release
    z = [0.10, 0.02, 0.02, 0.08, 0.02, 0.02, 0.06, 0.06, 0.02, 0.02, 0.06, 0.06, 0.06, 0.06]
    w = [0.08, 0.08, 0.001, 0.001, 0.08, 0.04, 0.04, 0.08, 0.08, 0.04, 0.04, 0.04, 0.08, 0.001]
    pos, width = _traj(z, w)
    b = seg.heuristic_bounds(pos, width, open_width=0.064, empty_width=0.005, lift=0.03)
    assert b[0].tolist() == [0, 7]            # the shut-empty lift at t=3 does not count; real lift at t=6
    assert b[1].tolist() == [7, 13]           # the LAST release (t=12) ends place, the drop at t=7 does not
    assert b[2].tolist() == [13, 14]


def test_heuristic_ignores_holds_that_never_lift_and_naive_rule_breaks_on_retry(seg):
    # grasp+lift, a drop, a re-pick, the release in the drawer, then a press with
    # half-closed fingers while pushing the drawer (held but never lifted)
    z = [0.10, 0.02, 0.02, 0.06, 0.06, 0.02, 0.02, 0.06, 0.06, 0.04, 0.04, 0.04, 0.04]
    w = [0.08, 0.08, 0.04, 0.04, 0.08, 0.08, 0.04, 0.04, 0.08, 0.08, 0.01, 0.01, 0.08]
    pos, width = _traj(z, w)
    b = seg.heuristic_bounds(pos, width, 0.064, 0.005, 0.03)
    assert b.tolist() == [[0, 4], [4, 9], [9, 13]]           # the press at t=10-11 is not a release of the object
    naive = seg.heuristic_bounds(pos, width, 0.064, 0.005, 0.03, place_rule="first_release")
    assert naive.tolist() == [[0, 4], [4, 5], [5, 13]]       # the drop at t=4 ends 'place' too early


def test_heuristic_never_lifted_is_all_pick(seg):
    pos, width = _traj([0.1] * 6, [0.08] * 6)
    assert seg.heuristic_bounds(pos, width, 0.064, 0.005, 0.03).tolist() == [[0, 6], [6, 6], [6, 6]]


def test_main_writes_exact_keys_and_matches_env_on_synthetic(seg, tmp_path):
    from synthetic import write_synthetic_demos

    h5 = tmp_path / "demos.hdf5"
    demos = write_synthetic_demos(h5, bad_specs=((0,), (1,), (2,), (0,)), incomplete=(3,))
    out, fig = tmp_path / "seg.npz", tmp_path / "segments.png"
    run(seg, "--data", str(h5), "--out", str(out), "--source", "env", "--figure", str(fig))
    f = np.load(out)
    assert sorted(f.files) == ["bounds", "demo_names", "k", "made_with", "subtask_names"]
    N = len(demos)
    assert f["bounds"].shape == (N, 3, 2) and f["bounds"].dtype == np.int64 and int(f["k"]) == 3
    assert list(f["subtask_names"]) == ["pick", "place", "close"]
    assert list(f["demo_names"]) == [f"demo_{i}" for i in range(N)]
    # env source: the synthetic signal of subtask j fires on its last step -> exact segment lengths
    for i, d in enumerate(demos):
        b = f["bounds"][i]
        lens = (b[:, 1] - b[:, 0]).tolist()
        ends = [int(np.flatnonzero(d["signals"][s])[0]) + 1 if d["signals"][s].any() else d["T"] for s in ["pick", "place", "close"]]
        assert b[0, 0] == 0 and b[-1, 1] == d["T"] and np.all(b[1:, 0] == b[:-1, 1])
        if i == N - 1:  # the incomplete demo stops after its bad pick
            assert lens == [d["T"], 0, 0]
        else:
            assert b[0, 1] == ends[0] and b[1, 1] == ends[1]
    assert fig.stat().st_size > 10_000

    # heuristic: same tiling; the release boundary (end of place) is within 1 step of the env's
    out_h = tmp_path / "seg_h.npz"
    run(seg, "--data", str(h5), "--out", str(out_h), "--figure", "")
    bh, be = np.load(out_h)["bounds"], f["bounds"]
    for i, d in enumerate(demos):
        assert bh[i, 0, 0] == 0 and bh[i, -1, 1] == d["T"] and np.all(bh[i, 1:, 0] == bh[i, :-1, 1])
    clean = [i for i, d in enumerate(demos) if d["operator"] == "expert"]
    assert np.abs(bh[clean, 1, 1] - be[clean, 1, 1]).max() <= 1
    # pick ends between the grasp (half way through pick) and the env's end of pick
    assert np.all(bh[clean, 0, 1] <= be[clean, 0, 1]) and np.all(bh[clean, 0, 1] > be[clean, 0, 1] // 2)


def test_errors_are_one_line_user_errors(seg, tmp_path, synth_h5):
    with pytest.raises(UserError, match="run 01_collect.py first"):
        run(seg, "--data", str(tmp_path / "nope.hdf5"), "--out", str(tmp_path / "s.npz"))
    with pytest.raises(UserError, match="--lift"):
        run(seg, "--data", str(synth_h5), "--out", str(tmp_path / "s.npz"), "--lift", "0")
    with h5py.File(synth_h5, "a") as f:
        for n in list(f["data"].keys()):
            del f["data"][n]["datagen_info"]
    with pytest.raises(UserError, match="use --source heuristic"):
        run(seg, "--data", str(synth_h5), "--out", str(tmp_path / "s.npz"), "--source", "env")
    assert not (tmp_path / "s.npz").exists()
    # the heuristic still works without signals (nothing to compare with)
    run(seg, "--data", str(synth_h5), "--out", str(tmp_path / "s.npz"), "--figure", "")
    assert np.load(tmp_path / "s.npz")["bounds"].shape == (11, 3, 2)


@pytest.mark.parametrize("kind", ["dropped", "placed_outside"])
def test_heuristic_close_presence_matches_env_on_recorded_demos(seg, stage, kind):
    """A simulated lay user who gives up after the error leaves no close (as in the env signals);
    the same user recovering pushes the drawer with closed fingers, and close is present."""
    from gib.env import DrawerEnv

    c = stage("01_collect")
    env = DrawerEnv(seed=0)
    try:
        for p, has_close in ((1.0, False), (0.0, True)):
            rng = np.random.default_rng(7)
            demo = c.Demonstrator(env, rng, c.lay_style(rng), errors={1: kind}, give_up=p)
            rec = c.record(env, demo, 7)
            w = seg.gripper_width(rec["obs"]["robot0_gripper_qpos"])
            T = len(w)
            hb = seg.heuristic_bounds(rec["obs"]["robot0_eef_pos"], w, 0.064, 0.008, 0.03)
            eb = signal_bounds(rec["signals"], ["pick", "place", "close"], T)
            assert (hb[2, 1] > hb[2, 0]) == (eb[2, 1] > eb[2, 0]) == has_close, (p, hb.tolist(), eb.tolist())
            assert abs(int(hb[1, 1]) - int(eb[1, 1])) <= 3                     # end of place within 3 steps
            if not has_close:                                                  # the first script's stub
                rest = seg.heuristic_bounds(rec["obs"]["robot0_eef_pos"], w, 0.064, 0.008, 0.03, close_rule="rest")
                assert rest[2, 1] > rest[2, 0]
    finally:
        env.close()


def test_main_close_rule_default_and_plumbing_on_a_crowd_collection(seg, stage, tmp_path):
    """03's command line defaults to --close-rule reclose and passes it on: on a small crowd
    collection whose users give up after a place outside and after a drop, the default has close
    exactly where the labels say it was attempted; --close-rule rest gives those two demos a close
    that neither the labels nor the env signals have."""
    assert seg.build_parser().parse_args([]).close_rule == "reclose"
    c = stage("01_collect")
    h5 = tmp_path / "crowd.hdf5"
    c.main(c.build_parser().parse_args(["--config", "crowd", "--n-lay", "5", "--seed", "2", "--out", str(h5),
                                        "--figures", ""]))
    attempted = np.array([np.asarray(d["gt_subtask_good"])[2] != -1 for d in load_demos(h5)["demos"]])
    present = lambda b: b[:, 2, 1] > b[:, 2, 0]
    env_b = run(seg, "--data", str(h5), "--out", str(tmp_path / "e.npz"), "--source", "env", "--figure", "")
    default_b = run(seg, "--data", str(h5), "--out", str(tmp_path / "h.npz"), "--figure", "")
    rest_b = run(seg, "--data", str(h5), "--out", str(tmp_path / "r.npz"), "--figure", "", "--close-rule", "rest")
    assert (present(default_b) == attempted).all()
    stubs = present(rest_b) & ~attempted
    assert stubs.sum() == 2 and not present(env_b)[stubs].any()


def test_open_finger_push_draws_a_note_and_rest_keeps_close(seg, tmp_path, capsys):
    """A task whose demos push with open fingers has no close under reclose: 03 says so and names
    --close-rule rest, which gives every such demo its close back."""
    from synthetic import write_synthetic_demos

    h5 = tmp_path / "demos.hdf5"
    write_synthetic_demos(h5)
    with h5py.File(h5, "r+") as f:
        for n in f["data"]:
            q = f["data"][n]["obs"]["robot0_gripper_qpos"]
            q[...] = np.where(q[...] < 0.01, 0.04, q[...])   # the push with open fingers instead of shut
    b = run(seg, "--data", str(h5), "--out", str(tmp_path / "h.npz"), "--figure", "")
    assert not (b[:, 2, 1] > b[:, 2, 0]).any()
    assert "--close-rule rest" in capsys.readouterr().out
    r = run(seg, "--data", str(h5), "--out", str(tmp_path / "r.npz"), "--figure", "", "--close-rule", "rest")
    assert (r[:8, 2, 1] > r[:8, 2, 0]).all()          # the 8 clean demos (the lay ones carry planted detours)
    assert "--close-rule rest" not in capsys.readouterr().out
