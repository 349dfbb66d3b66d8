"""The same candidates on held-out expert-rich collections (an unregistered check, after the crowd's
choice): one BED run (seed 0, m = 0.5) and the paper's scoring, the expert-rich defaults.
Usage (repository root): .venv/bin/python measurements/rho_rule/expert_rich.py FOLDER ...
  FOLDER holds demos.hdf5, bed.npz and segments.npz (expert_rich.sh makes /tmp/er/s101-s104)."""
import sys
import numpy as np
sys.path.insert(0, '.'); sys.path.insert(0, 'measurements/scoring_crowd'); sys.path.insert(0, 'measurements/scoring_robust/explore')
sys.path.insert(0, 'measurements/rho_rule')
import variants as V  # noqa: E402  (it imports measurements/stage04.py, 04's functions as the module "sc")
import sc  # noqa: E402
import common as C  # noqa: E402
import rules as R  # noqa: E402

P = sc.SCORINGS["paper"]
print("| collection | #bad | " + " | ".join(R.RULES) + " |")
print("|---|---|" + "---|" * len(R.RULES))
errs = {r: [] for r in R.RULES}
for D in sys.argv[1:]:
    x = C.inputs_at(sc, f"{D}/demos.hdf5", f"{D}/bed.npz", f"{D}/segments.npz")
    scored = sc.gib_scores(x.z, x.B, x.w_binary, x.starts, V.COND_MAX, P["aggregate"], P["phases"], P["fit"], 0)
    rho_tol, _ = sc.label_free_rho(x.z, x.B, x.w_binary, x.starts, x.present, V.COND_MAX, aggregate=P["aggregate"],
                                   phases=P["phases"], fit=P["fit"], seed=0, scored=scored)
    pres, lab, bad = C.labels(x)
    nb = int(bad.sum())
    r = R.rhos(np.log(np.maximum(scored[1], 1e-300)), pres, rho_tol, scored[1])
    for k, v in r.items():
        errs[k].append(abs(v - nb) / nb)
    print(f"| {D.rstrip('/').split('/')[-1]} | {nb} | " + " | ".join(f"{v} ({(v - nb) / nb:+.0%})" for v in r.values()) + " |")
print("| **mean \\|ρ − #bad\\| / #bad** | | " + " | ".join(f"{100 * np.mean(errs[k]):.1f} %" for k in R.RULES) + " |")
