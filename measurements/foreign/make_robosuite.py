"""A foreign data set made by robosuite's own tools: PickPlaceCan with scripted, noisy users (issue #35).

Runs in its OWN virtual environment (robosuite 1.5 needs mujoco 3.x; this project pins mujoco 4.x):
measurements/foreign/README.md says how to make it. Nothing of gib/ is imported.

The steps a robosuite user takes:
  1. robosuite.make("PickPlaceCan", robots="Panda") with the BASIC composite controller (OSC_POSE deltas, 7-D
     actions), wrapped in robosuite's DataCollectionWrapper, which writes every episode's MuJoCo states and
     actions to <out>/raw/ep_*/;
  2. robosuite's own gather_demonstrations_as_hdf5 (robosuite/scripts/collect_human_demonstrations.py) turns
     them into <out>/demo.hdf5 (states, actions, model_file; successful demos only, as it keeps);
  3. the steps of robomimic's dataset_states_to_obs.py, written out here because robomimic does not install
     beside robosuite 1.5 without its GPU stack: every demo is reset to its model XML and each recorded state in
     turn, and robosuite's observations are read there. <out>/demos.hdf5 is robomimic's layout: data/demo_i/
     {obs, next_obs, actions, rewards, dones, states}, num_samples, model_file, data.attrs env_args (robomimic's
     {env_name, type 1, env_kwargs}) and total, mask/train and mask/valid (90/10). Obs keys are robosuite's own
     names (object-state, Can_pos, robot0_joint_pos_cos, ...); only robot0_proprio-state, a concatenation of
     the others, is left out.

The users: each demo is one of four scripted users (speed, noise, grasp height, carrying height and pauses
of their own). Some demos carry an injected error, each followed by the user's recovery, so that every demo
still succeeds (robosuite's gather keeps only successful demos, as a real collection does):
  miss_retry      the first grasp closes several centimetres beside the can; the user lifts, opens, retries (pick);
  drop            the can is released while being carried and falls back; the user picks it up again (place);
  place_outside   the can is released over the wrong quarter of the goal bin; the user picks it up again and
                  puts it in the right one (place).
The labels go to <out>/labels.json, which GiB never reads: {demo: {error, subtask_good [pick, place], error_steps}}.

Example (about 10 min on one core):
  MUJOCO_GL=egl ../rs_venv/bin/python measurements/foreign/make_robosuite.py --out data_rs
"""
from __future__ import annotations

import argparse
import hashlib
import json
import os
import shutil
import time

import h5py
import numpy as np
import robosuite as suite
from robosuite.controllers import load_composite_controller_config
from robosuite.scripts.collect_human_demonstrations import gather_demonstrations_as_hdf5
from robosuite.wrappers import DataCollectionWrapper

ENV = "PickPlaceCan"
USERS = [  # gain (speed), action noise, grasp height offset (m), carry height (m), pause probability per waypoint
    dict(gain=1.6, noise=0.05, grasp_dz=0.000, carry=0.22, pause=0.0),
    dict(gain=1.1, noise=0.10, grasp_dz=0.010, carry=0.18, pause=0.3),
    dict(gain=2.0, noise=0.08, grasp_dz=-0.005, carry=0.26, pause=0.1),
    dict(gain=1.3, noise=0.15, grasp_dz=0.005, carry=0.20, pause=0.2),
]
KINDS = ["miss_retry", "drop", "place_outside"]
SUBTASK_OF = {"miss_retry": 0, "drop": 1, "place_outside": 1}


def make_env():
    cfg = load_composite_controller_config(controller="BASIC", robot="Panda")
    kwargs = dict(robots="Panda", controller_configs=cfg, has_renderer=False, has_offscreen_renderer=False,
                  use_camera_obs=False, use_object_obs=True, reward_shaping=False, control_freq=20,
                  ignore_done=True)
    return suite.make(ENV, **kwargs), kwargs


class User:
    """A scripted user: moves its hand towards waypoints with its own gain, smooth noise and pauses."""

    def __init__(self, env, rng, style):
        self.env, self.rng, self.s = env, rng, style
        self.noise = np.zeros(3)
        self.t = 0

    def act(self, obs, target, grip):
        # low-pass noise: a hand that wobbles rather than jitters
        self.noise = 0.8 * self.noise + 0.2 * self.rng.normal(0.0, self.s["noise"] * 3, 3)
        a = np.zeros(7)
        a[:3] = np.clip((target - obs["robot0_eef_pos"]) / 0.05 * self.s["gain"] + self.noise, -1, 1)
        a[6] = grip
        obs, *_ = self.env.step(a)
        self.t += 1
        return obs

    def go(self, obs, target, grip, tol=0.012, max_steps=120):
        target = np.asarray(target, dtype=float) + self.rng.normal(0, 0.004, 3)
        for _ in range(max_steps):
            if np.linalg.norm(target - obs["robot0_eef_pos"]) < tol:
                break
            obs = self.act(obs, target, grip)
        if self.rng.random() < self.s["pause"]:          # a hesitation of a lay user, not an error
            for _ in range(self.rng.integers(3, 10)):
                obs = self.act(obs, obs["robot0_eef_pos"], grip)
        return obs

    def grip(self, obs, grip, n=12):
        for _ in range(n):
            obs = self.act(obs, obs["robot0_eef_pos"], grip)
        return obs

    def pick(self, obs, offset=(0.0, 0.0)):
        c = obs["Can_pos"].copy()
        c[:2] += offset
        obs = self.go(obs, c + [0, 0, 0.12], -1)
        obs = self.go(obs, c + [0, 0, self.s["grasp_dz"]], -1, tol=0.006)
        obs = self.grip(obs, 1)
        return self.go(obs, obs["robot0_eef_pos"] + [0, 0, 0.10], 1)

    def place(self, obs, xy, release_dz=0.12):
        tgt_z = self.env.bin2_pos[2]
        obs = self.go(obs, np.r_[obs["robot0_eef_pos"][:2], tgt_z + self.s["carry"]], 1)
        obs = self.go(obs, np.r_[xy, tgt_z + self.s["carry"]], 1)
        obs = self.go(obs, np.r_[xy, tgt_z + release_dz], 1)
        return self.grip(obs, -1, 10)


def episode(env, rng, style, kind):
    """One demo; returns (error step range or None, whether the scripted error happened as labelled)."""
    obs = env.reset()
    u = User(env, rng, style)
    target = env.target_bin_placements[env.object_id][:2] + rng.uniform(-0.03, 0.03, 2)
    span, ok = None, True
    if kind == "miss_retry":
        a = u.t
        side = rng.choice([-1, 1])
        obs = u.pick(obs, offset=(side * rng.uniform(0.055, 0.07), 0.0))      # closes in front of/behind the can
        ok = np.abs(obs["robot0_gripper_qpos"]).sum() < 0.01                  # shut on nothing: it missed
        obs = u.grip(obs, -1, 8)
        span = [a, u.t]
        obs = u.pick(obs)
    else:
        obs = u.pick(obs)
    if kind == "drop":
        a = u.t
        mid = np.r_[obs["robot0_eef_pos"][:2] + [0.0, rng.uniform(0.05, 0.12)], obs["robot0_eef_pos"][2] + 0.04]
        obs = u.go(obs, mid, 1)
        obs = u.grip(obs, -1, 10)                                             # lets go while carrying
        obs = u.grip(obs, -1, 15)                                             # watches it fall
        ok = obs["Can_pos"][2] < 0.9
        span = [a, u.t]
        obs = u.pick(obs)
    if kind == "place_outside":
        a = u.t
        wrong = env.bin2_pos[:2] + (env.target_bin_placements[env.object_id][:2] - env.bin2_pos[:2]) * [-1, 1]
        obs = u.place(obs, wrong + rng.uniform(-0.02, 0.02, 2), release_dz=0.10)  # the wrong quarter of the bin
        ok = env.not_in_bin(obs["Can_pos"], env.object_id)
        obs = u.go(obs, obs["robot0_eef_pos"] + [0, 0, 0.08], -1)
        span = [a, u.t]
        obs = u.pick(obs)
    obs = u.place(obs, target)
    obs = u.go(obs, obs["robot0_eef_pos"] + [0, 0, 0.12], -1)              # the hand leaves the can
    return span, ok and bool(env._check_success())


def collect(out, n_demos, n_errors, seed):
    raw = os.path.join(out, "raw")
    shutil.rmtree(raw, ignore_errors=True)
    base, kwargs = make_env()
    env = DataCollectionWrapper(base, raw)
    rng = np.random.default_rng(seed)
    plan = [k for k in KINDS for _ in range(n_errors)] + [""] * (n_demos - n_errors * len(KINDS))
    rng.shuffle(plan)
    labels, tries = {}, 0
    for i, kind in enumerate(plan):
        while True:
            tries += 1
            style = USERS[rng.integers(len(USERS))]
            span, ok = episode(env, rng, style, kind)
            ep_dir = env.ep_directory
            key = hashlib.sha1(np.asarray(env._current_task_instance_state).tobytes()).hexdigest()
            env.reset()                                   # flushes the episode to ep_dir
            if ok:
                good = [1, 1]
                if kind:
                    good[SUBTASK_OF[kind]] = 0
                labels[key] = dict(error=kind, subtask_good=good, error_steps=span, user=USERS.index(style))
                break
            shutil.rmtree(ep_dir, ignore_errors=True)     # not what the plan said (or failed): drop it, redo
        print(f"demo {i + 1}/{n_demos}: {kind or 'clean'} (user {labels[key]['user']})", flush=True)
    env.close()
    env_info = json.dumps(dict(env_name=ENV, robots="Panda", controller_configs=kwargs["controller_configs"]))
    gather_demonstrations_as_hdf5(raw, out, env_info)
    return labels, kwargs, tries


def to_robomimic(out, labels_by_state, kwargs, seed):
    """robomimic's dataset_states_to_obs, step by step: obs at every recorded state, rewards, dones."""
    env, _ = make_env()
    src = h5py.File(os.path.join(out, "demo.hdf5"), "r")
    names = sorted(src["data"].keys(), key=lambda n: int(n.split("_")[1]))
    tmp = os.path.join(out, "demos.hdf5.tmp")
    dst = h5py.File(tmp, "w")
    data = dst.create_group("data")
    labels, total = {}, 0
    for name in names:
        g = src["data"][name]
        states, actions, xml = g["states"][()], g["actions"][()], g.attrs["model_file"]
        key = hashlib.sha1(states[0].tobytes()).hexdigest()
        env.reset()
        env.reset_from_xml_string(xml)
        env.sim.reset()
        obs_seq = []
        rewards, dones = [], []
        for t in range(len(states)):
            env.sim.set_state_from_flattened(states[t])
            env.sim.forward()
            o = env._get_observations(force_update=True)
            obs_seq.append({k: np.asarray(v) for k, v in o.items() if k != "robot0_proprio-state"})
            rewards.append(float(env.reward()))
            dones.append(int(env._check_success() or t == len(states) - 1))
        # next_obs[t] = obs[t + 1] (robomimic's layout); the last repeats the last
        d = data.create_group(name)
        for grp, seq in (("obs", obs_seq), ("next_obs", obs_seq[1:] + obs_seq[-1:])):
            for k in obs_seq[0]:
                d.create_dataset(f"{grp}/{k}", data=np.stack([o[k] for o in seq]))
        d.create_dataset("actions", data=actions)
        d.create_dataset("states", data=states)
        d.create_dataset("rewards", data=np.array(rewards))
        d.create_dataset("dones", data=np.array(dones))
        d.attrs["num_samples"] = len(actions)
        d.attrs["model_file"] = xml
        total += len(actions)
        labels[name] = labels_by_state[key]
    ctrl = kwargs["controller_configs"]
    env_kwargs = {k: v for k, v in kwargs.items() if k != "controller_configs"}
    data.attrs["env_args"] = json.dumps(dict(env_name=ENV, type=1, env_kwargs=dict(env_kwargs, controller_configs=ctrl)))
    data.attrs["total"] = total
    rng = np.random.default_rng(seed)
    order = rng.permutation(len(names))
    n_valid = max(1, len(names) // 10)
    for key, ix in (("valid", order[:n_valid]), ("train", order[n_valid:])):
        dst.create_dataset(f"mask/{key}", data=np.array(sorted((names[i] for i in ix),
                                                               key=lambda n: int(n.split("_")[1])), dtype="S"))
    dst.close()
    src.close()
    os.replace(tmp, os.path.join(out, "demos.hdf5"))
    return labels


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--out", default="data_rs", help="folder for raw/, demo.hdf5, demos.hdf5 and labels.json")
    p.add_argument("--demos", type=int, default=40)
    p.add_argument("--errors", type=int, default=5, help="demos per injected error kind")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()
    os.makedirs(args.out, exist_ok=True)
    t0 = time.time()
    by_state, kwargs, tries = collect(args.out, args.demos, args.errors, args.seed)
    labels = to_robomimic(args.out, by_state, kwargs, args.seed)
    with open(os.path.join(args.out, "labels.json"), "w") as f:
        json.dump(dict(robosuite=suite.__version__, env=ENV, seed=args.seed, demos=labels), f, indent=1)
    kinds = {k: sum(v["error"] == k for v in labels.values()) for k in KINDS}
    print(f"robosuite {suite.__version__} {ENV}: {len(labels)} demos ({tries} episodes tried), errors {kinds}; "
          f"wrote {args.out}/demos.hdf5 and {args.out}/labels.json in {time.time() - t0:.0f} s")


if __name__ == "__main__":
    main()
