#!/bin/bash
cd /work/main; PY=.venv/bin/python
for s in 101 102 103; do for m in 0.5; do
  D=/work/exp/heldout/expert-rich/s$s; O=/work/exp/m_study/er_s${s}_m$m; mkdir -p $O
  [ -f $O/bed.npz ] || $PY 02_bed.py --pool-seeds --data $D/demos.hdf5 --out $O/bed.npz --seed 0 --m $m --figures "" > $O/bed.log 2>&1
  echo "er $s $m $(date +%T)"
done; done
