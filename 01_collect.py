"""Stage 01: collect mixed-quality demonstrations of the drawer task.

Paper: Sec. "Experimental Set-ups" -> "Tasks" (the real-robot drawer task:
pick a broccoli, place it into an open drawer, close the drawer),
"Demonstration Set", "Non-Expert Demonstration Collection" and "Dataset" (D12:
40 expert + 30 lay demos).

The paper's demonstrations come from one expert and five lay users with a
SpaceMouse. Here both are simulated:
  * the expert is a waypoint controller with human-like variety (speed,
    approach and carry height, release point, smooth small noise);
  * a lay user is the same controller, slower and noisier in the subtasks it
    does right (harmless variety: "different" is not "bad"), with labelled
    human errors injected into chosen subtasks. Six kinds of error:
      missed_grasp    pick   closes on air (too high or beside the broccoli), lifts, retries
      pushed_object   pick   wrong approach: comes in low from the side and shoves the broccoli, then re-picks
      hesitation      pick/close stops halfway and wanders with shaky motion for 1-2 s, then goes on
                      (in the crowd also during transport, place)
      dropped         place  opens the gripper during transport; re-picks from the table (or gives up)
      placed_outside  place  releases the broccoli on the table beside the cabinet; re-picks (or gives up)
      partial_close   close  pushes the drawer only part of the way; pushes again (or gives up)
    Some lay demos are incomplete: they stop after subtask 1 or 2. --give-up sets the chance of
    giving up after the last three (the generator's original chances: 0.25 after a drop or a place
    outside, 0.3 after a partial close; the crowd uses 1); a lay user who gives up ends the demo
    there, with the error unrecovered.
Every subtask of a lay demo is labelled from what happened: 1 good, 0 bad
(an injected error, with or without recovery, or an unplanned failure),
-1 never attempted.

Named data sets (--config):
  crowd        (the default) the paper's study: five lay users (operators lay_1 ... lay_5), 60 demos, and
               --n-expert expert demos (0 by default). Each user has persistent habits (speed,
               noise, heights, waits, place point, push height, drawn once; each demo varies a
               little around them) and an error propensity (mean 0.5 per subtask); errors are
               drawn per subtask from it, so some lay demos are error-free, most of the rest have
               one or two bad subtasks. A user gives up after a drop, a place outside or a partial
               close (--give-up 1). Good data is scarce, and errors hurt the policy. Chosen by
               the headroom study (docs/headroom.md).
  expert-rich  40 expert + 30 lay demos from one pool of lay users ("lay"); every lay demo has
               one or two bad subtasks. The expert demos alone are plenty (the paper's Mug-like
               case; the default until the crowd was measured).
  square-d12   robosuite's NutAssemblySquare (MimicGen's Square, the paper's Table I; issue #48), 40 expert + 30
               lay demos, each lay demo with one or two bad subtasks (missed_grasp, hesitation in pick; dropped,
               placed_beside in place), every demo finished; run it with .rs-venv/bin/python (make
               robosuite-venv). The users are gib/robosuite_tasks.py's.
  multimodal   the crowd, with two good ways to pick (issue #32; the paper's "Multimodal Experiment"):
               each demo comes over the broccoli from its far side (grasp mode a) or its near side
               (mode b), 10 cm out, then descends as usual (gib.demonstrators.GRASP_MODES); half the
               demos in each mode. multimodal-unbalanced: 3:1 (--mode-b-share 0.25). The mode is
               drawn apart from the errors, which the users make in either mode.

Reads:  nothing (the MuJoCo scene is built by gib/robot.py, gib/env.py)
Writes: --out (data/demos.hdf5, robomimic layout; see README "Artifact contract"; the multimodal sets add
        each demo's `grasp_mode` attribute and the filter keys mask/mode_a, mask/mode_b),
        figures/collect_paths.png, figures/collect_frames.png (when rendering works),
        figures/collect_users.png (with lay users: the crowd)

Example:
    python 01_collect.py --seed 0 --obs lowdim --out data/demos.hdf5    # the crowd
    python 01_collect.py --config expert-rich --out expert-rich/data/demos.hdf5 --figures figures/expert-rich
    .rs-venv/bin/python 01_collect.py --config square-d12 --out square-d12/data/demos.hdf5   # robosuite (#48)
"""

import argparse
import json
import os
from pathlib import Path
import time
from collections import Counter

import numpy as np

from gib.demonstrators import (CROWD_ERROR_KINDS, ERROR_KINDS, ERROR_NAMES, MAX_STEPS, Demonstrator, crowd_users,
                               expert_style, lay_style, recoveries_of, user_style)
from gib.env import DrawerEnv
from gib import names
from gib.provenance import made_with_json
from gib.io import (HelpFormatter, IMAGE_KEYS, SUBTASK_NAMES, UserError, atomic_path, check_paths, check_range, is_lay, run_cli,
                    signal_bounds)
from gib.progress import progress_bar

# ----------------------------------------------------------------------------
# recording
# ----------------------------------------------------------------------------
def record(env: DrawerEnv, demo: Demonstrator, seed: int):
    """Run one demonstrator episode; return arrays in the HDF5 layout, or None if nothing was done."""
    obs = env.reset(seed=seed)
    rows = {k: [] for k in ("actions", "states", "rewards", "dones")}
    obs_rows = {k: [] for k in obs}
    sig_rows = {k: [] for k in SUBTASK_NAMES}
    info = {"success": False}
    for action in demo.script():
        for k, v in obs.items():
            obs_rows[k].append(v)
        for k, v in env.subtask_signals().items():
            sig_rows[k].append(v)
        rows["states"].append(env.get_state())
        rows["actions"].append(action)
        obs, r, _, info = env.step(action)
        rows["rewards"].append(r)
        rows["dones"].append(int(info["success"]))
        if len(rows["actions"]) >= MAX_STEPS:
            demo.gave_up = True
            break
    T = len(rows["actions"])
    out = {k: np.asarray(v) for k, v in rows.items()}
    out["actions"] = out["actions"].astype(np.float32)
    out["obs"] = {k: np.asarray(v, dtype=np.uint8 if k in IMAGE_KEYS else np.float32) for k, v in obs_rows.items()}
    out["signals"] = {k: np.asarray(v, dtype=np.int64) for k, v in sig_rows.items()}
    out["T"] = T
    out["success"] = bool(info["success"])
    return out


def label(rec, demo: Demonstrator):
    """gt_subtask_good and gt_errors from what was injected and what the predicates saw."""
    good, errs = [], []
    bounds = signal_bounds(rec["signals"], SUBTASK_NAMES, rec["T"])   # MimicGen's convention, as 03 --source env
    attempted_until = rec["T"]
    for j, name in enumerate(SUBTASK_NAMES):
        start, end = bounds[j]
        reached = bool(np.any(rec["signals"][name][start:end]))
        if j >= demo.stop_after or start >= attempted_until or (start >= rec["T"] - 1 and not reached):
            good.append(-1)
            errs.append("")
            continue
        if j in demo.errors:
            good.append(0)
            errs.append(demo.errors[j])
        elif not reached:
            good.append(0)
            errs.append("failed")
        else:
            good.append(1)
            errs.append("")
        if not reached:
            attempted_until = end  # nothing after a failed subtask was attempted
    return np.array(good, dtype=np.int64), errs


def lay_plan(n_lay, rng):
    """Which subtasks each lay user gets wrong, with which error, and where incomplete demos stop.

    About a third of the lay demos have two bad subtasks, the rest one (30 demos -> ~40 bad
    subtasks, so --rho 40 is the natural setting later); about a fifth stop early.
    """
    singles = [(0,), (1,), (2,)]
    pairs = [(0, 1), (0, 2), (1, 2)]
    n_two = round(n_lay / 3)
    specs = [pairs[i % 3] for i in range(n_two)] + [singles[i % 3] for i in range(n_lay - n_two)]
    rng.shuffle(specs)
    counters = {j: int(rng.integers(len(k))) for j, k in ERROR_KINDS.items()}
    plan = []
    for i, bad in enumerate(specs):
        errors = {}
        for j in bad:
            errors[j] = ERROR_KINDS[j][counters[j] % len(ERROR_KINDS[j])]
            counters[j] += 1
        stop_after = 3
        if max(bad) < 2 and rng.random() < 0.3:  # an incomplete demo: stops after its bad subtask
            stop_after = max(bad) + 1
        plan.append((errors, stop_after))
    return plan


def grasp_modes(n, share_b, seed):
    """Each demo's grasp mode for --mode-b-share: round(n * share_b) demos in mode b, the rest in a, in an
    order drawn from a generator of its own, so that the users' plan and the episodes are those of the
    same --seed without modes. None: no modes."""
    if share_b is None:
        return None
    modes = np.array(["b"] * int(round(n * share_b)) + ["a"] * (n - int(round(n * share_b))))
    np.random.default_rng([seed, 32]).shuffle(modes)
    return [str(m) for m in modes]


def crowd_plan(users, n_lay, rng):
    """(user, errors, stop_after) for each of n_lay crowd demos, split as evenly as possible over the users.

    Each subtask of a demo is bad with the user's propensity p: so some demos are error-free,
    most of the rest have one bad subtask and a few two (a third is dropped at random: nobody
    botches all three). Incomplete demos stop after their bad subtask, as in lay_plan.
    """
    counters = {j: int(rng.integers(len(k))) for j, k in CROWD_ERROR_KINDS.items()}
    plan = []
    for u, user in enumerate(users):
        for _ in range(n_lay // len(users) + (u < n_lay % len(users))):
            bad = [j for j in range(3) if rng.random() < user.propensity]
            if len(bad) == 3:
                bad.pop(int(rng.integers(3)))
            errors = {}
            for j in bad:
                errors[j] = CROWD_ERROR_KINDS[j][counters[j] % len(CROWD_ERROR_KINDS[j])]
                counters[j] += 1
            stop_after = 3
            if bad and max(bad) < 2 and rng.random() < 0.3:
                stop_after = max(bad) + 1
            plan.append((user, errors, stop_after))
    return plan


# ----------------------------------------------------------------------------
# writing
# ----------------------------------------------------------------------------
def write_hdf5(path, demos, env_args, users=(), subtask_names=SUBTASK_NAMES):
    import h5py

    need = sum(np.asarray(d[k]).nbytes for d in demos for k in ("actions", "states", "rewards", "dones")) + sum(
        np.asarray(v).nbytes for d in demos for v in [*d["obs"].values(), *d["signals"].values()])   # an upper bound
    with atomic_path(path, need) as tmp:
        with h5py.File(tmp, "w") as f:
            data = f.create_group("data")
            data.attrs["total"] = int(sum(d["T"] for d in demos))
            data.attrs["env_args"] = json.dumps(env_args)
            data.attrs["subtask_names"] = json.dumps(list(subtask_names))
            data.attrs["made_with"] = made_with_json()   # the versions and lock that wrote it (gib/provenance.py)
            if users:  # the crowd's users: their habits and error propensity (absent in the expert-rich set)
                data.attrs["lay_users"] = json.dumps({u.name: dict(propensity=u.propensity, **vars(u.habits))
                                                      for u in users})
            for i, d in enumerate(demos):
                g = data.create_group(f"demo_{i}")
                g.attrs["num_samples"] = int(d["T"])
                g.attrs["operator"] = d["operator"]
                g.attrs["gt_subtask_good"] = d["good"]
                g.attrs["gt_errors"] = json.dumps(d["errors"])
                g.attrs["seed"] = int(d["seed"])
                g.attrs["events"] = json.dumps(d["events"])
                g.attrs["gt_recoveries"] = json.dumps(d["recoveries"])   # [[kind, error step, recovery step]]
                if d.get("mode"):
                    g.attrs["grasp_mode"] = d["mode"]                      # "a" or "b" (--config multimodal)
                if d.get("model_file"):
                    g.attrs["model_file"] = d["model_file"]                # robosuite's MJCF, as robomimic keeps it
                g.create_dataset("actions", data=d["actions"])
                g.create_dataset("states", data=d["states"])
                g.create_dataset("rewards", data=d["rewards"].astype(np.float64))
                g.create_dataset("dones", data=d["dones"].astype(np.int64))
                for k, v in d["obs"].items():
                    kw = dict(compression="gzip", compression_opts=4) if k in IMAGE_KEYS else {}
                    g.create_dataset(f"obs/{k}", data=v, **kw)
                for k, v in d["signals"].items():
                    g.create_dataset(f"datagen_info/subtask_term_signals/{k}", data=v)
            m = f.create_group("mask")
            m.create_dataset("expert", data=np.array([f"demo_{i}" for i, d in enumerate(demos)
                                                      if d["operator"] == "expert"], dtype="S"))
            m.create_dataset("lay", data=np.array([f"demo_{i}" for i, d in enumerate(demos)
                                                   if is_lay(d["operator"])], dtype="S"))
            for mode in sorted({d["mode"] for d in demos if d.get("mode")}):   # mask/mode_a, mask/mode_b
                m.create_dataset(f"mode_{mode}", data=np.array([f"demo_{i}" for i, d in enumerate(demos)
                                                               if d.get("mode") == mode], dtype="S"))
            for u in users:  # robomimic filter keys per lay user: mask/lay_1 ... mask/lay_5
                m.create_dataset(u.name, data=np.array([f"demo_{i}" for i, d in enumerate(demos)
                                                        if d["operator"] == u.name], dtype="S"))


# ----------------------------------------------------------------------------
# the stage
# ----------------------------------------------------------------------------
# Named data sets (make reproduce CONFIG=...); a flag given explicitly overrides its config's value.
CONFIGS = {
    # the paper's D12 counts: 40 expert + 30 lay demos from one pool of lay users, every lay demo
    # with >= 1 bad subtask (the Mug-like case: the expert demos alone are plenty)
    "expert-rich": dict(n_expert=40, n_lay=30, lay_users=0, error_rate=None, give_up=None),
    # the paper's study: five lay users with their own habits and error propensity, good data scarce.
    # Deviation: no expert demos, and a user gives up after an unrecovered drop, place outside or partial
    # close (--give-up 1): the only composition that left room for subtask curation (docs/headroom.md).
    "crowd": dict(n_expert=0, n_lay=60, lay_users=5, error_rate=0.5, give_up=1.0),
    # issue #32: the crowd, each demo in one of two grasp modes (balanced, and 3:1)
    "multimodal": dict(n_expert=0, n_lay=60, lay_users=5, error_rate=0.5, give_up=1.0, mode_b_share=0.5),
    "multimodal-unbalanced": dict(n_expert=0, n_lay=60, lay_users=5, error_rate=0.5, give_up=1.0,
                                  mode_b_share=0.25),
    # issue #48: robosuite's NutAssemblySquare (MimicGen's Square), the paper's D12 counts: 40 expert + 30 lay
    # Deviation: scripted users in robosuite's base task, not MimicGen's human demos (docs/table1.md)
    # demos, every lay demo with one or two bad subtasks (gib/robosuite_tasks.py; needs .rs-venv)
    "square-d12": dict(task="square", n_expert=40, n_lay=30, lay_users=0, error_rate=None, give_up=None),
}


def give_up_arg(text):
    """--give-up: a chance (checked in main), or 'original' (the generator's first chances)."""
    if text == "original":
        return text
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is neither a chance in [0, 1] nor 'original'") from None


def build_parser():
    p = argparse.ArgumentParser(
        description="Stage 01: collect expert and simulated lay-user demonstrations of the drawer task "
                    "into a robomimic-layout HDF5 (data/demos.hdf5).",
        formatter_class=HelpFormatter)
    p.add_argument("--config", default="crowd", choices=sorted(CONFIGS),
                   help="named data set: " + "; ".join(
                       f"{k}: {v['n_expert']} expert + {v['n_lay']} lay demos"
                       + (f" from {v['lay_users']} users, error rate {v['error_rate']:g}" if v["lay_users"] else "")
                       + (f", grasp mode b in a share {v['mode_b_share']:g} of them" if v.get("mode_b_share") is not None
                          else "") for k, v in CONFIGS.items()))
    p.add_argument("--n-expert", type=int, default=None, help="number of expert demos (successful ones kept); "
                                                              "None: --config's")
    p.add_argument("--n-lay", type=int, default=None,
                   help="number of lay-user demos; None: --config's. With --lay-users 0 each has >= 1 bad "
                        "subtask; with users they are split evenly over them")
    p.add_argument("--lay-users", type=int, default=None,
                   help="lay users with persistent habits (operators lay_1 ...); 0: one pool 'lay' "
                        "(the expert-rich generator); None: --config's")
    p.add_argument("--error-rate", type=float, default=None,
                   help="with --lay-users > 0: the users' mean chance of an error per subtask; None: --config's")
    p.add_argument("--give-up", type=give_up_arg, default=None, metavar="{P,original}",
                   help="chance P that a lay user gives up (the demo ends) after dropping the broccoli, placing it "
                        "outside or closing the drawer part way, instead of recovering; 'original': the "
                        "generator's first chances, 0.25 (broccoli on the table) and 0.3 (drawer left open); "
                        "None: --config's (crowd 1, expert-rich original). The same random draw decides at every "
                        "value, so two values on one --seed differ only after these errors")
    p.add_argument("--mode-b-share", type=float, default=None,
                   help="grasp modes (issue #32): the share of demos that pick in mode b (near side), the rest in "
                        "mode a (far side); None: --config's (none for crowd and expert-rich: one way to pick)")
    p.add_argument("--seed", type=int, default=0, help="seed of the whole collection (deterministic)")
    p.add_argument("--obs", default="lowdim", choices=["lowdim", "image"],
                   help="low-dim observations only, or also two camera streams (--image-size)")
    p.add_argument("--out", default=None, help="output HDF5 file (default: data/demos.hdf5, with a token per setting "
                   "that differs from the default, gib.names: --seed 101 -> data/demos_seed101.hdf5)")
    p.add_argument("--figures", default="figures", help="folder for collect_paths.png and collect_frames.png "
                                                        "('' to skip figures); a variant run's default is figures/<out name>/")
    p.add_argument("--image-size", type=int, default=84, help="camera image size with --obs image")
    return p


def resolve_config(args):
    """Fill the flags left at None from --config."""
    cfg = CONFIGS[args.config]
    given_rate = getattr(args, "error_rate", None) is not None
    for k in ("n_expert", "n_lay", "lay_users", "error_rate", "give_up", "mode_b_share"):
        if getattr(args, k, None) is None:
            setattr(args, k, cfg.get(k))
    if args.lay_users and args.error_rate is None:  # users on top of the expert-rich config: the crowd's rate
        args.error_rate = CONFIGS["crowd"]["error_rate"]
    if given_rate and not args.lay_users:
        raise UserError(f"--error-rate {args.error_rate} needs --lay-users > 0 (the expert-rich generator plans "
                        "one or two bad subtasks per lay demo instead)")
    return args


COLLECT_SKIP = ("out", "figures", "config")   # the config is named first; the figures never change the data


def default_out(args) -> str:
    """data/demos[_config-<name>][_<token>...].hdf5: each flag that differs from its --config's value (gib.names)."""
    reference = build_parser().parse_args(["--config", args.config])
    resolve_config(reference)
    n = argparse.Namespace(**vars(args))
    n.image_size = n.image_size if args.obs == "image" else reference.image_size   # read only with --obs image
    tag = names.join([], [f"config-{args.config}" if args.config != "crowd" else "",
                          *names.tokens(build_parser(), n, COLLECT_SKIP, reference)])
    return f"data/demos{'_' * bool(tag)}{tag}.hdf5"


def collect_square(args):
    """Square in robosuite (issue #48): the scripted expert and lay users of gib/robosuite_tasks.py."""
    from gib.robosuite_tasks import SQUARE_SUBTASKS, collect_square as collect, require_robosuite

    require_robosuite()
    if args.lay_users or args.obs != "lowdim" or args.mode_b_share is not None:
        raise UserError("--config square-d12 collects low-dim demos from one pool of lay users: leave out "
                        "--lay-users, --obs image and --mode-b-share")
    check_paths({}, {"--out": args.out})
    t0 = time.time()
    bar = progress_bar(total=args.n_expert + args.n_lay, desc="collecting Square", unit="demo")
    demos, env_args, tries = collect(args.n_expert, args.n_lay, args.seed, bar)
    bar.close()
    write_hdf5(args.out, demos, env_args, subtask_names=SQUARE_SUBTASKS)
    kinds = Counter(e for d in demos for e in d["errors"] if e)
    print(f"wrote {args.out}: {len(demos)} Square demos ({args.n_expert} expert, {args.n_lay} lay), "
          f"{sum(d['T'] for d in demos)} steps in {time.time() - t0:.0f} s; bad subtasks by kind: "
          + ", ".join(f"{k} {v}" for k, v in sorted(kinds.items())))
    for who, n in (("expert", args.n_expert), ("lay", args.n_lay)):   # kept: succeeded, and each error as labelled
        T = [d["T"] for d in demos if d["operator"] == who]
        if T:
            print(f"{who}: {n} of {tries[who]} episodes kept ({n / tries[who]:.0%}); length {np.mean(T):.0f} +- "
                  f"{np.std(T):.0f} steps (min {min(T)}, max {max(T)})")
    return demos


def main(args):
    resolve_config(args)
    if args.out is None:
        args.out = default_out(args)
    args.figures = names.figures_folder("figures", args.figures, Path(args.out).stem, "demos", args.out)
    if not (0 <= args.n_expert <= 100000 and 0 <= args.n_lay <= 100000):
        raise UserError(f"--n-expert {args.n_expert} / --n-lay {args.n_lay}: counts must be in [0, 100000]")
    if args.n_expert + args.n_lay == 0:
        raise UserError("--n-expert and --n-lay are both 0: nothing to collect")
    check_range("lay_users", args.lay_users, 0, 100)
    if args.lay_users and args.n_lay < args.lay_users:
        raise UserError(f"--n-lay {args.n_lay} is fewer than --lay-users {args.lay_users}: every user needs a demo")
    if args.lay_users:
        check_range("error_rate", args.error_rate, 0.0, 0.95, what="a chance per subtask")
    if args.give_up not in (None, "original"):
        check_range("give_up", args.give_up, 0.0, 1.0, what="a chance, or 'original'")
    give_up = None if args.give_up == "original" else args.give_up  # None: the original chances
    if args.mode_b_share is not None:
        check_range("mode_b_share", args.mode_b_share, 0.0, 1.0, what="a share of the demos")
    check_range("image_size", args.image_size, 16, 1024, what="pixels; the paper uses 84")
    check_range("seed", args.seed, 0, 2**32 - 1)
    if args.out and not Path(args.out).is_dir() and Path(args.out).suffix.lower() not in (".hdf5", ".h5"):
        raise UserError(f"--out {args.out}: the demonstrations are a robomimic HDF5 file; end the path in .hdf5")
    if CONFIGS[args.config].get("task") == "square":
        return collect_square(args)
    figs = args.figures
    check_paths({}, {"--out": args.out, "--figures collect_paths.png": figs and os.path.join(figs, "collect_paths.png"),
                     "--figures collect_frames.png": figs and os.path.join(figs, "collect_frames.png"),
                     "--figures collect_users.png": os.path.join(figs, "collect_users.png") if figs and args.lay_users
                     else None})

    env = DrawerEnv(obs=args.obs, seed=args.seed, image_size=args.image_size)
    root = np.random.default_rng(args.seed)
    plan_rng = np.random.default_rng(root.integers(2**31))
    if args.lay_users:  # the crowd: users with habits; (user, errors, stop_after) per demo
        users = crowd_users(args.lay_users, args.error_rate, plan_rng)
        plan = crowd_plan(users, args.n_lay, plan_rng)
    else:  # one pool of lay users (the expert-rich generator, unchanged)
        users = []
        plan = [(None, errors, stop_after) for errors, stop_after in lay_plan(args.n_lay, plan_rng)]
    ep_seeds = iter(root.integers(2**31, size=10 * (args.n_expert + args.n_lay) + 100))
    modes = grasp_modes(args.n_expert + args.n_lay, args.mode_b_share, args.seed)   # None: one way to pick
    demos, expert_tries, expert_ok = [], 0, 0
    t0 = time.time()
    bar = progress_bar(total=args.n_expert + args.n_lay, desc="collecting", unit="demo")
    while sum(d["operator"] == "expert" for d in demos) < args.n_expert:
        seed = int(next(ep_seeds))
        rng = np.random.default_rng(seed)
        demo = Demonstrator(env, rng, expert_style(rng), mode=modes and modes[len(demos)])
        rec = record(env, demo, seed)
        expert_tries += 1
        if expert_tries > 3 * args.n_expert + 10:
            raise UserError(f"the expert failed {expert_tries - expert_ok} of {expert_tries} episodes: "
                            "the environment is broken (run the tests: make test)")
        if not rec["success"]:
            continue  # like robomimic's expert sets, only successful expert demos are kept
        expert_ok += 1
        rec.update(operator="expert", good=np.ones(3, np.int64), errors=[""] * 3, seed=seed, events=demo.events,
                   recoveries=[], mode=demo.mode)
        demos.append(rec)
        bar.update(1)
    for user, errors, stop_after in plan:
        seed = int(next(ep_seeds))
        rng = np.random.default_rng(seed)
        style = user_style(user, rng) if user else lay_style(rng)
        demo = Demonstrator(env, rng, style, errors=errors, stop_after=stop_after, give_up=give_up,
                            mode=modes and modes[len(demos)])
        rec = record(env, demo, seed)
        good, errs = label(rec, demo)
        rec.update(operator=user.name if user else "lay", good=good, errors=errs, seed=seed, events=demo.events,
                   recoveries=recoveries_of(demo.events), mode=demo.mode)
        demos.append(rec)
        bar.update(1)
    bar.close()
    elapsed = time.time() - t0

    write_hdf5(args.out, demos, env.env_args(), users)

    # ---- summary ---------------------------------------------------------
    steps = sum(d["T"] for d in demos)
    lay = [d for d in demos if is_lay(d["operator"])]
    kinds = Counter(e for d in lay for e, g in zip(d["errors"], d["good"]) if g == 0)
    n_bad = sum(int((d["good"] == 0).sum()) for d in lay)
    n_never = sum(int((d["good"] == -1).sum()) for d in lay)
    exp_T = [d["T"] for d in demos if d["operator"] == "expert"]
    print(f"wrote {args.out}: {len(demos)} demos ({args.n_expert} expert, {len(lay)} lay), {steps} steps "
          f"in {elapsed:.1f} s ({steps / max(elapsed, 1e-9):.0f} steps/s incl. scripting)")
    if exp_T:
        print(f"expert: success {expert_ok}/{expert_tries} = {expert_ok / expert_tries:.1%} of episodes; "
              f"length {np.mean(exp_T):.0f} +- {np.std(exp_T):.0f} steps (min {min(exp_T)}, max {max(exp_T)})")
    if lay:
        print(f"lay: {n_bad} bad subtasks, {n_never} never attempted, "
              f"{sum(int((d['good'] == -1).any()) for d in lay)} incomplete demos, "
              f"{sum(d['success'] for d in lay)} of {len(lay)} finish the task; bad subtasks by kind:")
        for k, v in sorted(kinds.items()):
            print(f"    {k:16s} {v}")
    for u in users:
        mine = [d for d in lay if d["operator"] == u.name]
        n_bad = [int((d["good"] == 0).sum()) for d in mine]
        print(f"{u.name}: {len(mine)} demos, propensity {u.propensity:.2f}, speed {u.habits.speed * 1000:.1f} mm/step; "
              f"error-free {n_bad.count(0)}, one bad subtask {n_bad.count(1)}, two {n_bad.count(2)}, "
              f"{sum(d['success'] for d in mine)} finish")
    n_good = sum(int((d["good"] == 1).all()) for d in demos)
    print(f"demos with no bad subtask (the Oracle's 'Only Good'): {n_good} of {len(demos)}")
    if modes:
        for mode in ("a", "b"):
            mine = [d for d in demos if d["mode"] == mode]
            print(f"grasp mode {mode}: {len(mine)} demos, {sum(int((d['good'] == 1).all()) for d in mine)} error-free, "
                  f"{sum(int(d['good'][0] == 1) for d in mine)} good picks, {sum(d['success'] for d in mine)} finish")
    if args.figures:
        from gib.figures import plot_collect_frames, plot_collect_paths

        plot_collect_paths(demos, os.path.join(args.figures, "collect_paths.png"), ERROR_NAMES)
        print(f"wrote {os.path.join(args.figures, 'collect_paths.png')}")
        if users:
            from gib.figures import plot_collect_users

            plot_collect_users(demos, os.path.join(args.figures, "collect_users.png"))
            print(f"wrote {os.path.join(args.figures, 'collect_users.png')}")
        # show a lay demo with two errors if there is one (else any lay demo)
        shown = max(lay, key=lambda d: (int((d["good"] == 0).sum()), d["success"]), default=None)
        if shown is not None:
            try:
                plot_collect_frames(env, shown, os.path.join(args.figures, "collect_frames.png"), ERROR_NAMES)
                print(f"wrote {os.path.join(args.figures, 'collect_frames.png')}")
            except Exception as e:  # no OpenGL: the dataset is still complete
                print(f"skipped collect_frames.png: rendering failed ({e.__class__.__name__}: {e})")
    env.close()
    return demos


if __name__ == "__main__":
    run_cli(main, build_parser())
