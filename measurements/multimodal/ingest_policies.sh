#!/usr/bin/env bash
# Copy policies.sh's evaluations from ROOT into policies/<config>_s0/, list each policy's steps, FLOPs and training
# time (its checkpoint's meta; a policy whose checkpoint ROOT lacks keeps its committed row) in policies/runs.csv,
# then write policies.txt (policies.py, on ROOT). Usage (repository root): bash measurements/multimodal/ingest_policies.sh mm
# To go on with a run spread over sessions: rebuild ROOT (`make multimodal`, deterministic: its detection matches the
# committed one), copy policies/<config>_s0/eval_*.json back into ROOT/<config>_s0/results/, and policies.sh skips them.
set -euo pipefail
ROOT=${1:-mm}
HERE=measurements/multimodal
PY=${PY:-.venv/bin/python}
for cfg in multimodal multimodal-unbalanced; do
  mkdir -p "$HERE/policies/${cfg}_s0"
  cp "$ROOT/${cfg}_s0"/results/eval_*_s*.json "$HERE/policies/${cfg}_s0/" 2>/dev/null || true
done
$PY measurements/runs_csv.py "$HERE/policies/runs.csv" collection,mask,seed "$ROOT/{collection}/runs/policy_{mask}_s{seed}.pt" \
    "$HERE/policies/*_s0/eval_*_s*.json" '.*/policies/(?P<collection>.+_s0)/eval_(?P<mask>.+)_s(?P<seed>\d+)\.json$'
$PY $HERE/policies.py "$ROOT" > "$HERE/policies.txt"
cat "$HERE/policies.txt"
