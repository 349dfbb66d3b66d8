"""FLOPs of one training step of 05's default policy (issue #37's unit of compute), counted by
torch.utils.flop_counter.FlopCounterMode over the forward and backward pass of 05's loss on one batch.

Usage (repository root): .venv/bin/python measurements/learning_curve_crowd/flops.py [batch]
"""
import sys

import numpy as np
import torch
from torch.utils.flop_counter import FlopCounterMode

sys.path.insert(0, ".")
from gib.diffusion import DiffusionPolicy, Normalizer, PolicyConfig  # noqa: E402

OBS_DIM = 3 + 4 + 2 + 7 + 14   # the five low-dim keys of gib.io.LOWDIM_KEYS
batch = int(sys.argv[1]) if len(sys.argv) > 1 else 128
cfg = PolicyConfig(obs_dim=OBS_DIM)
rng = np.random.default_rng(0)
policy = DiffusionPolicy(cfg, Normalizer.fit(rng.normal(size=(100, OBS_DIM))),
                         Normalizer.fit(rng.normal(size=(100, cfg.action_dim))))
obs = torch.randn(batch, cfg.obs_horizon, OBS_DIM)
act = torch.randn(batch, cfg.pred_horizon, cfg.action_dim)
with FlopCounterMode(display=False) as fc:
    loss = policy.per_sample_loss(obs, act, generator=torch.Generator().manual_seed(0)).mean()
    loss.backward()
step = fc.get_total_flops()
print(f"U-Net {'-'.join(map(str, cfg.down_dims))}, Tp {cfg.pred_horizon}, batch {batch}: {step / 1e9:.2f} GFLOP per "
      f"training step; 3000 / 6000 / 12000 / 24000 steps: "
      + " / ".join(f"{n * step / 1e12:.1f}" for n in (3000, 6000, 12000, 24000)) + " TFLOP")
