"""One line of a BED-m study (measurements/crowd_m/run.sh, measurements/crowd_m_robust/run.sh): how many
demos BED's w = 1 set keeps and how many of them have a bad subtask, then for each method its rho,
subtask AUROC, precision and recall at rho and removals by error kind (from DIR/detect_<method>.json,
04's output). Labels measure only.
Usage: python measurements/detect_line.py COLLECTION_SEED M DIR METHOD...   (DIR/../demos.hdf5 is the data)"""
import json
import sys

import h5py
import numpy as np

s, m, O, *methods = sys.argv[1:]
bed = np.load(f"{O}/bed.npz")
wb = bed["w_binary"]
names = [str(n) for n in bed["demo_names"]]
with h5py.File(f"{O}/../demos.hdf5") as f:
    badd = np.array([(np.asarray(f["data"][n].attrs["gt_subtask_good"]) == 0).any() for n in names])
line = (f"s{s} m={m} kept {int(wb.sum()):2d} (with errors {int((badd & (wb == 1)).sum()):2d}, "
        f"error-free rejected {int((~badd & (wb == 0)).sum())})")
for meth in methods:
    d = json.load(open(f"{O}/detect_{meth}.json"))
    line += (f" | {meth} rho {d['rho']}/{d['n_bad']} AUROC {d['auroc']:.3f} P {d['precision_at_rho']:.2f} "
             f"R {d['recall_at_rho']:.2f} "
             + " ".join(f"{e[:6]}={v['removed']}/{v['total']}" for e, v in d["recall_per_error_kind"].items()))
print(line, flush=True)
