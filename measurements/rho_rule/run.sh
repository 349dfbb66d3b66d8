#!/bin/bash
# Held-out crowd collections 107-114: data, segments, BED seeds 0-2 at the crowd's m = 0.3 (the
# folders ../bed_ensemble/run.sh writes for 101-106). Labels measure only.
# Usage (repository root): bash measurements/rho_rule/run.sh [WORKDIR=/tmp/crowd_m]
set -e
W=${1:-/tmp/crowd_m}; PY=.venv/bin/python; export MUJOCO_GL=egl MPLBACKEND=Agg
for s in 107 108 109 110 111 112 113 114; do D=$W/crowd_s$s; mkdir -p $D
  [ -f $D/demos.hdf5 ] || $PY 01_collect.py --config crowd --seed $s --out $D/demos.hdf5 --figures "" > $D/collect.log
  [ -f $D/segments.npz ] || $PY 03_segment.py --data $D/demos.hdf5 --out $D/segments.npz --figure "" > $D/seg.log
  for b in 0 1 2; do O=$D/m0.3$([ $b = 0 ] || echo _bed$b); mkdir -p $O
    [ -f $O/bed.npz ] || $PY 02_bed.py --pool-seeds --data $D/demos.hdf5 --out $O/bed.npz --seed $b --m 0.3 --figures "" > $O/bed.log
  done
  echo "crowd_s$s done $(date +%T)"
done
