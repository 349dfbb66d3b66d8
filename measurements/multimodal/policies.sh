#!/usr/bin/env bash
# The multimodal policies (issue #32, deliverable 3): All data, BED, GiB and the ground-truth subtask mask, training
# seeds 0-2, on the balanced and the 3:1 collection of seed 0, 100 paired episodes each; then policies.py.
# Usage (repository root, after `make multimodal`, whose masks it reuses):
#   bash measurements/multimodal/policies.sh [ROOT] [LANE]      ROOT: make multimodal's folder (mm/);
#   LANE (0 or 1 of JOBS=2): this process trains every other policy of the list, so two lanes run side by side:
#   bash measurements/multimodal/policies.sh mm 0 & bash measurements/multimodal/policies.sh mm 1 &
# Extra 05 flags (a recipe other than 05's default): TRAIN_FLAGS="--batch-size 64".
# 24 policies of 11 TFLOP each at 05's default (16-21 min each with its evaluation, beside another: 3.2-4.2 h on 2 cores).
set -euo pipefail
ROOT=${1:-mm}; LANE=${2:-0}; JOBS=${JOBS:-2}
P=.venv/bin/python
export MUJOCO_GL=${MUJOCO_GL:-egl} MPLBACKEND=Agg
for cfg in multimodal multimodal-unbalanced; do
  d=$ROOT/${cfg}_s0
  for m in all oracle_subtask; do   # the floor and the ceiling: lane 0 makes them, the other lanes wait for them
    if [ "$LANE" -eq 0 ]; then
      [ -f "$d/mask_$m.npz" ] || $P 04_score.py --data "$d/demos.hdf5" --bed "$d/bed.npz" --segments "$d/segments.npz" \
          --method $m --out "$d/mask_$m.npz" --figures '' > "$d/04_$m.log"
    else
      for _ in $(seq 600); do [ -f "$d/mask_$m.npz" ] && break; sleep 1; done
    fi
  done
  mkdir -p "$d/runs" "$d/results"
done
# seeds outermost, so that a run stopped part-way has whole seeds of both compositions
i=0
for s in 0 1 2; do for cfg in multimodal multimodal-unbalanced; do for m in all bed gib oracle_subtask; do
  d=$ROOT/${cfg}_s0
  i=$((i + 1)); [ $(( (i - 1) % JOBS )) -eq "$LANE" ] || continue
  out=$d/results/eval_${m}_s$s.json; [ -f "$out" ] && continue
  $P 05_train_policy.py --data "$d/demos.hdf5" --mask "$d/mask_$m.npz" --seed $s --threads 1 ${TRAIN_FLAGS:-} \
      --out "$d/runs/policy_${m}_s$s.pt" > "$d/runs/train_${m}_s$s.log" 2>&1
  $P 06_eval.py --policy "$d/runs/policy_${m}_s$s.pt" --episodes 100 --threads 1 --out "$out" > "$d/results/eval_${m}_s$s.log" 2>&1
done; done; done
echo "lane $LANE done; when both are: $P measurements/multimodal/policies.py $ROOT > measurements/multimodal/policies.txt"
