#!/bin/bash
# The paper scoring's label-free rho on held-out crowd collections 101-106 (README.md here, pre-registered):
# one BED run (seed 0), 04 --scoring paper --bed-pool none under --rho-rule otsu and tolerance.
# Usage (repository root): bash measurements/paper_row/rho_rule.sh [WORKDIR=/tmp/paper_rho]
set -e
W=${1:-/tmp/paper_rho}; PY=.venv/bin/python; export MUJOCO_GL=egl MPLBACKEND=Agg
for s in 101 102 103 104 105 106; do D=$W/crowd_s$s; mkdir -p $D
  [ -f $D/demos.hdf5 ] || $PY 01_collect.py --seed $s --out $D/demos.hdf5 --figures "" > $D/collect.log
  [ -f $D/segments.npz ] || $PY 03_segment.py --data $D/demos.hdf5 --out $D/segments.npz --figure "" > $D/seg.log
  [ -f $D/bed.npz ] || $PY 02_bed.py --pool-seeds --data $D/demos.hdf5 --out $D/bed.npz --figures "" > $D/bed.log
  for r in otsu tolerance; do
    $PY 04_score.py --scoring paper --bed-pool none --rho-rule $r --data $D/demos.hdf5 --bed $D/bed.npz \
      --segments $D/segments.npz --figures "" --out $D/mask_$r.npz > $D/score_$r.log
  done
  echo "crowd_s$s done $(date +%T)"
done
