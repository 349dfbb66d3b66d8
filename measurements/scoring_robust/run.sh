#!/bin/bash
# 04's GiB scoring, the paper's (--scoring paper, 04's default) against --scoring robust (4 phase
# Gaussians per subtask, MinCovDet fit, p90 of d), on collection folders that hold demos.hdf5, bed.npz
# and reclose/segments.npz (measurements/close_rule/run.sh writes such folders, crowd_s101 etc.;
# the tables here were made in folders named c101 ... er0, which table.py names "crowd 101" ...). For each scoring: GiB at the label-free rho, then LOF and DemInf at that same rho,
# BED and the ground-truth mask, and 04 --summarize's detection table. Labels measure only.
# Usage (repository root): bash measurements/scoring_robust/run.sh DIR...   (~6 min per folder on 2 cores)
set -e
PY=.venv/bin/python; OUT=measurements/scoring_robust
export MPLBACKEND=Agg
for D in "$@"; do
  n=$(basename $D)
  for sc in paper robust; do
    R=$D/scoring_$sc; mkdir -p $R
    $PY 04_score.py --bed-pool none --rho-rule tolerance --method gib --scoring $sc --rho auto --data $D/demos.hdf5 --bed $D/bed.npz --segments $D/reclose/segments.npz --figures "" --out $R/mask_gib.npz > $R/score_gib.log
    rho=$($PY -c "import numpy as np; print(int(np.load('$R/mask_gib.npz')['rho']))")
    for m in lof deminf bed oracle_subtask; do
      $PY 04_score.py --bed-pool none --scoring paper --method $m --rho $rho --data $D/demos.hdf5 --bed $D/bed.npz --segments $D/reclose/segments.npz \
          --figures "" --out $R/mask_$m.npz > $R/score_$m.log
    done
    $PY 04_score.py --summarize $R/ > /dev/null
    cp $R/detection.md $OUT/detection_${n}_$sc.md
  done
done
