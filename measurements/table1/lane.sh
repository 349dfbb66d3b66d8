#!/usr/bin/env bash
# One lane of Square policies (issue #48): for each METHOD:SEED[:STEPS] given, 05 trains on DIR/data/mask_<METHOD>.npz
# (the project's venv, one thread; STEPS: 05 --steps, for the learning curve) and 06 rolls it out for EPISODES paired
# episodes in robosuite (.rs-venv). A policy or evaluation already there is kept (a rerun resumes).
# Usage: bash measurements/table1/lane.sh DIR METHOD:SEED[:STEPS] ...
#   results: DIR/results/eval_<METHOD>_s<SEED>.json; with STEPS DIR/lc/eval_<METHOD>_n<STEPS>_s<SEED>.json
#   DATA (DIR/data by default): the folder with demos.hdf5 and the masks (make foreign's data_rs/ for PickPlaceCan)
set -euo pipefail
DIR=$1; shift
DATA=${DATA:-$DIR/data}
EPISODES=${EPISODES:-100}
export MUJOCO_GL=${MUJOCO_GL:-egl} MPLBACKEND=Agg
mkdir -p "$DIR/logs" "$DIR/lc" "$DIR/runs" "$DIR/results"
for job in "$@"; do
  IFS=: read -r m s n <<< "$job"
  if [ -n "$n" ]; then
    tag=${m}_n${n}_s${s}; pol=$DIR/runs/policy_${m}_steps${n}_s${s}.pt; ev=$DIR/lc/eval_${m}_n${n}_s${s}.json
  else
    tag=${m}_s${s}; pol=$DIR/runs/policy_${m}_s${s}.pt; ev=$DIR/results/eval_${m}_s${s}.json
  fi
  [ -f "$pol" ] || .venv/bin/python 05_train_policy.py --data "$DATA/demos.hdf5" --mask "$DATA/mask_${m}.npz" \
      --seed "$s" --threads 1 ${n:+--steps "$n"} --out "$pol" > "$DIR/logs/train_${tag}.log" 2>&1
  [ -f "$ev" ] || .rs-venv/bin/python 06_eval.py --policy "$pol" --episodes "$EPISODES" --threads 1 --out "$ev" \
      > "$DIR/logs/eval_${tag}.log" 2>&1
  tail -n 1 "$DIR/logs/eval_${tag}.log" 2>/dev/null || true
done
