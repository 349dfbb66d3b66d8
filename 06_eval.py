"""Stage 06: roll out a trained policy in the env its data names (the drawer, or robosuite); the paper's table.

Paper: "Experiments and Results" -> "Simulation Results" (Table I), "Real-World
Results" (Table II: success of each subtask and of the full task), "Tuning
Hyperparameter rho" (Fig. 5).

This file evaluates (the paper's evaluation); its three report modes call gib/report.py.
  evaluate   --policy runs/policy_<m>_s<s>.pt --episodes 100 (default --out results/eval_<m>_s<s>.json: the
             policy's name, gib/names.py)
             Batched, paired rollouts: episode e starts from env seed 10_000 + e (skipping
             collection seeds) and draws its sampler noise from its own generator, and the
             network is called on blocks of EVAL_BLOCK rows, so every policy meets the same
             starts and noise and an episode's outcome does not depend on --episodes.
             A subtask counts only in order: pick; place after pick; close after place.
             The full task is the environment's success (pick, place, drawer shut over the
             released broccoli). --video PATH.gif also records episode 0.
             A policy whose env_args name robosuite (robomimic's type 1: Square, PickPlaceCan) is rolled
             out in robosuite, with its seeded starts and its own subtask predicates (gib/robosuite_tasks.py); run
             it with .rs-venv/bin/python (make robosuite-venv: robosuite needs mujoco 3.3.x).
  (reports: gib/report.py)
  summarize  --summarize results/   -> results/table.md (methods x subtasks, mean +- std over
             seeds, each seed, GiB minus each method with a 95% paired bootstrap interval
             over seeds and episodes) and figures/success.png
  rho sweep  --rho-sweep results/rho/ --out figures/rho_sweep.png  (evals named
             eval_gib_rho<r>_s<s>.json): full-task success against rho; --detect data/ also
             marks GiB's default rho and the number of bad subtasks (labels, measuring only)
  learning   --learning-curve lc/results/ --out figures/learning_curve.png: full-task success
             against training steps, and the smallest budget on the plateau (if reached)

Reads:  runs/policy_*.pt (05_train_policy.py) or results/*.json (this stage)
Writes: results/eval_<method>_s<seed>.json, results/table.md, figures/success.png,
        figures/rho_sweep.png, figures/learning_curve.png, optionally a GIF

Examples:
    python 06_eval.py                   # evaluate runs/policy_gib_s0.pt: results/eval_gib_s0.json
    python 06_eval.py --policy runs/policy_gib_s0.pt --episodes 100 --out results/eval_gib_s0.json
    python 06_eval.py --policy runs/policy_gib_s0.pt --episodes 4 --out /tmp/e.json --video figures/rollout_gib.gif
    .rs-venv/bin/python 06_eval.py --policy square-d12/runs/policy_gib_s0.pt   # robosuite's Square (issue #48)
    python 06_eval.py --summarize results/
    python 06_eval.py --rho-sweep results/rho/ --out figures/rho_sweep.png
    python 06_eval.py --learning-curve lc/results/ --out figures/learning_curve.png
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import torch

from gib.diffusion import denoiser_label, flat_obs
from gib.progress import progress_bar
from gib import names as out_names
from gib.io import (LOWDIM_KEYS, SUBTASK_NAMES, HelpFormatter, UserError, atomic_path, check_paths, require_file,
                    require_finite, run_cli, save_json)

EVAL_SEED_BASE = 10_000
DEFAULT_POLICY = "runs/policy_gib_s0.pt"   # 05_train_policy.py's default --out


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description="Evaluate a policy in the env its data name (the drawer, or robosuite), "
                                            "or summarise evaluations.",
                                formatter_class=HelpFormatter)
    p.add_argument("--policy", help=f"checkpoint from 05_train_policy.py (with no mode given: {DEFAULT_POLICY})")
    p.add_argument("--episodes", type=int, default=100, help="number of evaluation episodes")
    p.add_argument("--out", help="evaluate: results JSON (default: results/eval_<policy name minus policy_>.json, "
                                 "results/ beside the policy's runs/, with a token per non-default flag, gib.names); "
                                 "--rho-sweep, --learning-curve: the figure (default figures/rho_sweep.png, "
                                 "figures/learning_curve.png)")
    p.add_argument("--max-steps", type=int, default=None,
                   help="step limit per episode (default: the checkpoint's, 2x the median expert demo length)")
    p.add_argument("--ddim-steps", type=int, default=None, help="sampler steps (default: the checkpoint's, 10)")
    p.add_argument("--video", default=None, help="also write a GIF of episode 0 to this path")
    p.add_argument("--device", default="auto", help="auto (CUDA if present), cpu or cuda")
    p.add_argument("--threads", type=int, default=1, help="torch CPU threads")
    p.add_argument("--summarize", metavar="DIR", help="summarise DIR/eval_*_s*.json into DIR/table.md and --figure")
    p.add_argument("--figure", default="figures/success.png", help="--summarize: the bar chart to write")
    p.add_argument("--reference", default="gib",
                   help="--summarize: the mask every other is compared with (the harm study: oracle_subtask)")
    p.add_argument("--detect", metavar="DIR", default=None,
                   help="--summarize: beside each harm-study mask oracle_subtask+KIND, the bad subtasks of KIND "
                        "that GiB, LOF and DemInf remove (DIR/detect_<method>.json); --rho-sweep: mark GiB's "
                        "default rho and the number of bad subtasks (DIR/detect_gib.json) and print each rho's "
                        "precision and recall (DIR/detect_gib_rho<r>.json)")
    p.add_argument("--rho-sweep", metavar="DIR", help="plot full-task success against rho from DIR/eval_gib_rho*_s*.json")
    p.add_argument("--learning-curve", metavar="DIR",
                   help="plot full-task success against training steps from DIR/eval_*.json (--out: the figure, "
                        "default figures/learning_curve.png)")
    return p


# ----------------------------------------------------------------------------
# evaluation
# ----------------------------------------------------------------------------
class OrderedProgress:
    """Subtasks counted in order: subtask j counts once its predicate holds after subtask j-1 was counted."""

    def __init__(self, names):
        self.names = list(names)
        self.reached = 0  # number of subtasks done in order

    def update(self, signals: dict):
        while self.reached < len(self.names) and signals.get(self.names[self.reached], 0):
            self.reached += 1

    def done(self):
        return [j < self.reached for j in range(len(self.names))]


EVAL_BLOCK = 50          # episodes simulated together; the network always sees a batch of this many rows
NOISE_SEED_BASE = 7_000_000  # episode with env seed s draws its sampler noise from seed NOISE_SEED_BASE + s


def rollout(policy, meta, seeds, max_steps, device, ddim_steps=None, video_frames=None, desc="eval"):
    """Run the episodes with env seeds `seeds`, EVAL_BLOCK at a time. Returns per-episode ordered subtask
    success (E, k), full-task success (E,), episode lengths (E,), final observations (E, obs_dim) and each
    episode's grasp mode (E,) str (episode_grasp_mode).

    Paired and reproducible: episode i starts from the state of env seed seeds[i] and draws its
    sampler noise from its own generator (seed NOISE_SEED_BASE + seeds[i]), and the network is always
    called on a full block of EVAL_BLOCK rows (finished or missing episodes are padding), so each row's
    floating-point result, and hence each episode's outcome, does not depend on how many episodes
    run or which of them are still going. Every policy meets the same starts and the same noise.
    """
    outs = []
    blocks = [seeds[i:i + EVAL_BLOCK] for i in range(0, len(seeds), EVAL_BLOCK)]
    bar = progress_bar(total=len(seeds), desc=desc, unit="ep", dynamic_ncols=True, mininterval=1.0)
    for b, block in enumerate(blocks):
        outs.append(_rollout_block(policy, meta, block, max_steps, device, ddim_steps,
                                   video_frames if b == 0 else None, bar))
    bar.close()
    return tuple(np.concatenate(x) for x in zip(*outs))


def subtask_names(meta):
    """The subtasks 06 checks: the drawer's (or the data's own names), or the robosuite env's predicates."""
    from gib.robosuite_tasks import is_robosuite, task_subtasks

    if is_robosuite(meta["env_args"]):
        return task_subtasks(meta["env_args"])
    return list(meta.get("subtask_names", SUBTASK_NAMES))


def _rollout_block(policy, meta, seeds, max_steps, device, ddim_steps, video_frames, bar):
    from gib.robosuite_tasks import is_robosuite

    cfg = policy.cfg
    names = subtask_names(meta)
    drawer = not is_robosuite(meta["env_args"])
    if drawer:
        from gib.env import DrawerEnv

        envs = [DrawerEnv.from_env_args(meta["env_args"], seed=int(s), obs="lowdim") for s in seeds]
    else:   # robosuite: the env the data names (robomimic's env_args type 1), in .rs-venv (gib/robosuite_tasks.py)
        from gib.robosuite_tasks import make_env

        envs = [make_env(meta["env_args"]) for _ in seeds]
    first = [env.reset(seed=int(s)) for env, s in zip(envs, seeds)]
    missing = [k for k in cfg.obs_keys if k not in first[0]]
    if missing:   # a robosuite env observes its own keys (no cameras here)
        raise UserError(f"the policy reads obs {missing}, which the {meta['env_args'].get('env_name')} env does not give "
                        f"here (it gives {sorted(first[0])}): retrain it with 05_train_policy.py --obs-keys")
    dim = flat_obs(first[0], cfg.obs_keys).shape[0]
    if dim != cfg.obs_dim:
        raise UserError(f"the policy expects {cfg.obs_dim} observation dims but the environment gives {dim}: "
                        "retrain with 05_train_policy.py on data collected by this environment")
    E, To, Ta = len(envs), cfg.obs_horizon, cfg.action_horizon
    hist = np.zeros((EVAL_BLOCK, To, dim), np.float32)  # rows >= E are padding
    hist[:E] = np.stack([np.stack([flat_obs(o, cfg.obs_keys)] * To) for o in first])  # first obs repeated
    gens = [torch.Generator().manual_seed(NOISE_SEED_BASE + int(s)) for s in seeds]
    progress = [OrderedProgress(names) for _ in envs]
    success, steps, active = np.zeros(E, bool), np.zeros(E, int), np.ones(E, bool)
    # for each episode's grasp mode (issue #32): the hand's and the broccoli's x, the gripper command, the pick's end
    path = [dict(eef=[o["robot0_eef_pos"][0]], obj=[o["object"][0]], grip=[], pick_end=None) for o in first]
    if video_frames is not None:
        video_frames.append((envs[0].render("agentview", 160), progress[0].done(), 0))
    t = 0
    while active.any() and t < max_steps:
        # every episode draws the noise of its next chunk from its own generator, running or not
        noise = torch.zeros((EVAL_BLOCK, cfg.pred_horizon, cfg.action_dim))
        for i, g in enumerate(gens):
            noise[i] = torch.randn((cfg.pred_horizon, cfg.action_dim), generator=g)
        obs = torch.from_numpy(hist).to(device)
        # one network call per chunk for the whole block; execute actions To-1 .. To-1+Ta-1
        chunk = policy.sample(obs, num_steps=ddim_steps, noise=noise)[:, To - 1:To - 1 + Ta].cpu().numpy()
        for h in range(Ta):
            for i in np.flatnonzero(active):
                o, _, done, info = envs[i].step(chunk[i, h])
                progress[i].update(info["subtask_signals"])
                pth = path[i]
                if drawer:   # the grasp mode is the drawer's (issue #32)
                    pth["grip"].append(chunk[i, h][6])
                    pth["eef"].append(o["robot0_eef_pos"][0])
                    pth["obj"].append(o["object"][0])
                    if pth["pick_end"] is None and info["subtask_signals"][names[0]]:
                        pth["pick_end"] = len(pth["grip"])
                hist[i] = np.roll(hist[i], -1, axis=0)
                hist[i, -1] = flat_obs(o, cfg.obs_keys)
                steps[i] += 1
                if info["success"]:
                    success[i] = True
                if info["success"] or done or steps[i] >= max_steps:
                    active[i] = False
                    bar.update(1)
                if video_frames is not None and i == 0:
                    video_frames.append((envs[0].render("agentview", 160), progress[0].done(), steps[0]))
            t += 1
            if not active.any() or t >= max_steps:
                break
        bar.set_postfix(running=int(active.sum()), success=int(success.sum()))
    bar.update(int(active.sum()))
    for env in envs:
        env.close()
    return (np.array([p.done() for p in progress], bool), success, steps, hist[:E, -1].copy(),
            np.array([episode_grasp_mode(p) for p in path]))


def episode_grasp_mode(path) -> str:
    """A rollout's grasp mode from its end-effector path (gib.demonstrators.grasp_mode_of): "a" or "b", or ""
    where the pick never ended or the hand came in directly (neither mode)."""
    from gib.demonstrators import grasp_close_step, grasp_mode_of

    if path["pick_end"] is None:
        return ""
    close = grasp_close_step(path["grip"], path["pick_end"])
    if close is None:
        return ""
    eef, obj = np.array(path["eef"])[:, None], np.array(path["obj"])[:, None]   # x only: grasp_mode_of reads x
    return grasp_mode_of(eef, obj, close) or ""


def write_gif(frames, path, names):
    from PIL import Image, ImageDraw

    images = []
    for img, done, t in frames[::2]:
        im = Image.fromarray(img).resize((320, 320), Image.NEAREST)
        d = ImageDraw.Draw(im)
        status = "  ".join(f"{n}:{'ok' if ok else '--'}" for n, ok in zip(names, done))
        d.rectangle([0, 0, 320, 16], fill=(0, 0, 0))
        d.text((4, 3), f"t={t:3d}  {status}", fill=(255, 255, 255))
        images.append(im)
    with atomic_path(path) as tmp:
        images[0].save(tmp, format="GIF", save_all=True, append_images=images[1:], duration=100, loop=0)


def eval_seeds(n, used) -> list:
    """Episode e uses env seed 10_000 + e, skipping any seed a collected demo used."""
    seeds, s = [], EVAL_SEED_BASE
    while len(seeds) < n:
        if s not in used:
            seeds.append(s)
        s += 1
    return seeds


EVAL_SKIP = ("policy", "out", "video", "summarize", "figure", "reference", "detect", "rho_sweep",
             "learning_curve")   # the flags that do not change an evaluation (gib.names)


def default_out(args) -> str:
    """results/eval_<policy stem minus policy_>[_<token>...].json, beside the policy's folder (gib.names):
    the name follows the policy file and this run's non-default flags, never a field read from the checkpoint."""
    pol = Path(args.policy)
    stem = pol.stem[len("policy_"):] if pol.stem.startswith("policy_") else pol.stem
    n = argparse.Namespace(**vars(args))
    from gib.diffusion import resolve_device

    n.device = "auto" if resolve_device(args.device).type == "cpu" else resolve_device(args.device).type
    tag = out_names.join([out_names.safe(stem, 120)], out_names.tokens(build_parser(), n, EVAL_SKIP))
    return str(out_names.sibling_folder(pol, "results") / f"eval_{tag}.json")


def evaluate(args):
    from gib.diffusion import load_policy, resolve_device

    require_file(args.policy, "05_train_policy.py")
    check_paths({"--policy": args.policy}, {"--out": args.out, "--video": args.video})
    if args.video and Path(args.video).suffix.lower() != ".gif":
        raise UserError(f"--video {args.video}: the video is a GIF; end the path in .gif")
    if args.out and Path(args.out).suffix != ".json":
        raise UserError(f"--out {args.out}: an evaluation is a .json file (a figure's path goes with --summarize, "
                        "--rho-sweep or --learning-curve)")
    if not 1 <= args.episodes <= 10**5:
        raise UserError(f"--episodes {args.episodes} must be in [1, 100000]")
    if args.max_steps is not None and not 1 <= args.max_steps <= 10**5:
        raise UserError(f"--max-steps {args.max_steps} must be in [1, 100000] (or left out for the checkpoint's limit)")
    if args.ddim_steps is not None and not 1 <= args.ddim_steps <= 100:
        raise UserError(f"--ddim-steps {args.ddim_steps} must lie in 1..100 (the DDPM noising steps)")
    if args.threads < 1:
        raise UserError(f"--threads {args.threads} must be at least 1")
    torch.set_num_threads(max(1, args.threads))
    device = resolve_device(args.device)
    try:
        policy, meta = load_policy(args.policy, device)
    except UserError:
        raise
    except Exception as e:
        raise UserError(f"{args.policy} is not a checkpoint of 05_train_policy.py ({e.__class__.__name__}): "
                        "retrain it") from None
    require_finite([policy, policy.obs_norm.state_dict(), policy.act_norm.state_dict()], str(args.policy),
                   "its weights hold NaN/Inf; retrain it with 05_train_policy.py (nothing was rolled out or written)")
    from gib.robosuite_tasks import is_robosuite, require_robosuite

    robosuite_env = is_robosuite(meta.get("env_args", {}))
    if robosuite_env:   # robomimic's env_args type 1: robosuite, an optional extra in its own venv
        require_robosuite()
        if args.video:
            raise UserError("--video records the drawer task only; leave it out for a robosuite policy")
    elif meta.get("env_args", {}).get("env_name") != "GiBDrawer":
        raise UserError(f"{args.policy} was trained on env {meta.get('env_args', {}).get('env_name')!r}, which is "
                        "neither the GiBDrawer task of 01_collect.py nor a robosuite env (env_args type 1): 06 "
                        "cannot roll it out")
    unknown = [key for key in policy.cfg.obs_keys if key not in LOWDIM_KEYS]
    if unknown and not robosuite_env:
        raise UserError(f"{args.policy}: config.obs_keys names {unknown}, which the GiBDrawer env does not observe "
                        f"(it gives {LOWDIM_KEYS}): retrain it with 05_train_policy.py")
    out = args.out or default_out(args)
    check_paths({"--policy": args.policy}, {"--out": out, "--video": args.video})  # the default --out too
    max_steps = args.max_steps if args.max_steps is not None else int(meta.get("step_limit", 400))
    # evaluation seeds: disjoint from the seeds of the collected demonstrations
    seeds = eval_seeds(args.episodes, {int(s) for s in meta.get("collection_seeds", [])})
    frames = [] if args.video else None
    t0 = time.time()
    sub, full, steps, _, modes = rollout(policy, meta, seeds, max_steps, device, args.ddim_steps, frames,
                               desc=f"eval {meta['mask_method']} s{meta['seed']}")
    wall = time.time() - t0
    names = subtask_names(meta)
    res = dict(subtask_success=[float(x) for x in sub.mean(0)], full_task_success=float(full.mean()),
               episode_full_task=[int(x) for x in full], episode_subtasks=[[int(x) for x in row] for row in sub],
               episodes=int(args.episodes), seed=int(meta["seed"]), mask_method=str(meta["mask_method"]),
               variant=str(meta.get("variant", "")),   # the mask's and training's non-default settings (gib.names)
               rho=int(meta.get("rho", -1)), subtask_names=names, max_steps=int(max_steps),
               eval_seeds=[int(seeds[0]), int(seeds[-1])], episode_env_seeds=[int(x) for x in seeds],
               mean_episode_steps=float(steps.mean()),
               # the grasp mode of each episode's pick, "" for none (issue #32), and the modes' shares of the successes
               episode_grasp_mode=[str(m) for m in modes],
               grasp_mode_share_of_successes={m or "none": float(np.mean(modes[full] == m)) if full.any() else None
                                              for m in ("a", "b", "")},
               wall_s=float(wall), policy=str(args.policy), ddim_steps=int(args.ddim_steps or policy.cfg.num_infer_steps),
               train_steps=int(meta.get("steps", -1)), denoiser=denoiser_label(policy.cfg),
               train_flops=meta.get("train_flops"))   # 05's FLOP count (None for older checkpoints)
    save_json(out, res)
    print(f"wrote {out}: " + ", ".join(f"{n} {v:.2f}" for n, v in zip(names, res["subtask_success"]))
          + f", full task {res['full_task_success']:.2f} over {args.episodes} episodes ({wall:.0f} s)")
    if args.video:
        write_gif(frames, args.video, names)
        print(f"wrote {args.video} ({len(frames)} frames, episode 0, "
              f"{'success' if full[0] else 'failure'})")
    return res


def main(args):
    modes = [bool(args.policy), bool(args.summarize), bool(args.rho_sweep), bool(args.learning_curve)]
    if sum(modes) > 1:
        raise UserError("give one of --policy (evaluate), --summarize DIR, --rho-sweep DIR or --learning-curve DIR")
    if sum(modes) == 0:  # no mode: evaluate 05's default policy
        args.policy = DEFAULT_POLICY
    if args.learning_curve or args.summarize or args.rho_sweep:   # reports of evaluations (gib/report.py)
        from gib import report

        return (report.learning_curve if args.learning_curve else report.summarize if args.summarize
                else report.rho_sweep)(args)
    return evaluate(args)


if __name__ == "__main__":
    run_cli(main, build_parser())
