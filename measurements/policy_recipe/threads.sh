#!/bin/bash
# 05's --threads default (issue #49): 1 against 2 torch threads per training, alone on the idle machine and
# with a second training beside it. 200 steps of 05's default recipe on data/mask_gib.npz; 05 prints the
# training loop's wall time (the startup excluded). Usage (repository root): bash measurements/policy_recipe/threads.sh
PY=.venv/bin/python; S=200
run() { $PY 05_train_policy.py --steps $S --threads $1 --out /tmp/threads_$2.pt 2>/dev/null | grep -o "$S steps in [0-9]* s.*GFLOP per step"; }
echo "nproc $(nproc); $(grep -m1 'model name' /proc/cpuinfo)"
echo "alone, 1 thread:  $(run 1 a)"
echo "alone, 2 threads: $(run 2 a)"
run 1 b > /tmp/threads_b.txt & run 1 c > /tmp/threads_c.txt; wait
echo "beside another, 1 thread each:  $(cat /tmp/threads_b.txt) | $(cat /tmp/threads_c.txt)"
run 2 b > /tmp/threads_b.txt & run 2 c > /tmp/threads_c.txt; wait
echo "beside another, 2 threads each: $(cat /tmp/threads_b.txt) | $(cat /tmp/threads_c.txt)"
