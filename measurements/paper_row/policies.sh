#!/bin/bash
# The paper's scoring's policy row (issue #49): data/mask_gib_paper.npz (04 --paper on collection 0, built under
# requirements.lock), five training seeds of 05's default recipe, 100 paired episodes each, in two lanes of one
# torch thread each (as make reproduce trains). Reuses what is done.
# Usage (repository root, after make data/mask_gib.npz and python 04_score.py --paper):
#   nohup bash measurements/paper_row/policies.sh > /tmp/paper_policies.log 2>&1 &
PY=.venv/bin/python; export MUJOCO_GL=egl MPLBACKEND=Agg; E=measurements/paper_row/evals; mkdir -p $E runs
one() {
  [ -f runs/policy_gib_paper_s$1.pt ] || $PY 05_train_policy.py --mask data/mask_gib_paper.npz --seed $1 --threads 1 \
      --out runs/policy_gib_paper_s$1.pt > runs/policy_gib_paper_s$1.log 2>&1
  [ -f $E/eval_gib_paper_s$1.json ] || $PY 06_eval.py --policy runs/policy_gib_paper_s$1.pt --episodes 100 --threads 1 \
      --out $E/eval_gib_paper_s$1.json > $E/eval_gib_paper_s$1.log 2>&1
  echo "seed $1 done $(date +%T)"
}
(one 0; one 2; one 4) & (one 1; one 3) & wait
