"""Stage 02: BED, the self-supervised model that weights each demonstration (paper Eq. 3).

Paper: section "Self-supervised feature learning" (Eq. 3) and "BED model and
Baselines". A behaviour-cloning policy pi_hat_theta = action head o phi is trained
jointly with one weight w_i per demonstration. A demonstration that is
inconsistent with the majority (its actions, its latent path, its end state)
costs more, so the optimiser lowers its weight; the size prior keeps about m*N
demonstrations at w = 1:

  L(D, w, m) = c * 1/N * sum_i w_i * sum_{(s,a) in tau_i} (pi_hat_theta(s) - a)^2     action consistency
             + h * sum_i w_i * ||G - g_i||                                           goal consistency
             + q * sum_i w_i * ||Z - z_i||                                           path consistency
             + k * (m*N - sum_j w_j)^2                                               size prior

(In the code the size prior's weight k is `size_weight`, --size-weight, because k also counts
subtasks, and the latent size d is `latent_dim`, --latent-dim, because d is also Eq. 6's
distance: README "Notation".) Written per demo, L = sum_i w_i r_i + k (mN - sum w)^2 with
r_i demo i's inconsistency (`eq3_terms`); w_i goes down while r_i exceeds the size prior's
pull 2k(mN - sum w).

phi maps a state to z in R^{latent_dim} (here the state and its change since the previous step: a
Deviation, see DELTA_KEYS); g_i is the latent of demo i's last state, G the
w-weighted mean of the g_i; z_i is demo i's latent trajectory and Z the
w-weighted mean of the z_i brought to one common length. Each w_i is clipped to
[0, 1] after every step and rounded to give w_binary (1 good, 0 bad).

Reads:  data/demos.hdf5 (stage 01; any robomimic-layout file with actions and obs)
Writes: (for --seed 0 and again for each of --pool-seeds 1 2, as data/bed_s1.npz, data/bed_s2.npz)
        data/bed.npz   demo_names (N,) str, w (N,) float32, w_binary (N,) int8,
                       z (sum T_i, latent_dim) float32, episode_ends (N,) int64, run_id str (a hash of w, z and the arguments)
        data/bed.pt    encoder phi (config, weights, standardisation): gib.nets.load_bed_encoder;
                       its run_id is the .npz's (04_score.py and load_bed_encoder refuse a pair from
                       two runs, e.g. after a kill between the two writes)
        figures/bed_weights.png, figures/bed_loss.png

Example:
  python 02_bed.py                                 # the default: m = 0.3, seeds 0, 1, 2 into data/bed*.npz
  python 02_bed.py --m 0.5 --pool-seeds            # one run, the paper's (and the expert-rich set's) m
"""
from __future__ import annotations

import argparse
import hashlib
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from gib.progress import progress_bar

from gib import names
from gib.io import (HelpFormatter, IMAGE_KEYS, UserError, check_paths, check_range, demo_starts, episode_ends, is_lay,
                    describe_keys, load_demos, lowdim_keys, require_data, require_finite, run_cli, save_npz, save_torch,
                    seed_everything)
from gib.scoring import POOL_SEEDS, bed_run_path
from gib.nets import (DELTA_SUFFIX, ActionHead, BedEncoder, Encoder, Standardiser, encoder_checkpoint,
                      with_deltas)

# Deviation (what phi sees): phi also sees each state's change since the previous step (hand, gripper, object):
# a hesitation visits nominal states, only its motion is off (docs/expert_rich.md; `--delta-keys` alone: the
# paper's states-only phi). object-state is robosuite's name for 01's object.
DELTA_KEYS = ("robot0_eef_pos", "robot0_gripper_qpos", "object", "object-state")



# ----------------------------------------------------------------------------
# Eq. (3), term by term
# ----------------------------------------------------------------------------
def weighted_mean(w, x):
    """sum_i w_i x_i / sum_i w_i (uniform if every w is 0)."""
    w = w if float(w.sum()) > 0 else torch.ones_like(w)
    return (w.reshape(-1, *[1] * (x.dim() - 1)) * x).sum(0) / w.sum()


def eq3_terms(w, bc, g, z, m, c, h, q, size_weight):
    """The four terms of Eq. (3), and each demo's inconsistency r_i.

    w  (N,)       demo weights
    bc (N,)       per-demo action error: the mean over demo i's steps of ||pi_hat_theta(s) - a||^2
                  (Deviation: the paper sums over the demo's (s, a); with a sum, a demo's length would
                  drive its weight)
    g  (N, latent_dim)     terminal latents g_i
    z  (N, T, latent_dim)  latent paths z_i resampled to the common length T
    size_weight   the paper's k (the size prior's weight)
    Returns a dict of scalar tensors action, goal, path, size (their sum is L), G, Z, and
    r (N,) = dL/dw_i without the size prior, detached: BED's ranking score.

    Deviation (G and Z): the appendix with their exact form is missing. Here they are the
    w-weighted means recomputed at every step from the current latents and weights and held
    fixed within the step (stop-gradient), like the centroid step of k-means: the gradient
    moves w_i and z_i towards consistency, never the target itself.
    Deviation (norms): ||Z - z_i|| is the Frobenius norm of the T x latent_dim difference
    divided by sqrt(T), the root-mean-square per-step distance, so its scale does not depend on T.
    """
    N, T = z.shape[0], z.shape[1]
    G = weighted_mean(w.detach(), g.detach())          # nominal goal, (latent_dim,)
    Z = weighted_mean(w.detach(), z.detach())          # nominal latent path, (T, latent_dim)
    goal_dist = torch.linalg.vector_norm(G - g, dim=-1)                 # ||G - g_i||
    path_dist = torch.linalg.vector_norm((Z - z).reshape(N, -1), dim=-1)  # ||Z - z_i||_F (/ sqrt(T) below)
    # Eq. (3)
    action = c * (1.0 / N) * (w * bc).sum()
    goal = h * (w * goal_dist).sum()
    path = q * (w * path_dist / math.sqrt(T)).sum()
    size = size_weight * (m * N - w.sum()) ** 2        # the paper's k (m N - sum_j w_j)^2
    # Eq. (3) per demo: L = sum_i w_i r_i + size, so r_i = dL/dw_i without the size prior
    r = (c / N * bc + h * goal_dist + q * path_dist / math.sqrt(T)).detach()
    return dict(action=action, goal=goal, path=path, size=size, G=G, Z=Z, r=r)


def per_demo_mean(x, demo, N):
    """Mean of x (B,) over the rows of each demo: (N,)."""
    s = torch.zeros(N, dtype=x.dtype).index_add_(0, demo, x)
    n = torch.zeros(N, dtype=x.dtype).index_add_(0, demo, torch.ones_like(x))
    return s / n.clamp_min(1)


def project(w):
    """The projection of the projected gradient step: clip every w_i to [0, 1]."""
    with torch.no_grad():
        w.clamp_(0.0, 1.0)
    return w


# ----------------------------------------------------------------------------
# training: one step of Eq. 3 on (theta, w), and the loop
# ----------------------------------------------------------------------------
@dataclass
class Bed:
    """What training makes: the networks, w, and the histories the figures draw."""
    phi: Encoder
    head: ActionHead
    embedder: BedEncoder          # phi with its input standardisation
    opt: torch.optim.Optimizer    # Adam on theta = (phi, head)
    w: torch.Tensor               # (N,) one learnable weight per demonstration
    eta: float                    # step size of the projected gradient step on w
    hist_w: np.ndarray = None     # (epochs + 1, N) w after each epoch
    hist_terms: np.ndarray = None  # (epochs, 5) action, goal, path, size, total L
    hist_r: np.ndarray = None     # (epochs, N) r_i of each epoch


def bed_step(bed: Bed, data, rows, demo_of_sample, path, args, warm: bool) -> dict:
    """One step of Eq. 3: the BC term on the sampled rows, the goal and path terms on every
    demo's resampled path; Adam on theta, then (after warm-up) a projected step on w."""
    lo, hi, frac = path
    N = len(demo_of_sample) // args.steps_per_demo
    phi, obs = bed.phi, data["obs"]
    # Deviation (encoder gradient): phi learns from the action term only; the goal and path terms move w. When
    # they also train phi, it locks in early mistakes and squeezes z into a near-singular cloud (docs/expert_rich.md).
    path_rows = torch.cat([lo.reshape(-1), hi.reshape(-1)])
    if args.encoder_grad == "all":   # one batch, gradients through every latent
        z_all = phi(bed.embedder.to_tensors(obs, torch.cat([rows, path_rows]).numpy()))
        z_bc, z_lh = z_all[:len(rows)], z_all[len(rows):]
    else:                            # the path latents need no gradient: embed them without
        z_bc = phi(bed.embedder.to_tensors(obs, rows.numpy()))
        with torch.no_grad():
            z_lh = phi(bed.embedder.to_tensors(obs, path_rows.numpy()))
    z_lo, z_hi = z_lh.reshape(2, N, -1, args.latent_dim)
    z_path = (1 - frac) * z_lo + frac * z_hi                       # z_i(tau), (N, T, latent_dim)
    g = z_path[:, -1]                                              # terminal latents g_i
    # Deviation (BC term): the mean over a demo's steps, not the sum, estimated on S random
    # steps per epoch; with the sum, w_i's gradient grows with T_i and a demo's LENGTH alone
    # would decide its weight (long slow demos out, short incomplete ones in).
    err = ((bed.head(z_bc) - data["actions_t"][rows]) ** 2).sum(-1)
    bc = per_demo_mean(err, demo_of_sample, N)
    w = bed.w
    t = eq3_terms(w.detach() if warm else w, bc, g, z_path, args.m, args.c, args.h, args.q, args.size_weight)
    loss = t["action"] + t["goal"] + t["path"] + t["size"]
    bed.opt.zero_grad()
    w.grad = None
    loss.backward()
    bed.opt.step()
    if not warm:  # projected gradient step on w: w <- clip(w - eta dL/dw, 0, 1)
        with torch.no_grad():
            w -= bed.eta * w.grad
        project(w)
    t["L"] = loss
    return t


def train_bed(data, args) -> Bed:
    N = len(data["names"])
    ends = data["ends"]
    starts = demo_starts(ends)
    gen = torch.Generator().manual_seed(args.seed)

    standardiser = Standardiser.fit({k: data["obs"][k] for k in data["lowdim"]})
    image_size = int(data["obs"][data["images"][0]].shape[1]) if data["images"] else 84
    config = dict(lowdim={k: int(np.prod(data["obs"][k].shape[1:])) for k in data["lowdim"]},
                  images=list(data["images"]), image_size=image_size, latent_dim=args.latent_dim,
                  group_hidden=32, fusion_hidden=64, delta_keys=list(data["delta_keys"]))
    phi = Encoder(config)
    head = ActionHead(args.latent_dim, action_dim=data["actions"].shape[1])
    embedder = BedEncoder(phi, standardiser)
    phi.train()
    opt = torch.optim.Adam(list(phi.parameters()) + list(head.parameters()), lr=args.lr)
    w = torch.ones(N, requires_grad=True)            # one learnable scalar per demonstration
    # Deviation (warm-up): for the first --warmup epochs w stays at 1 and only theta trains, so
    # that the first w steps compare demos under a policy that already fits the majority.
    # Projected gradient descent on w: w <- clip(w - eta * dL/dw, 0, 1). The step is capped at
    # eta <= 1/L, L = 2kN the curvature of the size prior along the all-ones direction: a larger
    # step makes all w_i overshoot together and oscillate.
    eta = min(args.lr_w, 1.0 / max(1e-12, 2 * args.size_weight * N))
    bed = Bed(phi, head, embedder, opt, w, eta)

    lo, hi, frac = path_indices(ends, args.path_len)
    path = torch.from_numpy(lo), torch.from_numpy(hi), torch.from_numpy(frac)[..., None]
    data = dict(data, actions_t=torch.from_numpy(data["actions"]))
    lengths = torch.from_numpy(ends - starts)
    S = args.steps_per_demo
    demo_of_sample = torch.arange(N).repeat_interleave(S)

    bed.hist_w = np.zeros((args.epochs + 1, N), np.float32)
    bed.hist_w[0] = w.detach().numpy()
    bed.hist_terms = np.zeros((args.epochs, 5), np.float64)
    bed.hist_r = np.zeros((args.epochs, N), np.float32)
    bar = progress_bar(range(args.epochs), desc="BED", unit="epoch")
    for epoch in bar:
        # S random steps of every demo for the action term, and every demo's resampled path
        offs = (torch.rand(N, S, generator=gen) * lengths[:, None]).long()
        rows = (torch.from_numpy(starts)[:, None] + offs).reshape(-1)
        t = bed_step(bed, data, rows, demo_of_sample, path, args, warm=epoch < args.warmup)
        bed.hist_r[epoch] = t["r"].numpy()
        bed.hist_w[epoch + 1] = w.detach().numpy()
        bed.hist_terms[epoch] = [float(t[n].detach()) for n in ("action", "goal", "path", "size", "L")]
        if epoch % 10 == 0 or epoch == args.epochs - 1:
            bar.set_postfix(action=f"{float(t['action'].detach()):.3f}", goal=f"{float(t['goal'].detach()):.3f}",
                            path=f"{float(t['path'].detach()):.3f}", size=f"{float(t['size'].detach()):.3f}",
                            sum_w=f"{float(w.detach().sum()):.1f}")
    return bed


@torch.no_grad()
def embed_all(phi, embedder, data, batch=2048):
    """Fix z's standardisation to the statistics of all steps, then z of every step in order."""
    n = len(data["actions"])
    phi.eval()
    u = torch.cat([phi.features(embedder.to_tensors(data["obs"], np.arange(s, min(n, s + batch))))
                   for s in range(0, n, batch)])
    phi.set_latent_stats(u)
    return phi.norm(u).numpy().astype(np.float32)


# ----------------------------------------------------------------------------
# the data: every step of every demo, concatenated (demo i is rows starts[i]:ends[i])
# ----------------------------------------------------------------------------
def choose_obs_keys(path, mode, obs_keys=None):
    """The low-dim keys (--obs-keys, or every one of the file: gib.io.lowdim_keys) and the cameras phi sees,
    and what is left out: printed, never dropped silently."""
    lowdim, left_out = lowdim_keys(path, obs_keys)
    images = [k for k in IMAGE_KEYS if k in left_out] if mode == "auto" else []
    if not lowdim and not images:
        raise UserError(f"{path}: obs has no low-dim key (one vector per step) and no camera of {IMAGE_KEYS} "
                        f"(--obs {mode}); available: {sorted(left_out)}")
    left_out = {k: w for k, w in left_out.items() if k not in images}
    if mode != "auto":
        left_out.update({k: "a camera; --obs lowdim" for k in IMAGE_KEYS if k in left_out})
    return lowdim, images, left_out


def load_dataset(path, mode, delta_keys=None, obs_keys=None):
    """Every step of every demo, concatenated. delta_keys None: those of DELTA_KEYS present."""
    lowdim, images, left_out = choose_obs_keys(path, mode, obs_keys)
    D = load_demos(path, obs_keys=lowdim + images)
    demos = D["demos"]
    lengths = [len(d["actions"]) for d in demos]
    if min(lengths) < 1:
        raise UserError(f"{path}: a demo has no steps; rerun 01_collect.py")
    obs = {k: np.concatenate([d["obs"][k] for d in demos]).reshape(sum(lengths), -1) if k in lowdim
           else np.concatenate([d["obs"][k] for d in demos]) for k in lowdim + images}
    if delta_keys is None:
        delta_keys = [k for k in DELTA_KEYS if k in lowdim]
    unknown = [k for k in delta_keys if k not in lowdim]
    if unknown:
        raise UserError(f"--delta-keys {' '.join(unknown)}: not among the low-dim obs of {path} ({lowdim})")
    ends = episode_ends(lengths)
    obs = with_deltas(obs, delta_keys, ends)
    used = describe_keys(lowdim, left_out)
    lowdim = lowdim + [k + DELTA_SUFFIX for k in delta_keys]
    return dict(
        names=D["demo_names"], obs=obs, lowdim=lowdim, images=images, delta_keys=list(delta_keys), used=used,
        actions=np.concatenate([d["actions"] for d in demos]).astype(np.float32),
        ends=ends, lengths=np.array(lengths),
        operator=[d["operator"] for d in demos],
        gt_good=[d["gt_subtask_good"] for d in demos], gt_errors=[d["gt_errors"] for d in demos],
    )


def path_indices(ends, T):
    """Rows and weights that resample each demo's latent path to T points.

    Deviation (common length T): the paper does not give T; --path-len 32 by default, short
    enough to be cheap, long enough that the pick/place/close phases each get several points.
    Normalised time tau = 0, 1/(T-1), ..., 1 maps to step p = tau * (T_i - 1) of demo i;
    z_i(tau) = (1 - frac) * z[lo] + frac * z[hi], lo = floor(p), hi = lo + 1 (linear
    interpolation). tau = 1 is the last step exactly, so g_i = z_i(1).
    Returns lo, hi (N, T) int64 global row indices and frac (N, T) float32.
    """
    starts = demo_starts(ends)
    L = ends - starts
    p = np.linspace(0.0, 1.0, T)[None, :] * (L[:, None] - 1)
    lo = np.floor(p).astype(np.int64)
    hi = np.minimum(lo + 1, L[:, None] - 1)
    frac = (p - lo).astype(np.float32)
    return lo + starts[:, None], hi + starts[:, None], frac


# ----------------------------------------------------------------------------
# the stage
# ----------------------------------------------------------------------------
def demo_groups(data):
    """Each demo's group (report, figure): 'expert', 'lay, error-free', 'lay, bad subtask'; None: unknown."""
    out = []
    for op, g in zip(data["operator"], data["gt_good"]):
        if op == "expert":
            out.append("expert")
        elif is_lay(op) and g is not None:
            out.append("lay, bad subtask" if (np.asarray(g) == 0).any() else "lay, error-free")
        else:
            out.append("lay" if is_lay(op) else None)
    return out


def report(data, w, w_binary, log=print, verbose=False):
    """Log a summary of the final w (every demo's with verbose); measure w_binary = 0 against the demos that have
    a bad subtask (labels: measuring only)."""
    from collections import Counter

    ops = [str(o) for o in data["operator"]]
    kept, rej = Counter(o for o, b in zip(ops, w_binary) if b == 1), Counter(o for o, b in zip(ops, w_binary) if b == 0)
    log(f"final w: {int((w_binary == 1).sum())} of {len(w)} demos kept (w_binary 1), {int((w_binary == 0).sum())} "
        f"rejected, {int(((w > 0.01) & (w < 0.99)).sum())} with 0.01 < w < 0.99; kept / rejected by operator: "
        + ", ".join(f"{o} {kept[o]}/{rej[o]}" for o in sorted(set(ops))) + " (--verbose: every demo's w)")
    if verbose:
        log("final w, sorted (name, operator, w, ground-truth errors):")
        for i in np.argsort(w, kind="stable"):
            errs = data["gt_errors"][i]
            errs = ",".join(e for e in errs if e) if errs else ""
            log(f"  {data['names'][i]:>9s}  {str(data['operator'][i]):7s}  w={w[i]:.3f}  {errs}")
    groups = np.array([str(g) for g in demo_groups(data)])
    metrics = dict(n_demos=len(w), n_rejected=int((w_binary == 0).sum()))
    bad = groups == "lay, bad subtask"
    if set(groups) <= {"expert", "lay, bad subtask", "lay, error-free"} and bad.any():
        rejected = w_binary == 0
        tp = int((bad & rejected).sum())
        expert = groups == "expert"
        metrics.update(precision=tp / max(1, rejected.sum()), recall=tp / bad.sum(),
                       expert_kept=float((w_binary[expert] == 1).mean()) if expert.any() else float("nan"))
        log(f"w_binary = 0 against demos with a bad subtask: precision {metrics['precision']:.3f} "
            f"({tp}/{rejected.sum()} rejected have one), recall {metrics['recall']:.3f} "
            f"({tp}/{bad.sum()} rejected); "
            + (f"experts kept at w=1: {metrics['expert_kept']:.3f}" if expert.any() else "no expert demos"))
        free = groups == "lay, error-free"
        if free.any():
            metrics["error_free_lay_kept"] = float((w_binary[free] == 1).mean())
            log(f"error-free lay demos kept at w=1: {metrics['error_free_lay_kept']:.3f} ({int(free.sum())} demos)")
    return metrics


def build_parser():
    p = argparse.ArgumentParser(
        description="BED (Eq. 3): learn latents z and a weight w per demonstration (1 good, 0 bad).",
        formatter_class=HelpFormatter)
    p.add_argument("--data", default="data/demos.hdf5", help="robomimic-layout HDF5 from 01_collect.py")
    p.add_argument("--out", default=None, help="output .npz; the encoder checkpoint goes beside it (.pt). Default: "
                   "bed.npz beside --data, bed_<variant>.npz for data/demos_<variant>.hdf5, with a token per "
                   "non-default flag (gib.names), e.g. bed_m0.5.npz")
    p.add_argument("--seed", type=int, default=0, help="random seed of the run written to --out (same seed, same result)")
    p.add_argument("--pool-seeds", type=int, nargs="*", default=list(POOL_SEEDS), metavar="SEED",
                   help="more BED runs, one per seed, each written beside --out as <out stem>_s<seed>.npz (+ .pt), "
                        "for 04's --bed-pool (NOT the paper; docs/pooling.md); the flag with no seeds: one run")
    p.add_argument("--figures", default="figures", help="folder for bed_weights.png and bed_loss.png ('' to skip); a "
                   "variant run's default is figures/<out name>/")
    p.add_argument("--verbose", action="store_true", help="log every demo's final w (by default: counts and the rejected)")
    g = p.add_argument_group("Eq. 3")
    g.add_argument("--c", type=float, default=20.0, help="weight of the action-consistency (BC) term")
    g.add_argument("--h", type=float, default=1.0, help="weight of the goal-consistency term")
    g.add_argument("--q", type=float, default=1.0, help="weight of the path-consistency term")
    g.add_argument("--size-weight", type=float, default=1.0,
                   help="the paper's k: strength of the size prior (m*N - sum w)^2")
    # Deviation: the paper sets m by hand; the crowd's 0.3 was chosen on held-out collections (docs/bed_m.md).
    g.add_argument("--m", type=float, default=0.3,
                   help="expected FRACTION of good demos, in (0, 1]; 0.3 for the crowd, 0.5 without knowledge of the data")
    g.add_argument("--latent-dim", type=int, default=32, help="the paper's d: latent dimension of z")
    g = p.add_argument_group("training")
    g.add_argument("--epochs", type=int, default=600,
                   help="passes over the N demos (each: --steps-per-demo sampled steps + the whole resampled path)")
    g.add_argument("--warmup", type=int, default=100, help="first epochs with w held at 1 (only theta trains)")
    g.add_argument("--lr", type=float, default=1e-3, help="Adam learning rate of phi and the action head")
    g.add_argument("--lr-w", type=float, default=0.05, help="step size of the projected gradient step on w (capped at 1/(2 k N), k = --size-weight)")
    g.add_argument("--path-len", type=int, default=32, help="common length T of the latent paths (Z is T x d)")
    g.add_argument("--steps-per-demo", type=int, default=16, help="steps sampled per demo per epoch for the BC term")
    g.add_argument("--encoder-grad", choices=["bc", "all"], default="bc",
                   help="which Eq. 3 terms train phi: only the action (BC) term, or all of them")
    g.add_argument("--threads", type=int, default=1,
                   help="torch CPU threads; the networks are small, so 1 is usually fastest")
    g.add_argument("--obs", choices=["auto", "lowdim"], default="auto",
                   help=f"auto: low-dim keys plus the cameras {' '.join(IMAGE_KEYS)} where the file has them; lowdim: no cameras")
    g.add_argument("--obs-keys", nargs="+", action="extend", default=None, metavar="KEY",
                   help="the low-dim obs keys phi sees; default: every low-dim key of the file (01's five, or e.g. "
                        "a robosuite file's own), printed with those left out")
    g.add_argument("--delta-keys", nargs="*", default=None, metavar="KEY",
                   help="low-dim keys whose step-to-step change s_t - s_{t-1} phi also sees; None (the default): "
                        f"those of {' '.join(DELTA_KEYS)} in the file; the flag with no keys: the paper's "
                        "states only")
    return p


def validate(args):
    """Every flag's range, before any work (one-line errors naming the valid range)."""
    check_range("m", args.m, 0.0, 1.0, lo_open=True, what="the expected fraction of good demos")
    for n in ("c", "h", "q", "size_weight"):
        check_range(n, getattr(args, n), 0.0)
    # upper bounds far above any sensible run: a typo is a one-line refusal, not a MemoryError or an endless run
    for n, hi in (("latent_dim", 4096), ("epochs", 10**6), ("steps_per_demo", 10**5), ("threads", 1024)):
        check_range(n, getattr(args, n), 1, hi)
    check_range("path_len", args.path_len, 2, 10**4)
    check_range("warmup", args.warmup, 0, args.epochs - 1, what="below --epochs, or w never moves")
    check_range("lr", args.lr, 0.0, lo_open=True)
    check_range("lr_w", args.lr_w, 0.0, lo_open=True)
    if Path(args.out).suffix != ".npz":
        raise UserError(f"--out {args.out} must end in .npz (the checkpoint goes beside it as .pt)")
    for s in args.pool_seeds:
        check_range("pool_seeds", s, 0, 2**32 - 1)
    if args.seed in args.pool_seeds or len(set(args.pool_seeds)) != len(args.pool_seeds):
        raise UserError(f"--pool-seeds {' '.join(map(str, args.pool_seeds))} must differ from --seed {args.seed} and "
                        "from each other (give the flag with no seeds for one run)")


def run_bed(data, args, out: Path, figs: Path | None) -> dict:
    """One BED run of seed args.seed: train, embed every state, write out (.npz) and its checkpoint (.pt)."""
    ckpt = out.with_suffix(".pt")
    seed_everything(args.seed)
    bed = train_bed(data, args)
    w = bed.w.detach().numpy().astype(np.float32)
    w_binary = np.round(w).astype(np.int8)
    z = embed_all(bed.phi, bed.embedder, data)
    metrics = report(data, w, w_binary, verbose=args.verbose)

    # the pair bed.npz + bed.pt shares one run id; both are checked finite before either is written.
    # The id is a hash of what the run produced (w, z) and its settings (the arguments but the file
    # paths and the pool), so it is deterministic for a --seed (same bytes on a rerun) and differs between
    # any two runs whose results differ.
    settings = sorted((k, v) for k, v in vars(args).items() if k not in ("data", "out", "figures", "pool_seeds", "verbose"))
    run_id = hashlib.sha256(w.tobytes() + z.tobytes() + repr(settings).encode()).hexdigest()[:32]
    arrays = dict(demo_names=np.array(data["names"]), w=w, w_binary=w_binary, z=z,
                  episode_ends=data["ends"].astype(np.int64), run_id=np.array(run_id))
    ck = encoder_checkpoint(bed.phi, bed.embedder.standardiser, extra=dict(
        head=bed.head.state_dict(), args={k: v for k, v in vars(args).items() if k not in ("pool_seeds", "verbose")},
        demo_names=list(data["names"]), w=w.tolist(), run_id=run_id))
    fix = f"BED diverged (lower --lr / --lr-w); {out} and {ckpt} are left as they were"
    require_finite(arrays, f"refusing to write {out}", fix)
    require_finite(ck, f"refusing to write {ckpt}", fix)
    save_npz(out, **arrays)
    save_torch(ckpt, ck)
    written = [f"{out} (z {z.shape})", str(ckpt)]
    if figs:
        from gib.figures import plot_bed_loss, plot_bed_weights

        plot_bed_weights(figs / "bed_weights.png", bed.hist_w, bed.hist_r, demo_groups(data), args.warmup,
                         args.size_weight, args.m)
        plot_bed_loss(figs / "bed_loss.png", bed.hist_terms, args.c, args.h, args.q, args.size_weight, args.warmup)
        written += [str(figs / "bed_weights.png"), str(figs / "bed_loss.png")]
    print("wrote " + ", ".join(written))
    return metrics


BED_SKIP = ("data", "out", "figures", "pool_seeds", "verbose")   # flags that do not change bed.npz (gib.names)


def default_out(args) -> str:
    """bed<data variant>[_<token>...].npz beside --data (gib.names): data/demos.hdf5 -> data/bed.npz,
    --m 0.5 -> data/bed_m0.5.npz, data/demos_seed101.hdf5 -> data/bed_seed101.npz."""
    tag = names.join([names.suffix_of(args.data, "demos")], names.tokens(build_parser(), args, BED_SKIP))
    return str(Path(args.data).parent / f"bed{'_' * bool(tag)}{tag}.npz")


def main(args):
    if args.out is None:
        args.out = default_out(args)
    args.figures = names.figures_folder("figures", args.figures, Path(args.out).stem, "bed", args.out)
    validate(args)
    require_data(args.data)
    # Deviation (--pool-seeds, not the paper, which trains BED once): runs of other seeds, which 04 pools, since
    # BED's seed decides which bad subtasks GiB finds (docs/pooling.md). Each is the run `--seed s --out
    # <out stem>_s<s>.npz` gives alone, without figures.
    runs = [(args.seed, Path(args.out))] + [(s, bed_run_path(args.out, s)) for s in args.pool_seeds]
    figs = Path(args.figures) if args.figures else None
    outs = {}
    for s, out in runs:
        label = "--out" if s == args.seed else f"--pool-seeds {s}"
        outs.update({label: out, f"the checkpoint beside {label}": out.with_suffix(".pt")})
    check_paths({"--data": args.data}, {**outs, "--figures bed_weights.png": figs and figs / "bed_weights.png",
                                        "--figures bed_loss.png": figs and figs / "bed_loss.png"})
    torch.set_num_threads(args.threads)

    data = load_dataset(args.data, args.obs, args.delta_keys, args.obs_keys)
    N = len(data["names"])
    print(f"{args.data}: {N} demos, {len(data['actions'])} steps, actions {data['actions'].shape[1]}-D; {data['used']}; "
          f"cameras {data['images'] or 'none'}; phi's inputs {data['lowdim']}")
    first = args.seed
    metrics = None
    for s, out in runs:
        args.seed = s
        if len(runs) > 1:
            print(f"BED run of seed {s} ({runs.index((s, out)) + 1} of {len(runs)})")
        m = run_bed(data, args, out, figs if s == first else None)
        metrics = metrics or m
    args.seed = first
    return metrics


if __name__ == "__main__":
    run_cli(main, build_parser())
