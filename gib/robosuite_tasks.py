"""robosuite's tasks for 01 and 06 (issue #48): the env named by a robomimic file's env_args, its subtask
predicates, and scripted users for NutAssemblySquare (MimicGen's Square, the paper's Table I).

robosuite is an optional extra: it needs mujoco 3.3.x, this project pins mujoco 4.x, so it lives in its own venv
(`make robosuite-venv`, .rs-venv/). Nothing here imports robosuite until an env is made, so the drawer, 02-05 and
the tests run without it (require_robosuite says how to install it).

The env follows robomimic's convention: env_args = {"env_name", "type": 1 (robosuite), "env_kwargs"} as
robosuite.make's keyword arguments. Episode e starts from the state robosuite's own reset draws with
np.random.default_rng(seed) as the env's and its placement samplers' generator, so every policy meets the same
starts (06's pairing).
"""
from __future__ import annotations

import json

import numpy as np

from gib.io import UserError

ROBOSUITE_TYPE = 1   # robomimic's EnvType.ROBOSUITE_TYPE
INSTALL = ("robosuite is not installed in this Python: `make robosuite-venv` builds .rs-venv/ (robosuite 1.5.2, "
           "mujoco 3.3.0; about 2 min), then run this command with .rs-venv/bin/python")
TABLE_Z = 0.82               # robosuite's table top (table_offset z) in NutAssembly and PickPlace
NUT_REST_Z = TABLE_Z + 0.01  # the square nut's centre lying on the table (its plates are 2 cm thick)
LIFT = 0.02                  # "lifted": the object's centre this far above where it rests
SQUARE_KWARGS = dict(robots="Panda", has_renderer=False, has_offscreen_renderer=False, use_camera_obs=False,
                     use_object_obs=True, reward_shaping=False, control_freq=20, ignore_done=True, hard_reset=False)


def _errors_only(record):
    return record.levelno >= 40      # logging.ERROR


def require_robosuite():
    import logging

    # its import-time notes (no private macros file, no robosuite_models, no mink IK: none is used by Square or
    # PickPlaceCan) and per-env notes about absent controller parts: errors only
    logger = logging.getLogger("robosuite_logs")
    if _errors_only not in logger.filters:
        logger.addFilter(_errors_only)
    try:
        import robosuite  # noqa: F401
    except ImportError:
        raise UserError(INSTALL) from None
    return robosuite


def is_robosuite(env_args) -> bool:
    return isinstance(env_args, dict) and env_args.get("type") == ROBOSUITE_TYPE


def square_env_args() -> dict:
    """robomimic's env_args for Square, with the BASIC controller (OSC_POSE deltas, 7-D actions)."""
    require_robosuite()
    from robosuite.controllers import load_composite_controller_config

    cfg = load_composite_controller_config(controller="BASIC", robot="Panda")
    return dict(env_name="NutAssemblySquare", type=ROBOSUITE_TYPE, env_kwargs=dict(SQUARE_KWARGS, controller_configs=cfg))


# ----------------------------------------------------------------------------
# subtask predicates (per task): pure functions of the sim's quantities, so tests can set them by hand
# ----------------------------------------------------------------------------
def on_peg(obj_pos, peg_pos, table_z=TABLE_Z) -> bool:
    """robosuite's NutAssembly.on_peg: the nut's centre within 3 cm of the peg's axis and below 5 cm over the table."""
    return bool(abs(obj_pos[0] - peg_pos[0]) < 0.03 and abs(obj_pos[1] - peg_pos[1]) < 0.03
                and obj_pos[2] < table_z + 0.05)


def square_signals(nut_pos, peg_pos, grasped: bool, hand_dist: float, table_z=TABLE_Z) -> dict:
    """Square's subtasks: pick = the nut held by both finger pads and lifted LIFT over its resting height;
    place = robosuite's own success: on_peg, and the hand's site over 4.2 cm from the nut's centre
    (1 - tanh(10 d) < 0.6). A hand on the handle (5.4 cm out) already meets that, so place can hold before the
    fingers open, as robosuite's success does."""
    pick = bool(grasped and nut_pos[2] > table_z + 0.01 + LIFT)
    place = on_peg(nut_pos, peg_pos, table_z) and bool(1 - np.tanh(10.0 * hand_dist) < 0.6)
    return dict(pick=pick, place=place)


def can_signals(can_pos, grasped: bool, in_bin: bool, hand_dist: float, table_z=TABLE_Z) -> dict:
    """PickPlaceCan's subtasks (measurements/foreign): pick = the can held and lifted 2 cm over the bin floor
    it stood on; place = the can in its target bin and let go (robosuite's success)."""
    return dict(pick=bool(grasped and can_pos[2] > table_z + 0.06), place=bool(in_bin and 1 - np.tanh(10.0 * hand_dist) < 0.6))


# the subtasks whose predicates RobosuiteEnv.subtask_signals computes, per env: 06 reports these, whatever names
# (or none: then 05 records the drawer's) the policy's data carried
TASK_SUBTASKS = {"NutAssemblySquare": ["pick", "place"], "PickPlaceCan": ["pick", "place"]}


def task_subtasks(env_args) -> list:
    name = env_args.get("env_name")
    if name not in TASK_SUBTASKS:
        raise UserError(f"robosuite env {name!r}: 06 has subtask predicates for {' and '.join(TASK_SUBTASKS)} "
                        "only (gib/robosuite_tasks.py)")
    return list(TASK_SUBTASKS[name])


class RobosuiteEnv:
    """A robosuite env behind the drawer env's interface (reset(seed), step -> obs, reward, done, info with
    success and subtask_signals, get_state, close). obs: robosuite's keys plus robomimic's `object`
    (= object-state)."""

    def __init__(self, env_args: dict):
        suite = require_robosuite()
        name = env_args.get("env_name")
        task_subtasks(env_args)
        kw = dict(env_args.get("env_kwargs", {}))
        kw.update(has_renderer=False, has_offscreen_renderer=False, use_camera_obs=False, ignore_done=True,
                  hard_reset=False)   # low-dim rollouts; no model rebuild per episode
        try:
            env = suite.make(name, **kw)
        except Exception as e:   # e.g. robosuite 1.4's controller_configs, or a keyword 1.5 does not take
            raise UserError(f"robosuite {suite.__version__} cannot make {name} from the file's env_args.env_kwargs "
                            f"({e.__class__.__name__}: {str(e).splitlines()[0][:200] if str(e) else ''}): rewrite "
                            "them for robosuite 1.5 (composite controller_configs), or collect the data with it") from None
        self.name, self.env = name, env
        self.sim = self.env.sim
        self.gripper = self.env.robots[0].gripper["right"]
        if name == "NutAssemblySquare":
            self.obj = self.env.nuts[0]
            self.obj_body = self.env.obj_body_id["SquareNut"]
        else:
            self.obj = self.env.objects[self.env.object_id]
            self.obj_body = self.env.obj_body_id[self.obj.name]
        self._obs = None

    def reset(self, seed: int = 0) -> dict:
        g = np.random.default_rng(int(seed))
        self.env.rng = g                                   # the robot's initial-joint noise
        samplers = getattr(self.env.placement_initializer, "samplers", {})
        for s in [self.env.placement_initializer, *samplers.values()]:
            s.rng = g                                      # the objects' placement
        return self._observe(self.env.reset())

    def _observe(self, o):
        o = {k: np.asarray(v, dtype=np.float64) for k, v in o.items()}
        o["object"] = o["object-state"]
        self._obs = o
        return o

    def obj_pos(self):
        return np.array(self.sim.data.body_xpos[self.obj_body])

    def hand_dist(self):
        eef = self.sim.data.site_xpos[self.env.robots[0].eef_site_id["right"]]
        return float(np.linalg.norm(eef - self.obj_pos()))

    def grasped(self) -> bool:
        return bool(self.env._check_grasp(gripper=self.gripper, object_geoms=self.obj))

    def subtask_signals(self) -> dict:
        if self.name == "NutAssemblySquare":
            peg = np.array(self.sim.data.body_xpos[self.env.peg1_body_id])
            return square_signals(self.obj_pos(), peg, self.grasped(), self.hand_dist())
        in_bin = not self.env.not_in_bin(self.obj_pos(), self.env.object_id)
        return can_signals(self.obj_pos(), self.grasped(), in_bin, self.hand_dist())

    def step(self, action):
        o, r, done, _ = self.env.step(np.asarray(action, dtype=np.float64))
        o = self._observe(o)
        success = bool(self.env._check_success())
        return o, float(r), bool(done), dict(success=success, subtask_signals=self.subtask_signals())

    def get_state(self) -> np.ndarray:
        return np.array(self.sim.get_state().flatten())

    def model_xml(self) -> str:
        return self.sim.model.get_xml()

    def close(self):
        self.env.close()


def make_env(env_args):
    if isinstance(env_args, str):
        env_args = json.loads(env_args)
    return RobosuiteEnv(env_args)


# ----------------------------------------------------------------------------
# Square's scripted users (01_collect.py --task square)
# ----------------------------------------------------------------------------
SQUARE_SUBTASKS = ["pick", "place"]
OBS_KEYS = ("robot0_eef_pos", "robot0_eef_quat", "robot0_gripper_qpos", "robot0_joint_pos", "object")   # the drawer's
# kind: the subtask it spoils (labelled 0); every error is followed by the user's recovery, so the demo finishes
# No "askew" kind: robosuite's square peg (half-side 1.6 cm) fits the nut's hole (half-side 2.275 cm) up to
# about 40 degrees of yaw (1.6 * sqrt(2) = 2.26 cm at 45), so a nut lowered 20-35 degrees askew still slid on in 2
# of 4 scripted tries; only near 45 degrees does it jam.
SQUARE_ERRORS = {"missed_grasp": 0, "hesitation": 0, "dropped": 1, "placed_beside": 1}
PEG_TOP = 0.95               # the square peg's top (pegs_arena.xml: centre 0.85, half-height 0.1)
MAX_DEMO_STEPS = 900


def _wrap_angle(a, period=np.pi):
    """a to [-period/2, period/2)."""
    return (a + period / 2) % period - period / 2


def _yaw(q):
    x, y, z, w = q   # robosuite's quaternions are (x, y, z, w)
    return np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def expert_square_style(rng):
    return dict(gain=rng.uniform(1.3, 1.7), noise=0.01, pause=0.0, along=rng.uniform(-0.008, 0.008),
                carry=rng.uniform(1.02, 1.07), tol=0.008)


def lay_square_style(rng):
    """Slower, shakier, pausing: harmless variety ("different" is not "bad")."""
    return dict(gain=rng.uniform(0.7, 1.1), noise=rng.uniform(0.04, 0.08), pause=0.25, along=rng.uniform(-0.012, 0.012),
                carry=rng.uniform(1.0, 1.12), tol=0.012)


class StepLimit(Exception):
    """A scripted demo reached MAX_DEMO_STEPS."""


# Deviation: the paper's Square demos are MimicGen's, by a human expert and lay users; here both are scripted, in
# robosuite's base NutAssemblySquare, with four labelled error kinds (docs/table1.md).
class SquareUser:
    """A scripted SpaceMouse user of Square: drives the hand to waypoints (its gain, low-pass noise, pauses),
    grasps the nut's handle across its width, carries it over the square peg with the nut's hole axis aligned,
    lowers it and lets go. `errors` maps a subtask index to an error kind (SQUARE_ERRORS)."""

    def __init__(self, env: RobosuiteEnv, rng, style, errors=None):
        self.env, self.sim, self.rng, self.s = env, env.sim, rng, style
        self.errors = dict(errors or {})
        self.handle = self.sim.model.site_name2id("SquareNut_handle_site")
        self.peg = np.array(self.sim.data.body_xpos[env.env.peg1_body_id])
        self.noise = np.zeros(3)
        self.checks = {}          # error kind -> whether it happened as labelled (from the sim)
        self.sig = None           # the subtask signals of the current state, once a step has computed them
        self.events = []          # [kind, step where it began, step where the recovery began]
        self.rows = None          # filled by run(): the recording

    # -- the hand --------------------------------------------------------
    def finger_yaw(self):
        m = self.sim.data.site_xmat[self.env.env.robots[0].eef_site_id["right"]].reshape(3, 3)
        return np.arctan2(m[1, 1], m[0, 1])     # the hand's y axis; the fingers close across it

    def step(self, target, grip, yaw=None, zmax=1.0, gain=None, noisy=True):
        o = self.obs
        self.noise = 0.8 * self.noise + 0.2 * self.rng.normal(0.0, self.s["noise"] * 3, 3) if noisy else 0 * self.noise
        a = np.zeros(7)
        a[:3] = np.clip((target - o["robot0_eef_pos"]) / 0.05 * (gain or self.s["gain"]) + self.noise, -1, 1)
        a[2] = np.clip(a[2], -zmax, zmax)
        if yaw is not None:
            a[5] = np.clip(_wrap_angle(yaw - self.finger_yaw()) / 0.5, -1, 1)
        a[6] = grip
        self.record(a)

    def record(self, a):
        r = self.rows
        for k in OBS_KEYS:
            r["obs"][k].append(self.obs[k].astype(np.float32))
        # the signals of the state before this action: the last step's, or (first step) computed here
        sig = self.sig if self.sig is not None else self.env.subtask_signals()
        for k in SQUARE_SUBTASKS:
            r["signals"][k].append(int(sig[k]))
        r["states"].append(self.env.get_state())
        r["actions"].append(a.astype(np.float32))
        self.obs, rew, _, info = self.env.step(a)
        self.sig = info["subtask_signals"]
        r["rewards"].append(rew)
        r["dones"].append(int(info["success"]))
        self.success = info["success"]
        if len(r["actions"]) >= MAX_DEMO_STEPS:
            raise StepLimit

    def go(self, target, grip, yaw=None, tol=None, n=150):
        target = np.asarray(target, float)
        for _ in range(n):
            close = np.linalg.norm(target - self.obs["robot0_eef_pos"]) < (tol or self.s["tol"])
            if close and (yaw is None or abs(_wrap_angle(yaw - self.finger_yaw())) < 0.05):
                break
            self.step(target, grip, yaw)
        if self.rng.random() < self.s["pause"]:          # a lay user's pause between moves: variety, not an error
            self.hold(grip, int(self.rng.integers(3, 10)))

    def hold(self, grip, n, yaw=None):
        for _ in range(n):
            self.step(self.obs["robot0_eef_pos"].copy(), grip, yaw)

    def hesitate(self, grip):
        """Stops and wanders with shaky motion for 1-2 s, then goes on (the drawer's hesitation)."""
        start, centre = len(self.rows["actions"]), self.obs["robot0_eef_pos"].copy()
        far = 0.0
        for _ in range(int(self.rng.integers(20, 40))):
            self.step(centre + self.rng.normal(0, 0.02, 3), grip, gain=0.6)
            far = max(far, float(np.linalg.norm(self.obs["robot0_eef_pos"] - centre)))
        self.events.append(["hesitation", start, len(self.rows["actions"])])
        # as labelled, from the sim: the hand lingered (within 6 cm of where it stopped) and the nut stayed put
        self.checks["hesitation"] = bool(far < 0.06 and not self.env.grasped() and self.env.obj_pos()[2] < NUT_REST_Z + 0.01)

    # -- the subtasks ----------------------------------------------------
    def grasp_point(self):
        hp, c = self.sim.data.site_xpos[self.handle].copy(), self.env.obj_pos()
        bar = np.arctan2(hp[1] - c[1], hp[0] - c[0])
        return hp + self.s["along"] * np.r_[np.cos(bar), np.sin(bar), 0.0], bar

    def pick(self, miss=False):
        p, bar = self.grasp_point()
        p[2] = max(p[2], NUT_REST_Z)
        if miss:   # closes beside the handle (or over it), on air
            side = self.rng.choice([-1, 1]) * self.rng.uniform(0.035, 0.05)
            p = p + side * np.r_[-np.sin(bar), np.cos(bar), 0.0] if self.rng.random() < 0.6 else p + [0, 0, 0.04]
        self.go(p + [0, 0, 0.10], -1, bar)
        if self.errors.get(0) == "hesitation" and not miss and not self.events:
            self.hesitate(-1)
        self.go(p, -1, bar, tol=0.008)
        self.hold(1, 12, bar)
        self.go(self.obs["robot0_eef_pos"] + [0, 0, 0.12], 1)

    def over_peg(self, z, tol, yaw, n=80, settle=1, zmax=1.0, xy=None):
        """Moves the held nut so that its hole's axis meets the peg's top at the peg (or at xy)."""
        xy, ok = self.peg[:2] if xy is None else xy, 0
        for _ in range(n):
            c, (x, y, zq, w) = self.env.obj_pos(), self.obs["SquareNut_quat"]
            axis = np.array([2 * (x * zq + w * y), 2 * (y * zq - w * x), 1 - 2 * (x * x + y * y)])   # the nut's axis
            at_top = c + axis * (PEG_TOP - c[2]) / max(axis[2], 0.5)
            tgt = np.r_[self.obs["robot0_eef_pos"][:2] + xy - at_top[:2], z]
            err = tgt - self.obs["robot0_eef_pos"]
            ok = ok + 1 if np.linalg.norm(err) < tol and abs(_wrap_angle(yaw - self.finger_yaw())) < 0.03 else 0
            if ok >= settle:
                break
            self.step(tgt, 1, yaw, zmax=zmax, gain=1.0, noisy=False)

    def place(self, kind=""):
        yaw = self.finger_yaw() + _wrap_angle(-_yaw(self.obs["SquareNut_quat"]), np.pi / 2)   # the hole square to the peg
        eef = self.obs["robot0_eef_pos"]
        self.go(np.r_[eef[:2], self.s["carry"]], 1)
        if kind == "dropped":     # lets go while carrying; watches it fall
            mid = (eef[:2] + self.peg[:2]) / 2 + self.rng.uniform(-0.03, 0.03, 2)
            self.go(np.r_[mid, self.s["carry"]], 1)
            self.hold(-1, 25)
            return
        if kind == "hesitation":
            self.hesitate(1)
        xy = None
        if kind == "placed_beside":   # sets the nut on the table beside the peg
            xy = self.peg[:2] + np.r_[-self.rng.uniform(0.10, 0.13), self.rng.uniform(-0.03, 0.03)]   # on the robot's side
        self.go(np.r_[self.peg[:2] + (eef[:2] - self.env.obj_pos()[:2]), self.s["carry"]], 1, yaw, tol=0.02)
        self.over_peg(PEG_TOP + 0.09, 0.005, yaw)
        self.over_peg(PEG_TOP + 0.05, 0.002, yaw, settle=4)
        self.over_peg(PEG_TOP - 0.05 if xy is None else NUT_REST_Z + 0.01, 0.006, yaw, zmax=0.2, xy=xy)
        self.hold(-1, 10)
        self.go(self.obs["robot0_eef_pos"] + [0, 0, 0.10], -1)

    def run(self, seed):
        """One demo from env seed `seed`: the recording (robomimic rows, signals) and whether it succeeded."""
        self.rows = dict(obs={k: [] for k in OBS_KEYS}, signals={k: [] for k in SQUARE_SUBTASKS}, states=[],
                         actions=[], rewards=[], dones=[])
        self.obs, self.success, self.sig = self.env.reset(seed), False, None
        self.checks = {}
        try:
            self.hold(-1, 6)                                  # the nut settles on the table
            if self.errors.get(0) == "missed_grasp":
                start = len(self.rows["actions"])
                self.pick(miss=True)
                self.checks["missed_grasp"] = bool(np.abs(self.obs["robot0_gripper_qpos"]).sum() < 0.01
                                                   or self.env.obj_pos()[2] < NUT_REST_Z + 0.005)
                self.hold(-1, 8)
                self.events.append(["missed_grasp", start, len(self.rows["actions"])])
            self.pick()
            kind = self.errors.get(1, "")
            if kind:
                start = len(self.rows["actions"])
                self.place(kind)
                if kind == "dropped":
                    self.checks[kind] = bool(self.env.obj_pos()[2] < NUT_REST_Z + 0.03 and not self.env.grasped())
                elif kind == "placed_beside":    # let go, and the nut is not round the peg
                    self.checks[kind] = bool(not self.env.grasped() and not on_peg(self.env.obj_pos(), self.peg))
                self.events.append([kind, start, len(self.rows["actions"])])
                self.pick()
                self.place()
            else:
                self.place()
            self.hold(-1, 4)
        except StepLimit:   # MAX_DEMO_STEPS reached: the demo ends where it is (kept only if it succeeded)
            pass
        return self.rows, bool(self.success)


def square_plan(n_lay, rng):
    """Each lay demo's errors, {subtask: kind}: one or two bad subtasks, as the drawer's expert-rich lay demos."""
    by_sub = {j: [k for k, v in SQUARE_ERRORS.items() if v == j] for j in range(len(SQUARE_SUBTASKS))}
    plan = []
    for _ in range(n_lay):
        subs = [[0], [1], [0, 1]][rng.choice(3, p=[0.35, 0.35, 0.3])]
        plan.append({j: str(rng.choice(by_sub[j])) for j in subs})
    return plan


def user_rng(ep_seed):
    """The user's generator for the episode whose env start is RobosuiteEnv.reset(ep_seed), as 06 resets: a child of
    ep_seed's SeedSequence, so a user's style and noise are independent of the start (default_rng(ep_seed) for both
    drew them from the same bits before this was fixed; docs/table1.md)."""
    return np.random.default_rng(np.random.SeedSequence(int(ep_seed)).spawn(1)[0])


def collect_square(n_expert, n_lay, seed, bar=None):
    """Square demos in 01's record format. An episode is kept when it succeeds and each planned error happened
    as labelled (checked from the sim); otherwise the same user tries again from a new env seed (a robomimic
    collection keeps its successful demos). Returns (demos, env_args, tries: {operator: episodes tried})."""
    env_args = square_env_args()
    env = RobosuiteEnv(env_args)
    xml = env.model_xml()
    root = np.random.default_rng(seed)
    plan = [("expert", {})] * n_expert + [("lay", e) for e in square_plan(n_lay, root)]
    demos, tries = [], {"expert": 0, "lay": 0}
    for operator, errors in plan:
        for attempt in range(20):
            tries[operator] += 1
            ep_seed = int(root.integers(2**31))
            rng = user_rng(ep_seed)
            style = expert_square_style(rng) if operator == "expert" else lay_square_style(rng)
            user = SquareUser(env, rng, style, errors)
            rows, ok = user.run(ep_seed)
            if ok and all(user.checks.get(k, False) for k in errors.values()):
                break
        else:
            raise UserError(f"the scripted {operator} failed 20 episodes in a row: the robosuite install is broken "
                            "(run its tests: .venv/bin/python -m pytest tests/test_robosuite.py)")
        T = len(rows["actions"])
        good = np.array([0 if j in errors else 1 for j in range(len(SQUARE_SUBTASKS))], np.int64)
        demos.append(dict(
            actions=np.asarray(rows["actions"], np.float32), states=np.asarray(rows["states"]),
            rewards=np.asarray(rows["rewards"]), dones=np.asarray(rows["dones"]),
            obs={k: np.asarray(v, np.float32) for k, v in rows["obs"].items()},
            signals={k: np.asarray(v, np.int64) for k, v in rows["signals"].items()},
            T=T, success=True, operator=operator, good=good, seed=ep_seed, model_file=xml,
            errors=[errors.get(j, "") for j in range(len(SQUARE_SUBTASKS))],
            events=[e for k, a, b in user.events for e in ([int(a), k], [int(b), f"recovers: {k}"])],   # 01's [[t, what]]
            recoveries=[[k, int(a), int(b)] for k, a, b in user.events]))
        if bar is not None:
            bar.update(1)
    env.close()
    return demos, env_args, tries
