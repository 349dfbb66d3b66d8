#!/bin/bash
# BED's m under the crowd's scoring (--scoring robust) on held-out crowd collections: 01 (--config crowd,
# the crowd default), 03 (default, reclose), 02 with each m (seed BED_SEED, 0 by default), then GiB at the label-free rho and
# LOF and DemInf at GiB's rho; one line per collection and m in detection.txt. Labels measure only.
# Usage (repository root): [BED_SEED=0] bash measurements/crowd_m_robust/run.sh [WORKDIR=/tmp/crowd_m] [SEEDS="101 102 103"] [MS="0.2 0.3 0.4 0.5"] [OUT=detection.txt]
set -e
W=${1:-/tmp/crowd_m}; SEEDS=${2:-101 102 103}; MS=${3:-0.2 0.3 0.4 0.5}
PY=.venv/bin/python; OUT=measurements/crowd_m_robust/${4:-detection.txt}
export MUJOCO_GL=egl MPLBACKEND=Agg
for s in $SEEDS; do D=$W/crowd_s$s; mkdir -p $D
  [ -f $D/demos.hdf5 ] || $PY 01_collect.py --config crowd --seed $s --out $D/demos.hdf5 --figures "" > $D/collect.log
  [ -f $D/segments.npz ] || $PY 03_segment.py --data $D/demos.hdf5 --out $D/segments.npz --figure "" > $D/seg.log
  B=${BED_SEED:-0}
  for m in $MS; do O=$D/m$m$([ $B = 0 ] || echo _bed$B); mkdir -p $O
    [ -f $O/bed.npz ] || $PY 02_bed.py --pool-seeds --data $D/demos.hdf5 --out $O/bed.npz --seed $B --m $m --figures "" > $O/bed.log
    $PY 04_score.py --bed-pool none --rho-rule tolerance --method gib --scoring robust --rho auto --data $D/demos.hdf5 --bed $O/bed.npz --segments $D/segments.npz \
        --figures "" --out $O/mask_gib.npz > $O/score_gib.log
    rho=$($PY -c "import numpy as np; print(int(np.load('$O/mask_gib.npz')['rho']))")
    for meth in lof deminf; do
      $PY 04_score.py --bed-pool none --scoring paper --method $meth --rho $rho --data $D/demos.hdf5 --bed $O/bed.npz --segments $D/segments.npz \
          --figures "" --out $O/mask_$meth.npz > $O/score_$meth.log
    done
    $PY measurements/detect_line.py "$s" "$m" "$O" gib lof deminf >> $OUT
  done; done
cat $OUT
