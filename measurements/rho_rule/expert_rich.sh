#!/bin/bash
# Held-out expert-rich collections 101-104 (01's expert-rich defaults, BED seed 0 at m = 0.5, heuristic
# segments) for expert_rich.py. Usage (repository root): bash measurements/rho_rule/expert_rich.sh [WORKDIR=/tmp/er]
set -e
W=${1:-/tmp/er}; PY=.venv/bin/python; export MUJOCO_GL=egl MPLBACKEND=Agg
for s in 101 102 103 104; do D=$W/s$s; mkdir -p $D
  [ -f $D/demos.hdf5 ] || $PY 01_collect.py --config expert-rich --seed $s --out $D/demos.hdf5 --figures "" > $D/collect.log 2>&1
  [ -f $D/bed.npz ] || $PY 02_bed.py --pool-seeds --m 0.5 --data $D/demos.hdf5 --out $D/bed.npz --seed 0 --figures "" > $D/bed.log 2>&1
  [ -f $D/segments.npz ] || $PY 03_segment.py --data $D/demos.hdf5 --out $D/segments.npz --source heuristic --figure "" > $D/seg.log 2>&1
done
