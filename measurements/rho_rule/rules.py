"""ρ rules from the pooled GiB scores' own distribution against --rho auto's tolerance count (README.md here).

For each collection FOLDER (demos.hdf5, segments.npz, BED runs BED0,BED1,BED2/bed.npz) the pooled
scores and --rho auto's count come from 04_score.py itself (pooled_scores, the crowd's robust scoring);
each candidate then turns the present subtasks' log scores into a count ρ, and Eq. 2 removes the ρ
highest. Labels measure only: #bad, F1, and how many w = 1 demos have errors. The pooled scores are
cached in FOLDER/rho_rule_cache.npz (MCD fits are slow).

Usage (repository root): .venv/bin/python measurements/rho_rule/rules.py FOLDER:BED0,BED1,BED2 ...
"""
import os
import sys
import numpy as np
from sklearn.mixture import GaussianMixture
sys.path.insert(0, '.'); sys.path.insert(0, 'measurements/scoring_crowd'); sys.path.insert(0, 'measurements/scoring_robust/explore')
import variants as V  # noqa: E402  (it imports measurements/stage04.py, 04's functions as the module "sc")
import sc  # noqa: E402
import common as C  # noqa: E402

P = sc.SCORINGS["robust"]


otsu = sc.otsu_upper_count   # Otsu's split, the upper class's size: 04's own (--rho-rule otsu sums it per subtask)


def gmm(v):
    g = GaussianMixture(2, random_state=0, n_init=5).fit(v[:, None])
    return int((g.predict(v[:, None]) == int(np.argmax(g.means_.ravel()))).sum())


def gap(v, lo=0.1, hi=0.9):
    v = np.sort(v)[::-1]
    cut = np.arange(1, len(v))                       # cut after the first `cut` subtasks
    ok = (cut >= lo * len(v)) & (cut <= hi * len(v))
    return int(cut[ok][np.argmax((v[:-1] - v[1:])[ok])])


RULES = ["tolerance", "otsu", "gmm", "gap", "otsu_per_subtask", "max(tolerance, otsu)"]


def rhos(logS, present, rho_tol, scores):
    v = logS[present]
    r = dict(tolerance=rho_tol, otsu=otsu(v), gmm=gmm(v), gap=gap(v),
             otsu_per_subtask=sc.otsu_rho(scores, present))   # the stage's --rho-rule otsu (gib.scoring)
    r["max(tolerance, otsu)"] = max(r["tolerance"], r["otsu"])
    return r


def pooled(D, subs):
    xs = [C.inputs_at(sc, f"{D}/demos.hdf5", f"{D}/{s}/bed.npz", f"{D}/segments.npz") for s in subs]
    cache = f"{D}/rho_rule_cache.npz"
    if os.path.exists(cache):
        f = np.load(cache)
        return xs, f["scores"], int(f["rho"])
    x = xs[0]
    runs = [(s, xi.z, xi.w_binary, None) for s, xi in zip(subs, xs)]
    scores, rho, _ = sc.pooled_scores(runs, x.B, x.starts, x.present, V.COND_MAX, aggregate=P["aggregate"],
                                      phases=P["phases"], fit=P["fit"], seed=0)
    np.savez(cache, scores=scores, rho=rho)
    return xs, scores, rho


def main(argv):
    print("| collection | #bad | w = 1 demos with errors (BED seeds 0 / 1 / 2) | "
          + " | ".join(RULES) + " |")
    print("|---|---|---|" + "---|" * len(RULES))
    errs, f1s = {r: [] for r in RULES}, {r: [] for r in RULES}
    for arg in argv:
        D, subs = arg.split(":")
        xs, scores, rho_tol = pooled(D, subs.split(","))
        x = xs[0]
        pres, lab, bad = C.labels(x)
        logS = np.log(np.maximum(scores, 1e-300))
        nb = int(bad.sum())
        cells = []
        for name, rho in rhos(logS, pres, rho_tol, scores).items():
            beta = sc.top_rho_beta(np.where(pres, logS, -np.inf), pres, rho)       # Eq. (2)
            rem = pres & (beta == 0)
            tp = int((rem & bad).sum()); p = tp / max(1, int(rem.sum())); r = tp / nb  # noqa: E702
            f1 = 2 * p * r / max(1e-12, p + r)
            errs[name].append(abs(rho - nb) / nb); f1s[name].append(f1)  # noqa: E702
            cells.append(f"{rho} ({(rho - nb) / nb:+.0%}, F1 {f1:.2f})")
        contam = " / ".join(str(int(((xi.gt_good == 0).any(axis=1) & (xi.w_binary == 1)).sum())) + f" of {int(xi.w_binary.sum())}"
                            for xi in xs)
        print(f"| {D.rstrip('/').split('/')[-1]} | {nb} | {contam} | " + " | ".join(cells) + " |", flush=True)
    if len(argv) > 1:
        print(f"| **mean \\|ρ − #bad\\| / #bad** | | | " + " | ".join(f"{100 * np.mean(errs[r]):.1f} %" for r in RULES) + " |")
        print(f"| **mean F1 (lowest)** | | | " + " | ".join(f"{np.mean(f1s[r]):.3f} ({np.min(f1s[r]):.2f})" for r in RULES) + " |")


if __name__ == "__main__":
    main(sys.argv[1:])
