"""gib/diffusion.py: noise schedule, normaliser, sampler (two modes), EMA, checkpoint."""
import math

import numpy as np
import pytest
import torch

from gib.diffusion import EMA, DiffusionPolicy, Normalizer, NoiseSchedule, PolicyConfig, load_policy, make_checkpoint


pytestmark = pytest.mark.usefixtures("torch_one_thread")


def test_alpha_bar_is_product_of_one_minus_b_and_matches_cosine_closed_form():
    S = NoiseSchedule(100)
    b = S.b.numpy()
    assert np.all(b > 0) and np.all(b <= 0.999) and np.all(np.diff(b) > 0)
    hand = np.ones(100)
    acc = 1.0
    for k in range(100):
        acc *= 1.0 - b[k]
        hand[k] = acc
    np.testing.assert_allclose(S.alpha_bar.numpy(), hand, rtol=1e-12)
    # where no clipping happened, alpha_bar_k = f(k+1)/f(0)
    f = lambda u: math.cos((u / 100 + 0.008) / 1.008 * math.pi / 2) ** 2  # noqa: E731
    for k in (0, 10, 50, 90):
        assert S.alpha_bar[k].item() == pytest.approx(f(k + 1) / f(0), rel=1e-9)
    assert S.alpha_bar[-1].item() < 1e-3  # the last step is (almost) pure noise


@pytest.mark.parametrize("k", [0, 20, 60, 99])
def test_q_sample_mean_and_variance(k):
    """q(x_k | x_0) = N(sqrt(ab_k) x_0, (1 - ab_k) I): closed form vs. Monte Carlo and vs. the Markov chain."""
    S = NoiseSchedule(100)
    g = torch.Generator().manual_seed(0)
    n = 200_000
    x0 = torch.full((n, 1), 0.7)
    xk = S.q_sample(x0, torch.full((n,), k), torch.randn(n, 1, generator=g))
    ab = float(np.prod(1.0 - S.b.numpy()[: k + 1]))
    assert xk.mean().item() == pytest.approx(math.sqrt(ab) * 0.7, abs=0.01)
    assert xk.var().item() == pytest.approx(1.0 - ab, abs=0.01)
    # step the forward chain x_s = sqrt(1 - b_s) x_{s-1} + sqrt(b_s) eps one step at a time
    x = x0.double().clone()
    for s in range(k + 1):
        x = math.sqrt(1 - S.b[s].item()) * x + math.sqrt(S.b[s].item()) * torch.randn(n, 1, generator=g, dtype=torch.float64)
    assert x.mean().item() == pytest.approx(xk.mean().item(), abs=0.01)
    assert x.var().item() == pytest.approx(xk.var().item(), abs=0.01)


def test_ddim_timesteps():
    S = NoiseSchedule(100)
    ks = S.ddim_timesteps(10)
    assert ks == [99, 89, 79, 69, 59, 49, 39, 29, 19, 9]


def test_normalizer_maps_range_to_minus_one_one_and_back():
    x = torch.tensor([[0.0, 5.0, 3.0], [2.0, 7.0, 3.0], [1.0, 6.0, 3.0]])
    n = Normalizer.fit(x)
    y = n.normalize(x)
    np.testing.assert_allclose(y[:, 0].numpy(), [-1, 1, 0], atol=1e-6)
    np.testing.assert_allclose(y[:, 1].numpy(), [-1, 1, 0], atol=1e-6)
    np.testing.assert_allclose(y[:, 2].numpy(), [0, 0, 0], atol=1e-6)  # constant dim -> 0, no division by 0
    np.testing.assert_allclose(n.unnormalize(y).numpy(), x.numpy(), atol=1e-5)
    n2 = Normalizer.from_state_dict(n.state_dict())
    np.testing.assert_allclose(n2.normalize(x).numpy(), y.numpy())


DENOISERS = [dict(denoiser="unet"), dict(denoiser="mlp", width=64, depth=2), dict(denoiser="unet", loss_weight="min-snr"),
             dict(denoiser="unet", prediction="v"), dict(denoiser="unet", prediction="v", loss_weight="min-snr")]
IDS = ["unet", "mlp", "unet-min-snr", "unet-v", "unet-v-min-snr"]


@pytest.mark.parametrize("den", DENOISERS, ids=IDS)
def test_network_output_shape_and_condition_changes_output(den):
    cfg = PolicyConfig(obs_dim=5, action_dim=7, down_dims=(16, 32, 64), **den)
    pol = DiffusionPolicy(cfg, Normalizer(torch.zeros(5), torch.ones(5)), Normalizer(-torch.ones(7), torch.ones(7)))
    x = torch.randn(3, 16, 7)
    k = torch.tensor([0, 50, 99])
    out = pol.net(x, k, torch.zeros(3, 10))
    assert out.shape == (3, 16, 7)
    assert not torch.allclose(out, pol.net(x, k, torch.ones(3, 10)))  # FiLM conditioning is wired in


@pytest.mark.parametrize("den", DENOISERS, ids=IDS)
def test_sampler_recovers_two_modes_of_a_1d_action_distribution(den):
    """Actions are +0.6 or -0.6 (50/50) for the same observation: a regressor would predict ~0,
    the diffusion sampler must produce both modes and (almost) nothing in between."""
    torch.manual_seed(0)
    cfg = PolicyConfig(obs_dim=1, action_dim=1, pred_horizon=8, down_dims=(16, 32), num_infer_steps=10, **den)
    g = torch.Generator().manual_seed(0)
    n = 4096
    sign = torch.where(torch.rand(n, generator=g) < 0.5, -1.0, 1.0)
    acts = (0.6 * sign)[:, None, None] + 0.03 * torch.randn(n, 8, 1, generator=g)
    obs = torch.zeros(n, 2, 1)
    pol = DiffusionPolicy(cfg, Normalizer.fit(obs.reshape(-1, 1)), Normalizer.fit(acts.reshape(-1, 1)))
    opt = torch.optim.Adam(pol.net.parameters(), lr=2e-3)
    for it in range(150):
        b = torch.randint(0, n, (128,), generator=g)
        loss = pol.per_sample_loss(obs[b], acts[b], generator=g).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
    pol.eval()
    a = pol.sample(torch.zeros(400, 2, 1), generator=torch.Generator().manual_seed(1))[:, :, 0]
    first = a[:, 0]
    near_pos = ((first - 0.6).abs() < 0.2).float().mean().item()
    near_neg = ((first + 0.6).abs() < 0.2).float().mean().item()
    middle = (first.abs() < 0.3).float().mean().item()
    assert near_pos > 0.25 and near_neg > 0.25, (near_pos, near_neg)
    assert middle < 0.1, middle
    # a chunk stays in one mode (temporal consistency of the sampled sequence)
    assert (torch.sign(a) == torch.sign(a[:, :1])).float().mean().item() > 0.95


@pytest.mark.parametrize("den", DENOISERS, ids=IDS)
def test_zero_weight_sample_contributes_no_gradient(den):
    cfg = PolicyConfig(obs_dim=4, action_dim=7, down_dims=(16, 32), **den)
    pol = DiffusionPolicy(cfg, Normalizer(torch.zeros(4), torch.ones(4)), Normalizer(-torch.ones(7), torch.ones(7)))
    obs, act = torch.randn(4, 2, 4), torch.randn(4, 16, 7)

    def grads(o, a, w):
        pol.net.zero_grad()
        pol.per_sample_loss(o, a, elem_weight=w, generator=torch.Generator().manual_seed(3)).mean().backward()
        return torch.cat([p.grad.flatten() for p in pol.net.parameters()])

    w = torch.ones(4, 16)
    w[2] = 0.0  # sample 2 lies in a subtask with beta = 0
    g1 = grads(obs, act, w)
    obs2, act2 = obs.clone(), act.clone()
    obs2[2], act2[2] = 100 * torch.randn(2, 4), 100 * torch.randn(16, 7)  # garbage in the beta = 0 sample
    g2 = grads(obs2, act2, w)
    torch.testing.assert_close(g1, g2)
    # with beta = 1 the same garbage changes the gradient (the test can fail)
    g3 = grads(obs2, act2, torch.ones(4, 16))
    assert not torch.allclose(g1, g3)


def test_ema_warmup_and_tracking():
    m = torch.nn.Linear(2, 1)
    e = EMA(m, max_decay=0.999, power=0.75)
    assert e.decay() == 0.0
    with torch.no_grad():
        m.weight.fill_(1.0)
    old_w = e.model.weight.clone()
    e.update(m)  # n = 1: decay = 1 - 2^-0.75
    d1 = 1 - 2 ** -0.75
    assert e.decay() == pytest.approx(d1)
    torch.testing.assert_close(e.model.weight, d1 * old_w + (1 - d1) * torch.ones(1, 2))
    # one more update by hand: theta_ema <- d theta_ema + (1 - d) theta, on every tensor (weight and bias)
    d2 = 1 - 3 ** -0.75
    old_w, old_b = e.model.weight.clone(), e.model.bias.clone()
    with torch.no_grad():
        m.weight.copy_(torch.tensor([[3.0, -5.0]]))
        m.bias.fill_(2.0)
    e.update(m)
    torch.testing.assert_close(e.model.weight, d2 * old_w + (1 - d2) * torch.tensor([[3.0, -5.0]]))
    torch.testing.assert_close(e.model.bias, d2 * old_b + (1 - d2) * 2.0)
    assert e.decay() == pytest.approx(d2)
    for _ in range(100_000 // 1000):
        e.n += 1000
    assert e.decay() == pytest.approx(0.999)


@pytest.mark.parametrize("den", DENOISERS, ids=IDS)
def test_checkpoint_round_trip(tmp_path, den):
    from gib.io import save_torch

    cfg = PolicyConfig(obs_dim=3, down_dims=(16, 32), **den)
    pol = DiffusionPolicy(cfg, Normalizer(torch.zeros(3), torch.ones(3) * 2), Normalizer(-torch.ones(7), torch.ones(7)))
    ema = EMA(pol)
    with torch.no_grad():
        for p in ema.model.parameters():
            p.add_(0.01)
    save_torch(tmp_path / "p.pt", make_checkpoint(pol, ema, mask_method="gib", seed=4, env_args={"env_name": "X"}))
    pol2, meta = load_policy(tmp_path / "p.pt")
    assert pol2.cfg == cfg
    assert meta["mask_method"] == "gib" and meta["seed"] == 4 and meta["env_args"] == {"env_name": "X"}
    # loads the EMA weights, not the raw ones
    for pa, pb in zip(pol2.net.parameters(), ema.model.net.parameters()):
        torch.testing.assert_close(pa, pb)
    torch.testing.assert_close(pol2.obs_norm.scale, pol.obs_norm.scale)
    o = torch.randn(2, 2, 3)
    torch.testing.assert_close(pol2.sample(o, generator=torch.Generator().manual_seed(0)),
                               ema.model.sample(o, generator=torch.Generator().manual_seed(0)))


@pytest.mark.parametrize("prediction", ["epsilon", "v"])
def test_min_snr_weights_each_sample_by_its_noising_step(prediction):
    """--loss-weight min-snr: each sample's loss is the uniform loss times min(SNR_k, gamma) / SNR_k for epsilon
    prediction and min(SNR_k, gamma) / (SNR_k + 1) for v, with SNR_k = alpha_bar_k / (1 - alpha_bar_k) from the
    cosine schedule's closed form (alpha_bar_k = f(k+1) / f(0))."""
    rng = np.random.default_rng(0)
    norms = (Normalizer.fit(rng.normal(size=(20, 3))), Normalizer.fit(rng.normal(size=(20, 7))))
    torch.manual_seed(0)
    uni = DiffusionPolicy(PolicyConfig(obs_dim=3, down_dims=(16, 32), prediction=prediction), *norms)
    msnr = DiffusionPolicy(PolicyConfig(obs_dim=3, down_dims=(16, 32), loss_weight="min-snr", snr_gamma=5.0,
                                        prediction=prediction), *norms)
    msnr.net.load_state_dict(uni.net.state_dict())
    B = 64
    obs, act = torch.randn(B, 2, 3), torch.randn(B, 16, 7)
    l_uni = uni.per_sample_loss(obs, act, generator=torch.Generator().manual_seed(7))
    l_snr = msnr.per_sample_loss(obs, act, generator=torch.Generator().manual_seed(7))
    k = torch.randint(0, 100, (B,), generator=torch.Generator().manual_seed(7)).numpy()   # the same draw as the loss's
    f = lambda u: math.cos((u / 100 + 0.008) / 1.008 * math.pi / 2) ** 2  # noqa: E731
    ab = np.array([f(kk + 1) / f(0) for kk in k])
    snr = ab / (1 - ab)
    hand = np.minimum(snr, 5.0) / (snr if prediction == "epsilon" else snr + 1)
    ok = k < 90                      # the closed form holds where the schedule's b was not clipped at 0.999
    assert ok.sum() > 40 and (snr[ok] > 5.0).any() and (snr[ok] < 5.0).any()   # both regimes are in the batch
    np.testing.assert_allclose(l_snr.detach().numpy()[ok], (l_uni.detach().numpy() * hand)[ok], rtol=1e-5)


def test_v_prediction_targets_v_and_its_sampler_inverts_it():
    """--prediction v: the loss's target is v = sqrt(ab_k) eps - sqrt(1 - ab_k) x0 (hand formula, float64 cosine
    closed form), and a denoiser that outputs the true v makes one DDIM step from any x_k return x0 itself."""
    norms = (Normalizer(torch.zeros(3), torch.ones(3)), Normalizer(-torch.ones(7), torch.ones(7)))
    pol = DiffusionPolicy(PolicyConfig(obs_dim=3, down_dims=(16, 32), prediction="v"), *norms)
    B = 32
    g = torch.Generator().manual_seed(5)
    x0 = torch.rand(B, 16, 7, generator=g) * 1.6 - 0.8          # inside [-1, 1], so the sampler's clip is idle
    k = torch.randint(0, 90, (B,), generator=g)
    eps = torch.randn(B, 16, 7, generator=g)
    f = lambda u: math.cos((u / 100 + 0.008) / 1.008 * math.pi / 2) ** 2  # noqa: E731
    ab = torch.tensor([f(kk + 1) / f(0) for kk in k.tolist()], dtype=torch.float64)[:, None, None]
    v_hand = ab.sqrt() * eps.double() - (1 - ab).sqrt() * x0.double()
    torch.testing.assert_close(pol.schedule.v_target(x0, k, eps).double(), v_hand, atol=1e-5, rtol=1e-5)
    # the loss is (v_theta - v)^2: 0 for a net that outputs the v of the loss's own draw of k and eps, not for eps
    obs, acts = torch.zeros(B, 2, 3), x0   # the action normaliser is the identity on [-1, 1]
    g = torch.Generator().manual_seed(9)
    k9 = torch.randint(0, 100, (B,), generator=g)
    eps9 = torch.randn(x0.shape, generator=g)   # the loss's draws, in its order
    for out, zero in ((pol.schedule.v_target(x0, k9, eps9), True), (eps9, False)):
        pol.net = _Fixed(out)
        loss = pol.per_sample_loss(obs, acts, generator=torch.Generator().manual_seed(9))
        assert bool(loss.abs().max() < 1e-10) == zero
    # one DDIM step from x_k at k = 99 with the true v lands on x0 (the last step's ab_prev is 1)
    kk = torch.full((B,), 99, dtype=torch.long)
    xK = pol.schedule.q_sample(x0, kk, eps)
    pol.net = _Fixed(pol.schedule.v_target(x0, kk, eps))
    out = pol.sample(obs, num_steps=1, noise=xK)
    torch.testing.assert_close(out, x0, atol=2e-4, rtol=0)


class _Fixed(torch.nn.Module):
    """A stand-in denoiser that returns a fixed tensor whatever its input."""

    def __init__(self, out):
        super().__init__()
        self.out = out

    def forward(self, x, k, cond):
        return self.out


def test_training_step_flops_of_a_tiny_mlp_match_a_hand_count():
    """gib.diffusion.training_step_flops on a tiny MLP denoiser against a hand count: FlopCounterMode
    counts matrix products only, 2*B*in*out per Linear forward; backward adds 2*B*in*out for the weight
    gradient and, where the layer's input needs a gradient, 2*B*in*out for it. Only the first layer of
    the step embedding takes an input with no gradient (the sinusoidal embedding of k)."""
    from gib.diffusion import training_step_flops

    obs_dim, B = 3, 5
    cfg = PolicyConfig(obs_dim=obs_dim, action_dim=2, obs_horizon=2, pred_horizon=4, denoiser="mlp", width=8, depth=1,
                       step_emb_dim=4)
    rng = np.random.default_rng(0)
    policy = DiffusionPolicy(cfg, Normalizer.fit(rng.normal(size=(20, obs_dim))), Normalizer.fit(rng.normal(size=(20, 2))))
    net = policy.net
    linears = [m for m in net.modules() if isinstance(m, torch.nn.Linear)]
    first = net.step_emb[1]
    hand = sum(2 * B * lin.in_features * lin.out_features * (2 if lin is first else 3) for lin in linears)
    # by shapes: c = 4 + 2*3 = 10; step_emb 4->16->4; inp 4*2+10 -> 8; block 8->8, 8->8, film 10->16; out 8->8
    assert hand == 2 * B * (4 * 16 * 2 + (16 * 4 + 18 * 8 + 8 * 8 + 8 * 8 + 10 * 16 + 8 * 8) * 3)
    obs = torch.randn(B, 2, obs_dim)
    act = torch.randn(B, 4, 2)
    before = [p.detach().clone() for p in policy.parameters()]
    assert training_step_flops(policy, obs, act) == hand
    assert all(p.grad is None for p in policy.parameters())                   # no gradient left behind
    assert all(torch.equal(a, p) for a, p in zip(before, policy.parameters()))  # and no weight changed
