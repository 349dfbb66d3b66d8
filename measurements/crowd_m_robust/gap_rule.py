"""A label-free rho candidate tried and rejected on held-out crowd collections 101-103 (m = 0.3 and 0.5,
--scoring robust): rho = the rank after the largest gap in the sorted log subtask scores. Prints the four
largest gaps per folder with precision / recall / F1 had rho stopped there (labels measure only).
Each DIR holds run.sh's mask_gib.npz; the collection's demos.hdf5 is in DIR/.. (run.sh's layout).
Usage (repository root, after run.sh): .venv/bin/python measurements/crowd_m_robust/gap_rule.py /tmp/crowd_m/crowd_s10{1,2,3}/m0.{3,5}"""
import sys
from pathlib import Path

import h5py
import numpy as np

for D in sys.argv[1:]:
    mask = np.load(Path(D) / "mask_gib.npz")
    names = [str(n) for n in mask["demo_names"]]
    with h5py.File(Path(D).parent / "demos.hdf5") as f:
        gt = np.array([np.asarray(f["data"][n].attrs["gt_subtask_good"]) for n in names])
    present = np.isfinite(mask["scores"]) & (gt >= 0)
    v, bad = mask["scores"][present], gt[present] == 0
    order = np.argsort(-v)
    gaps = -np.diff(np.log(v[order]))          # gaps[i]: between ranks i+1 and i+2

    def prf(rho):
        tp = bad[order[:rho]].sum()
        p, r = tp / max(rho, 1), tp / bad.sum()
        return p, r, 2 * p * r / (p + r) if p + r else 0.0

    print(D, "n", len(v), "bad", bad.sum(), "rho auto", int(mask["rho"]), "F1 %.2f" % prf(int(mask["rho"]))[2])
    for i in np.argsort(-gaps)[:4]:
        print("   gap after rank %d: log ratio %.3f (%.1f -> %.1f)  P %.2f R %.2f F1 %.2f"
              % ((i + 1, gaps[i], v[order][i], v[order][i + 1]) + prf(i + 1)))
