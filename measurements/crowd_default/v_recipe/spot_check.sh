#!/bin/bash
# lock.md's spot check: one policy of the committed table retrained and evaluated under requirements.lock with the
# stages' defaults (05 --seed 3 --mask data/mask_bed.npz names it runs/policy_bed_s3.pt; 06 names its evaluation
# results/eval_bed_s3.json), then compared episode by episode with the committed evals/eval_bed_s3.json.
# Usage (repository root, after the default data/mask_bed.npz): bash measurements/crowd_default/v_recipe/spot_check.sh
PY=.venv/bin/python; export MUJOCO_GL=egl MPLBACKEND=Agg
$PY 05_train_policy.py --seed 3 --mask data/mask_bed.npz > /tmp/spot_train.log 2>&1 && ls runs/policy_bed_s3.pt
$PY 06_eval.py --policy runs/policy_bed_s3.pt > /tmp/spot_eval.log 2>&1 && ls results/eval_bed_s3.json
$PY - <<'PY'
import json
a = json.load(open("measurements/crowd_default/v_recipe/evals/eval_bed_s3.json"))
b = json.load(open("results/eval_bed_s3.json"))
same = a["episode_full_task"] == b["episode_full_task"] and a["episode_subtasks"] == b["episode_subtasks"]
print(f"committed {a['full_task_success']:.2f}, under the lock {b['full_task_success']:.2f}; every episode the same: {same}")
PY
