"""Count the demos with no bad subtask (the Oracle), the bad subtasks, the good subtasks of the demos with
errors and the never-attempted ones (label -1, not counted as good): python count_good_demos.py DEMOS.hdf5"""
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
from gib.io import load_demos  # noqa: E402

G = np.array([d["gt_subtask_good"] for d in load_demos(sys.argv[1], obs_keys=[])["demos"]])
free = (G == 1).all(1)
print(sys.argv[1], "all-good demos", int(free.sum()), "bad subtasks", int((G == 0).sum()),
      "good subtasks in demos with errors", int((G[~free] == 1).sum()), "never attempted", int((G == -1).sum()))
