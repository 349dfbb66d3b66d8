"""Where GiB's mask on the default crowd collection differs from the harm study's mask
"ground truth + partial closes put back" (issue #13): per (GiB's beta, that mask's beta, label),
how many subtasks, and the steps each keeps. Says which harm row GiB's policy should be compared
with; the two policies themselves are compared in table_gib_vs_harm.md (summarize.sh).
Needs both masks:
    make data/mask_gib.npz data/harm/mask_oracle_subtask+partial_close.npz
Run from the repository root:
    .venv/bin/python measurements/crowd_default/mask_diff.py > measurements/crowd_default/mask_diff.txt
"""
import json
from collections import Counter
from pathlib import Path

import h5py
import numpy as np

D = Path("data")  # the crowd, make's default (crowd/data before the default moved)
g = dict(np.load(D / "mask_gib.npz"))
h = dict(np.load(D / "harm" / "mask_oracle_subtask+partial_close.npz"))
names = [str(n) for n in g["demo_names"]]
assert names == [str(n) for n in h["demo_names"]]
with h5py.File(D / "demos.hdf5", "r") as f:
    errors = [json.loads(f["data"][n].attrs["gt_errors"]) for n in names]
    good = np.array([f["data"][n].attrs["gt_subtask_good"] for n in names])


def label(i, j):
    return errors[i][j] or {1: "good", -1: "never attempted"}.get(int(good[i, j]), "bad")


count = Counter((int(g["beta"][i, j]), int(h["beta"][i, j]), label(i, j))
                for i, j in np.argwhere(g["beta"] != h["beta"]))
print(f"GiB mask: rho {int(g['rho'])}, {g['scoring']}")
print("subtasks where GiB's beta differs from 'ground truth + partial closes put back':")
for (bg, bh, what), n in sorted(count.items()):
    print(f"  GiB beta {bg}, put-back mask beta {bh}: {n} {what}")
print(f"steps kept: GiB {int(g['step_weight'].sum())}, put-back mask {int(h['step_weight'].sum())}, "
      f"of {len(g['step_weight'])}")
