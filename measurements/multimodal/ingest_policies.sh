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
$PY - "$ROOT" "$HERE" <<'PY'
import csv, glob, os, re, sys, torch
root, here = sys.argv[1], sys.argv[2]
try:
    kept = {(r["collection"], r["mask"], r["seed"]): r for r in csv.DictReader(open(f"{here}/policies/runs.csv"))}
except FileNotFoundError:
    kept = {}
rows = []
for f in sorted(glob.glob(f"{here}/policies/*_s0/eval_*_s*.json")):
    col, mask, s = re.match(r".*/policies/(.+_s0)/eval_(.+)_s(\d+)\.json$", f).groups()
    ckpt = f"{root}/{col}/runs/policy_{mask}_s{s}.pt"
    if not os.path.exists(ckpt):
        rows.append(kept[(col, mask, s)])
        continue
    m = torch.load(ckpt, weights_only=True)["meta"]
    rows.append(dict(collection=col, mask=mask, seed=s, steps=m["steps"], batch_size=m["batch_size"],
                     flops_per_step=m["flops_per_step"], train_flops=m["train_flops"], train_time_s=round(m["train_time_s"])))
with open(f"{here}/policies/runs.csv", "w", newline="") as fh:
    w = csv.DictWriter(fh, fieldnames=list(rows[0]))
    w.writeheader()
    w.writerows(rows)
PY
$PY $HERE/policies.py "$ROOT" > "$HERE/policies.txt"
cat "$HERE/policies.txt"
