"""gib.env.DrawerEnv: kinematics, determinism, control, predicates, state replay, rendering."""
import numpy as np
import pytest

from gib import robot
from gib.env import DrawerEnv


@pytest.fixture(scope="module")
def env():
    e = DrawerEnv(obs="lowdim", seed=0)
    yield e
    e.close()


def _dh_fk(q):
    """Independent forward kinematics from the Panda's modified DH table (Craig convention)."""
    def rotx(a):
        c, s = np.cos(a), np.sin(a)
        return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])

    def rotz(a):
        c, s = np.cos(a), np.sin(a)
        return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])

    def trans(x, y, z):
        T = np.eye(4)
        T[:3, 3] = [x, y, z]
        return T

    dh = [(0, 0.333, 0), (0, 0, -np.pi / 2), (0, 0.316, np.pi / 2), (0.0825, 0, np.pi / 2),
          (-0.0825, 0.384, -np.pi / 2), (0, 0, np.pi / 2), (0.088, 0, np.pi / 2)]
    T = np.eye(4)
    for (a, d, alpha), qi in zip(dh, q):
        T = T @ rotx(alpha) @ trans(a, 0, 0) @ rotz(qi) @ trans(0, 0, d)
    T = T @ trans(0, 0, 0.107)                 # flange
    T = T @ rotz(-np.pi / 4) @ trans(0, 0, robot.TCP_OFFSET)  # hand, fingertip centre
    return T


def test_forward_kinematics_match_public_dh_table(env):
    import mujoco

    rng = np.random.default_rng(0)
    m, d = env.model, env.data
    for _ in range(5):
        q = np.array([rng.uniform(lo, hi) for lo, hi in robot.PANDA_LIMITS])
        d.qpos[:7] = q
        mujoco.mj_kinematics(m, d)
        T = _dh_fk(q)
        np.testing.assert_allclose(d.site_xpos[m.site("tcp").id], T[:3, 3], atol=1e-9)
        np.testing.assert_allclose(d.site_xmat[m.site("tcp").id].reshape(3, 3), T[:3, :3], atol=1e-9)
    np.testing.assert_allclose(m.jnt_range[:7], np.array(robot.PANDA_LIMITS))
    env.reset(seed=0)


def test_grasp_is_physical_no_weld(env):
    assert env.model.neq == 0, "no equality constraints: the broccoli is held by contact and friction"
    assert env.model.opt.timestep * env.n_substeps == pytest.approx(1.0 / DrawerEnv.CONTROL_HZ)


def test_reset_is_deterministic_and_randomised():
    a, b = DrawerEnv(seed=3), DrawerEnv(seed=3)
    oa, ob = a.reset(seed=11), b.reset(seed=11)
    for k in oa:
        np.testing.assert_array_equal(oa[k], ob[k])
    acts = np.random.default_rng(0).uniform(-1, 1, (30, 7))
    for u in acts:
        ra, rb = a.step(u)[0], b.step(u)[0]
    for k in ra:
        np.testing.assert_array_equal(ra[k], rb[k])
    # different seeds give different broccoli poses, inside the documented ranges
    poses = []
    for s in range(12):
        a.reset(seed=s)
        p, yaw, tilt = a.object_pose()
        assert DrawerEnv.OBJ_X[0] - 0.005 <= p[0] <= DrawerEnv.OBJ_X[1] + 0.005
        assert DrawerEnv.OBJ_Y[0] - 0.005 <= p[1] <= DrawerEnv.OBJ_Y[1] + 0.005
        assert DrawerEnv.OBJ_YAW[0] - 0.02 <= yaw <= DrawerEnv.OBJ_YAW[1] + 0.02 and tilt < 0.02
        assert DrawerEnv.DRAWER_OPEN0[0] - 0.01 <= a.drawer_opening() <= DrawerEnv.DRAWER_OPEN0[1]
        poses.append([p[0], p[1], yaw])
    assert np.ptp(np.array(poses), axis=0).min() > 0.03


def test_observation_keys_and_shapes(env):
    o = env.reset(seed=0)
    shapes = {k: v.shape for k, v in o.items()}
    assert shapes == {"robot0_eef_pos": (3,), "robot0_eef_quat": (4,), "robot0_gripper_qpos": (2,),
                      "robot0_joint_pos": (7,), "object": (14,)}
    assert np.linalg.norm(o["robot0_eef_quat"]) == pytest.approx(1.0)
    p, _, _ = env.object_pose()
    np.testing.assert_allclose(o["object"][:3], p)
    np.testing.assert_allclose(o["object"][8:11], p - o["robot0_eef_pos"])
    assert o["object"][7] == pytest.approx(env.drawer_opening())
    # the gripper starts open: each finger 4 cm
    np.testing.assert_allclose(o["robot0_gripper_qpos"], [0.04, -0.04], atol=1e-3)


def test_actions_move_the_hand_and_gripper(env):
    o0 = env.reset(seed=1)
    for _ in range(10):
        o, *_ = env.step([1, 0, 0, 0, 0, 0, -1])
    dx = o["robot0_eef_pos"] - o0["robot0_eef_pos"]
    assert 0.12 < dx[0] < 0.22 and abs(dx[1]) < 0.02 and abs(dx[2]) < 0.02  # ~10 x 2 cm
    for _ in range(10):
        o, *_ = env.step([0, 0, 0, 0, 0, 1, -1])
    _, R = env.eef_pose()
    yaw = np.arctan2(R[1, 0], R[0, 0])
    assert 1.0 < yaw < 1.7  # ~10 x 0.15 rad about the vertical
    for _ in range(5):
        o, *_ = env.step([0, 0, 0, 0, 0, 0, 1])
    assert o["robot0_gripper_qpos"][0] < 0.003  # closed on nothing
    for _ in range(5):
        o, *_ = env.step([0, 0, 0, 0, 0, 0, -1])
    assert o["robot0_gripper_qpos"][0] > 0.037


def test_predicates_start_false_and_need_the_real_thing(env):
    env.reset(seed=2)
    assert env.subtask_signals() == {"pick": 0, "place": 0, "close": 0}
    # closing the gripper high above the table and lifting does not count as a pick
    for _ in range(8):
        _, _, _, info = env.step([0, 0, 1, 0, 0, 0, 1])
        assert info["subtask_signals"]["pick"] == 0
    # pushing the drawer shut with the broccoli still on the table is not "close"
    env.reset(seed=2)
    env.data.qpos[env._drawer_q] = 0.0
    env.set_state(env.get_state())
    assert env.drawer_opening() < DrawerEnv.CLOSED_TOL
    assert env.subtask_signals()["close"] == 0


def test_set_state_replays_obs_and_signals(env):
    env.reset(seed=4)
    rng = np.random.default_rng(1)
    states, obs, sigs = [], [], []
    o = env.reset(seed=4)
    for t in range(40):
        states.append(env.get_state())
        obs.append(o)
        sigs.append(env.subtask_signals())
        o, *_ = env.step(np.r_[rng.uniform(-0.5, 0.5, 6), 1.0 if t > 20 else -1.0])
    other = DrawerEnv(seed=99)
    for t in (0, 13, 39):
        o2 = other.set_state(states[t])
        for k in o2:
            np.testing.assert_allclose(o2[k], obs[t][k], atol=1e-10, err_msg=k)
        assert other.subtask_signals() == sigs[t]
    with pytest.raises(ValueError):
        other.set_state(states[0][:-1])


def test_env_args_round_trip(env):
    args = env.env_args()
    assert args["env_name"] == "GiBDrawer" and "env_kwargs" in args
    e2 = DrawerEnv.from_env_args(args, seed=0)
    a, b = env.reset(seed=5), e2.reset(seed=5)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k])
    assert DrawerEnv.SUBTASK_NAMES == ("pick", "place", "close")


def test_render_images():
    e = DrawerEnv(obs="image", seed=0, image_size=32)
    try:
        o = e.reset(seed=0)
    except Exception as exc:  # pragma: no cover - machines without OpenGL
        pytest.skip(f"rendering unavailable: {exc}")
    for k in ("agentview_image", "robot0_eye_in_hand_image"):
        assert o[k].shape == (32, 32, 3) and o[k].dtype == np.uint8
        assert o[k].std() > 5  # not a blank frame
    assert not np.array_equal(o["agentview_image"], o["robot0_eye_in_hand_image"])
    e.close()
    with pytest.raises(ValueError):
        DrawerEnv(obs="rgbd")
