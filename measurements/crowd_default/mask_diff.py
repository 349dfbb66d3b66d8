"""Where GiB's mask on the default crowd collection differs from the harm study's mask
"ground truth + partial closes put back" (issue #13): per (GiB's beta, that mask's beta, label),
how many subtasks, and the steps each keeps; then the two masks' policies, paired by episode over the
training seeds both have (evals_s<seed>/). Says which harm row GiB's policy should be compared with.
Needs make crowd/data/detection.md CONFIG=crowd. Run from the repository root:
    PYTHONPATH=. .venv/bin/python measurements/crowd_default/mask_diff.py > measurements/crowd_default/mask_diff.txt
"""
import json
import subprocess
import sys
import tempfile
from collections import Counter
from pathlib import Path

import h5py
import numpy as np

from gib.stats import paired_bootstrap_diff

D = Path("crowd/data")
with tempfile.TemporaryDirectory() as tmp:
    put_back = Path(tmp) / "mask_oracle_subtask+partial_close.npz"
    subprocess.run([sys.executable, "04_score.py", "--method", "oracle_subtask", "--put-back", "partial_close",
                    "--rho", "0", "--data", str(D / "demos.hdf5"), "--bed", str(D / "bed.npz"),
                    "--segments", str(D / "segments.npz"), "--figures", "", "--out", str(put_back),
                    "--detect-out", str(Path(tmp) / "detect.json")], check=True, capture_output=True)
    h = dict(np.load(put_back))
g = dict(np.load(D / "mask_gib.npz"))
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

# the two masks' policies, over the training seeds both have, paired by episode

M = Path("measurements/crowd_default")


def outcomes(method):
    runs = {}
    for p in sorted(M.glob(f"evals_s*/eval_{method}_s*.json")):
        e = json.loads(p.read_text())
        runs[e["seed"]] = e["episode_full_task"]
    return runs


a, b = outcomes("gib"), outcomes("oracle_subtask+partial_close")
seeds = sorted(set(a) & set(b))
A, Bo = np.array([a[s] for s in seeds]), np.array([b[s] for s in seeds])
diff, lo, hi = paired_bootstrap_diff(A, Bo)
print(f"full-task success over seeds {seeds}: GiB {A.mean():.2f} ({' / '.join(f'{x:.2f}' for x in A.mean(1))}), "
      f"put-back mask {Bo.mean():.2f} ({' / '.join(f'{x:.2f}' for x in Bo.mean(1))}); "
      f"GiB - put-back mask {diff:+.2f} [{lo:+.2f}, {hi:+.2f}] (95% paired bootstrap, seeds and episodes)")
