#!/usr/bin/env bash
# Copy a lane's evaluations here, list each policy's steps, batch, FLOPs and training time (from its
# checkpoint's meta) in runs.csv, and redraw table.md and pareto.png (issue #37).
# The policies were trained on held-out crowd collection 101 (the learning curve's data, 01_collect.py
# --config crowd --seed 101 and the default 02-04) with `05_train_policy.py --threads 1 <recipe flags>`,
# two trainings at once on the 2-core machine, and evaluated with `06_eval.py --episodes 100`.
# Usage (repository root): bash measurements/policy_recipe/ingest.sh /work/exp_rc/rc
set -euo pipefail
LANE=${1:-/work/exp_rc/rc}
HERE=measurements/policy_recipe
for f in "$LANE"/results/eval_*_s*.json; do
  python3 -c "import json,sys; d=json.load(open(sys.argv[1])); sys.exit(0 if 'episode_full_task' in d else 1)" "$f" \
    && cp "$f" "$HERE/"
done
.venv/bin/python measurements/runs_csv.py "$HERE/runs.csv" recipe,mask,seed "$LANE/runs/{recipe}_{mask}_s{seed}.pt" \
    "$HERE/eval_*_s*.json" '.*/eval_(?P<recipe>.+?)_(?P<mask>all|oracle_subtask)_s(?P<seed>\d+)\.json$'
.venv/bin/python $HERE/recipe.py
