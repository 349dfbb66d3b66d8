"""GiB on one BED seed against GiB on an ensemble of BED seeds (issue #13 item 3, #10 item 5).

On the default crowd collection 0, GiB (--scoring robust, --rho auto, BED m = 0.3) removes 5, 11 and
15 of the 15 partial closes at BED seeds 0, 1 and 2 (measurements/crowd_default/bed_seeds/table.md):
which partial closes GiB finds depends on BED's seed, through the w = 1 set (Eq. 4's reference demos)
and through phi. Three label-free ways to pool K BED seeds are compared here with each seed alone:

  ens_w      w_bar = mean over the seeds of BED's w, rounded (a majority of the seeds' w, roughly);
             GiB on seed 0's latents z with that w = 1 set
  ens_score  GiB on every seed alone (its own z, w, tolerances tau_k); the subtask score is
             mean_k log(S_k / tau_k), and rho counts the present subtasks whose out-of-sample
             mean_k log(oos_k / tau_k) > 0: the --rho auto rule, on the scores' pooled log-ratio to
             their tolerances (the tolerances put the seeds' different scales on one)
  ens_both   ens_score, with every seed's GiB fitted on the ens_w w = 1 set
  seed k log(S/tau)  one seed ranked by log(S / tau) (ens_score with K = 1): the tolerance also
             rescales each subtask's scores, so this separates that rescaling from the pooling.
             Its rho is the seed's own (the same count).
  ens_raw    ens_score's rho, but ranked by mean_k log(S_k), each subtask's own scale as in the
             paper's single ranking (no division by tau). Added after the default collection 0 was
             seen (ens_score, chosen on 101-106, failed there: its close tolerance is inflated by
             contaminated references, and dividing by it pushes the partial closes down the ranking)
  ens_both_raw  ens_raw on ens_both's runs
Per-run scores are cached in CACHE (default /tmp/bed_ensemble_cache) by folder and BED runs.

Everything else is 04's robust scoring and Hampel tolerance, called from 04 itself. Choose on the
held-out collections (crowd 101-106, measurements/bed_ensemble/run.sh makes their BED seeds 0-2); the
default collection 0 is reported after the choice. Labels measure only.

Usage (repository root): .venv/bin/python measurements/bed_ensemble/explore.py FOLDER:BED0,BED1,BED2 ...
  FOLDER holds demos.hdf5 and segments.npz; FOLDER/BEDk/bed.npz are BED's seeds.
"""
import sys
import numpy as np
sys.path.insert(0, '.'); sys.path.insert(0, 'measurements/scoring_crowd'); sys.path.insert(0, 'measurements/scoring_robust/explore')
import variants as V  # noqa: E402  (it imports measurements/stage04.py, 04's functions as the module "sc")
import sc  # noqa: E402
import common as C  # noqa: E402

P = sc.SCORINGS["robust"]


def gib(x, w_binary):
    """04's robust GiB on inputs x with this w = 1 set: (in-sample S, out-of-sample oos, tolerance tau)."""
    scored = sc.gib_scores(x.z, x.B, w_binary, x.starts, V.COND_MAX, P["aggregate"], P["phases"], P["fit"], 0)
    oos, ref = sc.out_of_sample_scores(x.z, x.B, w_binary, x.starts, V.COND_MAX, P["aggregate"], P["phases"],
                                       P["fit"], 0, scored)
    return scored[1], oos, sc.hampel_tolerances(oos, ref)


def row(name, x, S, rho, n_bad_kept):
    S = np.where(x.present, S, -np.inf)
    beta = sc.top_rho_beta(S, x.present, rho)                                      # Eq. (2)
    m = sc.detection_metrics(S, beta, x.present, x.gt_good, x.gt_errors, rho)   # 04's own metrics
    p, r = m["precision_at_rho"] or 0.0, m["recall_at_rho"]
    f1 = 2 * p * r / max(1e-12, p + r)
    k = {e: m["recall_per_error_kind"].get(e, dict(removed=0, total=0)) for e in
         ("partial_close", "hesitation", "dropped", "placed_outside", "missed_grasp", "pushed_object")}
    return (f"| {name} | {n_bad_kept} | {rho} | {m['n_bad']} | {m['auroc']:.3f} | {p:.3f} | {r:.3f} | {f1:.3f} | "
            + " | ".join(f"{v['removed']}/{v['total']}" for v in k.values()) + " |")


def with_errors(x, w_binary):
    """How many w = 1 demos have a bad subtask (labels: measuring only)."""
    return f"{int(((x.gt_good == 0).any(axis=1) & (w_binary == 1)).sum())} of {int(w_binary.sum())}"


def cached(key, fn):
    """fn()'s (S, oos, tau) list, stored in CACHE/key.npz (explore's per-run scores are slow: MCD)."""
    import os
    path = os.path.join(os.environ.get("CACHE", "/tmp/bed_ensemble_cache"), key.strip("/").replace("/", "_") + ".npz")
    if os.path.exists(path):
        f = np.load(path)
        return [(f[f"S{r}"], f[f"O{r}"], f[f"T{r}"]) for r in range(int(f["R"]))]
    runs = fn()
    os.makedirs(os.path.dirname(path), exist_ok=True)
    np.savez(path, R=len(runs), **{f"{n}{r}": a for r, run in enumerate(runs) for n, a in zip("SOT", run)})
    return runs


def main(args):
    print("| collection / method | w = 1 demos with errors | rho | #bad | AUROC | precision | recall | F1 | "
          "partial_close | hesitation | dropped | placed_outside | missed_grasp | pushed_object |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for arg in args:
        D, subs = arg.split(":")
        tag = D.rstrip('/').split('/')[-1]
        xs = [C.inputs_at(sc, f"{D}/demos.hdf5", f"{D}/{s}/bed.npz", f"{D}/segments.npz") for s in subs.split(",")]
        w_ens = np.round(np.mean([x.w for x in xs], axis=0)).astype(np.int8)
        own = cached(f"{D}_{subs}_own", lambda: [gib(x, x.w_binary) for x in xs])
        for b, (x, (S, oos, tau)) in enumerate(zip(xs, own)):
            rho = int(((oos > tau[None, :]) & x.present).sum())
            print(row(f"{tag} seed {b}", x, S, rho, with_errors(x, x.w_binary)), flush=True)
            with np.errstate(divide="ignore"):   # one seed, ranked by log(S / tau): ens_score's ranking at K = 1
                print(row(f"{tag} seed {b} log(S/tau)", x, np.log(np.maximum(S, 1e-300) / tau[None, :]), rho, "–"),
                      flush=True)
        S, oos, tau = cached(f"{D}_{subs}_ensw", lambda: [gib(xs[0], w_ens)])[0]
        rho = int(((oos > tau[None, :]) & xs[0].present).sum())
        print(row(f"{tag} ens_w", xs[0], S, rho, with_errors(xs[0], w_ens)), flush=True)
        both = cached(f"{D}_{subs}_both", lambda: [gib(x, w_ens) for x in xs])
        for name, runs in (("ens_score", own), ("ens_both", both)):
            with np.errstate(divide="ignore"):
                Sbar = np.mean([np.log(np.maximum(S, 1e-300) / tau[None, :]) for S, _, tau in runs], axis=0)
                Obar = np.mean([np.log(np.maximum(o, 1e-300) / tau[None, :]) for _, o, tau in runs], axis=0)
                Sraw = np.mean([np.log(np.maximum(S, 1e-300)) for S, _, _ in runs], axis=0)
            rho = int(((Obar > 0) & xs[0].present).sum())
            kept = with_errors(xs[0], w_ens) if name == "ens_both" else "–"
            print(row(f"{tag} {name}", xs[0], Sbar, rho, kept), flush=True)
            print(row(f"{tag} {name.replace('score', 'raw') if name == 'ens_score' else 'ens_both_raw'}", xs[0],
                      Sraw, rho, kept), flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
