#!/bin/bash
# BED's m at the crowd default (0 expert + 60 lay, rate 0.5, --give-up 1; --close-rule reclose) on held-out
# crowd collections 101-103: 02 with each m (seed 0), then GiB (the paper's mean) and LOF at the label-free
# rho. Reads the collections that measurements/close_rule/run.sh writes (its m = 0.5 beds are reused).
# Usage (repository root): bash measurements/crowd_m/run.sh [WORKDIR=/tmp/close_rule]   (labels measure only)
set -e
W=${1:-/tmp/close_rule}; PY=.venv/bin/python; OUT=measurements/crowd_m/detection.txt
export MUJOCO_GL=egl MPLBACKEND=Agg
: > $OUT
for s in 101 102 103; do D=$W/crowd_s$s; for m in 0.2 0.3 0.4 0.5 0.6; do
  O=$D/m$m; mkdir -p $O
  if [ $m = 0.5 ]; then cp $D/bed.npz $O/bed.npz; else
    [ -f $O/bed.npz ] || $PY 02_bed.py --pool-seeds --data $D/demos.hdf5 --out $O/bed.npz --seed 0 --m $m --figures "" > $O/bed.log; fi
  for meth in gib lof; do
    $PY 04_score.py --bed-pool none --scoring paper --rho-rule tolerance --method $meth --rho auto --data $D/demos.hdf5 --bed $O/bed.npz --segments $D/reclose/segments.npz \
        --figures "" --out $O/mask_$meth.npz > $O/score_$meth.log
  done
  $PY measurements/detect_line.py "$s" "$m" "$O" gib lof >> $OUT
done; done
cat $OUT
