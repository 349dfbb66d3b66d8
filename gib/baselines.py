"""The paper's data-filtering baselines, scored the way 04_score.py needs them.

They live here, with what each one sees (flat_states, standardised_states, the per-subtask
mean features of lof_subtask_scores) and how a demo-level score becomes a mask
(drop_whole_demos), so that 04_score.py reads like GiB's own section (Eq. 4-6, Eq. 2).

- LOF (Breunig et al. 2000): scikit-learn's LocalOutlierFactor over one fixed-size
  feature per subtask.
- DemInf (Hejna et al. 2025, "Robot Data Curation with Mutual Information
  Estimators"): a VAE embeds states, another embeds action chunks; the
  Kraskov-Stoegbauer-Grassberger (KSG) estimator gives every sample's
  contribution to the mutual information I(state; action chunk); a demo's
  quality is the mean over its samples (low = the actions are poorly predicted
  by the state = inconsistent demonstrator).
"""
from __future__ import annotations

import numpy as np
from scipy.special import digamma

from gib.io import demo_starts, episode_ends, subtask_rows


# ----------------------------------------------------------------------------
# what the baselines see
# ----------------------------------------------------------------------------
def flat_states(demo: dict, dtype=np.float32) -> np.ndarray:
    """(T, S): one demo's low-dim observations side by side, keys in sorted order."""
    T = len(demo["actions"])
    return np.concatenate([np.asarray(demo["obs"][key], dtype).reshape(T, -1) for key in sorted(demo["obs"])], 1)


def standardised_states(demos: list) -> np.ndarray:
    """(sum T_i, S): every step's flat_states, standardised over the whole data set."""
    x = np.concatenate([flat_states(dm, np.float64) for dm in demos])
    return (x - x.mean(0)) / (x.std(0) + 1e-8)


# ----------------------------------------------------------------------------
# LOF
# ----------------------------------------------------------------------------
def lof_scores(features: np.ndarray, n_neighbors: int = 20) -> np.ndarray:
    """Outlier score per row (higher = more outlying): -negative_outlier_factor_.

    Columns are standardised first (LOF is distance based). Inliers score about 1.
    Needs at least 2 rows; n_neighbors is capped at n-1.
    """
    from sklearn.neighbors import LocalOutlierFactor

    n = len(features)
    if n < 2:
        return np.ones(n)
    f = np.asarray(features, np.float64)
    f = (f - f.mean(0)) / (f.std(0) + 1e-9)
    lof = LocalOutlierFactor(n_neighbors=min(n_neighbors, n - 1))
    lof.fit(f)
    return -lof.negative_outlier_factor_


def lof_subtask_scores(x: np.ndarray, starts, bounds, n_neighbors: int = 20) -> np.ndarray:
    """LOF scores (N, k), NaN where a subtask is absent: one LOF per subtask j over the present
    subtasks' features, each the mean of x (sum T_i, F) over the subtask's rows.

    Deviation: the paper does not say what LOF sees. Here: one fixed-size feature per
    subtask, the mean over its steps of the BED latents (04_score.py --lof-features latent,
    the same z GiB uses: only the detector differs) or of the standardised low-dim
    observations (--lof-features state, a detector on the raw data); one LOF per subtask j.
    """
    N, k, _ = bounds.shape
    present = bounds[:, :, 1] > bounds[:, :, 0]
    scores = np.full((N, k), np.nan)
    for j in range(k):
        ix = np.flatnonzero(present[:, j])
        if len(ix):
            feats = np.stack([x[subtask_rows(starts, bounds, i, j)].mean(0) for i in ix])
            scores[ix, j] = lof_scores(feats, n_neighbors)
    return scores


# ----------------------------------------------------------------------------
# DemInf: VAE embeddings + KSG mutual information per sample
# ----------------------------------------------------------------------------
def action_chunks(actions: np.ndarray, H: int) -> np.ndarray:
    """(T, H*A): row t is a_t .. a_{t+H-1}, the last action repeated past the end of the demo."""
    T = len(actions)
    idx = np.minimum(np.arange(T)[:, None] + np.arange(H)[None, :], T - 1)
    return actions[idx].reshape(T, -1)


def train_vae_embed(x: np.ndarray, latent_dim: int = 8, steps: int = 1000, batch: int = 256,
                    lr: float = 1e-3, kl_weight: float = 1e-3, seed: int = 0) -> np.ndarray:
    """Fit a small MLP VAE on standardised x and return the posterior means (T, latent_dim)."""
    import torch
    from torch import nn

    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # a tiny MLP: one thread is faster than contended several
    g = torch.Generator().manual_seed(seed)
    torch.manual_seed(seed)
    x = np.asarray(x, dtype=np.float32)
    mean, std = x.mean(0), x.std(0) + 1e-6
    X = torch.from_numpy((x - mean) / std)
    D = X.shape[1]
    enc = nn.Sequential(nn.Linear(D, 128), nn.ReLU(), nn.Linear(128, 128), nn.ReLU(), nn.Linear(128, 2 * latent_dim))
    dec = nn.Sequential(nn.Linear(latent_dim, 128), nn.ReLU(), nn.Linear(128, 128), nn.ReLU(), nn.Linear(128, D))
    opt = torch.optim.Adam(list(enc.parameters()) + list(dec.parameters()), lr=lr)
    for _ in range(steps):
        xb = X[torch.randint(0, len(X), (min(batch, len(X)),), generator=g)]
        mu, logvar = enc(xb).chunk(2, dim=1)
        zb = mu + torch.randn(mu.shape, generator=g) * torch.exp(0.5 * logvar)
        recon = ((dec(zb) - xb) ** 2).sum(1).mean()
        kl = (-0.5 * (1 + logvar - mu ** 2 - logvar.exp()).sum(1)).mean()
        loss = recon + kl_weight * kl
        opt.zero_grad()
        loss.backward()
        opt.step()
    with torch.no_grad():
        mu, _ = enc(X).chunk(2, dim=1)
    torch.set_num_threads(threads)
    return mu.numpy().astype(np.float64)


def ksg_pointwise_mi(x: np.ndarray, y: np.ndarray, n_neighbors: int = 5, batch: int = 1024, passes: int = 4,
                     seed: int = 0) -> np.ndarray:
    """KSG estimator (Kraskov et al. 2004, algorithm 1), each sample's term.

    I_i = psi(k) + psi(n) - psi(n_x,i + 1) - psi(n_y,i + 1), k = n_neighbors (Kraskov's k), with
    eps_i the max-norm distance from sample i to its k-th neighbour in the joint space (x, y) and
    n_x,i, n_y,i the numbers of other samples strictly closer than eps_i in x alone
    and in y alone. mean(I_i) estimates I(X; Y) in nats.
    Samples are split into random batches of `batch` (n = the batch size), distances
    are brute force within a batch, and each sample's term is averaged over `passes`
    random splits: linear in the number of samples, and DemInf too estimates in batches.
    A tiny jitter (1e-8 of each column's spread) breaks exact ties.
    """
    rng = np.random.default_rng(seed)
    x = np.asarray(x, np.float64).reshape(len(x), -1)
    y = np.asarray(y, np.float64).reshape(len(y), -1)
    x = x + rng.normal(0, 1e-8, x.shape) * (x.std(0) + 1e-12)
    y = y + rng.normal(0, 1e-8, y.shape) * (y.std(0) + 1e-12)
    N = len(x)
    k = n_neighbors
    if N <= k:
        raise ValueError(f"KSG needs more than k={k} samples, got {N}")
    n_batches = max(1, int(round(N / batch)))
    total = np.zeros(N)
    for _ in range(passes if n_batches > 1 else 1):
        for ix in np.array_split(rng.permutation(N), n_batches):
            dx = np.abs(x[ix, None, :] - x[None, ix, :]).max(-1)     # max-norm distances within the batch
            dy = np.abs(y[ix, None, :] - y[None, ix, :]).max(-1)
            dxy = np.maximum(dx, dy)
            np.fill_diagonal(dxy, np.inf)
            eps = np.partition(dxy, k - 1, axis=1)[:, k - 1]        # distance to the k-th neighbour
            nx = (dx < eps[:, None]).sum(1) - 1                      # minus the sample itself
            ny = (dy < eps[:, None]).sum(1) - 1
            total[ix] += digamma(k) + digamma(len(ix)) - digamma(nx + 1) - digamma(ny + 1)
    return total / (passes if n_batches > 1 else 1)


def deminf_demo_scores(states: list, actions: list, H: int = 8, latent_dim: int = 8, n_neighbors: int = 5,
                       vae_steps: int = 1000, seed: int = 0):
    """DemInf quality per demo (higher = better) and every sample's MI term.

    states: list of (T_i, S) arrays; actions: list of (T_i, A) arrays.
    """
    S = np.concatenate(states).astype(np.float32)
    A = np.concatenate([action_chunks(np.asarray(a, np.float32), H) for a in actions])
    z_s = train_vae_embed(S, latent_dim, steps=vae_steps, seed=seed)
    z_a = train_vae_embed(A, latent_dim, steps=vae_steps, seed=seed + 1)
    mi = ksg_pointwise_mi(z_s, z_a, n_neighbors=n_neighbors, seed=seed)
    ends = episode_ends([len(s) for s in states])
    demo = np.array([mi[a:b].mean() for a, b in zip(demo_starts(ends), ends)])
    return demo, mi


def drop_whole_demos(demo_quality: np.ndarray, present: np.ndarray, rho: int) -> np.ndarray:
    """beta (N, k) for a demo-level score: drop the lowest-quality demos (all their present
    subtasks) until about rho subtasks are gone.

    A demo is dropped while that brings the number removed no further from rho
    than stopping would.
    """
    beta = np.ones(present.shape, dtype=np.int8)
    removed = 0
    for i in np.argsort(demo_quality, kind="stable"):
        n = int(present[i].sum())
        if removed >= rho or (removed + n - rho) > (rho - removed):
            break
        beta[i, present[i]] = 0
        removed += n
    return beta
