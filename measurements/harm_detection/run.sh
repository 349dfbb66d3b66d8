#!/bin/bash
# Issue #13's "before and after": GiB's recall of each error kind, and GiB's and LOF's subtask AUROC,
#   before:  the paper's scoring (Eq. 4-6 exactly) at the crowd's earlier BED m = 0.5, one BED run;
#   robust:  --scoring robust at m = 0.3, one BED run (seed 0);
#   pooled:  robust, m = 0.3, --bed-pool over BED seeds 0, 1, 2 (the crowd's defaults until RHO_RULE);
#   otsu:    pooled, with --rho-rule otsu (the crowd's defaults now);
# each at its label-free rho (--rho auto), LOF at GiB's rho, on the default crowd collection 0 and
# the held-out crowd collections 101-103. Labels measure only. Usage (repository root, after
# make data/segments.npz; WORKDIR holds crowd_s<seed>/{demos.hdf5,segments.npz} for
# 101-103, as measurements/crowd_m_robust/run.sh writes them; BED runs that are missing are trained):
#   bash measurements/harm_detection/run.sh [WORKDIR=/tmp/crowd_m]      (~30 min on 2 idle cores)
# A stage whose folder already holds detect_lof.json is not scored again: delete the harmdet_* folders
# to redo them after a change to 04.
set -e
W=${1:-/tmp/crowd_m}; PY=.venv/bin/python; OUT=measurements/harm_detection; export MUJOCO_GL=egl MPLBACKEND=Agg
mkdir -p $W/crowd_s0
ln -sf $(realpath data/demos.hdf5) $W/crowd_s0/demos.hdf5
ln -sf $(realpath data/segments.npz) $W/crowd_s0/segments.npz
bed() {  # bed D M SEED: the BED run's folder, trained if missing
  local O=$1/m$2$([ $3 = 0 ] || echo _bed$3); mkdir -p $O
  [ -f $O/bed.npz ] || $PY 02_bed.py --pool-seeds --data $1/demos.hdf5 --out $O/bed.npz --seed $3 --m $2 --figures "" > $O/bed.log
  echo $O
}
for s in 0 101 102 103; do D=$W/crowd_s$s
  for cfg in "paper 0.5 one" "robust 0.3 one" "robust 0.3 pooled" "robust 0.3 otsu"; do set -- $cfg; sc=$1; m=$2; how=$3
    B=$(bed $D $m 0); O=$B/harmdet_${sc}_$how; mkdir -p $O
    pool=$([ $how != one ] && echo "--bed-pool $(bed $D $m 1)/bed.npz $(bed $D $m 2)/bed.npz" || true)
    rule=$([ $how = otsu ] && echo "--rho-rule otsu" || true)
    [ -f $O/detect_lof.json ] && continue   # done on an earlier run
    $PY 04_score.py --bed-pool none --rho-rule tolerance --method gib --scoring $sc --rho auto $rule --data $D/demos.hdf5 --bed $B/bed.npz $pool \
        --segments $D/segments.npz --figures "" --out $O/mask_gib.npz > $O/score_gib.log
    rho=$($PY -c "import numpy as np; print(int(np.load('$O/mask_gib.npz')['rho']))")
    $PY 04_score.py --bed-pool none --scoring paper --method lof --rho $rho --data $D/demos.hdf5 --bed $B/bed.npz \
        --segments $D/segments.npz --figures "" --out $O/mask_lof.npz > $O/score_lof.log
  done
done
$PY $OUT/table.py $W > $OUT/table.md
cat $OUT/table.md
