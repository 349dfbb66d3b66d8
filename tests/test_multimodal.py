"""01's multimodal sets (issue #32): two good ways to pick, each demo's mode recorded and readable from its path."""
import h5py
import numpy as np
import pytest

from gib.demonstrators import GRASP_MODES, Demonstrator, grasp_close_step, grasp_mode_of, lay_style
from test_collect import c, env  # noqa: F401  (the stage and a DrawerEnv, module-scoped fixtures)


def mode_demo(c, env, seed, mode, errors=None):
    rng = np.random.default_rng(seed)
    demo = Demonstrator(env, rng, lay_style(rng), errors=errors, mode=mode)
    rec = c.record(env, demo, seed)
    close = int(np.argmax(rec["actions"][:, 6] > 0))        # the first step the gripper is told to close
    return rec, close


@pytest.mark.parametrize("mode", ["a", "b"])
def test_both_modes_succeed_and_their_paths_differ_by_centimetres(c, env, mode):
    for seed in (11, 12, 13):
        rec, close = mode_demo(c, env, seed, mode)
        assert rec["success"], (mode, seed)
        eef, obj = rec["obs"]["robot0_eef_pos"], rec["obs"]["object"][:, :3]
        dx = eef[close - 40:close, 0] - obj[close - 40:close, 0]
        # the hand comes over the broccoli 10 cm out on its mode's side (far +x for a, near -x for b)
        side = np.sign(GRASP_MODES[mode])
        assert (side * dx).max() > 0.07 and (side * dx).min() > -0.03, (mode, seed, dx.min(), dx.max())
        assert grasp_mode_of(eef, obj, close) == mode


def test_a_direct_approach_has_no_mode_and_errors_keep_the_mode(c, env):
    rec, close = mode_demo(c, env, 21, None)
    assert grasp_mode_of(rec["obs"]["robot0_eef_pos"], rec["obs"]["object"][:, :3], close) is None
    rec, close = mode_demo(c, env, 22, "b", errors={1: "dropped"})      # an error after the pick
    assert grasp_mode_of(rec["obs"]["robot0_eef_pos"], rec["obs"]["object"][:, :3], close) == "b"


def test_grasp_close_step_is_the_last_close_before_the_pick_ends():
    grip = np.array([1, 1, -1, -1, 1, 1, -1, 1, 1, 1], float)      # a shove closed, an air grasp, the grasp
    assert grasp_close_step(grip, 9) == 7 and grasp_close_step(grip, 6) == 4 and grasp_close_step(grip, 3) is None


def test_grasp_mode_of_by_hand():
    eef = np.zeros((50, 3))
    obj = np.zeros((50, 3))
    eef[20:30, 0] = 0.1                               # out on the far side, then over the object
    assert grasp_mode_of(eef, obj, 45) == "a"
    eef[20:30, 0] = -0.1
    assert grasp_mode_of(eef, obj, 45) == "b"
    assert grasp_mode_of(eef, obj, 10) is None        # the window before step 10 holds no detour


def test_modes_split_as_asked_and_are_recorded(c):
    assert c.grasp_modes(60, None, 0) is None
    for share, n_b in ((0.5, 30), (0.25, 15)):
        m = c.grasp_modes(60, share, 0)
        assert m.count("b") == n_b and m.count("a") == 60 - n_b and m == c.grasp_modes(60, share, 0)


def test_multimodal_collection_writes_modes_and_filter_keys(c, tmp_path):
    out = tmp_path / "mm.hdf5"
    c.main(c.build_parser().parse_args(["--config", "multimodal", "--n-lay", "10", "--seed", "2", "--out", str(out),
                                        "--figures", ""]))
    with h5py.File(out) as f:
        modes = [f["data"][n].attrs["grasp_mode"] for n in sorted(f["data"], key=lambda n: int(n[5:]))]
        assert sorted(modes) == ["a"] * 5 + ["b"] * 5
        checked = 0
        for m in ("a", "b"):
            names = [x.decode() for x in f[f"mask/mode_{m}"][()]]
            assert names == [n for n in sorted(f["data"], key=lambda n: int(n[5:])) if f["data"][n].attrs["grasp_mode"] == m]
            for n in names:                            # the attribute agrees with the path of every good pick
                g = f["data"][n]
                if g.attrs["gt_subtask_good"][0] != 1:
                    continue
                pick_end = int(np.argmax(g["datagen_info/subtask_term_signals/pick"][()] > 0))
                close = grasp_close_step(g["actions"][:, 6], pick_end)
                assert grasp_mode_of(g["obs/robot0_eef_pos"][()], g["obs/object"][:, :3], close) == m, n
                checked += 1
        assert checked >= 2


def test_06_labels_a_rollout_by_the_same_rule(stage):
    ev = stage("06_eval")
    x = np.zeros(61)
    x[20:30] = -0.1                                   # out on the near side, then over the broccoli
    grip = np.r_[-np.ones(45), np.ones(15)]           # closes at step 45; the pick ends at 55
    assert ev.episode_grasp_mode(dict(eef=list(x), obj=[0.0] * 61, grip=list(grip), pick_end=55)) == "b"
    assert ev.episode_grasp_mode(dict(eef=list(x), obj=[0.0] * 61, grip=list(grip), pick_end=None)) == ""
    assert ev.episode_grasp_mode(dict(eef=[0.0] * 61, obj=[0.0] * 61, grip=list(grip), pick_end=55)) == ""


def test_a_multimodal_collection_is_its_crowd_twin_but_for_the_modes(c, tmp_path):
    from gib.io import load_demos

    out = {}
    for cfg in ("crowd", "multimodal"):
        out[cfg] = tmp_path / f"{cfg}.hdf5"
        c.main(c.build_parser().parse_args(["--config", cfg, "--n-lay", "10", "--seed", "4", "--out", str(out[cfg]),
                                            "--figures", ""]))
    a, b = (load_demos(out[k], obs_keys=[])["demos"] for k in ("crowd", "multimodal"))
    # the same users, planned errors and start states (versus_crowd.py pairs on them)
    assert [(d["operator"], d["seed"]) for d in a] == [(d["operator"], d["seed"]) for d in b]
    def planned(demos):   # an unplanned failure ("failed") is an outcome, not a plan
        return [["" if e == "failed" else e for e in d["gt_errors"]] for d in demos]
    assert planned(a) == planned(b)
    with h5py.File(out["crowd"]) as f:
        assert "mode_a" not in f["mask"] and "grasp_mode" not in f["data/demo_0"].attrs
