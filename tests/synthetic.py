"""A tiny synthetic dataset in the exact robomimic layout of data/demos.hdf5.

It needs no simulator: an end-effector follows a three-phase path (reach the
object and grasp = "pick", carry it to the drawer and release = "place", push
= "close"), with actions equal to the scaled position deltas. Bad subtasks are
planted on chosen demos: their path detours far from the nominal one and their
actions are random, so every method that works should find them.

Used by the tests of stages 02-05; stage 01's own tests use the real task.
"""
from __future__ import annotations

import json

import h5py
import numpy as np

SUBTASKS = ["pick", "place", "close"]
WAYPOINTS = np.array([
    [0.50, 0.00, 0.20],   # start
    [0.55, 0.10, 0.02],   # object (end of pick approach)
    [0.55, 0.10, 0.15],   # lifted: pick done
    [0.45, -0.20, 0.10],  # over the drawer, released: place done
    [0.35, -0.20, 0.10],  # drawer pushed: close done
])


def _segment(a, b, n, rng, noise):
    t = np.linspace(0.0, 1.0, n)[:, None]
    return a + (b - a) * t + rng.normal(0, noise, (n, 3))


def make_demo(rng, bad=(), lengths=(30, 25, 20), incomplete_after=None):
    """One demo. bad: indices of planted bad subtasks. Returns dict of arrays + labels."""
    pts = []
    for j, n in enumerate(lengths):
        if incomplete_after is not None and j >= incomplete_after:
            break
        if j == 0:
            a, b = WAYPOINTS[0], WAYPOINTS[2]
            mid = WAYPOINTS[1]
            seg = np.concatenate([_segment(a, mid, n // 2, rng, 0.002),
                                  _segment(mid, b, n - n // 2, rng, 0.002)])
        else:
            seg = _segment(WAYPOINTS[j + 1], WAYPOINTS[j + 2], n, rng, 0.002)
        if j in bad:  # a detour far from the nominal path
            bump = np.sin(np.linspace(0, np.pi, n))[:, None] * np.array([0.0, 0.25, 0.2])
            seg = seg + bump + rng.normal(0, 0.02, seg.shape)
        pts.append(seg)
    pos = np.concatenate(pts).astype(np.float64)
    T = len(pos)
    bounds = np.cumsum([0] + [len(p) for p in pts])
    act = np.zeros((T, 7), np.float32)
    act[:-1, :3] = np.clip((pos[1:] - pos[:-1]) / 0.05, -1, 1)
    grip = np.full(T, -1.0)
    if len(pts) >= 1:
        grip[lengths[0] // 2: bounds[min(2, len(pts))]] = 1.0
    act[:, 6] = grip
    for j in bad:
        if j < len(pts):
            act[bounds[j]:bounds[j + 1], :6] = rng.uniform(-1, 1, (bounds[j + 1] - bounds[j], 6))
    signals = {s: np.zeros(T, np.int64) for s in SUBTASKS}
    for j in range(len(pts)):
        signals[SUBTASKS[j]][bounds[j + 1] - 1:] = 1
    obj = np.tile(WAYPOINTS[1], (T, 1))
    holding = grip > 0
    obj[holding] = pos[holding]
    drawer = np.full((T, 1), 0.2)
    if len(pts) == 3:
        drawer[bounds[2]:, 0] = np.linspace(0.2, 0.0, T - bounds[2])
    gq = np.where(holding, 0.02, 0.04)[:, None].repeat(2, 1)
    if len(pts) == 3:            # the push: fingers shut on nothing, as the scripted users do
        gq[bounds[2] + 1:] = 0.0005
        act[bounds[2] + 1:, 6] = 1.0
    obs = dict(
        robot0_eef_pos=pos.astype(np.float32),
        robot0_eef_quat=np.tile([1.0, 0, 0, 0], (T, 1)).astype(np.float32),
        robot0_gripper_qpos=gq.astype(np.float32),
        robot0_joint_pos=(np.tile(np.linspace(-1, 1, 7), (T, 1)) + pos[:, :1]).astype(np.float32),
        object=np.concatenate([obj, np.tile([1.0, 0, 0, 0], (T, 1)), drawer], 1).astype(np.float32),
    )
    good = np.array([(-1 if (incomplete_after is not None and j >= incomplete_after)
                      else (0 if j in bad else 1)) for j in range(3)])
    errors = ["planted_detour" if j in bad and good[j] == 0 else "" for j in range(3)]
    return dict(actions=act, obs=obs, signals=signals, good=good, errors=errors, T=T)


def write_synthetic_demos(path, n_good=8, bad_specs=((0,), (1,), (2,)), seed=0,
                          incomplete=(), images=False):
    """Write n_good clean demos then one lay demo per entry of bad_specs.

    bad_specs: tuple of tuples, the bad subtask indices of each lay demo.
    incomplete: indices (into bad_specs) of lay demos that stop after their first bad subtask.
    Returns the list of demo dicts written.
    """
    rng = np.random.default_rng(seed)
    demos = []
    for i in range(n_good):
        L = tuple(int(x) for x in rng.integers([26, 22, 18], [34, 28, 22]))
        d = make_demo(rng, lengths=L)
        d["operator"] = "expert"
        demos.append(d)
    for b, spec in enumerate(bad_specs):
        inc = (max(spec) + 1) if b in incomplete else None
        d = make_demo(rng, bad=spec, incomplete_after=inc)
        d["operator"] = "lay"
        demos.append(d)
    with h5py.File(path, "w") as f:
        data = f.create_group("data")
        data.attrs["total"] = int(sum(d["T"] for d in demos))
        data.attrs["env_args"] = json.dumps({"env_name": "Synthetic", "env_kwargs": {}})
        data.attrs["subtask_names"] = json.dumps(SUBTASKS)
        for i, d in enumerate(demos):
            g = data.create_group(f"demo_{i}")
            g.attrs["num_samples"] = d["T"]
            g.attrs["operator"] = d["operator"]
            g.attrs["gt_subtask_good"] = d["good"]
            g.attrs["gt_errors"] = json.dumps(d["errors"])
            g["actions"] = d["actions"]
            g["states"] = np.zeros((d["T"], 4))
            g["rewards"] = np.zeros(d["T"])
            g["dones"] = np.zeros(d["T"], np.int64)
            for k, v in d["obs"].items():
                g[f"obs/{k}"] = v
            if images:
                g["obs/agentview_image"] = (np.random.default_rng(i).random((d["T"], 84, 84, 3)) * 255).astype(np.uint8)
            for s, v in d["signals"].items():
                g[f"datagen_info/subtask_term_signals/{s}"] = v
        m = f.create_group("mask")
        m["expert"] = np.array([f"demo_{i}" for i, d in enumerate(demos) if d["operator"] == "expert"], dtype="S")
        m["lay"] = np.array([f"demo_{i}" for i, d in enumerate(demos) if d["operator"] == "lay"], dtype="S")
    return demos


def write_foreign_demos(path, n_good=8, bad_specs=((0,), (1,), (1,)), seed=1, action_dim=4):
    """The synthetic demos as someone else's robomimic file (robosuite's key names, issue #35): obs
    robot0_eef_pos, robot0_gripper_qpos, robot0_joint_pos_cos/_sin and object-state (not 01's object), a
    camera, `action_dim`-D actions, NO subtask_names, operator, gt_* or signal attributes, mask/train and
    mask/valid. Two subtasks: pick, then place (the drawer's place and close together).
    Returns the demos and the labels, which the file does not hold (for measuring only)."""
    rng = np.random.default_rng(seed)
    demos = [make_demo(rng, lengths=tuple(int(x) for x in rng.integers([26, 22, 18], [34, 28, 22])))
             for _ in range(n_good)] + [make_demo(rng, bad=spec) for spec in bad_specs]
    names = [f"demo_{i + 1}" for i in range(len(demos))]           # robosuite numbers from 1
    with h5py.File(path, "w") as f:
        data = f.create_group("data")
        data.attrs["total"] = int(sum(d["T"] for d in demos))
        data.attrs["env_args"] = json.dumps({"env_name": "PickPlaceCan", "type": 1, "env_kwargs": {}})
        for n, d in zip(names, demos):
            g = data.create_group(n)
            g.attrs["num_samples"] = d["T"]
            g.attrs["model_file"] = "<mujoco/>"
            a = d["actions"]
            g["actions"] = np.concatenate([a[:, :action_dim - 1], a[:, 6:]], 1)
            g["states"] = np.arange(d["T"] * 5, dtype=np.float64).reshape(d["T"], 5)
            g["rewards"] = np.zeros(d["T"])
            g["dones"] = np.r_[np.zeros(d["T"] - 1), 1].astype(np.int64)
            jp = d["obs"]["robot0_joint_pos"]
            for k, v in dict(robot0_eef_pos=d["obs"]["robot0_eef_pos"], robot0_gripper_qpos=d["obs"]["robot0_gripper_qpos"],
                             robot0_joint_pos_cos=np.cos(jp), robot0_joint_pos_sin=np.sin(jp),
                             **{"object-state": d["obs"]["object"]}).items():
                g[f"obs/{k}"] = v
                g[f"next_obs/{k}"] = np.concatenate([v[1:], v[-1:]])
            g["obs/agentview_image"] = np.zeros((d["T"], 8, 8, 3), np.uint8)
        f["mask/train"] = np.array(names[1:], dtype="S")
        f["mask/valid"] = np.array(names[:1], dtype="S")
    good = [[0 if j in spec else 1 for j in range(3)] for spec in [()] * n_good + list(bad_specs)]
    labels = {n: [g[0], min(g[1], g[2])] for n, g in zip(names, good)}   # pick, place (+ close)
    return demos, labels
