#!/bin/bash
# BED's m on held-out crowd seeds: 02 with each m, then GiB/LOF detection at rho = the rule's and the true count.
cd /work/main; PY=.venv/bin/python
for s in 101 102 103; do for m in 0.4 0.5 0.7 0.8; do
  D=/work/exp/heldout/crowd/s$s; O=/work/exp/m_study/s${s}_m$m; mkdir -p $O
  [ -f $O/bed.npz ] || $PY 02_bed.py --pool-seeds --data $D/demos.hdf5 --out $O/bed.npz --seed 0 --m $m --figures "" > $O/bed.log 2>&1
  echo "$s $m $(date +%T)"
done; done
