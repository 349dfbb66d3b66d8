"""What S2I's and GiB's masks keep of each subtask, good and bad, by error kind (issue #33).

Usage (repository root): .venv/bin/python measurements/s2i/kept.py DIR [DIR_GIB] > measurements/s2i/kept_0.txt
DIR holds demos.hdf5 and mask_s2i.npz; DIR_GIB (default DIR) holds mask_gib.npz. The labels only measure.
"""
import json
import sys

import h5py
import numpy as np

d = sys.argv[1]
dg = sys.argv[2] if len(sys.argv) > 2 else d
with h5py.File(f"{d}/demos.hdf5", "r") as f:
    masks = {"s2i": np.load(f"{d}/mask_s2i.npz"), "gib": np.load(f"{dg}/mask_gib.npz")}
    names = [str(n) for n in masks["s2i"]["demo_names"]]
    good = np.array([f["data"][n].attrs["gt_subtask_good"] for n in names])
    errs = [json.loads(f["data"][n].attrs["gt_errors"]) for n in names]
    subtasks = json.loads(f["data"].attrs["subtask_names"])   # 01 writes it as a JSON list
print("kept subtasks by label (good: label 1, bad: label 0; the labels only measure)")
for meth, m in masks.items():
    assert [str(n) for n in m["demo_names"]] == names
    beta = m["beta"]
    print(f"{meth} (rho {int(m['rho'])})")
    for j, s in enumerate(subtasks):
        kg, ng = int(((beta[:, j] == 1) & (good[:, j] == 1)).sum()), int((good[:, j] == 1).sum())
        kb, nb = int(((beta[:, j] == 1) & (good[:, j] == 0)).sum()), int((good[:, j] == 0).sum())
        kinds = {}
        for i in range(len(names)):
            if good[i, j] == 0 and beta[i, j] == 1:
                kinds[errs[i][j]] = kinds.get(errs[i][j], 0) + 1
        share = kb / (kg + kb) if kg + kb else float("nan")
        print(f"  {s:6s} good kept {kg:2d}/{ng:2d}   bad kept {kb:2d}/{nb:2d} (bad share of the kept {share:.2f})   "
              + ", ".join(f"{k} {v}" for k, v in sorted(kinds.items())))
