"""Where a recipe's denoiser errs: its epsilon error per noising step k, and the sampled actions' error.

Usage: python measurements/policy_recipe/per_step_error.py DEMOS.hdf5 MASK.npz POLICY.pt [POLICY.pt ...]

On 512 training windows of MASK (fixed draw), for each checkpoint (its EMA weights, as 06 uses them):
  - eps MSE at k in {0, 5, 20, 50, 80, 99}: mean over the chunk of (eps - eps_theta(x_k, k, obs))^2, same eps for every
    policy (a v-prediction net's eps_theta is sqrt(1 - ab_k) x_k + sqrt(ab_k) v_theta). Uniform DDPM loss averages these; the first steps of DDIM read the large-k ones.
  - the x0 error a large-k eps error implies, eps MSE / SNR_k: what the first DDIM step's clean-chunk guess is off by.
  - action MSE: 06's sampler (10 DDIM steps) against the demo's next 8 actions, in raw units, per action dimension.
Prints one block per checkpoint. Reads 05_train_policy.py's own data loading, so the windows are 05's.
"""
import importlib.util
import sys
import types
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
from gib.diffusion import load_policy  # noqa: E402

KS = [0, 5, 20, 50, 80, 99]


def main(data, mask, policies):
    torch.set_num_threads(1)
    spec = importlib.util.spec_from_file_location("train", ROOT / "05_train_policy.py")
    train = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(train)
    d = train.load_training_data(types.SimpleNamespace(data=data, mask=mask, obs_keys=None))
    state_rows, obs_rows, act_rows = train.window_indices(d["ends"], 2, 16)
    keep = d["step_weight"][state_rows] > 0
    obs_rows, act_rows = obs_rows[keep], act_rows[keep]
    idx = np.random.default_rng(0).choice(len(obs_rows), 512, replace=False)
    O, A = torch.from_numpy(d["O"][obs_rows[idx]]), torch.from_numpy(d["A"][act_rows[idx]])
    eps = torch.randn(A.shape, generator=torch.Generator().manual_seed(2))
    print(f"# {data} {mask}: 512 windows; k = {KS}")
    for path in policies:
        out = load_policy(path)
        pol = out[0] if isinstance(out, tuple) else out
        pol.eval()
        x0, c = pol.act_norm.normalize(A), pol.cond(O)
        snr = pol.schedule.snr
        err, x0err = [], []
        with torch.no_grad():
            for k in KS:
                kk = torch.full((len(x0),), k, dtype=torch.long)
                xk = pol.schedule.q_sample(x0, kk, eps)
                out = pol.net(xk, kk, c)
                if pol.cfg.prediction == "v":   # eps_hat = sqrt(1 - ab) x_k + sqrt(ab) v_hat
                    ab = float(pol.schedule.alpha_bar[k])
                    out = (1 - ab) ** 0.5 * xk + ab ** 0.5 * out
                e = (out - eps).pow(2).mean().item()
                err.append(e)
                x0err.append(e / float(snr[k]))
            sampled = pol.sample(O, generator=torch.Generator().manual_seed(0))
        act = (sampled[:, :8] - A[:, :8]).pow(2).mean((0, 1)).numpy()
        print(f"{Path(path).name}: config down_dims {pol.cfg.down_dims} kernel {pol.cfg.kernel_size} "
              f"loss_weight {pol.cfg.loss_weight} prediction {pol.cfg.prediction}")
        print("  eps MSE      " + " ".join(f"{e:.4f}" for e in err))
        print("  x0 MSE implied " + " ".join(f"{e:.3g}" for e in x0err))
        print("  sampled action MSE per dim " + " ".join(f"{e:.4f}" for e in act))


if __name__ == "__main__":
    if len(sys.argv) < 4:
        sys.exit(__doc__.splitlines()[2])
    main(sys.argv[1], sys.argv[2], sys.argv[3:])
