#!/bin/bash
# Rebuild the crowd default's policy tables from the evaluations committed here
# (evals_s<seed>/eval_<mask>_s<seed>.json, 12000 steps, 100 paired episodes each; BED's m = 0.3, the
# Makefile's BED_M for the crowd; m0.5/evals_s<seed>/: GiB and BED at the earlier m = 0.5, rows "(m 0.5)";
# pooled/evals_s<seed>/: GiB pooled over BED seeds 0-2 at the tolerance rule's rho 53, the crowd's mask from
# BED_POOL until RHO_RULE, rows "(pooled, rho 53)"; otsu/evals_s<seed>/: GiB, LOF and DemInf with the same
# pool at --rho-rule otsu's rho 77, the crowd's default since RHO_RULE, rows "(pooled, rho otsu)").
#   table.md        every mask against GiB (pooled, rho otsu), the crowd's default mask; figure figures/success.png
#   table_vs_gt.md  the same masks against the ground-truth subtask mask (Oracle (subtask))
#   table_gib_vs_harm.md  GiB at m = 0.5 against the harm study's masks (is GiB's policy one of them?)
#   harm_table.md   the ground-truth subtask mask, All data and each "+KIND" (one error kind put
#                   back) against the ground-truth mask, with what GiB / LOF / DemInf remove of
#                   each kind; figure figures/harm.png
# Needs .venv; the harm table's detection column reads detect_otsu/ (04 on data/ (crowd/data before the default moved) with the crowd's
# defaults: --bed-pool over BED seeds 0-2, --rho auto --rho-rule otsu, rho 77; LOF, DemInf and the rest at
# that rho), committed here
# Run from the repository root: bash measurements/crowd_default/summarize.sh
set -euo pipefail
M=measurements/crowd_default
PY=${PY:-.venv/bin/python}
HARM_SEEDS="0 1 2"  # the harm study's training seeds (the Makefile's HARM_SEEDS); more seeds of the references stay out of it
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
mkdir -p "$tmp/main" "$tmp/harm" "$tmp/gib_harm"
for f in $M/evals_s*/eval_*_s*.json; do
  case "$(basename "$f")" in
    eval_oracle_subtask+*) cp "$f" "$tmp/harm/"; cp "$f" "$tmp/gib_harm/" ;;
    eval_gib_s*) cp "$f" "$tmp/main/"; cp "$f" "$tmp/gib_harm/" ;;
    eval_oracle_subtask_s*|eval_all_s*)  # the harm study's references: its seeds only (the Makefile's HARM_SEEDS)
      b=$(basename "$f" .json); case " $HARM_SEEDS " in *" ${b##*_s} "*) cp "$f" "$tmp/harm/" ;; esac
      cp "$f" "$tmp/main/" ;;
    *) cp "$f" "$tmp/main/" ;;
  esac
done
# m0.5/: GiB and BED with BED's m = 0.5, the crowd's m before BED_M = 0.3; their own rows ("METHOD@m 0.5").
# pooled/: GiB with --bed-pool over BED seeds 0, 1, 2 at the tolerance rule's rho ("gib@pooled, rho 53");
# otsu/: the same pool at --rho-rule otsu, the crowd's default ("gib@pooled, rho otsu", and LOF, DemInf at
# that rho); the rows "GiB" without a suffix are GiB on BED seed 0 alone, the crowd's mask before pooling.
for sub in "m0.5:m 0.5:m0.5" "pooled:pooled, rho 53:pooled" "otsu:pooled, rho otsu:otsu"; do
  IFS=: read -r dir tag stem <<< "$sub"
  for f in $M/$dir/evals_s*/eval_*_s*.json; do
    [ -e "$f" ] || continue
    b=$(basename "$f" .json); meth=${b#eval_}; meth=${meth%_s*}; seed=${b##*_s}
    for dest in main gib_harm; do
      [ "$dest" = gib_harm ] && { [ "$meth" != gib ] || [ "$dir" != m0.5 ]; } && continue
      $PY -c "import json, sys; r = json.load(open(sys.argv[1])); r['mask_method'] += '@' + sys.argv[3]; json.dump(r, open(sys.argv[2], 'w'))" \
          "$f" "$tmp/$dest/eval_${meth}_${stem}_s${seed}.json" "$tag"
    done
  done
done
MPLBACKEND=Agg $PY 06_eval.py --summarize "$tmp/main" --reference "gib@pooled, rho otsu" --figure figures/success.png
cp "$tmp/main/table.md" $M/table.md
MPLBACKEND=Agg $PY 06_eval.py --summarize "$tmp/main" --reference oracle_subtask --figure "$tmp/vs_gt.png"
cp "$tmp/main/table.md" $M/table_vs_gt.md
MPLBACKEND=Agg $PY 06_eval.py --summarize "$tmp/harm" --reference oracle_subtask --detect $M/detect_otsu \
    --figure figures/harm.png
cp "$tmp/harm/table.md" $M/harm_table.md
MPLBACKEND=Agg $PY 06_eval.py --summarize "$tmp/gib_harm" --reference "gib@m 0.5" --figure "$tmp/gib_harm.png"
cp "$tmp/gib_harm/table.md" $M/table_gib_vs_harm.md
echo "wrote $M/table.md, $M/table_vs_gt.md, $M/table_gib_vs_harm.md, $M/harm_table.md, figures/success.png, figures/harm.png"
