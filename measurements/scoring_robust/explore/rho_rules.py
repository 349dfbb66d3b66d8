"""Label-free rules for rho's per-subtask tolerance (issue #10 item 5, #13): 04's label_free_rho counts
the present subtasks whose out-of-sample score lies above median + 3 MAD of the w = 1 demos' scores.
In the crowd BED's w = 1 set holds many demos with errors, whose scores inflate that MAD
(rho_rule.txt). Candidates, each on the same out-of-sample scores (04's out_of_sample_scores):
  hampel       median + 3 MAD (04's rule until this study)
  hampel_iter  the same, repeated on the scores at or below the last tolerance until none is dropped
               (iterated clipping)
  log_hampel   median + 3 MAD of log scores
  qn           median + 3 Qn (Rousseeuw & Croux's scale: 2.2219 x the first quartile of the pairwise
               distances, 50% breakdown)
Eq. 2 then removes the rho highest scores. Labels measure only: F1, precision and recall of the removed
subtasks against the bad ones, and the partial closes and hesitations removed.
Usage (repository root): .venv/bin/python measurements/scoring_robust/explore/rho_rules.py SCORING DIR ...
  (SCORING robust or paper; each DIR holds demos.hdf5, bed.npz and reclose/segments.npz)
"""
import sys
from itertools import combinations
import numpy as np
sys.path.insert(0, '.'); sys.path.insert(0, 'measurements/scoring_crowd'); sys.path.insert(0, 'measurements/scoring_robust/explore')
import variants as V  # noqa: E402  (it imports measurements/stage04.py, 04's functions as the module "sc")
import sc  # noqa: E402
import common as C  # noqa: E402


def hampel(s):
    return sc.hampel_tolerance(s, 3.0)


def hampel_iter(s):
    while True:
        t = sc.hampel_tolerance(s, 3.0)
        if (s > t).sum() == 0 or (s <= t).sum() < 3:
            return t
        s = s[s <= t]


def log_hampel(s):
    return float(np.exp(sc.hampel_tolerance(np.log(np.maximum(s, 1e-12)), 3.0)))


def qn(s):
    diffs = np.sort([abs(a - b) for a, b in combinations(s, 2)])
    h = len(s) // 2 + 1
    return float(np.median(s) + 3.0 * 2.2219 * diffs[h * (h - 1) // 2 - 1])


RULES = dict(hampel=hampel, hampel_iter=hampel_iter, log_hampel=log_hampel, qn=qn)
P = sc.SCORINGS[sys.argv[1]]
print(f"scoring {sys.argv[1]} {P}")
f1s = {r: [] for r in RULES}
for D in sys.argv[2:]:
    x = C.inputs(sc, D)
    scored = sc.gib_scores(x.z, x.B, x.w_binary, x.starts, V.COND_MAX, P["aggregate"], P["phases"], P["fit"], 0)
    oos, ref = sc.out_of_sample_scores(x.z, x.B, x.w_binary, x.starts, V.COND_MAX, P["aggregate"], P["phases"],
                                      P["fit"], 0, scored)
    _, lab, bad = C.labels(x)
    kind = np.array(x.gt_errors)
    print(f"{D}: {bad.sum()} bad of {lab.sum()} labelled")
    for r, rule in RULES.items():
        tol = np.array([rule(oos[ref[:, j], j]) if ref[:, j].any() else np.inf for j in range(x.B.shape[1])])
        rho = int(((oos > tol[None, :]) & x.present).sum())
        rem = x.present & (sc.top_rho_beta(scored[1], x.present, rho) == 0)
        tp = (rem & bad).sum(); prec = tp / max(1, (rem & lab).sum()); rec = tp / bad.sum()  # noqa: E702
        f1 = 2 * prec * rec / max(1e-12, prec + rec); f1s[r].append(f1)  # noqa: E702
        pc = [(rem & bad & (kind == e)).sum() for e in ("partial_close", "hesitation")]
        npc = [(bad & (kind == e)).sum() for e in ("partial_close", "hesitation")]
        print(f"  {r:12s} rho {rho:3d}  precision {prec:.3f} recall {rec:.3f} F1 {f1:.3f}  "
              f"partial_close {pc[0]}/{npc[0]} hesitation {pc[1]}/{npc[1]}  tol " + " ".join(f"{t:.1f}" for t in tol))
print("mean F1: " + "  ".join(f"{r} {np.mean(v):.3f}" for r, v in f1s.items()))
