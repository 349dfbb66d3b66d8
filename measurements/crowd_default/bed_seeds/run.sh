#!/bin/bash
# Detection on the default crowd collection across BED seeds (02 --seed 0 1 2 at the crowd's m = 0.3):
# GiB (--scoring robust, label-free rho), LOF and DemInf at that rho (04 --rho auto), BED and the Oracle;
# then their mean +- std over the seeds and the per-seed values in table.md.
# Labels measure only. Usage (repository root, after make data/detection.md):
#   bash measurements/crowd_default/bed_seeds/run.sh [WORKDIR=/tmp/bed_seeds]   (about 7 min for the three seeds, beside two trainings)
set -e
W=${1:-/tmp/bed_seeds}; PY=.venv/bin/python; OUT=measurements/crowd_default/bed_seeds
D=data; export MPLBACKEND=Agg  # the crowd, make's default (crowd/data before the default moved)
for s in 0 1 2; do O=$W/s$s; mkdir -p $O
  [ -f $O/bed.npz ] || $PY 02_bed.py --pool-seeds --data $D/demos.hdf5 --out $O/bed.npz --seed $s --m 0.3 --figures "" > $O/bed.log
  for m in gib lof deminf bed oracle; do
    $PY 04_score.py --bed-pool none --rho-rule tolerance --method $m --rho auto --scoring robust --data $D/demos.hdf5 --bed $O/bed.npz \
        --segments $D/segments.npz --figures "" --out $O/mask_$m.npz > $O/score_$m.log
  done
done
$PY - "$W" > $OUT/table.md <<'PYEOF'
import json, sys
import numpy as np
W = sys.argv[1]
meths = ["oracle", "bed", "deminf", "lof", "gib"]
print("Detection on the default crowd collection 0 over BED seeds 0, 1, 2 (02 --m 0.3; 04 --scoring robust, "
      "--rho auto; LOF and DemInf at GiB's rho): mean ± std over the three seeds, then the per-seed values. "
      "Made by measurements/crowd_default/bed_seeds/run.sh.\n")
print("| method | rho | subtask AUROC | precision at rho | recall at rho | partial closes removed | hesitations removed | per seed: AUROC / recall |")
print("|---|---|---|---|---|---|---|---|")
for m in meths:
    d = [json.load(open(f"{W}/s{s}/detect_{m}.json")) for s in range(3)]
    def ms(key, fmt="{:.3f}"):
        v = np.array([x[key] if x.get(key) is not None else np.nan for x in d], float)
        return "–" if np.isnan(v).all() else f"{fmt.format(np.nanmean(v))} ± {fmt.format(np.nanstd(v, ddof=1))}"
    kinds = lambda k: " / ".join(f"{x['recall_per_error_kind'][k]['removed']}" for x in d) + f" of {d[0]['recall_per_error_kind'][k]['total']}"
    rho = " / ".join(str(x["rho"]) for x in d) if m in ("gib", "lof", "deminf") else "–"   # the others ignore rho
    per = " ; ".join(f"{x['auroc']:.3f} / {x['recall_at_rho']:.2f}" for x in d)
    print(f"| {m} | {rho} | {ms('auroc')} | {ms('precision_at_rho', '{:.2f}')} | {ms('recall_at_rho', '{:.2f}')} | {kinds('partial_close')} | {kinds('hesitation')} | {per} |")
PYEOF
cat $OUT/table.md
