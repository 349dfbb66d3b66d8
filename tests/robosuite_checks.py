"""robosuite's sim checks, run by tests/test_robosuite.py in .rs-venv/ (robosuite needs mujoco 3.3.x, the project's
venv has 4.x). Usage: .rs-venv/bin/python tests/robosuite_checks.py TMPDIR PROJECT_PYTHON

1. Square's predicates on hand-set sim states: the nut on the table, on the peg, beside the peg, in the gripper.
2. The scripted expert succeeds on most env seeds.
3. Each lay error happens as labelled, checked from the sim, and lies in the subtask it is labelled in.
4. 06 rolls a tiny Square policy out in robosuite: 01 (2 demos) -> an All-data mask -> 05 (3 steps, the project's
   venv) -> 06 --episodes 2 (here).
5. The collection draws each user from user_rng(ep_seed), not from the start's bits, and a demo's start is
   RobosuiteEnv.reset(its seed), as 06 resets.
"""
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from gib.robosuite_tasks import (NUT_REST_Z, OBS_KEYS, PEG_TOP, SQUARE_ERRORS, TABLE_Z, RobosuiteEnv, SquareUser,
                                 expert_square_style, lay_square_style, square_env_args, user_rng)

tmp, project_python = Path(sys.argv[1]), sys.argv[2]
env = RobosuiteEnv(square_env_args())
sim = env.sim
joint = env.obj.joints[0]


def put_nut(xyz):
    env.reset(1)
    sim.data.set_joint_qpos(joint, np.r_[xyz, 1.0, 0.0, 0.0, 0.0])   # (x y z, w x y z): the hole square to the peg
    sim.forward()
    return env.subtask_signals()


# 0. the constants are robosuite's
assert float(env.env.table_offset[2]) == TABLE_Z, env.env.table_offset
assert abs(float(sim.data.body_xpos[env.env.peg1_body_id][2]) + 0.1 - PEG_TOP) < 1e-9, "the square peg's top"

# 1. hand-set states (the hand stays at its start, > 10 cm away)
assert put_nut([-0.11, 0.15, NUT_REST_Z]) == dict(pick=False, place=False), "nut on the table"
assert put_nut([0.23, 0.10, NUT_REST_Z]) == dict(pick=False, place=True), "nut round the peg"
assert env.env._check_success(), "robosuite's own check: the nut round the peg"
assert put_nut([0.17, 0.10, NUT_REST_Z]) == dict(pick=False, place=False), "nut beside the peg"
rng = np.random.default_rng(0)
u = SquareUser(env, rng, expert_square_style(rng))
u.rows = dict(obs={k: [] for k in OBS_KEYS}, signals={"pick": [], "place": []}, states=[], actions=[], rewards=[], dones=[])
u.obs = env.reset(3)
u.hold(-1, 6)
u.pick()
assert env.grasped() and env.subtask_signals() == dict(pick=True, place=False), "nut in the gripper, lifted"
print("1. predicates on hand-set sim states: ok")

# 2. the expert
ok = []
for s in range(3):
    r = user_rng(100 + s)                         # as the collection draws its users
    rows, success = SquareUser(env, r, expert_square_style(r)).run(100 + s)
    ok.append(success)
    # place's signal at step t (the state before action t) is robosuite's _check_success after action t - 1
    assert rows["signals"]["place"][1:] == rows["dones"][:-1], "place's predicate differs from robosuite's success"
assert sum(ok) >= 2, f"the expert succeeded on {sum(ok)} of 3 seeds"
print(f"2. expert: {sum(ok)} of 3 seeds succeed")

# 3. each lay error as labelled, in its subtask
for kind, sub in SQUARE_ERRORS.items():
    for s in range(4):
        r = user_rng(200 + s)
        user = SquareUser(env, r, lay_square_style(r), {sub: kind})
        rows, success = user.run(200 + s)
        if success and user.checks.get(kind):
            break
    else:
        raise AssertionError(f"{kind}: not as labelled on 4 seeds")
    pick_end = int(np.argmax(rows["signals"]["pick"]))          # pick's subtask ends where its signal first fires
    start, end = [e for e in user.events if e[0] == kind][0][1:]
    if sub == 0:
        assert end <= pick_end, f"{kind} at steps {start}-{end} must lie in pick (ends at {pick_end})"
    else:
        assert pick_end < start, f"{kind} at steps {start}-{end} must lie in place (pick ends at {pick_end})"
    print(f"3. {kind}: as labelled (steps {start}-{end}, pick ends at {pick_end})")

# 4. 06 in robosuite on a tiny policy
data = tmp / "sq.hdf5"
run = dict(check=True, capture_output=True, text=True)
subprocess.run([sys.executable, "01_collect.py", "--config", "square-d12", "--n-expert", "1", "--n-lay", "1",
                "--out", str(data), "--figures", ""], **run)
ALL = ("import numpy as np, sys; from gib.io import load_demos, save_npz; D = load_demos(sys.argv[1]); "
       "T = [len(d['actions']) for d in D['demos']]; N = len(T); save_npz(sys.argv[2], demo_names=np.array("
       "D['demo_names']), scores=np.zeros((N, 2)), beta=np.ones((N, 2), np.int8), step_weight=np.ones(sum(T), "
       "np.float32), episode_ends=np.cumsum(T), d=np.zeros(sum(T)), rho=np.int64(0), method=np.array('all'), "
       "scoring=np.array(''))")
subprocess.run([project_python, "-c", ALL, str(data), str(tmp / "m.npz")], **run)   # an All-data mask
subprocess.run([project_python, "05_train_policy.py", "--data", str(data), "--mask", str(tmp / "m.npz"), "--steps", "3",
                "--width", "32", "--depth", "1", "--down-dims", "16", "32", "--out", str(tmp / "p.pt")], **run)
subprocess.run([sys.executable, "06_eval.py", "--policy", str(tmp / "p.pt"), "--episodes", "2", "--max-steps", "24",
                "--out", str(tmp / "e.json")], **run)
res = json.loads((tmp / "e.json").read_text())
assert res["episodes"] == 2 and res["subtask_names"] == ["pick", "place"] and len(res["episode_full_task"]) == 2
assert res["max_steps"] == 24 and res["mean_episode_steps"] == 24.0, "an untrained policy runs to the limit"
print(f"4. 06 rolled out 2 episodes in robosuite: {res['subtask_success']}, full {res['full_task_success']}")

# 5. the collection's generators: the user from user_rng(ep_seed), the start from reset(ep_seed)
import gib.robosuite_tasks as rt  # noqa: E402

calls = []
rt.user_rng = lambda seed, _real=rt.user_rng: calls.append(int(seed)) or _real(seed)
demos, _, tries = rt.collect_square(1, 0, seed=0)
assert calls and demos[0]["seed"] == calls[-1] and len(calls) == tries["expert"], (calls, tries)
start = RobosuiteEnv(square_env_args())
start.reset(demos[0]["seed"])
assert np.allclose(start.get_state(), demos[0]["states"][0]), "a demo starts where reset(its seed) starts"
print(f"5. the user from user_rng, the start from reset(seed): {len(calls)} episode(s)")
print("all robosuite checks passed")
