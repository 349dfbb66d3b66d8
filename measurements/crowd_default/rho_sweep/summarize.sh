#!/bin/bash
# #10's rho sweep on policy success, crowd default collection 0, GiB pooled over BED seeds 0-2
# (the crowd's default scoring), 12000 steps, 100 paired episodes per training seed.
# A measurement, not a choice: the crowd's rho is 04's label-free --rho auto --rho-rule otsu (RHO0, read
# from ../detect_otsu/detect_gib.json: 77), chosen on held-out collections (measurements/rho_rule/); the
# tolerance rule, the crowd's rule before, gave RHO1 (../detect_pooled/detect_gib.json: 53). This sweep
# only shows where the two land on collection 0's curve.
#   rho 0      = the All data policy (beta all ones, the same mask as GiB at rho 0):
#                ../evals_s<seed>/eval_all_s<seed>.json
#   rho RHO0   = the pooled GiB policy at --rho auto --rho-rule otsu: ../otsu/evals_s<seed>/eval_gib_s<seed>.json
#   rho RHO1   = the pooled GiB policy at the tolerance rule: ../pooled/evals_s<seed>/eval_gib_s<seed>.json
#   the others = evals/eval_gib_rho<r>_s<seed>.json (04 --method gib --rho r with the same pool, 05, 06;
#                `make rho-sweep SEEDS=0 RHOS="30 60 90 120"` trains them as
#                results/rho/eval_gib_rho<r>_s0.json; crowd/results/rho/ before the default moved)
# SEEDS (default 0): the training seeds used, every one needed at every rho, so that each point of the
# figure and each row of the table has the same seeds.
# Writes table.md (every rho against RHO0, paired by episode, 95% bootstrap over seeds and episodes),
# figure.png (the paper's Fig. 5, GiB's default rho and the number of bad subtasks marked) and
# sweep.txt (06 --rho-sweep's lines, with each rho's precision / recall from detect/).
# Run from the repository root: bash measurements/crowd_default/rho_sweep/summarize.sh
set -euo pipefail
M=measurements/crowd_default
R=$M/rho_sweep
PY=${PY:-.venv/bin/python}
SEEDS=${SEEDS:-0}
RHO0=$($PY -c "import json, sys; print(json.load(open(sys.argv[1]))['rho'])" $M/detect_otsu/detect_gib.json)
RHO1=$($PY -c "import json, sys; print(json.load(open(sys.argv[1]))['rho'])" $M/detect_pooled/detect_gib.json)
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
mkdir -p "$tmp/sweep" "$tmp/table" "$tmp/detect"
need() { [ -f "$1" ] || { echo "$1 not found: train and evaluate that rho and seed first (see this script's header)" >&2; exit 1; }; }
for s in $SEEDS; do
  need $M/evals_s$s/eval_all_s$s.json; cp $M/evals_s$s/eval_all_s$s.json "$tmp/sweep/eval_gib_rho0_s$s.json"
  need $M/otsu/evals_s$s/eval_gib_s$s.json; cp $M/otsu/evals_s$s/eval_gib_s$s.json "$tmp/sweep/eval_gib_rho${RHO0}_s$s.json"
  need $M/pooled/evals_s$s/eval_gib_s$s.json; cp $M/pooled/evals_s$s/eval_gib_s$s.json "$tmp/sweep/eval_gib_rho${RHO1}_s$s.json"
done
for f in $R/evals/eval_gib_rho*_s*.json; do
  b=$(basename "$f" .json); r=${b#eval_gib_rho}; r=${r%_s*}
  for s in $SEEDS; do need $R/evals/eval_gib_rho${r}_s$s.json; done
  s=${b##*_s}; case " $SEEDS " in *" $s "*) cp "$f" "$tmp/sweep/" ;; esac
done
# table: the same evaluations, each tagged with its rho ("GiB masked (rho r)")
for f in "$tmp"/sweep/eval_gib_rho*_s*.json; do
  b=$(basename "$f" .json); r=${b#eval_gib_rho}; r=${r%_s*}
  $PY -c "import json, sys; r = json.load(open(sys.argv[1])); r['mask_method'] = 'gib@rho ' + sys.argv[3]; json.dump(r, open(sys.argv[2], 'w'))" \
      "$f" "$tmp/table/$b.json" "$r"
done
MPLBACKEND=Agg $PY 06_eval.py --summarize "$tmp/table" --reference "gib@rho $RHO0" --figure "$tmp/table.png" > /dev/null
# detection: detect/detect_gib_rho<r>.json (04 --detect-out at each rho); for rho RHO0 ../detect_otsu/
# (also detect_gib.json: the default rho the figure marks), for RHO1 ../detect_pooled/
cp $R/detect/detect_gib_rho*.json "$tmp/detect/"
cp $M/detect_otsu/detect_gib.json "$tmp/detect/detect_gib.json"
cp $M/detect_otsu/detect_gib.json "$tmp/detect/detect_gib_rho${RHO0}.json"
cp $M/detect_pooled/detect_gib.json "$tmp/detect/detect_gib_rho${RHO1}.json"
MPLBACKEND=Agg $PY 06_eval.py --rho-sweep "$tmp/sweep" --detect "$tmp/detect" --out "$tmp/figure.png" > "$tmp/sweep.txt"
cp "$tmp/table/table.md" $R/table.md; cp "$tmp/figure.png" $R/figure.png; grep -v "^wrote" "$tmp/sweep.txt" > $R/sweep.txt
cat $R/sweep.txt
echo "wrote $R/table.md, $R/figure.png, $R/sweep.txt"
