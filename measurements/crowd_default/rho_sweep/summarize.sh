#!/bin/bash
# #10's rho sweep on policy success, crowd default collection 0, GiB pooled over BED seeds 0-2
# (the crowd's default scoring), 12000 steps, 100 paired episodes per training seed.
# A measurement, not a choice: the crowd's rho is 04's label-free rule (rho 53 here), chosen on held-out
# collections; this sweep only shows where that rule lands on collection 0's curve.
#   rho 0   = the All data policy (beta all ones): ../evals_s<seed>/eval_all_s<seed>.json
#   rho 53  = the pooled GiB policy at --rho auto: ../pooled/evals_s<seed>/eval_gib_s<seed>.json
#   others  = evals/eval_gib_rho<r>_s<seed>.json (04 --method gib --rho r, same pool; 05; 06)
# Writes figure.png (the paper's Fig. 5 with GiB's default rho and the number of bad subtasks marked),
# sweep.txt (06 --rho-sweep's lines, with each rho's detection precision / recall from detect/) and
# table.md (every rho against rho 53, paired by episode, 95% bootstrap over seeds and episodes).
# Run from the repository root: bash measurements/crowd_default/rho_sweep/summarize.sh
set -euo pipefail
M=measurements/crowd_default
R=$M/rho_sweep
PY=${PY:-.venv/bin/python}
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
mkdir -p "$tmp/sweep" "$tmp/table" "$tmp/detect"
# detection: detect/detect_gib_rho<r>.json (04 --detect-out at each rho) and, for the default rho 53,
# ../detect_pooled/detect_gib.json
cp $R/detect/detect_gib_rho*.json "$tmp/detect/"
cp $M/detect_pooled/detect_gib.json "$tmp/detect/detect_gib.json"; cp $M/detect_pooled/detect_gib.json "$tmp/detect/detect_gib_rho53.json"
# SEEDS: the training seeds of the sweep (those every rho has), so each point of the figure has the
# same seeds; table.md pairs each rho with rho 53 over every seed they share
SEEDS=${SEEDS:-0}
for s in $SEEDS; do
  cp $M/evals_s$s/eval_all_s$s.json "$tmp/sweep/eval_gib_rho0_s$s.json"
  cp $M/pooled/evals_s$s/eval_gib_s$s.json "$tmp/sweep/eval_gib_rho53_s$s.json"
  cp $R/evals/eval_gib_rho*_s$s.json "$tmp/sweep/"
done
for f in $M/evals_s*/eval_all_s*.json; do s=${f##*_s}; cp "$f" "$tmp/table/eval_gib_rho0_s$s"; done
for f in $M/pooled/evals_s*/eval_gib_s*.json; do s=${f##*_s}; cp "$f" "$tmp/table/eval_gib_rho53_s$s"; done
cp $R/evals/eval_gib_rho*_s*.json "$tmp/table/"
for f in "$tmp"/table/eval_gib_rho*_s*.json; do
  b=$(basename "$f" .json); r=${b#eval_gib_rho}; r=${r%_s*}
  $PY -c "import json, sys; r = json.load(open(sys.argv[1])); r['mask_method'] = 'gib@rho ' + sys.argv[2]; json.dump(r, open(sys.argv[1], 'w'))" "$f" "$r"
done
MPLBACKEND=Agg $PY 06_eval.py --rho-sweep "$tmp/sweep" --detect "$tmp/detect" --out $R/figure.png | tee $R/sweep.txt
MPLBACKEND=Agg $PY 06_eval.py --summarize "$tmp/table" --reference "gib@rho 53" --figure "$tmp/table.png" > /dev/null
cp "$tmp/table/table.md" $R/table.md
echo "wrote $R/figure.png, $R/sweep.txt, $R/table.md"
