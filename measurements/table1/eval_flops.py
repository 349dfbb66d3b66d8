"""FLOPs of one 100-episode evaluation (issue #48): a network call of 06 (a DDIM sample of EVAL_BLOCK rows) counted
with torch's FlopCounterMode, times the calls of a full run (each of the two blocks calls the network once per
executed chunk, up to the step limit: an upper bound, reached when some episode runs to the limit).
Usage (project venv): .venv/bin/python measurements/table1/eval_flops.py POLICY [EPISODES]
"""
import math
import sys

import torch
from torch.utils.flop_counter import FlopCounterMode

sys.path.insert(0, ".")
from gib.diffusion import load_policy  # noqa: E402

EVAL_BLOCK = 50   # 06_eval.py's
policy, meta = load_policy(sys.argv[1], torch.device("cpu"))
episodes = int(sys.argv[2]) if len(sys.argv) > 2 else 100
cfg = policy.cfg
obs = torch.zeros((EVAL_BLOCK, cfg.obs_horizon, cfg.obs_dim))
with torch.no_grad(), FlopCounterMode(display=False) as fc:
    policy.sample(obs, noise=torch.zeros((EVAL_BLOCK, cfg.pred_horizon, cfg.action_dim)))
per_call = fc.get_total_flops()
calls = math.ceil(episodes / EVAL_BLOCK) * math.ceil(int(meta["step_limit"]) / cfg.action_horizon)
print(f"{sys.argv[1]}: step limit {meta['step_limit']}, {per_call / 1e9:.2f} GFLOP per network call "
      f"({EVAL_BLOCK} rows, {cfg.num_infer_steps} DDIM steps), at most {calls} calls: "
      f"{per_call * calls / 1e12:.2f} TFLOP per {episodes}-episode evaluation")
