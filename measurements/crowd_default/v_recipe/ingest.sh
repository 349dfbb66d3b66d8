#!/usr/bin/env bash
# Copy a `make reproduce` folder's evaluations (05's default recipe since #37) into evals/, its detection into
# detect/, list each policy's steps, FLOPs and training time (its checkpoint's meta) in runs.csv, then rebuild
# table.md (every mask against GiB), table_vs_gt.md (against the ground-truth mask), success.png and recipes.md.
# The run: a clone at 9710b71 or later, `make -j2` (two one-thread trainings at once on the 2-core machine) of
# results/eval_<mask>_s<seed>.json, seed-major (every mask of seed 0 first).
# A policy whose checkpoint RUN lacks keeps its row of the committed runs.csv (a run spread over sessions).
# Usage (repository root): bash measurements/crowd_default/v_recipe/ingest.sh /work/table_v
set -euo pipefail
RUN=${1:-/work/table_v}
HERE=measurements/crowd_default/v_recipe
PY=${PY:-.venv/bin/python}
mkdir -p "$HERE/evals" "$HERE/detect"
cp "$RUN"/results/eval_*_s*.json "$HERE/evals/"
cp "$RUN"/data/detect_*.json "$HERE/detect/"
$PY 04_score.py --summarize "$HERE/detect/" > /dev/null
$PY measurements/runs_csv.py "$HERE/runs.csv" mask,seed "$RUN/runs/policy_{mask}_s{seed}.pt" \
    "$HERE/evals/eval_*_s*.json" '.*/eval_(?P<mask>.+)_s(?P<seed>\d+)\.json$'
MPLBACKEND=Agg $PY 06_eval.py --summarize "$HERE/evals" --reference gib --figure "$HERE/success.png" > /dev/null
mv "$HERE/evals/table.md" "$HERE/table.md"
MPLBACKEND=Agg $PY 06_eval.py --summarize "$HERE/evals" --reference oracle_subtask --figure "$HERE/.vs_gt.png" > /dev/null
mv "$HERE/evals/table.md" "$HERE/table_vs_gt.md"; rm -f "$HERE/.vs_gt.png"
$PY $HERE/compare.py > "$HERE/recipes.md"
echo "wrote $HERE/{evals,detect,runs.csv,table.md,table_vs_gt.md,success.png,recipes.md}"
