"""The BED networks (paper section "BED model and Baselines"): encoder phi and action head.

    phi:  state s -> latent z in R^{latent_dim}           (the paper's R^d)
          one small MLP per low-dim observation group   (paper: an MLP per low-dim input)
          one small CNN + spatial softmax per camera    (paper: a ResNet-18 per camera)
          a fusion MLP over the concatenated features
          a fixed standardisation of the output         (see Deviation below)
    pi_hat_theta: z -> a in R^7, a three-layer MLP      (paper: "a three-layer MLP, action decoder")

`load_bed_encoder("data/bed.pt")` rebuilds phi from the checkpoint written by
02_bed.py, with its standardisation statistics, so anyone can embed new data:

    enc = load_bed_encoder("data/bed.pt")
    z = enc.embed(obs)          # obs: {key: (T, ...) array} of ONE demo in time order, as in
                                # the HDF5 (the step-to-step changes are computed from it);
                                # z: (T, latent_dim) float32
"""
from __future__ import annotations

import numpy as np
import torch
from torch import nn

from gib.io import UserError, demo_starts, require_file, require_finite


def mlp(sizes, final_act=False):
    """Linear layers with ReLU between them (and after the last one if final_act)."""
    layers = []
    for i in range(len(sizes) - 1):
        layers.append(nn.Linear(sizes[i], sizes[i + 1]))
        if i < len(sizes) - 2 or final_act:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


DELTA_SUFFIX = "_delta"


def with_deltas(obs: dict, keys, ends=None) -> dict:
    """obs plus, for each key k in keys, obs[k + "_delta"] = s_t - s_{t-1}: the change since
    the previous step, computed inside each demo and 0 at a demo's first step.

    obs holds the steps of one or more demos in order; ends (N,) are the demos' exclusive end
    rows (gib.io.episode_ends), or None for a single demo.
    """
    out = dict(obs)
    starts = [0] if ends is None else demo_starts(ends)
    for k in keys:
        x = np.asarray(obs[k], np.float32)
        dx = np.zeros_like(x)
        dx[1:] = x[1:] - x[:-1]
        dx[starts] = 0.0  # no change across demo boundaries
        out[k + DELTA_SUFFIX] = dx
    return out


class SpatialSoftmax(nn.Module):
    """(B, C, H, W) feature maps -> (B, 2C): the expected (x, y) image position of each channel.

    A softmax over the H*W positions of each channel gives a distribution; its mean
    position is a "keypoint" in [-1, 1]^2 (Levine et al. 2016; robomimic's image encoder).
    """

    def __init__(self, h, w):
        super().__init__()
        ys, xs = torch.meshgrid(torch.linspace(-1, 1, h), torch.linspace(-1, 1, w), indexing="ij")
        self.register_buffer("pos", torch.stack([xs.reshape(-1), ys.reshape(-1)], 1))  # (H*W, 2)

    def forward(self, x):
        b, c, h, w = x.shape
        p = torch.softmax(x.reshape(b, c, h * w), dim=-1)  # (B, C, H*W)
        return (p @ self.pos).reshape(b, 2 * c)             # (B, 2C)


class ConvEncoder(nn.Module):
    """A small CNN for one camera: 3 conv layers, spatial softmax (16 keypoints), a linear layer."""

    def __init__(self, image_size=84, channels=16, out_dim=64):
        super().__init__()
        self.conv = nn.Sequential(                     # 84 -> 40 -> 19 -> 17 (cheap enough for a CPU)
            nn.Conv2d(3, channels, 5, stride=2), nn.ReLU(),
            nn.Conv2d(channels, channels, 3, stride=2), nn.ReLU(),
            nn.Conv2d(channels, channels, 3),
        )
        with torch.no_grad():
            h = self.conv(torch.zeros(1, 3, image_size, image_size)).shape[-1]
        self.softmax = SpatialSoftmax(h, h)
        self.out = nn.Sequential(nn.Linear(2 * channels, out_dim), nn.ReLU())

    def forward(self, img):  # img: (B, 3, H, W) float in [-0.5, 0.5]
        return self.out(self.softmax(self.conv(img)))


class Encoder(nn.Module):
    """phi: a dict of observation tensors -> z (B, latent_dim).

    config: {"lowdim": {key: dim}, "images": [key, ...], "image_size": int, "latent_dim": int,
             "group_hidden": int, "fusion_hidden": int, "delta_keys": [key, ...]}
    A "<key>_delta" entry of "lowdim" is the step-to-step change of <key> (`with_deltas`);
    "delta_keys" lists the keys whose changes phi sees (missing in old checkpoints: none).
    Low-dim inputs are expected already standardised (see `Standardiser`), images as
    (B, H, W, 3) uint8 or float; the encoder scales them to [-0.5, 0.5] itself.

    Deviation (architecture): the paper's ResNet-18 per camera is replaced by the small CNN
    above (CPU budget); the low-dim groups get a 2-layer MLP each (32 units), the fusion MLP
    has one hidden layer (64 units).
    Deviation (collapse of z): the goal and path terms of Eq. 3 are smallest when every
    latent is the same point (with 02_bed.py --encoder-grad all they train phi; by default
    they do not). To make collapse impossible either way the fusion MLP's output u is
    standardised per dimension, z = (u - mean) / std, with the statistics of the batch
    while training (BatchNorm without learnable scale; the scale of z cannot shrink)
    and fixed statistics, stored in the checkpoint, afterwards.
    """

    def __init__(self, config):
        super().__init__()
        config = dict(config)
        if "latent_dim" not in config and "d" in config:      # checkpoints written before the rename
            config["latent_dim"] = config.pop("d")
        self.config = config
        gh, fh, latent_dim = config["group_hidden"], config["fusion_hidden"], config["latent_dim"]
        self.lowdim_keys = list(config["lowdim"])
        self.image_keys = list(config["images"])
        self.groups = nn.ModuleDict({k: mlp([n, gh, gh], final_act=True) for k, n in config["lowdim"].items()})
        self.cameras = nn.ModuleDict({k: ConvEncoder(config["image_size"], out_dim=gh) for k in self.image_keys})
        n_feat = gh * (len(self.lowdim_keys) + len(self.image_keys))
        self.fusion = mlp([n_feat, fh, latent_dim])
        self.norm = nn.BatchNorm1d(latent_dim, affine=False, momentum=None)  # momentum=None: exact running average

    def features(self, obs):
        """u: the fusion MLP's output, before the standardisation."""
        feats = [self.groups[k](obs[k]) for k in self.lowdim_keys]
        for k in self.image_keys:
            x = obs[k].float()
            x = x.permute(0, 3, 1, 2) / 255.0 - 0.5
            feats.append(self.cameras[k](x))
        return self.fusion(torch.cat(feats, dim=-1))

    def forward(self, obs):
        return self.norm(self.features(obs))

    @torch.no_grad()
    def set_latent_stats(self, u):
        """Fix the standardisation to the mean/variance of u (all steps of the data set)."""
        self.norm.running_mean.copy_(u.mean(0))
        self.norm.running_var.copy_(u.var(0, unbiased=False).clamp_min(1e-8))


class ActionHead(nn.Module):
    """pi_hat_theta's decoder: z -> predicted action, a three-layer MLP."""

    def __init__(self, latent_dim, action_dim=7, hidden=128):
        super().__init__()
        self.net = mlp([latent_dim, hidden, hidden, action_dim])

    def forward(self, z):
        return self.net(z)


class Standardiser:
    """Per-key mean/std of the low-dim observations, x -> (x - mean) / std (images are scaled
    inside the encoder). Not gib.diffusion's min/max normaliser."""

    def __init__(self, stats):
        self.stats = {k: (np.asarray(m, np.float32), np.asarray(s, np.float32)) for k, (m, s) in stats.items()}

    @classmethod
    def fit(cls, arrays: dict):
        stats = {}
        for k, x in arrays.items():
            x = np.asarray(x, np.float64).reshape(len(x), -1)
            stats[k] = (x.mean(0), np.maximum(x.std(0), 1e-3))  # floor: constant inputs stay finite
        return cls(stats)

    def __call__(self, key, x):
        m, s = self.stats[key]
        return ((np.asarray(x, np.float32).reshape(len(x), -1) - m) / s).astype(np.float32)

    def state_dict(self):
        return {k: (m.tolist(), s.tolist()) for k, (m, s) in self.stats.items()}


class BedEncoder:
    """phi with its input standardiser, ready to embed observation dicts (numpy in, numpy out)."""

    def __init__(self, encoder: Encoder, standardiser: Standardiser):
        self.encoder = encoder.eval()
        self.standardiser = standardiser
        self.delta_keys = list(encoder.config.get("delta_keys", []))
        # the observation keys a caller gives (the "_delta" inputs are derived from them)
        self.keys = [k for k in encoder.lowdim_keys if not k.endswith(DELTA_SUFFIX)] + encoder.image_keys

    @property
    def latent_dim(self):
        return self.encoder.config["latent_dim"]

    @staticmethod
    def _require(obs, keys):
        missing = [k for k in keys if k not in obs]
        if missing:
            raise UserError(f"observations lack {missing}, which the BED encoder was trained on")

    def to_tensors(self, obs: dict, idx=None) -> dict:
        """HDF5-style obs dict, with the "<key>_delta" entries of `with_deltas` -> encoder
        input tensors (rows idx, or all)."""
        self._require(obs, self.keys + [k + DELTA_SUFFIX for k in self.delta_keys])
        out = {}
        for k in self.encoder.lowdim_keys:
            x = obs[k] if idx is None else obs[k][idx]
            out[k] = torch.from_numpy(self.standardiser(k, x))
        for k in self.encoder.image_keys:
            x = obs[k] if idx is None else obs[k][idx]
            out[k] = torch.from_numpy(np.ascontiguousarray(x))
        return out

    @torch.no_grad()
    def embed(self, obs: dict, batch_size=1024, ends=None) -> np.ndarray:
        """z for every row of obs: (T, latent_dim) float32.

        obs is one demo in time order (or several, with their episode ends): the step-to-step
        changes phi sees are computed here from consecutive rows."""
        self._require(obs, self.keys)
        obs = with_deltas(obs, self.delta_keys, ends)
        T = len(obs[self.keys[0]])
        zs = []
        for s in range(0, T, batch_size):
            zs.append(self.encoder(self.to_tensors(obs, np.arange(s, min(T, s + batch_size)))))
        return torch.cat(zs).numpy().astype(np.float32) if zs else np.zeros((0, self.latent_dim), np.float32)


def encoder_checkpoint(encoder: Encoder, standardiser: Standardiser, extra=None) -> dict:
    """What data/bed.pt holds: config, encoder weights, standardisation statistics."""
    ck = {"config": encoder.config, "encoder": encoder.state_dict(), "standardiser": standardiser.state_dict()}
    ck.update(extra or {})
    return ck


def bed_npz_run_id(npz_path):
    """The run id of a 02_bed.py bed.npz (None if it has none), the file read through its schema."""
    from gib.schema import BED, load_npz_as

    return load_npz_as(BED, npz_path, "02_bed.py")["run_id"]


def check_bed_pair(npz_path, npz_run_id, ck_run_id, pt_path):
    """bed.npz and bed.pt must come from one run of 02_bed.py (a kill between its two writes, or a
    copy from another run, leaves a pair that disagrees)."""
    if npz_run_id is None or ck_run_id is None or str(npz_run_id) != str(ck_run_id):
        raise UserError(f"{npz_path} and {pt_path} come from different runs of 02_bed.py "
                        f"(run ids {npz_run_id} and {ck_run_id}): rerun 02_bed.py")


def _load_ck(p, require=()):
    """A BED checkpoint through its schema (gib.schema.BED_CHECKPOINT). Tensors and plain types only:
    weights_only=True never runs code from the file (a pickled object that would call a function is refused)."""
    import warnings

    from gib.schema import BED_CHECKPOINT, check

    try:
        with warnings.catch_warnings():   # torch's note on a foreign pickle protocol: the refusal below says it
            warnings.simplefilter("ignore")
            ck = torch.load(p, map_location="cpu", weights_only=True)
    except Exception as e:
        raise UserError(f"{p} is not a BED checkpoint ({e.__class__.__name__}): rerun 02_bed.py") from None
    return {**ck, **check(BED_CHECKPOINT, ck, str(p), require=require)} if isinstance(ck, dict) else check(
        BED_CHECKPOINT, ck, str(p))


def bed_checkpoint_run_id(pt_path):
    """The run id stored in a 02_bed.py checkpoint (None if it has none)."""
    return _load_ck(require_file(pt_path, "02_bed.py"))["run_id"]


def load_bed_encoder(path="data/bed.pt") -> BedEncoder:
    """Rebuild phi from a 02_bed.py checkpoint. Where the bed.npz of the same name lies beside it,
    the two must carry the same run id (see check_bed_pair)."""
    p = require_file(path, "02_bed.py")
    ck = _load_ck(p, require=("config", "encoder"))
    from gib.schema import check_weights_fit

    check_weights_fit(lambda: Encoder(ck["config"]), ck["encoder"], str(p), "rerun 02_bed.py")
    stats = ck["standardiser"] if ck["standardiser"] is not None else ck["normaliser"]   # the old name
    if stats is None:
        raise UserError(f"{p} lacks its standardiser (a BED checkpoint of 02_bed.py): rerun 02_bed.py")
    try:
        enc = Encoder(ck["config"])
        enc.load_state_dict(ck["encoder"])
        standardiser = Standardiser(stats)
    except Exception as e:   # a config or standardiser of another shape than 02 writes
        raise UserError(f"{p} is not a BED checkpoint ({e.__class__.__name__}): rerun 02_bed.py") from None
    npz = p.with_suffix(".npz")
    if npz.is_file():
        check_bed_pair(npz, bed_npz_run_id(npz), ck.get("run_id"), p)
    require_finite(ck["encoder"], str(p), "rerun 02_bed.py")
    return BedEncoder(enc, standardiser)
