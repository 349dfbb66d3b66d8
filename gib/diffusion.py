"""A small Diffusion Policy (Chi et al., 2023) for a CPU, shared by stages 05 and 06.

The policy the paper trains on GiB-filtered data ("Baselines": Diffusion Policy
with default hyperparameters). Here it is shrunk so it trains in minutes on a
laptop CPU, but keeps the parts that make it a Diffusion Policy:

  * a denoiser eps_theta over an action chunk, conditioned by FiLM on the
    observation features (observation horizon To = 2, prediction horizon Tp = 16,
    the first Ta = 8 actions after the current step are executed). The default
    is Diffusion Policy's 1-D temporal convolutional U-Net (`ConditionalUnet1D`);
    a residual MLP over the flattened chunk (`MLPDenoiser`, `--denoiser mlp`) costs
    a quarter of its CPU time per step but, measured on this task, learns far less
    per step and per CPU-minute (docs/training_budget.md);
  * DDPM training with K = 100 noising steps and v-prediction: the denoiser predicts
    v = sqrt(alpha_bar_k) eps - sqrt(1 - alpha_bar_k) x_0 (Salimans & Ho 2022), every noising step
    weighted alike (`--loss-weight min-snr` weights them by min(SNR_k, gamma) / (SNR_k + 1));
    `--prediction epsilon` predicts the noise, as DDPM and Diffusion Policy do;
  * an exponential moving average (EMA) of the weights, used for inference;
  * a few-step DDIM sampler (deterministic, eta = 0) for inference;
  * a min/max normaliser to [-1, 1] fitted on the kept training data.

Notation. DDPM calls its per-step noise variance "beta_t". The GiB paper uses
beta for the subtask weights of Eq. (2), so here the noise variances are `b`
(b_k, k = 0..K-1), alpha_k = 1 - b_k and alpha_bar_k = prod_{s<=k} alpha_s.
The forward process is
    q(x_k | x_0) = N( sqrt(alpha_bar_k) x_0 , (1 - alpha_bar_k) I ).
"""
from __future__ import annotations

import copy
import math
import warnings
from dataclasses import asdict, dataclass, field

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

# ----------------------------------------------------------------------------
# configuration
# ----------------------------------------------------------------------------


@dataclass
class PolicyConfig:
    """Every hyperparameter of the policy, documented once. 05_train_policy.py's flags default to these."""
    obs_dim: int                 # one observation step (concatenated low-dim keys)
    action_dim: int = 7
    obs_horizon: int = 2         # To
    pred_horizon: int = 16       # Tp
    action_horizon: int = 8      # Ta (executed per network call)
    num_noise_steps: int = 100   # K, the DDPM noising steps (not the gradient steps of 05's --steps)
    num_infer_steps: int = 10    # DDIM steps at inference
    denoiser: str = "unet"       # "unet" (ConditionalUnet1D, the default) or "mlp" (MLPDenoiser)
    width: int = 256             # mlp: hidden width
    depth: int = 3               # mlp: residual blocks
    down_dims: tuple = (32, 64, 128)  # unet: channel widths per level
    kernel_size: int = 5         # unet
    n_groups: int = 8            # unet: GroupNorm groups
    step_emb_dim: int = 64       # sinusoidal embedding of the noising step k
    loss_weight: str = "uniform"  # per noising step: "uniform" (DDPM's simple loss) or "min-snr" (Hang et al. 2023)
    snr_gamma: float = 5.0       # min-snr: the SNR above which a step's weight falls as gamma / SNR
    # Deviation: Diffusion Policy predicts epsilon. v-prediction weighs the noisiest steps, which the sampler reads
    # first, most; at a quarter of the compute it reached the earlier recipe's plateau (docs/policy_recipe.md).
    prediction: str = "v"        # the denoiser's target: "v" (Salimans & Ho 2022) or "epsilon" (the noise, DDPM's)
    obs_keys: list = field(default_factory=list)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["down_dims"] = list(self.down_dims)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "PolicyConfig":
        d = dict(d)
        d["down_dims"] = tuple(d["down_dims"])
        if "num_train_steps" in d:  # checkpoints written before the rename
            d["num_noise_steps"] = d.pop("num_train_steps")
        if "denoiser" not in d:  # checkpoints written before the MLP denoiser: always the U-Net
            d["denoiser"] = "unet"
        if "prediction" not in d:  # checkpoints written before --prediction: always epsilon
            d["prediction"] = "epsilon"
        if "loss_weight" not in d:  # checkpoints written before --loss-weight: always uniform
            d["loss_weight"] = "uniform"
        return cls(**d)


def flat_obs(obs: dict, keys, T=None) -> np.ndarray:
    """The policy's observation vector: obs[k] for k in keys, flattened and concatenated.

    T=None: one step, (D,) (06's rollouts). T given: a whole demo, (T, D) (05's training
    data). One function for both, so training and rollout always agree on the layout.
    """
    lead = () if T is None else (T,)
    return np.concatenate([np.asarray(obs[k], np.float32).reshape(*lead, -1) for k in keys], -1)


# ----------------------------------------------------------------------------
# normaliser: per-dimension min/max -> [-1, 1]
# ----------------------------------------------------------------------------
class Normalizer:
    """x_n = 2 (x - lo) / (hi - lo) - 1, per dimension.

    A dimension that never varies in the training data (hi - lo < eps) is
    only shifted (scale 1), so it maps to 0 instead of dividing by zero.
    """

    def __init__(self, lo: torch.Tensor, hi: torch.Tensor, eps: float = 1e-4):
        lo, hi = torch.as_tensor(lo, dtype=torch.float32), torch.as_tensor(hi, dtype=torch.float32)
        rng = hi - lo
        flat = rng < eps
        self.scale = torch.where(flat, torch.ones_like(rng), 2.0 / rng.clamp_min(eps))
        self.offset = torch.where(flat, -(lo + hi) / 2, -1.0 - 2.0 * lo / rng.clamp_min(eps))

    @classmethod
    def fit(cls, x) -> "Normalizer":
        x = torch.as_tensor(x, dtype=torch.float32).reshape(-1, x.shape[-1])
        return cls(x.min(0).values, x.max(0).values)

    def normalize(self, x):
        return x * self.scale.to(x.device) + self.offset.to(x.device)

    def unnormalize(self, x):
        return (x - self.offset.to(x.device)) / self.scale.to(x.device)

    def state_dict(self) -> dict:
        return {"scale": self.scale.clone(), "offset": self.offset.clone()}

    @classmethod
    def from_state_dict(cls, d: dict) -> "Normalizer":
        n = cls.__new__(cls)
        n.scale, n.offset = d["scale"].float(), d["offset"].float()
        return n


# ----------------------------------------------------------------------------
# noise schedule (DDPM forward process)
# ----------------------------------------------------------------------------
class NoiseSchedule:
    """Squared-cosine schedule (Nichol & Dhariwal 2021), the Diffusion Policy default.

    alpha_bar(k) = f(k) / f(0), f(k) = cos^2( (k/K + s) / (1 + s) * pi/2 ), s = 0.008,
    b_k = min(1 - alpha_bar(k+1) / alpha_bar(k), 0.999).
    Index k = 0..K-1 is the k-th noising step: x_k has been noised k+1 times.
    """

    def __init__(self, K: int = 100, s: float = 0.008, max_b: float = 0.999):
        self.K = K
        f = lambda u: math.cos((u / K + s) / (1 + s) * math.pi / 2) ** 2  # noqa: E731
        b = [min(1.0 - f(k + 1) / f(k), max_b) for k in range(K)]
        self.b = torch.tensor(b, dtype=torch.float64)
        self.alpha = 1.0 - self.b
        self.alpha_bar = torch.cumprod(self.alpha, 0)
        self.snr = self.alpha_bar / (1.0 - self.alpha_bar)   # signal-to-noise ratio of x_k, (K,) float64

    def q_sample(self, x0, k, eps):
        """Sample x_k ~ q(x_k | x_0) = N(sqrt(alpha_bar_k) x_0, (1 - alpha_bar_k) I)."""
        ab = self.alpha_bar.to(x0.device)[k].float().view(-1, *([1] * (x0.dim() - 1)))
        return ab.sqrt() * x0 + (1.0 - ab).sqrt() * eps

    def v_target(self, x0, k, eps):
        """v = sqrt(alpha_bar_k) eps - sqrt(1 - alpha_bar_k) x_0, the v-prediction target. Its error weighs the
        epsilon error by (SNR_k + 1) / SNR_k, so the noisiest steps, which the sampler reads first, weigh most."""
        ab = self.alpha_bar.to(x0.device)[k].float().view(-1, *([1] * (x0.dim() - 1)))
        return ab.sqrt() * eps - (1.0 - ab).sqrt() * x0

    def ddim_timesteps(self, n: int) -> list:
        """n evenly spaced noising indices, from K-1 down to 0."""
        step = self.K // n
        return list(range(self.K - 1, -1, -step))[:n] if step > 0 else list(range(self.K - 1, -1, -1))


# ----------------------------------------------------------------------------
# the network: 1-D temporal conv U-Net with FiLM conditioning
# ----------------------------------------------------------------------------
class SinusoidalEmbedding(nn.Module):
    def __init__(self, dim: int):
        super().__init__()
        self.dim = dim

    def forward(self, k):
        half = self.dim // 2
        freqs = torch.exp(-math.log(10000.0) * torch.arange(half, device=k.device) / (half - 1))
        arg = k.float()[:, None] * freqs[None]
        return torch.cat([arg.sin(), arg.cos()], -1)


class ConvBlock(nn.Module):
    """Conv1d -> GroupNorm -> Mish over the time axis."""

    def __init__(self, c_in, c_out, kernel, groups):
        super().__init__()
        self.net = nn.Sequential(nn.Conv1d(c_in, c_out, kernel, padding=kernel // 2),
                                 nn.GroupNorm(groups, c_out), nn.Mish())

    def forward(self, x):
        return self.net(x)


class FiLMResBlock(nn.Module):
    """Two conv blocks; between them the features are modulated by FiLM:
    h <- gamma(c) * h + delta(c), with (gamma, delta) a linear function of the condition c."""

    def __init__(self, c_in, c_out, cond_dim, kernel, groups):
        super().__init__()
        self.block1 = ConvBlock(c_in, c_out, kernel, groups)
        self.block2 = ConvBlock(c_out, c_out, kernel, groups)
        self.film = nn.Sequential(nn.Mish(), nn.Linear(cond_dim, 2 * c_out))
        self.skip = nn.Conv1d(c_in, c_out, 1) if c_in != c_out else nn.Identity()

    def forward(self, x, c):
        h = self.block1(x)
        gamma, delta = self.film(c).unsqueeze(-1).chunk(2, dim=1)
        h = gamma * h + delta
        return self.block2(h) + self.skip(x)


class ConditionalUnet1D(nn.Module):
    """eps_theta(x_k, k, obs): predicts the noise added to an action chunk x_0 (B, Tp, Da)."""

    def __init__(self, action_dim, cond_dim, down_dims=(64, 128, 256), kernel=5, step_emb_dim=64, groups=8):
        super().__init__()
        self.step_emb = nn.Sequential(SinusoidalEmbedding(step_emb_dim), nn.Linear(step_emb_dim, 4 * step_emb_dim),
                                      nn.Mish(), nn.Linear(4 * step_emb_dim, step_emb_dim))
        c = step_emb_dim + cond_dim
        dims = [action_dim] + list(down_dims)
        self.down = nn.ModuleList()
        for i, (a, b) in enumerate(zip(dims[:-1], dims[1:])):
            last = i == len(down_dims) - 1
            self.down.append(nn.ModuleList([FiLMResBlock(a, b, c, kernel, groups), FiLMResBlock(b, b, c, kernel, groups),
                                            nn.Conv1d(b, b, 3, 2, 1) if not last else nn.Identity()]))
        mid = down_dims[-1]
        self.mid = nn.ModuleList([FiLMResBlock(mid, mid, c, kernel, groups), FiLMResBlock(mid, mid, c, kernel, groups)])
        self.up = nn.ModuleList()
        rev = list(reversed(down_dims))
        for i, (a, b) in enumerate(zip(rev[:-1], rev[1:])):
            self.up.append(nn.ModuleList([FiLMResBlock(2 * a, b, c, kernel, groups), FiLMResBlock(b, b, c, kernel, groups),
                                          nn.ConvTranspose1d(b, b, 4, 2, 1)]))
        self.head = nn.Sequential(ConvBlock(down_dims[0], down_dims[0], kernel, groups),
                                  nn.Conv1d(down_dims[0], action_dim, 1))

    def forward(self, x, k, cond):
        # x: (B, Tp, Da) -> channels first (B, Da, Tp)
        h = x.transpose(1, 2)
        c = torch.cat([self.step_emb(k), cond], -1)
        skips = []
        for r1, r2, down in self.down:
            h = r2(r1(h, c), c)
            skips.append(h)
            h = down(h)
        for r in self.mid:
            h = r(h, c)
        for r1, r2, up in self.up:
            h = torch.cat([h, skips.pop()], 1)
            h = up(r2(r1(h, c), c))
        return self.head(h).transpose(1, 2)


class MLPDenoiser(nn.Module):
    """eps_theta(x_k, k, obs) as a residual MLP over the flattened action chunk (B, Tp*Da).

    The chunk x_k, the step embedding of k and the observation condition are concatenated
    and mapped through `depth` residual blocks of width `width` (LayerNorm -> Linear -> FiLM ->
    Mish -> Linear, added back); FiLM modulates by (1 + gamma(c)) h + delta(c), c = (k, obs).
    The chunk keeps its temporal structure only through the data: a chunk is one vector.
    """

    def __init__(self, action_dim, pred_horizon, cond_dim, width=256, depth=3, step_emb_dim=64):
        super().__init__()
        self.Tp, self.Da = pred_horizon, action_dim
        self.step_emb = nn.Sequential(SinusoidalEmbedding(step_emb_dim), nn.Linear(step_emb_dim, 4 * step_emb_dim),
                                      nn.Mish(), nn.Linear(4 * step_emb_dim, step_emb_dim))
        c = step_emb_dim + cond_dim
        self.inp = nn.Linear(pred_horizon * action_dim + c, width)
        self.blocks = nn.ModuleList([nn.ModuleList([nn.LayerNorm(width), nn.Linear(width, width), nn.Linear(width, width),
                                                    nn.Linear(c, 2 * width)]) for _ in range(depth)])
        self.out = nn.Sequential(nn.LayerNorm(width), nn.Mish(), nn.Linear(width, pred_horizon * action_dim))

    def forward(self, x, k, cond):
        c = torch.cat([self.step_emb(k), cond], -1)
        h = self.inp(torch.cat([x.flatten(1), c], -1))
        for norm, l1, l2, film in self.blocks:
            gamma, delta = film(F.mish(c)).chunk(2, dim=-1)
            h = h + l2(F.mish((1 + gamma) * l1(norm(h)) + delta))
        return self.out(h).view(-1, self.Tp, self.Da)


# ----------------------------------------------------------------------------
# the policy: network + schedule + normalisers
# ----------------------------------------------------------------------------
class DiffusionPolicy(nn.Module):
    def __init__(self, cfg: PolicyConfig, obs_norm: Normalizer, act_norm: Normalizer):
        super().__init__()
        self.cfg = cfg
        self.obs_norm, self.act_norm = obs_norm, act_norm
        self.schedule = NoiseSchedule(cfg.num_noise_steps)
        cond_dim = cfg.obs_horizon * cfg.obs_dim
        if cfg.denoiser == "mlp":
            self.net = MLPDenoiser(cfg.action_dim, cfg.pred_horizon, cond_dim, cfg.width, cfg.depth, cfg.step_emb_dim)
        elif cfg.denoiser == "unet":
            self.net = ConditionalUnet1D(cfg.action_dim, cond_dim, cfg.down_dims, cfg.kernel_size,
                                         cfg.step_emb_dim, cfg.n_groups)
        else:
            raise ValueError(f"unknown denoiser {cfg.denoiser!r}: 'mlp' or 'unet'")

    def cond(self, obs):
        """obs (B, To, obs_dim) raw -> flattened normalised condition (B, To*obs_dim)."""
        return self.obs_norm.normalize(obs).flatten(1)

    def per_sample_loss(self, obs, actions, elem_weight=None, generator=None):
        """DDPM loss of each sample: mean over (Tp, Da) of (eps - eps_theta)^2 (cfg.prediction "epsilon") or of
        (v - v_theta)^2 ("v"), times the noising step's weight (1, or with cfg.loss_weight "min-snr"
        min(SNR_k, gamma) / SNR_k for epsilon and min(SNR_k, gamma) / (SNR_k + 1) for v: the same weight on the
        epsilon error either way).

        obs (B, To, obs_dim), actions (B, Tp, Da) raw; elem_weight (B, Tp) optional
        per-action weights inside the chunk (0 = this action is never imitated).
        """
        x0 = self.act_norm.normalize(actions)
        B = x0.shape[0]
        k = torch.randint(0, self.schedule.K, (B,), device=x0.device, generator=generator)
        eps = torch.randn(x0.shape, device=x0.device, generator=generator)
        xk = self.schedule.q_sample(x0, k, eps)
        target = eps if self.cfg.prediction == "epsilon" else self.schedule.v_target(x0, k, eps)
        err = (self.net(xk, k, self.cond(obs)) - target).pow(2).mean(-1)  # (B, Tp)
        if self.cfg.loss_weight == "min-snr":
            # Min-SNR-gamma (Hang et al. 2023): step k's loss times min(SNR_k, gamma) / SNR_k for epsilon prediction
            # (/ (SNR_k + 1) for v), so the nearly clean steps (SNR_k > gamma), whose noise is hardest to tell and
            # matters least, weigh less
            snr = self.schedule.snr.to(x0.device)[k]
            denom = snr if self.cfg.prediction == "epsilon" else snr + 1
            err = err * (snr.clamp(max=self.cfg.snr_gamma) / denom).float()[:, None]
        if elem_weight is None:
            return err.mean(-1)
        return (err * elem_weight).sum(-1) / elem_weight.shape[-1]

    @torch.no_grad()
    def sample(self, obs, generator=None, num_steps=None, noise=None):
        """DDIM (Song et al. 2021, eta = 0) from pure noise: returns raw action chunks (B, Tp, Da).

        noise (B, Tp, Da): the starting x_K; drawn from `generator` when not given. With eta = 0
        the sampler is deterministic given x_K, so a rollout's randomness is exactly its x_K's.
        """
        cfg, S = self.cfg, self.schedule
        B = obs.shape[0]
        c = self.cond(obs)
        if noise is None:
            noise = torch.randn((B, cfg.pred_horizon, cfg.action_dim), device=obs.device, generator=generator)
        x = noise.to(obs.device)
        ab = S.alpha_bar.to(obs.device).float()
        ks = S.ddim_timesteps(num_steps or cfg.num_infer_steps)
        for i, k in enumerate(ks):
            kk = torch.full((B,), k, device=obs.device, dtype=torch.long)
            out = self.net(x, kk, c)  # eps_theta(x_k, k, obs), or v_theta
            if cfg.prediction == "epsilon":
                # the predicted clean chunk: x0_hat = (x_k - sqrt(1 - ab_k) eps) / sqrt(ab_k), clipped to the data range
                x0 = ((x - (1 - ab[k]).sqrt() * out) / ab[k].sqrt()).clamp(-1, 1)
            else:
                # from v: x0_hat = sqrt(ab_k) x_k - sqrt(1 - ab_k) v (no division by a small sqrt(ab_k)), clipped
                x0 = (ab[k].sqrt() * x - (1 - ab[k]).sqrt() * out).clamp(-1, 1)
            ab_prev = ab[ks[i + 1]] if i + 1 < len(ks) else torch.tensor(1.0, device=obs.device)
            # the noise that x0_hat implies: eps = (x_k - sqrt(ab_k) x0_hat) / sqrt(1 - ab_k)
            # (re-derived from the clipped x0_hat, so the update stays consistent)
            eps = (x - ab[k].sqrt() * x0) / (1 - ab[k]).sqrt()
            # x_prev = sqrt(ab_prev) x0_hat + sqrt(1 - ab_prev) eps: x0_hat pushed back to the previous
            # (less noisy) level along the direction eps; at the last step ab_prev = 1 and x_prev = x0_hat
            x = ab_prev.sqrt() * x0 + (1 - ab_prev).sqrt() * eps
        return self.act_norm.unnormalize(x)


# ----------------------------------------------------------------------------
# EMA of weights
# ----------------------------------------------------------------------------
class EMA:
    """Exponential moving average of parameters, with the usual warm-up:
    decay_n = min(max_decay, 1 - (1 + n) ** -power)  (power 0.75, as in Diffusion Policy, whose
    inv_gamma is 1 and so left out here); theta_ema <- decay_n theta_ema + (1 - decay_n) theta."""

    def __init__(self, model: nn.Module, max_decay: float = 0.999, power: float = 0.75):
        self.model = copy.deepcopy(model).eval()
        for p in self.model.parameters():
            p.requires_grad_(False)
        self.max_decay, self.power, self.n = max_decay, power, 0

    def decay(self) -> float:
        return 0.0 if self.n <= 0 else min(self.max_decay, 1.0 - (1.0 + self.n) ** -self.power)

    @torch.no_grad()
    def update(self, model: nn.Module):
        self.n += 1
        d = self.decay()
        # theta_ema <- theta_ema + (1 - d) (theta - theta_ema), one call over every tensor (its timing:
        # measurements/policy_recipe/step_overhead.txt)
        torch._foreach_lerp_(list(self.model.parameters()), [p.detach() for p in model.parameters()], 1.0 - d)
        for be, b in zip(self.model.buffers(), model.buffers()):
            be.copy_(b)


# ----------------------------------------------------------------------------
# checkpoint
# ----------------------------------------------------------------------------
def make_checkpoint(policy: DiffusionPolicy, ema: EMA, **meta) -> dict:
    """Everything 06 needs: config, normalisers, EMA weights, plus metadata (all torch-safe types)."""
    return dict(config=policy.cfg.to_dict(), obs_norm=policy.obs_norm.state_dict(),
                act_norm=policy.act_norm.state_dict(),
                ema_state_dict={k: v.detach().cpu() for k, v in ema.model.net.state_dict().items()},
                meta=meta)


def check_checkpoint(ck, path) -> None:
    """Every field of a 05 checkpoint that 06 reads, through its schema (gib.schema.CHECKPOINT), before anything
    is built from it. Fields that older checkpoints lack take their values of then: the PolicyConfig defaults,
    and Diffusion Policy's epsilon objective from before those flags."""
    from gib.schema import CHECKPOINT, check

    if isinstance(ck, dict) and isinstance(ck.get("config"), dict):
        c = dict(ck["config"])
        if "num_train_steps" in c:          # older checkpoints (PolicyConfig.from_dict renames it)
            c["num_noise_steps"] = c.pop("num_train_steps")
        ck = {**ck, "config": {**{k: v for k, v in asdict(PolicyConfig(obs_dim=0)).items() if k != "obs_dim"},
                               "prediction": "epsilon", "loss_weight": "uniform", **c}}
    check(CHECKPOINT, ck, str(path), sep=": ")


def load_policy(path, device="cpu"):
    """Rebuild the EMA policy from a checkpoint, its fields checked first (check_checkpoint).
    Returns (policy in eval mode, meta dict)."""
    with warnings.catch_warnings():   # a junk file draws a pickle-protocol warning before its error
        warnings.filterwarnings("ignore", message=".*pickle protocol.*", category=UserWarning)
        ck = torch.load(path, map_location="cpu", weights_only=True)
    check_checkpoint(ck, path)
    from gib.schema import check_weights_fit

    cfg = PolicyConfig.from_dict(ck["config"])
    obs_norm, act_norm = Normalizer.from_state_dict(ck["obs_norm"]), Normalizer.from_state_dict(ck["act_norm"])
    check_weights_fit(lambda: DiffusionPolicy(cfg, obs_norm, act_norm).net, ck["ema_state_dict"], str(path),
                      "retrain it with 05_train_policy.py")
    pol = DiffusionPolicy(cfg, obs_norm, act_norm)
    pol.net.load_state_dict(ck["ema_state_dict"])
    return pol.to(device).eval(), ck["meta"]


def resolve_device(name: str) -> torch.device:
    """'auto' (CUDA when present), 'cpu' or 'cuda[:N]'; a one-line error for anything else."""
    from gib.io import UserError

    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cpu":
        return torch.device("cpu")
    if name.startswith("cuda"):
        if not torch.cuda.is_available():
            raise UserError(f"--device {name}: this machine has no CUDA device (use --device cpu or auto)")
        return torch.device(name)
    raise UserError(f"--device {name!r}: use auto, cpu or cuda")


def training_step_flops(policy: "DiffusionPolicy", obs, actions, elem_weight=None) -> int:
    """FLOPs of one training step's forward and backward pass on this batch, as counted by
    torch.utils.flop_counter.FlopCounterMode (matrix products and convolutions; elementwise ops and
    the optimiser step are not counted). Uses its own generator and leaves no gradient behind, so a
    training run that calls it first trains exactly as one that does not."""
    from torch.utils.flop_counter import FlopCounterMode

    gen = torch.Generator(device=obs.device).manual_seed(0)
    with FlopCounterMode(display=False) as counter:
        policy.per_sample_loss(obs, actions, elem_weight=elem_weight, generator=gen).mean().backward()
    policy.zero_grad(set_to_none=True)
    return int(counter.get_total_flops())


def denoiser_label(cfg) -> str:
    """'unet 32-64-128' (' k3' added for a kernel other than 5) or 'mlp 256x3', then ' v-pred' and ' min-snr'
    for those objectives: the denoiser, its size and its objective, as the learning curve names its lines.
    The names are fixed relative to Diffusion Policy's own choices (kernel 5, epsilon, uniform weights), not to
    05's current defaults, so an evaluation written before a default changed keeps naming its recipe."""
    dp = PolicyConfig(obs_dim=0, prediction="epsilon", loss_weight="uniform", kernel_size=5)
    obj = ("" if cfg.prediction == dp.prediction else f" {cfg.prediction}-pred") + \
        ("" if cfg.loss_weight == dp.loss_weight else f" {cfg.loss_weight}")
    if cfg.denoiser == "unet":
        k = "" if cfg.kernel_size == dp.kernel_size else f" k{cfg.kernel_size}"
        return "unet " + "-".join(str(c) for c in cfg.down_dims) + k + obj
    return f"mlp {cfg.width}x{cfg.depth}" + obj
