"""The scripted demonstrators of 01_collect.py: an expert and lay users who teleoperate the drawer task.

Paper: "Non-Expert Demonstration Collection": one expert and five lay users with a SpaceMouse. Here
a Demonstrator is a waypoint controller written as a generator of actions, with a Style (speed,
heights, waits, noise); lay users are slower and noisier and make labelled errors (ERROR_KINDS). The
crowd's users (LayUser) keep their habits across their demos. 01_collect.py plans who records which
demo with which errors, records them, labels every subtask and writes the HDF5.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gib import robot
from gib.env import DrawerEnv
from gib.io import SUBTASK_NAMES

# Deviation: the paper's lay users are people with a SpaceMouse whose errors "arose naturally" and
# are not catalogued; here scripted lay users make these six kinds, chosen from what non-expert
# teleoperation produces, so that every error is labelled per subtask.
ERROR_KINDS = {  # which errors a lay user can make in each subtask (cycled, so kinds are balanced)
    0: ["missed_grasp", "pushed_object", "hesitation", "missed_grasp"],
    1: ["dropped", "placed_outside"],
    2: ["partial_close", "partial_close", "hesitation"],
}
ERROR_NAMES = sorted({k for v in ERROR_KINDS.values() for k in v})
MAX_STEPS = 900  # a demonstrator that has not finished by then gives up
# the generator's original chances of giving up after an error (--give-up original)
GIVE_UP_TABLE = 0.25   # after the broccoli ended on the table (dropped, placed_outside)
GIVE_UP_DRAWER = 0.3   # after a partial close


# --config multimodal (issue #32): two good ways to pick, as the paper's left and right pot handles. The hand
# first comes over the broccoli from its far side (+x, away from the robot: mode a) or its near side (-x: mode b),
# this far out, then hovers above it and descends as in every demo. (The hand starts on neither side: a direct
# approach is neither mode.)
GRASP_MODES = {"a": 0.10, "b": -0.10}


def grasp_close_step(grip, pick_end):
    """The step the gripper is told to close for the grasp that picks: the last open-to-closed switch of the
    gripper command grip (T,) before pick_end (the step the pick is done); None if there is none."""
    g = np.asarray(grip)[:pick_end] >= 0          # the env closes the fingers for a command >= 0
    switch = np.flatnonzero(g[1:] & ~g[:-1]) + 1
    return int(switch[-1]) if len(switch) else None


def grasp_mode_of(eef_pos, obj_pos, close_step, window=40):
    """A pick's grasp mode from its end-effector path: the side (a: far, +x; b: near, -x) of the broccoli the
    hand is furthest out on, across the `window` steps before the gripper closes at close_step (see
    grasp_close_step); None if the hand never strays 7 cm to either side (a direct approach: its hand starts
    at most ~6 cm beyond the broccoli). Read from a good pick: an error in the pick (a shove, a grasp of air)
    moves the hand too."""
    lo = max(0, close_step - window)
    dx = np.asarray(eef_pos)[lo:close_step, 0] - np.asarray(obj_pos)[lo:close_step, 0]
    if len(dx) == 0 or np.abs(dx).max() < 0.07:
        return None
    return "a" if dx[np.argmax(np.abs(dx))] > 0 else "b"


def wrap(a):
    return (a + np.pi) % (2 * np.pi) - np.pi


def wrap_half(a):
    """The grasp is symmetric under a half turn: wrap a yaw to [-pi/2, pi/2)."""
    return (a + np.pi / 2) % np.pi - np.pi / 2


# ----------------------------------------------------------------------------
# the demonstrators
# ----------------------------------------------------------------------------
@dataclass
class Style:
    """How one demonstration is performed (all variety is smooth, per episode)."""
    speed: float         # m of hand motion per 20 Hz step
    approach_h: float    # hover height above the broccoli before descending
    carry_h: float       # height of the hand while carrying
    noise: float         # std of the smooth (Ornstein-Uhlenbeck) noise on each step, m
    grasp_wait: int      # steps the gripper is given to close
    release_wait: int    # steps the gripper is given to open
    place_dx: float      # release point offset inside the drawer
    place_dy: float
    push_z: float        # height at which the drawer front is pushed


def expert_style(rng) -> Style:
    return Style(speed=rng.uniform(0.009, 0.013), approach_h=rng.uniform(0.06, 0.10),
                 carry_h=rng.uniform(0.18, 0.21), noise=rng.uniform(0.0006, 0.0012),
                 grasp_wait=int(rng.integers(4, 7)), release_wait=int(rng.integers(3, 6)),
                 place_dx=rng.uniform(-0.01, 0.01), place_dy=rng.uniform(-0.02, 0.02),
                 push_z=rng.uniform(0.035, 0.045))


def lay_style(rng) -> Style:
    """Lay users are slower, noisier and wait longer, even when they do it right."""
    s = expert_style(rng)
    s.speed *= rng.uniform(0.6, 0.85)
    s.noise *= rng.uniform(1.5, 2.5)
    s.grasp_wait += int(rng.integers(1, 5))
    s.release_wait += int(rng.integers(1, 4))
    return s


# ---- the crowd (--config crowd): five lay users (and --n-expert experts), as in the paper's study
# Deviation: the paper does not describe its users' habits or how often each erred; these ranges
# are ours. A user's habits are drawn once (lay_style), each demo varies a little around them,
# and errors are drawn per subtask from the user's own propensity.
CROWD_ERROR_KINDS = {  # as ERROR_KINDS, plus a hesitation during transport (cycled, so kinds stay balanced)
    0: ["missed_grasp", "pushed_object", "missed_grasp", "pushed_object", "hesitation"],
    1: ["dropped", "placed_outside", "dropped", "placed_outside", "hesitation"],
    2: ["partial_close", "partial_close", "hesitation"],
}


@dataclass
class LayUser:
    name: str           # the demos' `operator`: "lay_1" ... "lay_5"
    habits: Style       # persistent: drawn once per user
    propensity: float   # chance of an error in each subtask of one demo


def crowd_users(n_users, error_rate, rng):
    """Draw each lay user's habits and error propensity (mean propensity = error_rate)."""
    return [LayUser(f"lay_{u + 1}", lay_style(rng), float(np.clip(error_rate * rng.uniform(0.5, 1.5), 0, 0.95)))
            for u in range(n_users)]


def user_style(user: LayUser, rng) -> Style:
    """One demo of `user`: the user's habits plus small per-demo variation."""
    h = user.habits
    return Style(speed=h.speed * rng.uniform(0.95, 1.05), approach_h=h.approach_h + rng.uniform(-0.005, 0.005),
                 carry_h=h.carry_h + rng.uniform(-0.005, 0.005), noise=h.noise * rng.uniform(0.9, 1.1),
                 grasp_wait=max(2, h.grasp_wait + int(rng.integers(-1, 2))),
                 release_wait=max(2, h.release_wait + int(rng.integers(-1, 2))),
                 place_dx=h.place_dx + rng.uniform(-0.003, 0.003), place_dy=h.place_dy + rng.uniform(-0.005, 0.005),
                 push_z=h.push_z + rng.uniform(-0.002, 0.002))


# Deviation: the demonstrators are scripted and read the simulator state (a person reads the scene).
def recoveries_of(events) -> list:
    """The errors a demo recovers from, from its events (issue #36's ground truth; labels, never used by a
    mask): [[error kind, error step, recovery step]] for every error event followed by a 'recovers: ...'
    event before the next error or the demo's end. The error step is when the error happens (the
    hesitation starts, the hand closes on air, the shove starts, the broccoli is dropped or released
    outside, the push stops short); the recovery step is when the demonstrator resumes the task's nominal
    motion (moves on, grasps again, re-approaches, re-picks, pushes again). An error the demo gives up
    after has no recovery."""
    out, pending = [], None
    for t, what in events:
        if what in ERROR_NAMES:
            pending = (what, int(t))
        elif what.startswith("recovers:") and pending is not None:
            out.append([pending[0], pending[1], int(t)])
            pending = None
        elif what == "gives up" or what.endswith("demo ends"):
            pending = None
    return out


class Demonstrator:
    """A scripted teleoperator: a waypoint controller written as a generator of actions.

    It steers the controller's target pose (as a human steers a SpaceMouse
    cursor) and decides from the simulator state when a waypoint is reached.
    errors: {subtask index: error kind}; stop_after: number of subtasks attempted.
    give_up: chance of giving up after an error that leaves the broccoli on the table or the drawer
    open (None: GIVE_UP_TABLE and GIVE_UP_DRAWER, the generator's original chances).
    After running, `events` lists (step, what happened), stored per demo and used by the figures.
    """

    def __init__(self, env: DrawerEnv, rng, style: Style, errors=None, stop_after=3, give_up=None, mode=None):
        self.env, self.rng, self.s = env, rng, style
        self.mode = mode            # None, or a grasp mode of GRASP_MODES (--config multimodal)
        self.give_up = give_up
        self.errors = dict(errors or {})
        self.stop_after = stop_after
        self.grip = -1.0
        self.ou = np.zeros(3)
        self.t = 0
        self.events = []
        self.gave_up = False

    # ---- low-level motion -------------------------------------------------
    def action(self, goal, yaw=None, speed=None, shake=0.0):
        """One action moving the target toward `goal` (and yaw), plus smooth noise."""
        env, s = self.env, self.s
        speed = s.speed if speed is None else speed
        tpos, tR = env.target_pose()
        d = np.asarray(goal, dtype=float) - tpos
        n = np.linalg.norm(d)
        step = d * min(1.0, speed / n) if n > 1e-9 else np.zeros(3)
        # smooth noise: the target follows the nominal path plus an Ornstein-Uhlenbeck offset
        # (the offset, not its sum, is what the hand shows, so it never drifts away)
        sigma = s.noise + shake
        ou_prev = self.ou
        self.ou = 0.85 * self.ou + sigma * self.rng.normal(size=3)
        a = np.zeros(7)
        a[:3] = (step + self.ou - ou_prev) / env.POS_SCALE
        # keep the gripper pointing down; turn about the vertical toward `yaw`
        tilt_err = np.cross(tR[:, 2], [0.0, 0.0, -1.0])
        a[3:5] = 0.5 * tilt_err[:2] / env.ROT_SCALE
        if yaw is not None:
            e = wrap(yaw - np.arctan2(tR[1, 0], tR[0, 0]))
            a[5] = np.clip(0.5 * e, -0.08, 0.08) / env.ROT_SCALE
        if shake:
            a[3:6] += shake * 20 * self.rng.normal(size=3)
        a[:6] = np.clip(a[:6], -1, 1)
        a[6] = self.grip
        self.t += 1
        return a

    def move(self, goal, yaw=None, tol=0.008, speed=None, max_steps=120):
        """Go to `goal` (array or callable returning one); True once the hand is within tol."""
        for _ in range(max_steps):
            g = goal() if callable(goal) else goal
            pos, R = self.env.eef_pose()
            yaw_ok = yaw is None or abs(wrap(yaw - np.arctan2(R[1, 0], R[0, 0]))) < 0.06
            if np.linalg.norm(g - pos) < tol and yaw_ok:
                return True
            yield self.action(g, yaw, speed)
        return False

    def hold(self, n, shake=0.0):
        """Stay put for n steps (with shaky wandering when shake > 0)."""
        tpos, _ = self.env.target_pose()
        for _ in range(n):
            yield self.action(tpos, None, shake=shake)

    def hesitate(self):
        """A lay user's long hesitation: 1-2 s of shaky wandering around where it stopped."""
        self.events.append((self.t, "hesitation"))
        center, _ = self.env.target_pose()
        for _ in range(int(self.rng.integers(25, 45))):
            yield self.action(center, None, speed=0.01, shake=0.003)
        self.events.append((self.t, "recovers: moves on"))

    def done(self, j):
        return self.env.subtasks_done()[SUBTASK_NAMES[j]]

    # ---- the three subtasks ------------------------------------------------
    def script(self):
        for j, sub in enumerate((self.pick, self.place, self.close)):
            if j >= self.stop_after or self.gave_up:
                return
            yield from sub()
            if not self.done(j) and not self.gave_up:
                self.gave_up = True  # a subtask that did not succeed ends the demo
                self.events.append((self.t, f"{SUBTASK_NAMES[j]} failed; demo ends"))
        # after the last subtask: back off a little so the fingers leave the drawer
        if self.stop_after >= 3 and not self.gave_up:
            pos, _ = self.env.eef_pose()
            yield from self.move(pos + [-0.03, 0.0, 0.03], None, tol=0.01, max_steps=6)

    def grasp_from_table(self, first_error=None):
        """Hover over the broccoli, descend, close, lift. first_error injects a pick error."""
        env, s, rng = self.env, self.s, self.rng
        obj, yaw, _ = env.object_pose()
        g_yaw = wrap_half(yaw)
        hover = lambda: env.object_pose()[0] + [0.0, 0.0, s.approach_h]  # noqa: E731
        if first_error == "hesitation":  # stops half way to the broccoli
            start, _ = env.eef_pose()
            yield from self.move(lambda: 0.5 * (start + hover()), g_yaw, tol=0.02)
            yield from self.hesitate()
        if first_error == "pushed_object":
            yield from self.shove_object()
            obj, yaw, _ = env.object_pose()
            g_yaw = wrap_half(yaw)
        if self.mode is not None:   # the multimodal set: come in over the broccoli's far or near side
            side = lambda: env.object_pose()[0] + [GRASP_MODES[self.mode], 0.0, s.approach_h + 0.03]  # noqa: E731
            yield from self.move(side, g_yaw, tol=0.015)
        yield from self.move(hover, g_yaw, tol=0.012)
        if first_error == "missed_grasp":
            yield from self.grasp_air(g_yaw)
            obj, yaw, _ = env.object_pose()
            g_yaw = wrap_half(yaw)
            yield from self.move(hover, g_yaw, tol=0.012)
        obj, _, _ = env.object_pose()
        grasp = obj + [0.0, 0.0, rng.uniform(-0.002, 0.008)]
        yield from self.move(grasp, g_yaw, tol=0.005, speed=0.6 * s.speed)
        self.grip = 1.0
        yield from self.hold(s.grasp_wait)
        pos, _ = env.eef_pose()
        yield from self.move(np.array([pos[0], pos[1], s.carry_h]), None, tol=0.015)

    def grasp_air(self, g_yaw):
        """missed_grasp: close on air (too high, or beside the broccoli along its length), lift, reopen."""
        env, rng = self.env, self.rng
        obj, yaw, _ = env.object_pose()
        if rng.random() < 0.5:
            wrong = obj + [0.0, 0.0, rng.uniform(0.045, 0.06)]
        else:
            side = rng.choice([-1.0, 1.0]) * rng.uniform(0.055, 0.065)
            wrong = obj + side * np.array([np.cos(yaw), np.sin(yaw), 0.0])
        yield from self.move(wrong, g_yaw, tol=0.006, speed=0.6 * self.s.speed)
        self.events.append((self.t, "missed_grasp"))
        self.grip = 1.0
        yield from self.hold(self.s.grasp_wait)
        pos, _ = env.eef_pose()
        yield from self.move(pos + [0.0, 0.0, rng.uniform(0.05, 0.08)], None, tol=0.012)
        yield from self.hold(int(rng.integers(3, 8)))  # notices the gripper is empty
        self.grip = -1.0
        yield from self.hold(self.s.release_wait)
        self.events.append((self.t, "recovers: grasps again"))

    def shove_object(self):
        """pushed_object: a wrong, low approach from the side that pushes the broccoli away."""
        env, rng = self.env, self.rng
        obj, yaw, _ = env.object_pose()
        u = rng.choice([-1.0, 1.0]) * np.array([np.cos(yaw), np.sin(yaw), 0.0])
        low = 0.02
        start = obj - 0.09 * u
        start[2] = low
        self.grip = 1.0
        yield from self.move(start + [0, 0, 0.08], None, tol=0.015)
        yield from self.move(start, None, tol=0.008)
        self.events.append((self.t, "pushed_object"))
        end = obj + rng.uniform(0.05, 0.08) * u
        end[2] = low
        yield from self.move(end, None, tol=0.01, speed=0.8 * self.s.speed)
        pos, _ = env.eef_pose()
        yield from self.move(pos + [0.0, 0.0, 0.08], None, tol=0.015)
        self.grip = -1.0
        yield from self.hold(self.s.release_wait)
        self.events.append((self.t, "recovers: re-approaches"))

    def pick(self):
        yield from self.grasp_from_table(first_error=self.errors.get(0))
        self.events.append((self.t, "pick done" if self.done(0) else "pick not done"))

    def release_point(self):
        """Over the part of the open drawer that sticks out of the cabinet."""
        h = self.env.handle_pos()
        x_in = 0.5 * (h[0] + 0.006 + robot.CAB_FRONT_X) + self.s.place_dx
        return np.array([x_in, h[1] + self.s.place_dy, self.s.carry_h])

    def place(self, _retry=False):
        env, s, rng = self.env, self.s, self.rng
        err = None if _retry else self.errors.get(1)
        start, _ = env.eef_pose()
        if err in ("dropped", "hesitation"):
            frac = rng.uniform(0.3, 0.45) if err == "dropped" else 0.5
            yield from self.move(lambda: start + frac * (self.release_point() - start), None, tol=0.02)
            if err == "hesitation":
                yield from self.hesitate()
            else:
                self.events.append((self.t, "dropped"))
                self.grip = -1.0
                yield from self.hold(int(rng.integers(8, 14)))  # watches it fall
                yield from self.recover_from_table()
                return
        if err == "placed_outside":
            yield from self.put_beside_cabinet()
            return
        yield from self.move(self.release_point, None, tol=0.015)
        # lower until the broccoli's bottom is ~1 cm above the drawer floor
        obj, _, _ = env.object_pose()
        pos, _ = env.eef_pose()
        above_obj = pos[2] - obj[2]
        rp = self.release_point()
        rp[2] = env.tray_pos()[2] + robot.OBJ_HALF[2] + 0.01 + above_obj
        yield from self.move(rp, None, tol=0.008, speed=0.7 * s.speed)
        self.grip = -1.0
        yield from self.hold(s.release_wait)
        pos, _ = env.eef_pose()
        yield from self.move(np.array([pos[0], pos[1], s.carry_h]), None, tol=0.015)
        self.events.append((self.t, "place done" if self.done(1) else "place not done"))

    def put_beside_cabinet(self):
        """placed_outside: lowers and releases the broccoli on the table next to the cabinet."""
        env, s, rng = self.env, self.s, self.rng
        h = env.handle_pos()
        spot = np.array([h[0] + rng.uniform(0.02, 0.08), robot.CAB_Y + rng.uniform(0.17, 0.2), s.carry_h])
        yield from self.move(spot, None, tol=0.015)
        obj, _, _ = env.object_pose()
        pos, _ = env.eef_pose()
        spot[2] = robot.OBJ_HALF[2] + 0.012 + (pos[2] - obj[2])
        yield from self.move(spot, None, tol=0.008, speed=0.7 * s.speed)
        self.events.append((self.t, "placed_outside"))
        self.grip = -1.0
        yield from self.hold(s.release_wait)
        pos, _ = env.eef_pose()
        yield from self.move(pos + [0.0, 0.0, 0.08], None, tol=0.015)
        yield from self.hold(int(rng.integers(4, 10)))  # realises the mistake
        yield from self.recover_from_table()

    def recover_from_table(self):
        """After the broccoli ended on the table: re-pick and place it (or give up)."""
        _, _, tilt = self.env.object_pose()
        p = GIVE_UP_TABLE if self.give_up is None else self.give_up  # (the same draw at every p: paired data sets)
        if tilt > 0.35 or self.rng.random() < p:
            self.gave_up = True
            self.events.append((self.t, "gives up"))
            return
        self.events.append((self.t, "recovers: re-picks"))
        yield from self.grasp_from_table()
        if self.env.subtask_signals()["pick"]:
            yield from self.place(_retry=True)

    def close(self):
        env, s, rng = self.env, self.s, self.rng
        err = self.errors.get(2)
        h = env.handle_pos()
        pre = np.array([h[0] - 0.045, h[1], s.carry_h])
        self.grip = 1.0  # closed fingers push the drawer front
        yield from self.move(pre, 0.0, tol=0.015)
        pre[2] = s.push_z
        yield from self.move(pre, 0.0, tol=0.008)
        if err == "hesitation":
            yield from self.hesitate()
            yield from self.move(pre, 0.0, tol=0.01)
        push = np.array([robot.CAB_FRONT_X - 0.006, h[1], s.push_z])
        push_speed = 0.8 * s.speed
        if err == "partial_close":
            open0 = env.drawer_opening()
            stop_at = open0 * rng.uniform(0.35, 0.6)
            for _ in range(100):
                if env.drawer_opening() < stop_at:
                    break
                yield self.action(push, 0.0, push_speed)
            self.events.append((self.t, "partial_close"))
            pos, _ = env.eef_pose()
            yield from self.move(pos + [-0.03, 0.0, 0.06], 0.0, tol=0.012)
            yield from self.hold(int(rng.integers(4, 10)))
            if rng.random() < (GIVE_UP_DRAWER if self.give_up is None else self.give_up):
                self.gave_up = True
                self.events.append((self.t, "gives up"))
                return
            self.events.append((self.t, "recovers: pushes again"))
            h = env.handle_pos()
            pre = np.array([h[0] - 0.04, h[1], s.push_z])
            yield from self.move(pre, 0.0, tol=0.01)
        shut_for = 0
        for _ in range(150):
            shut_for = shut_for + 1 if env.drawer_opening() < env.CLOSED_TOL else 0
            if env.drawer_opening() < 0.003 or shut_for > 4:
                break
            yield self.action(push, 0.0, push_speed)
        yield from self.hold(2)
