#!/usr/bin/env bash
# GiB's mask from a LeRobot folder against its mask from the HDF5 of the same demos (issue #51), the stages'
# defaults on both but 02 --obs lowdim (the folder's cameras are videos, which GiB does not decode, so BED sees
# the same low-dim arrays from both). From the repository root, after run.sh made OUT/demos.hdf5 and
# OUT/crowd_lerobot:   bash measurements/lerobot/same_mask.sh [OUT]      (OUT: lr/; about 4 min on 2 cores)
set -euo pipefail
OUT=${1:-lr}
P=.venv/bin/python
export MUJOCO_GL=${MUJOCO_GL:-egl} MPLBACKEND=Agg
for src in hdf5 lerobot; do
  data=$OUT/demos.hdf5; [ $src = lerobot ] && data=$OUT/crowd_lerobot
  d=$OUT/from_$src; mkdir -p $d
  s=$(date +%s.%N)
  $P -c "import sys, time; from gib.io import load_demos, lowdim_keys; t = time.perf_counter(); \
D = load_demos(sys.argv[1], obs_keys=lowdim_keys(sys.argv[1])[0]); \
print(f'read {sys.argv[1]} (its low-dim obs, as 02-05 do): {len(D[\"demos\"])} demos in {time.perf_counter() - t:.2f} s')" \
    "$data" | tee $d/read.log
  $P 02_bed.py --data "$data" --out $d/bed.npz --figures '' --obs lowdim > $d/02.log   # the folder's cameras are videos, not read
  $P 03_segment.py --data "$data" --out $d/segments.npz --figure '' > $d/03.log
  $P 04_score.py --data "$data" --bed $d/bed.npz --segments $d/segments.npz --out $d/mask_gib.npz --figures '' > $d/04.log
  echo "$src: 02-04 in $(echo "$(date +%s.%N) - $s" | bc) s" | tee -a $d/read.log
done
$P - "$OUT" <<'PY'
import sys
import numpy as np
o = sys.argv[1]
a, b = (np.load(f"{o}/from_{s}/mask_gib.npz") for s in ("hdf5", "lerobot"))
same = {k: bool(np.array_equal(a[k], b[k])) for k in ("demo_names", "beta", "step_weight", "rho")}
print(f"mask from the HDF5 and from the LeRobot folder: {same}; beta differs in "
      f"{int((a['beta'] != b['beta']).sum())} of {a['beta'].size} subtasks; rho {int(a['rho'])} / {int(b['rho'])}")
PY
