"""Label-free rho rules, measured on held-out collection seeds (labels only to measure).

For each data set: GiB's subtask scores (paper's Eq. 4-6, 04's gib_scores), then each rule's rho,
then precision / recall / F1 of the rho removed subtasks against the ground truth."""
import sys, json, glob, argparse
import numpy as np
sys.path.insert(0, "."); sys.path.insert(0, "measurements")
import stage04 as S  # noqa: E402  04's functions under their old names

def loo_null(x, cond_max):
    """Leave-one-demo-out scores of the w=1 demos: each w=1 demo scored by Gaussians fitted without it."""
    N, k, _ = x.B.shape
    out = np.full((N, k), np.nan)
    for i in np.flatnonzero(x.w_binary == 1):
        wb = x.w_binary.copy(); wb[i] = 0
        _, sc, _ = S.gib_scores(x.z, x.B, wb, x.starts, cond_max)
        out[i] = sc[i]
    return out

def rules(x, scores, cond_max):
    present = x.present
    w1 = (x.w_binary == 1)[:, None] & present
    out = {}
    loo = loo_null(x, cond_max)
    # out-of-sample scores: leave-one-out for the w = 1 demos (as 04's label_free_rho counts)
    oos = np.where(np.isnan(loo), scores, loo)
    for name, thr in [
        ("w1_max", [np.nanmax(np.where(w1[:, j], scores[:, j], np.nan)) for j in range(3)]),
        ("w1_q95", [np.nanpercentile(np.where(w1[:, j], scores[:, j], np.nan), 95) for j in range(3)]),
        ("loo_max", [np.nanmax(loo[:, j]) for j in range(3)]),
        ("loo_q90", [np.nanpercentile(loo[:, j], 90) for j in range(3)]),
        ("loo_q75", [np.nanpercentile(loo[:, j], 75) for j in range(3)]),
        ("loo_med+3mad", [np.nanmedian(loo[:, j]) + 3 * 1.4826 * np.nanmedian(np.abs(loo[:, j] - np.nanmedian(loo[:, j]))) for j in range(3)]),
        ("all_med+3mad", [np.nanmedian(scores[present[:, j], j]) + 3 * 1.4826 * np.nanmedian(np.abs(scores[present[:, j], j] - np.nanmedian(scores[present[:, j], j]))) for j in range(3)]),
    ]:
        thr = np.array(thr)
        sc = oos if name.startswith("loo_") else scores
        out[name] = int(((sc > thr[None]) & present).sum())
    out["n_w0_demos"] = int((x.w_binary == 0).sum())
    return out

def main():
    rows = []
    for D in sorted(glob.glob(sys.argv[1])):
        a = S.build_parser().parse_args(["--method", "gib", "--data", f"{D}/demos.hdf5", "--bed", f"{D}/bed.npz",
                                         "--segments", f"{D}/segments.npz"])
        x = S.load_inputs(a)
        _, scores, _ = S.gib_scores(x.z, x.B, x.w_binary, x.starts, a.cond_max)
        lab = x.present & (x.gt_good >= 0)
        bad = (x.gt_good == 0) & x.present
        n_bad = int(bad.sum())
        r = rules(x, scores, a.cond_max)
        res = {}
        for name, rho in r.items():
            beta = S.top_rho_beta(scores, x.present, min(rho, int(x.present.sum())))
            removed = (beta == 0) & lab
            tp = int((removed & bad).sum())
            prec = tp / max(1, removed.sum()); rec = tp / max(1, n_bad)
            res[name] = dict(rho=rho, precision=prec, recall=rec, f1=2 * prec * rec / max(1e-9, prec + rec))
        rows.append(dict(data=D.split("/work/exp/")[1], n_bad=n_bad, n_present=int(x.present.sum()), rules=res))
        print(D, "bad", n_bad, " ".join(f"{k}:{v['rho']}(F1 {v['f1']:.2f})" for k, v in res.items()), flush=True)
    json.dump(rows, open(sys.argv[2], "w"), indent=1)
    names = list(rows[0]["rules"])
    print("\nrule            mean |rho - n_bad|/n_bad   mean F1   (per data set rho / n_bad)")
    for n in names:
        dev = np.mean([abs(r["rules"][n]["rho"] - r["n_bad"]) / r["n_bad"] for r in rows])
        f1 = np.mean([r["rules"][n]["f1"] for r in rows])
        print(f"{n:16s} {dev:8.2f} {f1:8.3f}   " + "  ".join(f"{r['rules'][n]['rho']}/{r['n_bad']}" for r in rows))
main()
