"""Every present close subtask of a collection, sorted by its out-of-sample GiB score (04's robust
scoring, the scores --rho auto compares with the tolerance): NAME[* if BED kept it, w = 1]:SCORE:LABEL:STEPS:OPERATOR,
LABEL 'ok' or the first four letters of the error kind, OPERATOR the demo's lay user. Labels measure only.
Usage (repository root): .venv/bin/python measurements/tolerance_rule/close_scores.py FOLDER:SUB ...
(FOLDER/demos.hdf5, FOLDER/segments.npz, FOLDER/SUB/bed.npz, as explore.py)
"""
import sys
import h5py
import numpy as np
sys.path.insert(0, '.'); sys.path.insert(0, 'measurements/scoring_crowd'); sys.path.insert(0, 'measurements/scoring_robust/explore')
import variants as V  # noqa: E402  (it imports measurements/stage04.py, 04's functions as the module "sc")
import sc  # noqa: E402
import common as C  # noqa: E402
from gib.io import subtask_rows  # noqa: E402

P = sc.SCORINGS["robust"]
for arg in sys.argv[1:]:
    D, sub = arg.split(":")
    x = C.inputs_at(sc, f"{D}/demos.hdf5", f"{D}/{sub}/bed.npz", f"{D}/segments.npz")
    scored = sc.gib_scores(x.z, x.B, x.w_binary, x.starts, V.COND_MAX, P["aggregate"], P["phases"], P["fit"], 0)
    oos, _ = sc.out_of_sample_scores(x.z, x.B, x.w_binary, x.starts, V.COND_MAX, P["aggregate"], P["phases"],
                                     P["fit"], 0, scored)
    with h5py.File(f"{D}/demos.hdf5", "r") as f:
        operator = {n: f["data"][n].attrs["operator"] for n in x.names}
    j = x.subtask_names.index("close")
    _, _, bad = C.labels(x)
    items = [f"{x.names[i]}{'*' if x.w_binary[i] else ''}:{oos[i, j]:.0f}:"
             f"{x.gt_errors[i][j][:4] if bad[i, j] else 'ok'}:{len(np.r_[subtask_rows(x.starts, x.B, i, j)])}:{operator[x.names[i]]}"
             for i in np.argsort(oos[:, j]) if x.present[i, j]]
    print(f"{D.rstrip('/').split('/')[-1]} ({sub}):\n  " + "  ".join(items))
