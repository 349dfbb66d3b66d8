"""GiB's Gaussians fitted robustly, on held-out collection seeds (labels only to measure).

variants: paper (Eq. 4-5 on every step of the w=1 demos); trim (fit, drop the w=1 subtasks whose
score is above median + 3 MAD of the w=1 scores of that subtask, refit; twice); mcd (sklearn
MinCovDet on X^j). Reports subtask AUROC and recall at rho = n_bad, and per error kind."""
import sys, glob, json
import numpy as np
from sklearn.metrics import roc_auc_score
sys.path.insert(0, "."); sys.path.insert(0, "measurements")
import stage04 as S  # noqa: E402  04's functions under their old names

def score_with(x, fit_sets, cond_max, mcd=False):
    N, k, _ = x.B.shape
    scores = np.full((N, k), np.nan)
    for j in range(k):
        rows = [np.r_[S.subtask_rows(x.starts, x.B, i, j)] for i in range(N)]
        X = x.z[np.concatenate([rows[i] for i in fit_sets[j]])].astype(np.float64)
        if mcd:
            from sklearn.covariance import MinCovDet
            sub = X[np.random.default_rng(0).choice(len(X), min(len(X), 3000), replace=False)]
            m = MinCovDet(random_state=0, support_fraction=0.75).fit(sub)
            mu, Sigma = m.location_, m.covariance_
            lam, V = np.linalg.eigh(Sigma); lam = np.maximum(lam, lam.max() / cond_max)
            Sinv = (V / lam) @ V.T
        else:
            mu, _, Sinv, _ = S.gaussian_of_good_steps(X, cond_max)
        for i in range(N):
            if len(rows[i]):
                scores[i, j] = S.mahalanobis(x.z[rows[i]], mu, Sinv).mean()
    return scores

def variants(x, cond_max):
    N, k, _ = x.B.shape
    w1 = [[i for i in range(N) if x.w_binary[i] == 1 and x.present[i, j]] for j in range(k)]
    out = {"paper": score_with(x, w1, cond_max)}
    fit = [list(f) for f in w1]
    sc = out["paper"]
    for it in range(2):
        new = []
        for j in range(k):
            s = sc[w1[j], j]
            med = np.median(s); mad = 1.4826 * np.median(np.abs(s - med))
            new.append([i for i in w1[j] if sc[i, j] <= med + 3 * mad])
        fit = new
        sc = score_with(x, fit, cond_max)
    out["trim_mad3"] = sc
    fit = []
    sc = out["paper"]
    for it in range(2):
        fit = []
        for j in range(k):
            s = sc[w1[j], j]
            thr = np.percentile(s, 75)
            fit.append([i for i in w1[j] if sc[i, j] <= thr])
        sc = score_with(x, fit, cond_max)
    out["trim_q75"] = sc
    out["mcd"] = score_with(x, w1, cond_max, mcd=True)
    return out

def measure(x, scores):
    lab = x.present & (x.gt_good >= 0); bad = lab & (x.gt_good == 0)
    auroc = roc_auc_score(bad[lab], scores[lab])
    rho = int(bad.sum())
    beta = S.top_rho_beta(scores, x.present, rho)
    rem = (beta == 0)
    kinds = {}
    for i, j in zip(*np.nonzero(bad)):
        e = x.gt_errors[i][j]; a = kinds.setdefault(e, [0, 0]); a[0] += int(rem[i, j]); a[1] += 1
    return auroc, (rem & bad).sum() / rho, kinds

def main(pattern, bed_name="bed.npz"):
    res = {}
    for D in sorted(glob.glob(pattern)):
        bed = D + "/" + bed_name if not bed_name.startswith("/") else bed_name
        a = S.build_parser().parse_args(["--method", "gib", "--rho", "1", "--data", f"{D}/demos.hdf5", "--bed", bed,
                                         "--segments", f"{D}/segments.npz"])
        x = S.load_inputs(a)
        lof = S.MASKS["lof"](x, a)["scores"]
        v = variants(x, a.cond_max); v["lof"] = lof
        for name, sc in v.items():
            au, rec, kinds = measure(x, sc)
            res.setdefault(name, []).append((au, rec))
            print(f"{D.split('heldout/')[-1]:22s} {name:10s} AUROC {au:.3f} recall@n_bad {rec:.3f}  " +
                  " ".join(f"{k}:{a}/{b}" for k, (a, b) in sorted(kinds.items())), flush=True)
    print()
    for name, r in res.items():
        r = np.array(r); print(f"{name:10s} mean AUROC {r[:,0].mean():.3f}  mean recall {r[:,1].mean():.3f}")

if __name__ == "__main__":
    main(sys.argv[1], *(sys.argv[2:3]))
