"""Scoring variants on the crowd (issue #13, item 3): can another aggregation of Eq. 6's d, or a
per-subtask normalisation, find the partial closes that GiB misses?

For each collection folder (demos.hdf5, bed.npz, reclose/segments.npz: measurements/close_rule/run.sh
writes them), every aggregate below scores every present subtask, raw or normalised per subtask by
the median and MAD of the w = 1 demos' leave-one-out scores; rho is the label-free rule applied to
that aggregate (out-of-sample score above median + 3 MAD). Labels measure only.
Usage (repository root): .venv/bin/python measurements/scoring_crowd/variants.py /tmp/close_rule/crowd_s101 ...
"""
import sys, importlib.util, numpy as np
sys.path.insert(0, '.')
sys.path.insert(0, 'measurements'); import stage04 as sc  # noqa: E402  04's functions, registered as "sc"
from gib.io import subtask_rows
from sklearn.metrics import roc_auc_score
L = 10
AGG = {"mean": lambda d: d.mean(), "p90": lambda d: np.percentile(d, 90), "last": lambda d: d[-L:].mean(),
       "mean+last": lambda d: 0.5 * (d.mean() + d[-L:].mean()), "max(mean,last)": lambda d: max(d.mean(), d[-L:].mean())}
COND_MAX = sc.build_parser().get_default("cond_max")     # 04's default cap on cond(Sigma^j)


def step_distances(D):
    """04's inputs for folder D, and Eq. 6's per-step d of every present subtask: din[i, j] from the
    Gaussians of all w = 1 demos (Eq. 4-5), dout[i, j] for a w = 1 demo from those fitted without it."""
    class A: pass
    a = A(); a.data=f"{D}/demos.hdf5"; a.bed=f"{D}/bed.npz"; a.segments=f"{D}/reclose/segments.npz"; a.method="gib"; a.lof_features="latent"
    x = sc.load_inputs(a)
    N, k, _ = x.B.shape
    din = {}; dout = {}
    for j in range(k):
        rows = [np.r_[subtask_rows(x.starts, x.B, i, j)] for i in range(N)]
        kept = [i for i in range(N) if x.w_binary[i] == 1 and len(rows[i])]
        mu, _, Si, _ = sc.gaussian_of_good_steps(x.z[np.concatenate([rows[i] for i in kept])], COND_MAX)
        for i in range(N):
            if len(rows[i]): din[i, j] = sc.mahalanobis(x.z[rows[i]], mu, Si)
        for i in kept:
            mu, _, Si, _ = sc.gaussian_of_good_steps(x.z[np.concatenate([rows[m] for m in kept if m != i])], COND_MAX)
            dout[i, j] = sc.mahalanobis(x.z[rows[i]], mu, Si)
    return x, din, dout


def aggregate(x, din, dout, f):
    """Scores S (in-sample) and O (out-of-sample for w = 1 demos) by aggregate f; per-subtask median
    and MAD of the w = 1 demos' O (the label-free tolerance's pieces)."""
    N, k, _ = x.B.shape
    S = np.full((N, k), np.nan); O = np.full((N, k), np.nan)
    for (i, j), d in din.items(): S[i, j] = f(d); O[i, j] = f(dout.get((i, j), d))
    med = np.zeros(k); mad = np.zeros(k)
    for j in range(k):
        kept = [i for i in range(N) if (i, j) in dout]
        v = O[kept, j]; med[j] = np.median(v); mad[j] = 1.4826 * np.median(np.abs(v - med[j]))
    return S, O, med, mad


def run(D):
    x, din, dout = step_distances(D)
    pres = x.present; lab = pres & (x.gt_good >= 0); bad = lab & (x.gt_good == 0)
    for an, f in AGG.items():
        S, O, med, mad = aggregate(x, din, dout, f)
        rho = int(((O - med) / mad > 3)[pres].sum())
        for name, s in [("raw", S), ("norm", (S - med) / mad)]:
            s = np.where(pres, s, -np.inf)
            beta = sc.top_rho_beta(s, pres, rho); rem = pres & (beta == 0)
            auc = roc_auc_score(bad[lab].astype(int), s[lab])
            kinds = {}
            for i, j in zip(*np.nonzero(bad)):
                e = x.gt_errors[i][j]; kinds.setdefault(e, [0, 0]); kinds[e][0] += int(rem[i, j]); kinds[e][1] += 1
            print(f"{D.split('/')[-1]:5s} {an:15s} {name:5s} rho {rho:3d} AUROC {auc:.3f} recall {(rem&bad).sum()/bad.sum():.3f} prec {(rem&bad).sum()/max(1,(rem&lab).sum()):.3f} " + " ".join(f"{e[:7]}={v[0]}/{v[1]}" for e, v in sorted(kinds.items())))


if __name__ == "__main__":
    for D in sys.argv[1:]:
        run(D)
