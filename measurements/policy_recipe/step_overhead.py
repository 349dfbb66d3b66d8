"""The optimiser's and the EMA's share of one training step of 05's default recipe (issue #37), and what
fused AdamW (torch.optim.AdamW(fused=True)) and a one-call EMA (torch._foreach_lerp_) save. The rest of the
step (forward, backward, gradient clipping) is the same in both. Random data of the crowd's shapes, one
thread, the default U-Net at batch 32. Output: step_overhead.txt.
Usage (repository root, nothing else running): .venv/bin/python measurements/policy_recipe/step_overhead.py
"""
import sys
import time

import torch
sys.path.insert(0, ".")
from gib.diffusion import DiffusionPolicy, EMA, Normalizer, PolicyConfig
torch.set_num_threads(1)
obs_dim, B, N = 22, 32, 60
cfg = PolicyConfig(obs_dim=obs_dim)
O, A, w = torch.rand(B, 2, obs_dim), torch.rand(B, cfg.pred_horizon, 7), torch.ones(B, cfg.pred_horizon)


def build(fast):
    torch.manual_seed(0)
    pol = DiffusionPolicy(cfg, Normalizer(torch.full((obs_dim,), -1.), torch.ones(obs_dim)),
                          Normalizer(torch.full((7,), -1.), torch.ones(7)))
    ema = EMA(pol)
    opt = torch.optim.AdamW(pol.net.parameters(), lr=1e-3, weight_decay=1e-6, fused=fast)
    pe, pp = list(ema.model.parameters()), list(pol.parameters())

    def ema_update():
        if fast:   # gib.diffusion.EMA.update since 9710b71: one torch._foreach_lerp_ over every tensor
            ema.update(pol)
        else:      # the loop EMA.update was before: one mul_ and one add_ per tensor
            ema.n += 1
            d = ema.decay()
            with torch.no_grad():
                for q, p in zip(pe, pp):
                    q.mul_(d).add_(p.detach(), alpha=1 - d)

    def fwd_bwd():
        loss = pol.per_sample_loss(O, A, w).mean()
        opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(pol.net.parameters(), 1.0)
    return fwd_bwd, opt.step, ema_update


def ms(f, n=N):
    t = time.perf_counter()
    for _ in range(n):
        f()
    return (time.perf_counter() - t) / n * 1e3


rows = {}
for rep in range(3):
    for fast in (False, True):
        fwd_bwd, opt_step, ema_update = build(fast)
        for _ in range(5):
            fwd_bwd(); opt_step(); ema_update()
        r = rows.setdefault(fast, {"forward+backward+clip": [], "AdamW step": [], "EMA update": []})
        r["forward+backward+clip"].append(ms(fwd_bwd)); r["AdamW step"].append(ms(opt_step)); r["EMA update"].append(ms(ema_update))
print(f"05's default step (U-Net 32-64-128, batch {B}, one thread), ms per call, median of 3 repeats of {N}:")
tot = {}
for fast, r in rows.items():
    med = {k: sorted(v)[1] for k, v in r.items()}
    tot[fast] = sum(med.values())
    name = "fused AdamW + foreach EMA" if fast else "AdamW (for-loop) + EMA loop"
    print(f"  {name:28s} " + ", ".join(f"{k} {v:.1f}" for k, v in med.items()) + f"; step {tot[fast]:.1f}")
print(f"  saving: {tot[False] - tot[True]:.1f} ms per step, {100 * (1 - tot[True] / tot[False]):.0f}% of the step")
