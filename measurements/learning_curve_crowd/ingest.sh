#!/usr/bin/env bash
# Copy the crowd learning curve's evaluations here and redraw the curve (issue #37).
# The policies were trained as `make learning-curve LC_CONFIG=crowd` would (held-out crowd collection
# 101, 05's default recipe at --steps 3000 / 6000 / 24000, one torch thread, two trainings at once),
# into a scratch clone's lc_crowd/ (LANE_DIR); the 12000-step points are the headroom study's
# policies of the same collection and masks (copied once, see README.md).
# Usage (repository root): bash measurements/learning_curve_crowd/ingest.sh /work/exp_lc/lc_crowd
set -euo pipefail
LANE_DIR=${1:-/work/exp_lc/lc_crowd}
HERE=measurements/learning_curve_crowd
for f in "$LANE_DIR"/results/eval_unet_*_n*_s*.json; do cp "$f" "$HERE/"; done
.venv/bin/python 06_eval.py --learning-curve "$HERE/" --out docs/figures/learning_curve_crowd.png | tee "$HERE/learning_curve.txt"
.venv/bin/python "$HERE/paired.py" | tee "$HERE/paired.txt"
