#!/bin/bash
# Held-out collections of the 0 expert + 60 lay, rate 0.5 composition: data, segments, BED at several m.
cd /work/main; PY=.venv/bin/python
for s in 102 103 101; do
  D=/work/exp/r05/s$s; mkdir -p $D
  [ -f $D/demos.hdf5 ] || $PY 01_collect.py --config crowd --n-expert 0 --n-lay 60 --error-rate 0.5 --give-up original --seed $s --out $D/demos.hdf5 --figures "" > $D/collect.log 2>&1
  [ -f $D/segments.npz ] || $PY 03_segment.py --data $D/demos.hdf5 --out $D/segments.npz --source heuristic --figure "" > $D/seg.log 2>&1
  for m in 0.5 0.3; do
    [ -f $D/bed_m$m.npz ] || $PY 02_bed.py --pool-seeds --data $D/demos.hdf5 --out $D/bed_m$m.npz --seed 0 --m $m --threads 1 --figures "" > $D/bed_m$m.log 2>&1
  done
  echo "$s done $(date +%T)"
done
