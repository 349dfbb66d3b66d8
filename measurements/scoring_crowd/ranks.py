"""Where the partial closes rank among all present subtasks (mean and p90 aggregates, raw and
normalised per subtask; variants.py's fits). Usage, from the repository root:
    .venv/bin/python measurements/scoring_crowd/ranks.py DIR ...   (ranks count from 1; labels measure only)"""
import importlib.util
import sys

import numpy as np

spec = importlib.util.spec_from_file_location("variants", "measurements/scoring_crowd/variants.py")
V = importlib.util.module_from_spec(spec); spec.loader.exec_module(V)

for D in sys.argv[1:]:
    x, din, dout = V.step_distances(D)
    for an in ["mean", "p90"]:
        S, O, med, mad = V.aggregate(x, din, dout, V.AGG[an])
        for nm, s in [("raw", S), ("norm", (S - med) / mad)]:
            s = np.where(x.present, s, -np.inf)
            order = np.dstack(np.unravel_index(np.argsort(-s, axis=None), s.shape))[0]
            r = [n for n, (i, j) in enumerate(order, 1) if x.gt_errors[i][j] == "partial_close"]
            nb = int(((x.gt_good == 0) & x.present).sum())
            print(D.rstrip("/").split("/")[-1], an, nm, "n_bad", nb, "partial-close ranks", r)
