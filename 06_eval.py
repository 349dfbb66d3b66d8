"""Stage 06: roll out a trained policy in the MuJoCo drawer task; the paper's result table.

Paper: "Experiments and Results" -> "Simulation Results" (Table I), "Real-World
Results" (Table II: success of each subtask and of the full task), "Tuning
Hyperparameter rho" (Fig. 5).

Four modes:
  evaluate   --policy runs/policy_<m>_s<s>.pt --episodes 100 --out results/eval_<m>_s<s>.json
             Batched, paired rollouts: episode e starts from env seed 10_000 + e (skipping
             collection seeds) and draws its sampler noise from its own generator, and the
             network is called on blocks of EVAL_BLOCK rows, so every policy meets the same
             starts and noise and an episode's outcome does not depend on --episodes.
             A subtask counts only in order: pick; place after pick; close after place.
             The full task is the environment's success (pick, place, drawer shut over the
             released broccoli). --video PATH.gif also records episode 0.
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
    python 06_eval.py --summarize results/
    python 06_eval.py --rho-sweep results/rho/ --out figures/rho_sweep.png
    python 06_eval.py --learning-curve lc/results/ --out figures/learning_curve.png
"""
from __future__ import annotations

import argparse
import re
import time
from pathlib import Path

import numpy as np
import torch

from gib.diffusion import flat_obs
from gib.progress import progress_bar
from gib.figures import plot_learning_curve, plot_rho_sweep, plot_success
from gib.io import (LOWDIM_KEYS, SUBTASK_NAMES, UserError, atomic_path, check_paths, is_number, load_detect_report, read_json,
                    require_file, require_finite, run_cli, save_json)

EVAL_SEED_BASE = 10_000
DEFAULT_POLICY = "runs/policy_gib_s0.pt"   # 05_train_policy.py's default --out
METHOD_ORDER = ["all", "oracle", "oracle_subtask", "bed", "deminf", "lof", "s2i", "gib"]
METHOD_LABEL = {"all": "All data", "oracle": "Oracle masked", "oracle_subtask": "Oracle (subtask) masked",
                "bed": "BED masked", "deminf": "DemInf masked", "lof": "LOF masked", "s2i": "S2I masked",
                "gib": "GiB masked"}


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description="Evaluate a policy in the drawer task, or summarise evaluations.",
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--policy", help=f"checkpoint from 05_train_policy.py (with no mode given: {DEFAULT_POLICY})")
    p.add_argument("--episodes", type=int, default=100, help="number of evaluation episodes")
    p.add_argument("--out", help="evaluate: results JSON (default results/eval_<method>_s<seed>.json); "
                                 "--rho-sweep: the figure (default figures/rho_sweep.png)")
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


def _rollout_block(policy, meta, seeds, max_steps, device, ddim_steps, video_frames, bar):
    from gib.env import DrawerEnv

    cfg = policy.cfg
    names = list(meta.get("subtask_names", SUBTASK_NAMES))
    envs = [DrawerEnv.from_env_args(meta["env_args"], seed=int(s), obs="lowdim") for s in seeds]
    first = [env.reset(seed=int(s)) for env, s in zip(envs, seeds)]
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


def denoiser_label(cfg) -> str:
    """'unet 32-64-128' (' k3' added for a kernel other than 5) or 'mlp 256x3', then ' v-pred' and ' min-snr'
    for those objectives: the denoiser, its size and its objective, as the learning curve names its lines.
    The names are fixed relative to Diffusion Policy's own choices (kernel 5, epsilon, uniform weights), not to
    05's current defaults, so an evaluation written before a default changed keeps naming its recipe."""
    from gib.diffusion import PolicyConfig

    dp = PolicyConfig(obs_dim=0, prediction="epsilon", loss_weight="uniform", kernel_size=5)
    obj = ("" if cfg.prediction == dp.prediction else f" {cfg.prediction}-pred") + \
        ("" if cfg.loss_weight == dp.loss_weight else f" {cfg.loss_weight}")
    if cfg.denoiser == "unet":
        k = "" if cfg.kernel_size == dp.kernel_size else f" k{cfg.kernel_size}"
        return "unet " + "-".join(str(c) for c in cfg.down_dims) + k + obj
    return f"mlp {cfg.width}x{cfg.depth}" + obj


def evaluate(args):
    from gib.diffusion import load_policy, resolve_device

    require_file(args.policy, "05_train_policy.py")
    check_paths({"--policy": args.policy}, {"--out": args.out, "--video": args.video})
    if args.video and Path(args.video).suffix.lower() != ".gif":
        raise UserError(f"--video {args.video}: the video is a GIF; end the path in .gif")
    if args.out and Path(args.out).suffix != ".json":
        raise UserError(f"--out {args.out}: an evaluation is a .json file (a figure's path goes with --summarize, "
                        "--rho-sweep or --learning-curve)")
    if args.episodes < 1:
        raise UserError(f"--episodes {args.episodes} must be at least 1")
    if args.max_steps is not None and args.max_steps < 1:
        raise UserError(f"--max-steps {args.max_steps} must be at least 1 (or left out for the checkpoint's limit)")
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
    if meta.get("env_args", {}).get("env_name") != "GiBDrawer":
        raise UserError(f"{args.policy} was trained on env {meta.get('env_args', {}).get('env_name')!r}, "
                        "not the GiBDrawer task of 01_collect.py: only policies trained on its data can be rolled out")
    unknown = [key for key in policy.cfg.obs_keys if key not in LOWDIM_KEYS]
    if unknown:
        raise UserError(f"{args.policy}: config.obs_keys names {unknown}, which the GiBDrawer env does not observe "
                        f"(it gives {LOWDIM_KEYS}): retrain it with 05_train_policy.py")
    out = args.out or f"results/eval_{meta['mask_method']}_s{meta['seed']}.json"
    check_paths({"--policy": args.policy}, {"--out": out, "--video": args.video})  # the default --out too
    max_steps = args.max_steps if args.max_steps is not None else int(meta.get("step_limit", 400))
    # evaluation seeds: disjoint from the seeds of the collected demonstrations
    seeds = eval_seeds(args.episodes, {int(s) for s in meta.get("collection_seeds", [])})
    frames = [] if args.video else None
    t0 = time.time()
    sub, full, steps, _, modes = rollout(policy, meta, seeds, max_steps, device, args.ddim_steps, frames,
                               desc=f"eval {meta['mask_method']} s{meta['seed']}")
    wall = time.time() - t0
    names = list(meta.get("subtask_names", list(SUBTASK_NAMES)))
    res = dict(subtask_success=[float(x) for x in sub.mean(0)], full_task_success=float(full.mean()),
               episode_full_task=[int(x) for x in full], episode_subtasks=[[int(x) for x in row] for row in sub],
               episodes=int(args.episodes), seed=int(meta["seed"]), mask_method=str(meta["mask_method"]),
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


# ----------------------------------------------------------------------------
# summary table (Table II analogue) and figures
# ----------------------------------------------------------------------------
def load_results(files):
    """The evaluation JSONs, each checked field by field (types, ranges, no NaN) before any summary is written."""
    rows = []
    keys = ("subtask_success", "full_task_success", "episodes", "seed", "mask_method")
    for f in files:
        try:
            r = read_json(f)
            if not isinstance(r, dict) or not all(k in r for k in keys):
                raise KeyError
        except (ValueError, KeyError, UnicodeDecodeError, OSError):
            raise UserError(f"{f} is not an evaluation of 06_eval.py (needs {list(keys)}, finite numbers): "
                            "rerun 06_eval.py --policy ...") from None
        rate = lambda v: is_number(v) and 0 <= v <= 1   # noqa: E731
        n = r["episodes"]
        bad = ("full_task_success" if not rate(r["full_task_success"]) else
               "subtask_success" if not (isinstance(r["subtask_success"], list) and r["subtask_success"]
                                         and all(rate(v) for v in r["subtask_success"])) else
               "episodes" if not (isinstance(n, int) and not isinstance(n, bool) and n > 0) else
               "seed" if not (isinstance(r["seed"], int) and not isinstance(r["seed"], bool)) else
               "mask_method" if not isinstance(r["mask_method"], str) else
               "episode_full_task" if r.get("episode_full_task") is not None and not (
                   isinstance(r["episode_full_task"], list) and len(r["episode_full_task"]) == n
                   and all(v in (0, 1) and not isinstance(v, bool) for v in r["episode_full_task"])) else
               "train_steps" if "train_steps" in r and not (isinstance(r["train_steps"], int)
                                                            and not isinstance(r["train_steps"], bool)) else None)
        if bad:
            raise UserError(f"{f}: {bad} is {r[bad]!r}, not what 06_eval.py writes: rerun 06_eval.py --policy ...")
        names = r.get("subtask_names", list(SUBTASK_NAMES))
        if not (isinstance(names, list) and all(isinstance(x, str) for x in names)
                and len(names) == len(r["subtask_success"])):
            raise UserError(f"{f}: subtask_names {names!r} do not name its {len(r['subtask_success'])} subtask "
                            "success rates: rerun 06_eval.py --policy ...")
        if rows and names != rows[0].get("subtask_names", list(SUBTASK_NAMES)):
            raise UserError(f"{f} evaluates the subtasks {names}, {rows[0]['_file']} evaluates "
                            f"{rows[0].get('subtask_names', list(SUBTASK_NAMES))}: summarise evaluations of one task "
                            "(move the others to their own folder)")
        r["_file"] = str(f)
        rows.append(r)
    return rows


def eval_files(folder, pattern, out, fix, name_re=None):
    """The evaluations DIR/pattern (names matching name_re, if given), and the figure path `out`,
    checked to be none of them. A one-line error when there are none."""
    d = Path(folder)
    files = sorted(f for f in d.glob(pattern) if name_re is None or name_re.search(f.name)) if d.is_dir() else []
    if not files:
        raise UserError(f"no {d}/{pattern} found: {fix}")
    check_paths({f.name: f for f in files}, {"--out (a figure)": out})
    return files, out


def method_sort_key(m):
    """Table order: METHOD_ORDER; a variant 'METHOD@NOTE' right after its METHOD; others last."""
    base = m.split("@", 1)[0]
    natural = [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", m)]   # 'gib@rho 30' before 'gib@rho 120'
    return (METHOD_ORDER.index(base) if base in METHOD_ORDER else len(METHOD_ORDER), natural)


def method_label(m):
    """A mask's name in tables and figures. 'oracle_subtask+KIND' is the harm study's mask;
    'METHOD@NOTE' a variant of METHOD (e.g. 'gib@m 0.5', from another BED m), labelled 'LABEL (NOTE)'."""
    if "@" in m:
        base, note = m.split("@", 1)
        return f"{method_label(base)} ({note})"
    if m.startswith("oracle_subtask+"):
        return f"GT mask, {m.split('+', 1)[1]} put back"
    return METHOD_LABEL.get(m, m)


def harm_detection_cells(agg, detect_dir):
    """For each harm-study mask oracle_subtask+KIND: GiB's, LOF's and DemInf's recall of KIND at
    their rho, from detect_dir/detect_<method>.json (04); {} without detect_dir."""
    if not detect_dir:
        return {}
    rec = {}
    for m in ("gib", "lof", "deminf"):
        f = Path(detect_dir) / f"detect_{m}.json"
        if f.is_file():
            rec[m] = load_detect_report(f, m, need=("recall_per_error_kind",))["recall_per_error_kind"]
    cells = {}
    for name in agg:
        if name.startswith("oracle_subtask+"):
            kind = name.split("+", 1)[1]
            cells[name] = " / ".join(f"{rec[m][kind]['removed']}/{rec[m][kind]['total']}"
                                     if m in rec and kind in rec[m] else "–" for m in ("gib", "lof", "deminf"))
    return cells


def aggregate(rows):
    """{method: dict(values (S, k+1), seeds, episodes, full (S, E) per-episode outcomes or None)}
    with value columns subtasks..., full task."""
    by = {}
    for r in rows:
        by.setdefault(r["mask_method"], []).append(r)
    out = {}
    for m in sorted(by, key=method_sort_key):
        rs = sorted(by[m], key=lambda r: r["seed"])
        vals = np.array([list(r["subtask_success"]) + [r["full_task_success"]] for r in rs], float)
        per_ep = [r.get("episode_full_task") for r in rs]
        full = None
        if all(p is not None for p in per_ep) and len({len(p) for p in per_ep}) == 1:
            full = np.array(per_ep, float)
        out[m] = dict(values=vals, seeds=[r["seed"] for r in rs], episodes=sorted({r["episodes"] for r in rs}),
                      full=full)
    return out


def paired_difference(agg, a, b):
    """Full-task success of mask a minus mask b with its 95% paired bootstrap interval over the
    training seeds both have and the episodes (same starts and noise in every evaluation);
    None when the evaluations lack per-episode outcomes or share no seed."""
    from gib.stats import paired_bootstrap_diff

    A, B = agg.get(a), agg.get(b)
    if A is None or B is None or A["full"] is None or B["full"] is None or A["full"].shape[1] != B["full"].shape[1]:
        return None
    common = sorted(set(A["seeds"]) & set(B["seeds"]))
    if not common:
        return None
    rows_a = A["full"][[A["seeds"].index(s) for s in common]]
    rows_b = B["full"][[B["seeds"].index(s) for s in common]]
    return paired_bootstrap_diff(rows_a, rows_b)


def fmt(vals):
    """mean +- std over seeds (sample std); a single seed has no spread to show."""
    if len(vals) == 1:
        return f"{vals[0]:.2f}"
    return f"{vals.mean():.2f} ± {vals.std(ddof=1):.2f}"


def fmt_diff(d):
    return "–" if d is None else f"{d[0]:+.2f} [{d[1]:+.2f}, {d[2]:+.2f}]"


def fmt_rate(v):
    """A detection rate from 04's JSON; 04 writes None where it is undefined (precision with nothing removed)."""
    return "–" if v is None else f"{v:.2f}"


def table_markdown(agg, names, ref="gib", extra=None) -> str:
    """extra: {method: cell} for a last column (the harm study's detection recalls)."""
    cols = [n.capitalize() for n in names] + ["Full task"]
    ref_label = method_label(ref).replace(" masked", "")
    last = " GiB / LOF / DemInf removed of that kind |" if extra else ""
    lines = ["| Method | " + " | ".join(cols) + f" | Full task per seed | {ref_label} − method (95% CI) | Seeds | "
             f"Episodes/seed |" + last,
             "|---|" + "---|" * len(cols) + "---|---|---|---|" + ("---|" if extra else "")]
    for m, a in agg.items():
        cells = [fmt(a["values"][:, c]) for c in range(a["values"].shape[1])]
        per_seed = " / ".join(f"{v:.2f}" for v in a["values"][:, -1])
        diff = "(reference)" if m == ref else fmt_diff(paired_difference(agg, ref, m))
        lines.append(f"| {method_label(m)} | " + " | ".join(cells) + f" | {per_seed} | {diff}"
                     + f" | {len(a['seeds'])} ({', '.join(str(s) for s in a['seeds'])}) | "
                     + ", ".join(str(e) for e in a["episodes"]) + " |"
                     + (f" {extra.get(m, '')} |" if extra else ""))
    return "\n".join(lines) + "\n"


def summarize(args):
    d = Path(args.summarize)
    if not d.is_dir():
        raise UserError(f"--summarize {d}: not a folder of evaluations (run 06_eval.py --policy ... first)")
    files = sorted(f for f in d.glob("eval_*_s*.json"))
    if not files:
        raise UserError(f"no {d}/eval_*_s*.json found: run 06_eval.py --policy runs/policy_<m>_s<s>.pt first")
    table_path = d / "table.md"
    check_paths({f.name: f for f in files}, {"table": table_path, "--figure": args.figure})
    rows = load_results(files)
    names = rows[0].get("subtask_names", list(SUBTASK_NAMES))
    agg = aggregate(rows)
    ref = args.reference
    if ref not in agg and ref != "gib":  # the default, absent, leaves the difference column empty ('–')
        raise UserError(f"--reference {ref}: no evaluation in {d} has that mask (masks there: {', '.join(agg)})")
    eps = sorted({r["episodes"] for r in rows})
    extra = harm_detection_cells(agg, args.detect)
    text = ("Success rate of the Diffusion Policy trained on each mask (subtasks counted in order; "
            f"mean ± std over training seeds, {'/'.join(map(str, eps))} episodes per seed). The last columns: "
            f"full-task success of {method_label(ref).replace(' masked', '')} minus each method, paired by episode "
            "(same initial states and sampler noise), with a 95% bootstrap interval resampling training seeds and "
            "episodes; an interval that holds 0 ranks neither method above the other."
            + (" Last column: the bad subtasks of that kind that GiB, LOF and DemInf remove at their rho "
               f"({args.detect}/detect_<method>.json)." if extra else "")
            + "\n\n" + table_markdown(agg, names, ref, extra))
    with atomic_path(table_path) as tmp:
        tmp.write_text(text)
    labels = {m: method_label(m) + (f"\n(GiB / LOF / DemInf remove {extra[m]})" if extra.get(m) else "")
              for m in agg}   # the harm study: what each detector removes of the kind put back
    plot_success(agg, names, args.figure, eps, labels, paired_difference, ref)
    print(text, end="")
    print(f"wrote {table_path} and {args.figure}")


# ----------------------------------------------------------------------------
# learning curve: full-task success against the training budget
# ----------------------------------------------------------------------------
def learning_curve(args):
    """Plot DIR/eval_*.json (each with train_steps, denoiser) as full-task success against training
    steps, one line per (denoiser, mask), mean and 95% bootstrap interval over seeds and episodes; and
    name the smallest budget on the plateau: the smallest whose interval holds the best point's mean,
    for every line of the default denoiser (or say that the plateau was not reached)."""
    from gib.stats import bootstrap_mean

    files, out = eval_files(args.learning_curve, "eval_*.json", args.out or "figures/learning_curve.png",
                            "run make learning-curve (or 05 --steps N, then 06, per budget) first")
    rows = load_results(files)
    by = {}
    for r in rows:
        if r.get("train_steps", -1) < 1 or r.get("episode_full_task") is None:
            raise UserError(f"{r['_file']} has no train_steps or episode_full_task: re-evaluate it with this 06_eval.py")
        by.setdefault((r["denoiser"], r["mask_method"]), {}).setdefault(r["train_steps"], []).append(r)
    curves = {}
    for key, per_budget in sorted(by.items()):
        pts = []
        for n in sorted(per_budget):
            rs = sorted(per_budget[n], key=lambda r: r["seed"])
            if len({len(r["episode_full_task"]) for r in rs}) != 1:
                raise UserError(f"the evaluations of {key} at {n} steps differ in episode count: rerun them alike")
            full = np.array([r["episode_full_task"] for r in rs], float)
            mean, lo, hi = bootstrap_mean(full)
            pts.append(dict(steps=n, mean=mean, lo=lo, hi=hi, per_seed=full.mean(1).tolist(), seeds=[r["seed"] for r in rs],
                            episodes=full.shape[1]))
        curves[key] = pts
    from gib.diffusion import PolicyConfig

    # the line of 05's default recipe; else the same denoiser at Diffusion Policy's epsilon objective (the
    # committed curves, made before v-prediction became the default); else the first
    labels = {k[0] for k in curves}
    default = next((lab for lab in (denoiser_label(PolicyConfig(obs_dim=0)),
                                    denoiser_label(PolicyConfig(obs_dim=0, prediction="epsilon", loss_weight="uniform")))
                    if lab in labels), sorted(labels)[0])
    # A budget is on the plateau when its interval holds the best point's mean. When only the largest
    # budget measured qualifies, the curve is still rising there: the plateau was not reached.
    plateau, reached = {}, {}
    for (den, m), pts in curves.items():
        best = max(pts, key=lambda p: p["mean"])
        plateau[(den, m)] = min(p["steps"] for p in pts if p["lo"] <= best["mean"] <= p["hi"])
        reached[(den, m)] = len(pts) > 1 and plateau[(den, m)] < pts[-1]["steps"]
    chosen = max(v for (den, _), v in plateau.items() if den == default)
    all_reached = all(r for (den, _), r in reached.items() if den == default)

    plot_learning_curve(curves, default, chosen, all_reached, out, METHOD_LABEL)
    for (den, m), pts in curves.items():
        print(f"{den:15s} {m:8s} " + "  ".join(f"{p['steps']}: {p['mean']:.2f} [{p['lo']:.2f}, {p['hi']:.2f}]"
                                             for p in pts)
              + (f"  -> plateau from {plateau[(den, m)]}" if reached[(den, m)] else "  -> plateau not reached"))
    if all_reached:
        print(f"smallest budget on the plateau of every {default} curve: {chosen} steps")
    else:
        print(f"plateau not reached by every {default} curve within the budgets measured (largest: {chosen} steps)")
    print(f"wrote {out}")
    return dict(curves={f"{k[0]}/{k[1]}": v for k, v in curves.items()}, chosen=chosen, reached=all_reached)


RHO_FILE = re.compile(r"eval_gib_rho(\d+)_s(\d+)\.json$")


def rho_sweep(args):
    files, out = eval_files(args.rho_sweep, "eval_gib_rho*_s*.json", args.out or "figures/rho_sweep.png",
                            "run make rho-sweep (or 04-06 per rho) first", RHO_FILE)
    rows = load_results(files)
    by = {}
    for f, r in zip(files, rows):
        rho = int(RHO_FILE.search(f.name).group(1))
        by.setdefault(rho, []).append(r)
    rhos = sorted(by)
    names = rows[0].get("subtask_names", list(SUBTASK_NAMES))
    full = [np.array([r["full_task_success"] for r in by[x]]) for x in rhos]
    sub = [np.array([r["subtask_success"] for r in by[x]]) for x in rhos]

    # With --detect: where GiB's default rho (04's detect_gib.json, e.g. --rho auto) and the number of
    # bad subtasks (the labels: a measurement a user without labels cannot make) fall on the axis,
    # and each rho's detection precision and recall, so success can be read against what was removed
    marks, det = {}, {}
    if args.detect:
        d = Path(args.detect)
        require_file(d / "detect_gib.json", "04_score.py --method gib on labelled data (it writes detect_gib.json "
                                            "only when the HDF5 has subtask labels)")
        ref = load_detect_report(d / "detect_gib.json", "gib", need=("rho", "n_bad"))
        marks = {"GiB's default rho": ref["rho"], "bad subtasks (labels)": ref["n_bad"]}
        for x in rhos:
            f = d / f"detect_gib_rho{x}.json"
            if f.is_file():
                det[x] = load_detect_report(f, "gib", need=("precision_at_rho", "recall_at_rho"))

    plot_rho_sweep(rhos, full, sub, names, out, marks)
    for name, x in marks.items():
        print(f"{name}: {x}")
    for x, a in zip(rhos, full):
        extra = (f"; precision {fmt_rate(det[x]['precision_at_rho'])}, recall {fmt_rate(det[x]['recall_at_rho'])}"
                 if x in det else "")
        print(f"rho {x:3d}: full-task success {a.mean():.2f} over {len(a)} seed(s){extra}")
    print(f"wrote {out}")


def main(args):
    modes = [bool(args.policy), bool(args.summarize), bool(args.rho_sweep), bool(args.learning_curve)]
    if sum(modes) > 1:
        raise UserError("give one of --policy (evaluate), --summarize DIR, --rho-sweep DIR or --learning-curve DIR")
    if sum(modes) == 0:  # no mode: evaluate 05's default policy
        args.policy = DEFAULT_POLICY
    if args.learning_curve:
        return learning_curve(args)
    if args.summarize:
        return summarize(args)
    if args.rho_sweep:
        return rho_sweep(args)
    return evaluate(args)


if __name__ == "__main__":
    run_cli(main, build_parser())
