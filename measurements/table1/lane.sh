#!/usr/bin/env bash
# One lane of Square policies (issue #48): for each METHOD:SEED given, 05 trains on DIR/data/mask_<METHOD>.npz (the
# project's venv, one thread) and 06 rolls it out for EPISODES paired episodes in robosuite (.rs-venv). A policy or
# evaluation already there is kept (a rerun resumes). Usage: bash measurements/table1/lane.sh DIR METHOD:SEED ...
set -euo pipefail
DIR=$1; shift
EPISODES=${EPISODES:-100}
export MUJOCO_GL=${MUJOCO_GL:-egl} MPLBACKEND=Agg
mkdir -p "$DIR/logs"
for job in "$@"; do
  m=${job%%:*}; s=${job##*:}
  pol=$DIR/runs/policy_${m}_s${s}.pt; ev=$DIR/results/eval_${m}_s${s}.json
  [ -f "$pol" ] || .venv/bin/python 05_train_policy.py --data "$DIR/data/demos.hdf5" --mask "$DIR/data/mask_${m}.npz" \
      --seed "$s" --threads 1 --out "$pol" > "$DIR/logs/train_${m}_s${s}.log" 2>&1
  [ -f "$ev" ] || .rs-venv/bin/python 06_eval.py --policy "$pol" --episodes "$EPISODES" --threads 1 --out "$ev" \
      > "$DIR/logs/eval_${m}_s${s}.log" 2>&1
  tail -1 "$DIR/logs/eval_${m}_s${s}.log"
done
