"""--rho auto's per-subtask tolerance when BED's w = 1 set is contaminated (issue #13 item 3, #10 item 5).

On the default crowd collection 0 (BED m = 0.3), 6 of the 14 demos BED keeps have a bad close. Hampel's
median + 3 MAD of their close scores is then 258, while every good close scores at most 100, so rho
counts no close and Eq. 2 stops before most partial closes (measurements/crowd_m_robust/rho_rule_c0_m0.3.txt).
This script compares tolerance rules on held-out crowd collections only (the folders
measurements/crowd_m_robust/run.sh writes); the default collection is reported afterwards, once a rule
is chosen. Every rule sees the same out-of-sample scores of 04's robust scoring; only the tolerance
differs. Labels measure only.

Rules (s: the w = 1 demos' out-of-sample scores of one subtask):
  hampel       median(s) + 3 * 1.4826 * MAD(s)                       (04's rule today)
  hampel_iter  hampel, then again on the s at or below the tolerance, until no s is dropped
               (at least 3 kept): outliers among the kept demos stop vouching for themselves
  shorth       centre and scale of the shortest half of s (Rousseeuw's LMS location, scale =
               its length / 1.349, a std under a normal), tolerance = centre + 3 * scale:
               breaks down only when half of s are outliers
  log_hampel   hampel on log(s), back-transformed: for the right-skewed scores

Usage (repository root): .venv/bin/python measurements/tolerance_rule/explore.py FOLDER ...
  FOLDER holds demos.hdf5 and segments.npz, and BED's bed.npz in FOLDER/<bed subfolder> (argument 'FOLDER:SUB').
"""
import sys
import numpy as np
sys.path.insert(0, '.'); sys.path.insert(0, 'measurements/scoring_crowd'); sys.path.insert(0, 'measurements/scoring_robust/explore')
import variants as V  # noqa: E402  (it imports measurements/stage04.py, 04's functions as the module "sc")
import sc  # noqa: E402
import common as C  # noqa: E402


def hampel(s):
    return sc.hampel_tolerance(s, 3.0)


def hampel_iter(s):
    s = np.sort(s)
    while True:
        t = hampel(s)
        keep = s[s <= t]
        if len(keep) == len(s) or len(keep) < 3:
            return t
        s = keep


def shorth(s):
    s = np.sort(s)
    h = len(s) // 2 + 1
    widths = s[h - 1:] - s[:len(s) - h + 1]
    a = int(np.argmin(widths))
    centre = 0.5 * (s[a] + s[a + h - 1])
    return float(centre + 3.0 * widths[a] / 1.349)


def log_hampel(s):
    return float(np.exp(hampel(np.log(np.maximum(s, 1e-12)))))


RULES = {"hampel": hampel, "hampel_iter": hampel_iter, "shorth": shorth, "log_hampel": log_hampel}


def main(folders):
    P = sc.SCORINGS["robust"]
    print("| collection | BED | rule | rho | #bad | precision | recall | F1 | partial_close | hesitation | tolerance pick / place / close |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for arg in folders:
        D, sub = arg.split(":")
        x = C.inputs_at(sc, f"{D}/demos.hdf5", f"{D}/{sub}/bed.npz", f"{D}/segments.npz")
        scored = sc.gib_scores(x.z, x.B, x.w_binary, x.starts, V.COND_MAX, P["aggregate"], P["phases"], P["fit"], 0)
        oos, ref = sc.out_of_sample_scores(x.z, x.B, x.w_binary, x.starts, V.COND_MAX, P["aggregate"], P["phases"],
                                           P["fit"], 0, scored)
        S = np.where(x.present, scored[1], -np.inf)
        for name, rule in RULES.items():
            tol = np.array([rule(oos[ref[:, j], j]) if ref[:, j].any() else np.inf for j in range(x.B.shape[1])])
            rho = int(((oos > tol[None, :]) & x.present).sum())
            beta = sc.top_rho_beta(S, x.present, rho)                                      # Eq. (2)
            m = sc.detection_metrics(S, beta, x.present, x.gt_good, x.gt_errors, rho)   # 04's own metrics
            prec, rec = m["precision_at_rho"] or 0.0, m["recall_at_rho"]
            f1 = 2 * prec * rec / max(1e-12, prec + rec)
            pc, he = (m["recall_per_error_kind"].get(k, dict(removed=0, total=0)) for k in ("partial_close", "hesitation"))
            print(f"| {D.rstrip('/').split('/')[-1]} | {sub} | {name} | {rho} | {m['n_bad']} | {prec:.3f} | {rec:.3f} | "
                  f"{f1:.3f} | {pc['removed']}/{pc['total']} | {he['removed']}/{he['total']} | "
                  f"{' / '.join(f'{t:.0f}' for t in tol)} |", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
