"""robosuite's Square (issue #48): the subtask predicates by hand; without robosuite, one line that says how to
install it; with .rs-venv/ (make robosuite-venv), the sim checks of tests/robosuite_checks.py in that venv:
predicates on hand-set sim states, the scripted expert, each lay error as labelled, and 06's robosuite
rollouts of a tiny policy. CI has no .rs-venv, so those skip there, with the reason."""
import json
import os
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest

from gib.io import UserError
from gib.robosuite_tasks import INSTALL, LIFT, TABLE_Z, can_signals, is_robosuite, on_peg, square_signals, user_rng

ROOT = Path(__file__).resolve().parents[1]
RS_PYTHON = ROOT / ".rs-venv" / "bin" / "python"
PEG = np.array([0.23, 0.10, 0.85])            # robosuite's square peg (pegs_arena.xml)
REST = TABLE_Z + 0.01                          # the nut's centre lying on the table


def has_robosuite():
    try:
        import robosuite  # noqa: F401
        return True
    except ImportError:
        return False


# ---------------------------------------------------------------- the predicates, by hand
@pytest.mark.parametrize("where, nut, grasped, hand, pick, place", [
    ("on the table, let go", [-0.11, 0.15, REST], False, 0.10, False, False),
    ("on the table, held (not lifted)", [-0.11, 0.15, REST], True, 0.05, False, False),
    ("in the gripper, lifted", [0.0, 0.10, REST + LIFT + 0.005], True, 0.05, True, False),
    ("lifted but not held (falling)", [0.0, 0.10, REST + 0.1], False, 0.2, False, False),
    ("on the peg, let go", [0.235, 0.095, REST], False, 0.06, False, True),
    # robosuite's success measures the hand from the nut's centre: a hand still on the handle (5.4 cm out) counts
    ("on the peg, still held at the handle", [0.235, 0.095, REST], True, 0.054, False, True),
    ("on the peg, the hand over its centre", [0.235, 0.095, REST], False, 0.03, False, False),
    ("beside the peg, let go", [0.23 - 0.04, 0.10, REST], False, 0.06, False, False),
    ("on top of the peg (not round it)", [0.23, 0.10, 0.96], False, 0.06, False, False),
])
def test_square_predicates_on_hand_set_states(where, nut, grasped, hand, pick, place):
    assert square_signals(np.array(nut), PEG, grasped, hand) == dict(pick=pick, place=place), where


def test_the_constants_are_robosuites():
    # NutAssembly's table_offset (0, 0, 0.82); the square nut's plates are 2 cm thick (square-nut.xml, half 0.01)
    assert TABLE_Z == 0.82 and REST == pytest.approx(0.83) and LIFT == 0.02


def test_on_peg_is_robosuites_rule_and_the_hand_must_leave():
    # robosuite's NutAssembly.on_peg: |dx| < 0.03, |dy| < 0.03, z < table + 0.05
    assert on_peg([0.259, 0.129, TABLE_Z + 0.049], PEG) and not on_peg([0.261, 0.10, REST], PEG)
    assert not on_peg([0.23, 0.10, TABLE_Z + 0.051], PEG)
    # success needs 1 - tanh(10 d) < 0.6: d > atanh(0.4) / 10 = 0.0424 m
    d = np.arctanh(0.4) / 10
    assert square_signals(PEG + [0, 0, -0.02], PEG, False, d + 1e-4)["place"]
    assert not square_signals(PEG + [0, 0, -0.02], PEG, False, d - 1e-4)["place"]


def test_can_predicates():
    assert can_signals([0, 0, TABLE_Z + 0.07], True, False, 0.0) == dict(pick=True, place=False)
    assert can_signals([0, 0, TABLE_Z + 0.05], True, False, 0.0)["pick"] is False
    assert can_signals([0, 0, TABLE_Z], False, True, 0.1) == dict(pick=False, place=True)


def test_is_robosuite_follows_robomimics_env_type():
    assert is_robosuite({"env_name": "NutAssemblySquare", "type": 1}) and not is_robosuite({"type": "gib_mujoco"})


# ---------------------------------------------------------------- without robosuite: one line
@pytest.mark.skipif(has_robosuite(), reason="robosuite is installed in this Python")
def test_without_robosuite_a_robosuite_policy_and_square_collection_get_the_install_line(stage, synth_h5, tmp_path):
    with h5py.File(synth_h5, "r+") as f:   # the synthetic set, named as a robosuite Square file
        f["data"].attrs["env_args"] = json.dumps(dict(env_name="NutAssemblySquare", type=1, env_kwargs={}))
    from test_policy import train_args, write_mask

    write_mask(synth_h5, tmp_path / "m.npz", lambda d: np.ones(3))
    s6 = stage("06_eval")
    stage("05_train_policy").main(train_args(stage, synth_h5, tmp_path / "m.npz", tmp_path / "p.pt"))
    with pytest.raises(UserError) as e:
        s6.main(s6.build_parser().parse_args(["--policy", str(tmp_path / "p.pt"), "--episodes", "2",
                                              "--out", str(tmp_path / "e.json")]))
    assert str(e.value) == INSTALL and "make robosuite-venv" in INSTALL and not (tmp_path / "e.json").exists()
    s1 = stage("01_collect")
    with pytest.raises(UserError, match="make robosuite-venv"):
        s1.main(s1.build_parser().parse_args(["--config", "square-d12", "--out", str(tmp_path / "d.hdf5")]))
    assert not (tmp_path / "d.hdf5").exists()


# ---------------------------------------------------------------- with .rs-venv: the sim
@pytest.mark.skipif(not RS_PYTHON.exists(), reason="no .rs-venv/ (make robosuite-venv): robosuite's sim checks skip")
def test_robosuite_sim_checks_in_the_robosuite_venv(tmp_path):
    """tests/robosuite_checks.py in .rs-venv: hand-set sim states, the expert, the lay errors, 06's rollouts."""
    env = dict(os.environ, MUJOCO_GL="egl", PYTHONPATH=str(ROOT))
    r = subprocess.run([str(RS_PYTHON), str(ROOT / "tests" / "robosuite_checks.py"), str(tmp_path), sys.executable],
                       capture_output=True, text=True, cwd=ROOT, env=env, timeout=600)
    assert r.returncode == 0 and "all robosuite checks passed" in r.stdout, r.stdout[-3000:] + r.stderr[-3000:]


def test_a_users_draws_are_independent_of_the_env_start():
    """The env's start is default_rng(ep_seed) (RobosuiteEnv.reset); the user's style must not be the same bits.
    Over 400 episode seeds the first draws of the two generators are uncorrelated (they were identical before)."""
    seeds = np.random.default_rng(0).integers(2**31, size=400)
    start = np.array([np.random.default_rng(int(s)).uniform() for s in seeds])
    user = np.array([user_rng(int(s)).uniform() for s in seeds])
    assert not np.allclose(start, user)
    assert abs(np.corrcoef(start, user)[0, 1]) < 0.15      # |r| of independent draws: sd 0.05 at n = 400
    again = np.array([user_rng(int(s)).uniform() for s in seeds])
    assert np.array_equal(user, again)                     # and it is still a function of ep_seed alone


def test_06_reports_the_robosuite_envs_subtasks_whatever_names_the_data_had(stage):
    """A robosuite file without subtask_names (make foreign's PickPlaceCan) gives 05 the drawer's three names; 06
    reports the env's two predicates, not a third subtask that no predicate checks."""
    from gib.io import SUBTASK_NAMES

    s6 = stage("06_eval")
    can = dict(env_args=dict(env_name="PickPlaceCan", type=1), subtask_names=list(SUBTASK_NAMES))
    assert s6.subtask_names(can) == ["pick", "place"] and len(SUBTASK_NAMES) == 3
    assert s6.subtask_names(dict(env_args={"type": "gib_mujoco"})) == list(SUBTASK_NAMES)
    with pytest.raises(UserError, match="NutAssemblySquare and PickPlaceCan only"):
        s6.subtask_names(dict(env_args=dict(env_name="Lift", type=1)))
