"""Statistics for the result tables: paired bootstrap intervals over training seeds and episodes
(policies), and bootstrap intervals over demos (detection: auroc, demo_bootstrap).

Every policy is rolled out from the same initial states with the same sampler noise
(06_eval.py), so two masks' outcomes are paired episode by episode. A difference in
full-task success between two masks has two sources of noise: which training seeds
were drawn (a policy's score depends on its seed) and which episodes were drawn.
The paired bootstrap resamples both: in each replicate, S of the S seed indices and
E of the E episode indices are drawn with replacement, the same indices for both
masks, and the mean difference over the drawn (seed, episode) cells is recorded.
The 95% interval is the 2.5th to 97.5th percentile of those replicates.
"""
from __future__ import annotations

import numpy as np


def paired_bootstrap_diff(a, b, n_boot: int = 10_000, seed: int = 0, level: float = 0.95):
    """Mean of a - b and its bootstrap interval, resampling seeds and episodes.

    a, b: (S, E) arrays of per-episode outcomes (0/1), row s = training seed s, column
    e = evaluation episode e, paired across a and b. Returns (mean difference, low, high).
    """
    a, b = np.asarray(a, float), np.asarray(b, float)
    if a.shape != b.shape or a.ndim != 2 or a.size == 0:
        raise ValueError(f"a and b must be (seeds, episodes) arrays of one shape, got {a.shape} and {b.shape}")
    D = a - b
    S, E = D.shape
    rng = np.random.default_rng(seed)
    reps = np.empty(n_boot)
    for lo in range(0, n_boot, 1000):  # in chunks, to bound memory
        n = min(1000, n_boot - lo)
        s = rng.integers(0, S, (n, S))
        e = rng.integers(0, E, (n, E))
        reps[lo:lo + n] = D[s[:, :, None], e[:, None, :]].mean(axis=(1, 2))
    q = (1 - level) / 2
    low, high = np.quantile(reps, [q, 1 - q])
    return float(D.mean()), float(low), float(high)


def bootstrap_mean(a, n_boot: int = 10_000, seed: int = 0, level: float = 0.95):
    """Mean of a (S, E) and its interval, resampling seeds and episodes (one method alone)."""
    a = np.asarray(a, float)
    return paired_bootstrap_diff(a, np.zeros_like(a), n_boot, seed, level)


def auroc(y, s):
    """Area under the ROC curve of scores s for labels y (True = positive, here a bad subtask):
    the Mann-Whitney U statistic over n_pos * n_neg, a tie counting one half. None unless both
    classes are present. (A numpy twin of sklearn's roc_auc_score, fast enough to bootstrap.)"""
    y, s = np.asarray(y, bool), np.asarray(s, float)
    n_pos = int(y.sum())
    n_neg = len(y) - n_pos
    if n_pos == 0 or n_neg == 0:
        return None
    _, inverse, counts = np.unique(s, return_inverse=True, return_counts=True)
    rank = (np.cumsum(counts) - (counts - 1) / 2.0)[inverse]   # 1-based ranks, ties averaged
    return float((rank[y].sum() - n_pos * (n_pos + 1) / 2) / (n_pos * n_neg))


def demo_bootstrap(stat, n_demos: int, n_boot: int = 2000, seed: int = 0, level: float = 0.95):
    """Bootstrap interval of a detection statistic over demos: each replicate draws n_demos demo
    indices with replacement and evaluates stat(idx). Demos, not subtasks, are resampled, since a
    demo's subtasks share one user and one BED weight. The scores behind stat stay fixed, so the
    interval is the precision of this collection's measurement, not the spread over BED seeds or
    collections; a percentile interval of a rate at 0 or 1 has zero width. Replicates where stat
    is None (no bad subtask drawn, say) are left out; None if more than half are.
    Returns (low, high) or None."""
    rng = np.random.default_rng(seed)
    reps = [stat(rng.integers(0, n_demos, n_demos)) for _ in range(n_boot)]
    reps = np.array([r for r in reps if r is not None], float)
    if len(reps) < n_boot / 2:
        return None
    q = (1 - level) / 2
    low, high = np.quantile(reps, [q, 1 - q])
    return float(low), float(high)
