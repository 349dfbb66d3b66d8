#!/bin/bash
# BED's m at the crowd default (0 expert + 60 lay, rate 0.5, --give-up 1; --close-rule reclose) on held-out
# crowd collections 101-103: 02 with each m (seed 0), then GiB (the paper's mean) and LOF at the label-free
# rho. Reads the collections that measurements/close_rule/run.sh writes (its m = 0.5 beds are reused).
# Usage (repository root): bash measurements/crowd_m/run.sh [WORKDIR=/tmp/close_rule]   (labels measure only)
set -e
W=${1:-/tmp/close_rule}; PY=.venv/bin/python; OUT=measurements/crowd_m/detection.txt
export MUJOCO_GL=egl MPLBACKEND=Agg
: > $OUT
for s in 101 102 103; do D=$W/crowd_s$s; for m in 0.2 0.3 0.4 0.5 0.6; do
  O=$D/m$m; mkdir -p $O
  if [ $m = 0.5 ]; then cp $D/bed.npz $O/bed.npz; else
    [ -f $O/bed.npz ] || $PY 02_bed.py --data $D/demos.hdf5 --out $O/bed.npz --seed 0 --m $m --figures "" > $O/bed.log; fi
  for meth in gib lof; do
    $PY 04_score.py --method $meth --rho auto --data $D/demos.hdf5 --bed $O/bed.npz --segments $D/reclose/segments.npz \
        --figures "" --out $O/mask_$meth.npz > $O/score_$meth.log
  done
  $PY - "$s" "$m" "$O" >> $OUT <<'PYEOF'
import json, sys, numpy as np, h5py
s, m, O = sys.argv[1:]
wb = np.load(f"{O}/bed.npz")["w_binary"]; names = [str(n) for n in np.load(f"{O}/bed.npz")["demo_names"]]
with h5py.File(f"{O}/../demos.hdf5") as f:
    badd = np.array([(np.asarray(f["data"][n].attrs["gt_subtask_good"]) == 0).any() for n in names])
line = f"s{s} m={m} kept {int(wb.sum()):2d} (with errors {int((badd & (wb == 1)).sum()):2d}, error-free rejected {int((~badd & (wb == 0)).sum())})"
for meth in ("gib", "lof"):
    d = json.load(open(f"{O}/detect_{meth}.json"))
    k = d["recall_per_error_kind"]
    line += (f" | {meth} rho {d['rho']}/{d['n_bad']} AUROC {d['auroc']:.3f} P {d['precision_at_rho']:.2f} R {d['recall_at_rho']:.2f} "
             + " ".join(f"{e[:6]}={v['removed']}/{v['total']}" for e, v in k.items()))
print(line, flush=True)
PYEOF
done; done
cat $OUT
