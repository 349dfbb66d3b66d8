#!/bin/bash
# Held-out collection seeds (not 0, which the README's tables report; not 1, the learning curve's):
# data, BED, segments for both configs. Detection-only studies (rho rule, m, robust fit) run on these.
cd /work/main; PY=.venv/bin/python
for cfg in crowd expert-rich; do for s in 101 102 103; do
  D=/work/exp/heldout/$cfg/s$s; mkdir -p $D
  # the crowd as it was then: 5 expert + 60 lay, rate 0.3, the original give-up chances
  [ $cfg = crowd ] && extra="--n-expert 5 --n-lay 60 --error-rate 0.3 --give-up original" || extra=""
  [ -f $D/demos.hdf5 ] || $PY 01_collect.py --config $cfg $extra --seed $s --out $D/demos.hdf5 --figures "" > $D/collect.log 2>&1
  [ -f $D/bed.npz ] || $PY 02_bed.py --pool-seeds --m 0.5 --data $D/demos.hdf5 --out $D/bed.npz --seed 0 --figures "" > $D/bed.log 2>&1
  [ -f $D/segments.npz ] || $PY 03_segment.py --data $D/demos.hdf5 --out $D/segments.npz --source heuristic --figure "" > $D/seg.log 2>&1
  echo "$cfg $s done $(date +%T)"
done; done
