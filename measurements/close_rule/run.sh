#!/bin/bash
# 03's --close-rule: reclose (close only if the fingers close again after the place release) against
# rest (the first script: close is always the rest of the demo). For the default crowd collection 0,
# held-out crowd collections 101-103 (the crowd default: 0 expert + 60 lay, rate 0.5, --give-up 1)
# and expert-rich collection 0: BED (seed 0), both segmentations, and the detection table of GiB,
# LOF, DemInf, BED and the ground-truth mask at the label-free rho. Labels measure only.
# Usage (from the repository root): bash measurements/close_rule/run.sh [WORKDIR]   (~15 min on 2 cores)
set -e
W=${1:-/tmp/close_rule}; PY=.venv/bin/python; OUT=measurements/close_rule
export MUJOCO_GL=egl MPLBACKEND=Agg
for c in crowd:0 crowd:101 crowd:102 crowd:103 expert-rich:0; do
  cfg=${c%%:*}; s=${c##*:}; D=$W/${cfg}_s$s; mkdir -p $D
  [ -f $D/demos.hdf5 ] || $PY 01_collect.py --config $cfg --seed $s --out $D/demos.hdf5 --figures "" > $D/collect.log
  [ -f $D/bed.npz ] || $PY 02_bed.py --pool-seeds --m 0.5 --data $D/demos.hdf5 --out $D/bed.npz --seed 0 --figures "" > $D/bed.log
  for r in rest reclose; do
    mkdir -p $D/$r
    $PY 03_segment.py --data $D/demos.hdf5 --out $D/$r/segments.npz --close-rule $r --figure "" > $D/$r/seg.log
    for m in gib lof deminf bed oracle_subtask; do
      $PY 04_score.py --bed-pool none --scoring paper --rho-rule tolerance --method $m --rho auto --data $D/demos.hdf5 --bed $D/bed.npz --segments $D/$r/segments.npz \
          --figures "" --out $D/$r/mask_$m.npz > $D/$r/score_$m.log
    done
    $PY 04_score.py --summarize $D/$r/ > /dev/null
    cp $D/$r/detection.md $OUT/detection_${cfg}_s${s}_$r.md
    sed -n '/heuristic vs env/,/^$/p' $D/$r/seg.log > $OUT/segments_${cfg}_s${s}_$r.txt
  done
done
