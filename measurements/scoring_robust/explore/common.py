"""What the explore scripts share: 04's inputs for a collection folder, and the detection summary of a
score matrix at a given rho (labels measure only)."""
import numpy as np
from sklearn.metrics import roc_auc_score


def inputs_at(sc, data, bed, segments, method="gib", lof_features="latent"):
    """04's load_inputs for these three artifacts; sc is 04_score.py."""
    class A: pass  # noqa: E701
    a = A(); a.data = data; a.bed = bed; a.segments = segments  # noqa: E702
    a.method = method; a.lof_features = lof_features  # noqa: E702
    return sc.load_inputs(a)


def inputs(sc, D, method="gib", lof_features="latent"):
    """04's load_inputs for folder D (demos.hdf5, bed.npz, reclose/segments.npz); sc is 04_score.py."""
    return inputs_at(sc, f"{D}/demos.hdf5", f"{D}/bed.npz", f"{D}/reclose/segments.npz", method, lof_features)


def labels(x):
    """(present, labelled, bad) masks (N, k) of 04's inputs x."""
    pres = x.present
    lab = pres & (x.gt_good >= 0)
    return pres, lab, lab & (x.gt_good == 0)


def detection(sc, x, S, rho):
    """'AUROC .. recall .. prec .. kind=removed/total ..' when Eq. 2 removes the rho highest of S."""
    pres, lab, bad = labels(x)
    s = np.where(pres, S, -np.inf)
    beta = sc.top_rho_beta(s, pres, rho); rem = pres & (beta == 0)  # noqa: E702
    auc = roc_auc_score(bad[lab].astype(int), s[lab])
    kinds = {}
    for i, j in zip(*np.nonzero(bad)):
        e = x.gt_errors[i][j]; kinds.setdefault(e, [0, 0]); kinds[e][0] += int(rem[i, j]); kinds[e][1] += 1  # noqa: E702
    return (f"AUROC {auc:.3f} recall {(rem & bad).sum() / bad.sum():.3f} prec {(rem & bad).sum() / max(1, (rem & lab).sum()):.3f} "
            + " ".join(f"{e[:7]}={v[0]}/{v[1]}" for e, v in sorted(kinds.items())))
