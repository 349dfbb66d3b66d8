"""The scripted Square expert from 06's evaluation starts (issue #48): can the task be done there within the
policies' step limit? Runs in .rs-venv. Usage: .rs-venv/bin/python measurements/table1/expert_on_eval_starts.py
[EPISODES] [STEP_LIMIT]; prints the expert's success within the limit and its episode lengths. The user draws
from user_rng(seed), as the collection does since commit d55dce2 (d12_v1's log: default_rng(seed), the start's bits).
"""
import sys
import time

import numpy as np

sys.path.insert(0, ".")
from gib.robosuite_tasks import RobosuiteEnv, SquareUser, expert_square_style, square_env_args, user_rng  # noqa: E402

n, limit = (int(sys.argv[1]) if len(sys.argv) > 1 else 100), (int(sys.argv[2]) if len(sys.argv) > 2 else 434)
env = RobosuiteEnv(square_env_args())
t0, ok, lengths = time.time(), [], []
for e in range(n):
    seed = 10_000 + e                                        # 06's env seed of episode e (gib: EVAL_SEED_BASE)
    rng = user_rng(seed)
    rows, success = SquareUser(env, rng, expert_square_style(rng)).run(seed)
    first = int(np.argmax(rows["dones"])) + 1 if any(rows["dones"]) else None   # the step the task was done
    ok.append(first is not None and first <= limit)
    lengths.append(first or len(rows["actions"]))
print(f"expert from 06's first {n} evaluation starts: success within {limit} steps {np.mean(ok):.2f} "
      f"({sum(ok)}/{n}); steps to success {np.median(lengths):.0f} median, {np.max(lengths)} max; {time.time() - t0:.0f} s")
