"""Stage 05: train a small Diffusion Policy on the GiB-masked demonstrations (Eq. 2).

Paper: "Problem Formulation" (Eq. 2, subtask-weighted policy learning) and
"Baselines" (the filtered data trains Diffusion Policy, Chi et al. 2023).

Eq. (2) replaces the BC negative log-likelihood of each (s, a) pair with a
loss weighted by beta_ij, the weight of the subtask j of demo i that the pair
belongs to. Diffusion Policy's training loss (the DDPM denoising error, here of
v-prediction; `--prediction epsilon` for DDPM's) stands in for -log pi_theta(a | s). A training sample is
(o_{t-1}, o_t) -> (a_{t-1}, ..., a_{t+14}); its weight is the beta of the
subtask its current state s_t lies in, read from the mask's `step_weight`.
Samples with beta = 0 are never drawn.

Reads:  data/demos.hdf5 (01_collect.py), data/mask_<method>.npz (04_score.py)
Writes: runs/policy_<method>_s<seed>.pt, a checkpoint with the config, the
        normalisers, the EMA weights and metadata (mask method, seed, rho,
        env_args, step limit for evaluation, loss curve, training time and FLOPs: flops_per_step, train_flops).

Example:
    python 05_train_policy.py                                   # runs/policy_gib_s0.pt
    python 05_train_policy.py --mask data/mask_bed.npz --seed 3   # runs/policy_bed_s3.pt
"""
from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np
import torch
from gib.progress import progress_bar

from gib.diffusion import (EMA, DiffusionPolicy, Normalizer, PolicyConfig, flat_obs, make_checkpoint, resolve_device,
                           training_step_flops)
from gib import names
from gib.io import (HelpFormatter, DRAWER_ACTION_DIM, DRAWER_ENV, LOWDIM_KEYS, UserError, check_demo_names, check_paths, demo_starts, describe_keys, load_demos, lowdim_keys,
                    load_mask, run_cli, save_torch, seed_everything)

# Deviation: the paper trains 200 epochs with Diffusion Policy's defaults; this recipe (v-prediction, batch 32,
# 11900 steps) matches the earlier plateau at a quarter of its FLOPs (docs/policy_recipe.md).
DEFAULT_STEPS = 11900
DEFAULT_BATCH = 32
DEFAULTS = PolicyConfig(obs_dim=0)  # the policy's hyperparameters, documented once in gib/diffusion.py


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(description="Train a Diffusion Policy on masked demos (GiB Eq. 2).",
                                formatter_class=HelpFormatter)
    p.add_argument("--data", default="data/demos.hdf5", help="robomimic-layout HDF5 from 01_collect.py")
    p.add_argument("--mask", default="data/mask_gib.npz", help="mask from 04_score.py (its step_weight = beta per step)")
    p.add_argument("--seed", type=int, default=0, help="training seed (init, batches, noise)")
    p.add_argument("--steps", type=int, default=DEFAULT_STEPS,
                   help="number of gradient steps (the default recipe's, docs/policy_recipe.md; the earlier recipe "
                        "was 12000 at batch 128)")
    p.add_argument("--batch-size", type=int, default=DEFAULT_BATCH,
                   help="samples per gradient step (the earlier recipe's was 128)")
    p.add_argument("--lr", type=float, default=1e-3, help="AdamW peak learning rate (linear warm-up, then cosine decay to 0)")
    p.add_argument("--warmup", type=int, default=500, help="linear learning-rate warm-up steps (at most --steps/10)")
    p.add_argument("--denoiser", choices=["mlp", "unet"], default=DEFAULTS.denoiser,
                   help="eps_theta: the 1-D conv U-Net (Diffusion Policy's), or a residual MLP over the flattened action chunk")
    p.add_argument("--width", type=int, default=DEFAULTS.width, help="mlp: hidden width")
    p.add_argument("--depth", type=int, default=DEFAULTS.depth, help="mlp: number of residual blocks")
    p.add_argument("--down-dims", type=int, nargs="+", default=list(DEFAULTS.down_dims), help="unet: channel widths")
    p.add_argument("--kernel-size", type=int, default=DEFAULTS.kernel_size, help="unet: the 1-D convolutions' kernel (odd)")
    p.add_argument("--loss-weight", choices=["uniform", "min-snr"], default=DEFAULTS.loss_weight,
                   help="the noising steps' weights in the denoising loss: uniform (DDPM's simple loss) or min-snr "
                        f"(Min-SNR-gamma, gamma {DEFAULTS.snr_gamma:g}: min(SNR_k, gamma) / SNR_k on the epsilon error; a recipe candidate, "
                        "docs/policy_recipe.md)")
    p.add_argument("--prediction", choices=["epsilon", "v"], default=DEFAULTS.prediction,
                   help="the denoiser's target: v (sqrt(alpha_bar) eps - sqrt(1 - alpha_bar) x0, Salimans & Ho 2022; "
                        "docs/policy_recipe.md) or epsilon (the noise, DDPM's and Diffusion Policy's)")
    p.add_argument("--obs-keys", nargs="+", action="extend", default=None, metavar="KEY",
                   help="the low-dim obs keys the policy sees; default: every low-dim key of --data (01's five)")
    p.add_argument("--device", default="auto", help="auto (CUDA if present), cpu or cuda")
    p.add_argument("--threads", type=int, default=1,
                   help="torch CPU threads (results are deterministic for a given --seed and --threads; make trains "
                        "with 1, two at once): 2 is 1.2x faster alone, 4.3x slower beside another training "
                        "(docs/policy_recipe.md)")
    p.add_argument("--out", default=None,
                   help="checkpoint to write (default: runs/policy_<mask name minus mask_>_s<seed>.pt, runs/ beside "
                        "the mask's data/, with a token per other non-default flag, gib.names)")
    return p


def check_args(args):
    """Every flag's range, checked before any work (one-line errors)."""
    # upper bounds far above any sensible run, so that a typo (--width 1e12) is a one-line error, not a MemoryError
    for name, lo, hi in (("steps", 1, 10**8), ("batch_size", 1, 2**20), ("width", 1, 2**16), ("depth", 1, 256),
                         ("threads", 1, 1024), ("warmup", 0, 10**8)):
        if not lo <= getattr(args, name) <= hi:
            raise UserError(f"--{name.replace('_', '-')} {getattr(args, name)} must be in [{lo}, {hi}]")
    if not (args.lr > 0 and math.isfinite(args.lr)):
        raise UserError(f"--lr {args.lr} must be a positive number")
    if not args.down_dims or min(args.down_dims) < 1 or max(args.down_dims) > 2**14 or len(args.down_dims) > 8:
        raise UserError(f"--down-dims {args.down_dims} must be 1 to 8 channel widths in [1, {2**14}]")
    if not (1 <= args.kernel_size <= 63 and args.kernel_size % 2 == 1):
        raise UserError(f"--kernel-size {args.kernel_size} must be odd and in [1, 63] (the chunk keeps its length)")
    if args.denoiser == "unet" and any(w % DEFAULTS.n_groups for w in args.down_dims):
        raise UserError(f"--down-dims {' '.join(map(str, args.down_dims))}: the U-Net's GroupNorm needs every width "
                        f"divisible by {DEFAULTS.n_groups} (e.g. 32 64 128)")


# ----------------------------------------------------------------------------
# data: observation windows, action chunks and their Eq. (2) weights
# ----------------------------------------------------------------------------
def window_indices(ends, To: int, Tp: int):
    """Row indices of every sample's observation window and action chunk.

    For step t of a demo with rows [s, e): observations rows t-To+1 .. t,
    actions rows t-To+1 .. t-To+Tp (Diffusion Policy convention: the chunk starts
    with the oldest observed step). Rows outside [s, e) repeat the edge row.
    Returns state_rows (M,), obs_rows (M, To), act_rows (M, Tp).
    """
    starts = demo_starts(ends)
    state, obs, act = [], [], []
    for s, e in zip(starts, ends):
        t = np.arange(s, e)
        state.append(t)
        obs.append(np.clip(t[:, None] + np.arange(-To + 1, 1)[None], s, e - 1))
        act.append(np.clip(t[:, None] + np.arange(-To + 1, -To + 1 + Tp)[None], s, e - 1))
    return np.concatenate(state), np.concatenate(obs), np.concatenate(act)


def load_training_data(args):
    mask = load_mask(args.mask)   # every field typed and ranged: step_weight in [0, 1], rho a count, ...
    keys, left_out = lowdim_keys(args.data, args.obs_keys)   # the file's own low-dim keys, or --obs-keys
    if not keys:
        raise UserError(f"{args.data}: obs has no low-dim key (one vector per step), which the policy reads")
    print(f"{args.data}: " + describe_keys(keys, left_out))
    D = load_demos(args.data, obs_keys=keys)
    missing = [k for k in LOWDIM_KEYS if k not in keys]
    if D["env_args"].get("env_name") == DRAWER_ENV and args.obs_keys is None and missing:
        raise UserError(f"{args.data}: its env_args name the {DRAWER_ENV} task of 01_collect.py, but its obs lack "
                        f"{missing}: rerun 01_collect.py (or choose the keys with --obs-keys)")
    check_demo_names(mask["demo_names"], D["demo_names"], args.mask, args.data)
    lengths = np.array([len(d["actions"]) for d in D["demos"]])
    if not np.array_equal(np.asarray(mask["episode_ends"]), np.cumsum(lengths)):
        raise UserError(f"{args.mask} episode_ends do not match the demo lengths in {args.data}: rerun 04_score.py")
    step_weight = mask["step_weight"]
    if step_weight.shape != (lengths.sum(),):
        raise UserError(f"{args.mask} step_weight has shape {step_weight.shape}, expected ({lengths.sum()},): rerun 04_score.py")
    if not (step_weight > 0).any():
        raise UserError(f"{args.mask} keeps no step (all beta = 0): lower --rho in 04_score.py")
    O = np.concatenate([flat_obs(d["obs"], keys, T=len(d["actions"])) for d in D["demos"]])
    A = np.concatenate([d["actions"] for d in D["demos"]]).astype(np.float32)   # the file's action dimension
    if D["env_args"].get("env_name") == DRAWER_ENV and A.shape[1] != DRAWER_ACTION_DIM:
        raise UserError(f"{args.data}: its env_args name the {DRAWER_ENV} task of 01_collect.py, whose actions are "
                        f"{DRAWER_ACTION_DIM}-D, but its actions have {A.shape[1]} dims: rerun 01_collect.py")
    # the evaluation step limit: about twice an expert demonstration
    ops = [d["operator"] for d in D["demos"]]
    ref = lengths[[o == "expert" for o in ops]] if "expert" in ops else lengths
    return dict(O=O, A=A, obs_keys=keys, step_weight=step_weight, ends=np.cumsum(lengths), mask=mask, env_args=D["env_args"],
                subtask_names=D["subtask_names"], step_limit=int(2 * np.median(ref)), n_demos=len(lengths),
                # the env seeds of the demos (attr `seed`), so that 06 keeps its evaluation seeds apart from them
                collection_seeds=[d["seed"] for d in D["demos"] if d["seed"] is not None])


TRAIN_SKIP = ("data", "mask", "seed", "out")   # the seed is always in the name; the rest never change a policy


def default_out(args) -> str:
    """runs/policy_<mask stem minus mask_>[_<token>...]_s<seed>.pt (gib.names): data/mask_bed.npz --seed 3 ->
    runs/policy_bed_s3.pt; --steps 3000 -> runs/policy_gib_steps3000_s0.pt."""
    mask = Path(args.mask)
    stem = mask.stem[len("mask_"):] if mask.stem.startswith("mask_") else mask.stem
    n = argparse.Namespace(**vars(args))
    n.device = "auto" if resolve_device(args.device).type == "cpu" else resolve_device(args.device).type   # cpu is auto's
    tag = names.join([names.safe(stem, 120)], [*names.tokens(build_parser(), n, TRAIN_SKIP), f"s{args.seed}"])
    return str(names.sibling_folder(mask, "runs") / f"policy_{tag}.pt")


def main(args):
    check_args(args)
    args.out = default_out(args) if args.out is None else args.out
    check_paths({"--data": args.data, "--mask": args.mask}, {"--out": args.out})  # also checks it is writable
    seed_everything(args.seed)
    torch.set_num_threads(max(1, args.threads))
    device = resolve_device(args.device)
    data = load_training_data(args)
    O, A, sw = data["O"], data["A"], data["step_weight"]

    cfg = PolicyConfig(obs_dim=O.shape[1], action_dim=A.shape[1], denoiser=args.denoiser, width=args.width,
                       depth=args.depth, down_dims=tuple(args.down_dims), kernel_size=args.kernel_size,
                       loss_weight=args.loss_weight, prediction=args.prediction,
                       obs_keys=data["obs_keys"])
    state_rows, obs_rows, act_rows = window_indices(data["ends"], cfg.obs_horizon, cfg.pred_horizon)

    # Eq. (2): beta_ij of the subtask each sample's state lies in. Samples with beta = 0 are never drawn.
    beta = sw[state_rows]
    keep = beta > 0
    # Deviation: a Diffusion Policy sample predicts a chunk of 16 actions, which near a subtask
    # boundary reaches into the next subtask. Actions of the chunk that lie in a beta = 0 subtask
    # get zero loss, so no action of a removed segment is ever imitated.
    elem_w = beta[:, None] * (sw[act_rows] > 0)
    state_rows, obs_rows, act_rows, beta, elem_w = (x[keep] for x in (state_rows, obs_rows, act_rows, beta, elem_w))

    # Normalisation to [-1, 1], fitted on the kept data only.
    obs_norm = Normalizer.fit(O[np.unique(obs_rows)])
    act_norm = Normalizer.fit(A[np.unique(act_rows[elem_w > 0])])
    policy = DiffusionPolicy(cfg, obs_norm, act_norm).to(device)
    ema = EMA(policy)

    Ot, At = torch.from_numpy(O).to(device), torch.from_numpy(A).to(device)
    obs_rows_t, act_rows_t = torch.from_numpy(obs_rows).to(device), torch.from_numpy(act_rows).to(device)
    elem_w_t = torch.from_numpy(elem_w.astype(np.float32)).to(device)
    M = len(obs_rows)
    gen = torch.Generator(device=device).manual_seed(args.seed)
    # fused: one kernel for every tensor, the same update, faster (measurements/policy_recipe/step_overhead.txt)
    opt = torch.optim.AdamW(policy.net.parameters(), lr=args.lr, weight_decay=1e-6, fused=True)
    # Diffusion Policy's schedule: a linear warm-up, then a cosine decay to 0 (a constant rate failed: docs/training_budget.md)
    warm = min(args.warmup, args.steps // 10)
    sched = torch.optim.lr_scheduler.LambdaLR(
        opt, lambda n: min(1.0, (n + 1) / (warm + 1)) * 0.5 * (1 + math.cos(math.pi * min(n, args.steps) / args.steps)))

    def train_step():
        b = torch.randint(0, M, (min(args.batch_size, M),), device=device, generator=gen)
        obs, act, w = Ot[obs_rows_t[b]], At[act_rows_t[b]], elem_w_t[b]
        # Eq. (2): L = (1/B) sum_b l_b over drawn samples (all with beta = 1), l_b the denoising loss of
        # sample b weighted per action of its chunk by elem_w (0 where an action lies in a beta = 0 subtask)
        loss = policy.per_sample_loss(obs, act, elem_weight=w, generator=gen).mean()
        opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(policy.net.parameters(), 1.0)
        opt.step()
        sched.step()
        ema.update(policy)
        return loss.item()

    mask = data["mask"]
    # variant: the mask's and this training's settings that differ from the defaults (gib.names), "" for make's
    variant = names.join([mask["variant"]], names.tokens(build_parser(), args, TRAIN_SKIP + ("threads", "device")))
    meta = dict(mask_method=mask["method"], variant=variant, rho=mask["rho"], seed=int(args.seed),
                mask_scoring=mask["scoring"],   # "" for masks of older commits, which lack it
                batch_size=int(args.batch_size), lr=float(args.lr), data=str(args.data), mask=str(args.mask),
                env_args=data["env_args"], subtask_names=list(data["subtask_names"]),
                collection_seeds=data["collection_seeds"], step_limit=data["step_limit"],
                n_samples_kept=int(M), n_samples_total=int(len(sw)), n_demos=int(data["n_demos"]), device=str(device))

    # compute is reported as FLOPs beside wall time: one step on a batch of this run's shape, counted once
    first = torch.arange(min(args.batch_size, M), device=device)
    flops_per_step = training_step_flops(policy, Ot[obs_rows_t[first]], At[act_rows_t[first]], elem_w_t[first])
    meta.update(flops_per_step=int(flops_per_step), train_flops=int(flops_per_step) * int(args.steps))

    curve, t0, running = [], time.time(), None
    bar = progress_bar(range(1, args.steps + 1), desc=f"train {mask['method']}", dynamic_ncols=True, mininterval=1.0)
    for n in bar:
        loss = train_step()
        if not math.isfinite(loss):
            raise UserError(f"the training loss became {loss} at step {n}: check {args.data} for NaN/Inf, or lower --lr"
                            f" ({args.out} left as it was)")
        running = loss if running is None else 0.98 * running + 0.02 * loss
        if n % 25 == 0 or n == args.steps:
            bar.set_postfix(loss=f"{running:.4f}")
            curve.append([n, running])
    train_time = time.time() - t0
    save_torch(args.out, make_checkpoint(policy, ema, **meta, steps=int(args.steps), train_time_s=float(train_time),
                                         final_loss=float(running), loss_curve=curve))
    print(f"wrote {args.out}: {M}/{len(sw)} samples kept (mask {meta['mask_method']}, rho {meta['rho']}), "
          f"{args.steps} steps in {train_time:.0f} s ({meta['train_flops'] / 1e12:.1f} TFLOP, "
          f"{flops_per_step / 1e9:.2f} GFLOP per step), final loss {running:.4f}")


if __name__ == "__main__":
    run_cli(main, build_parser())
