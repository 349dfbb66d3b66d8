"""Tabulate measurements/scoring_robust/run.sh's detect_<method>.json: the paper's scoring against
--scoring robust per collection folder. Usage: .venv/bin/python measurements/scoring_robust/table.py DIR..."""
import json, sys
from pathlib import Path

import numpy as np

sys.path.insert(0, ".")
from gib.io import load_demos  # noqa: E402

KINDS = ["dropped", "hesitation", "missed_grasp", "partial_close", "placed_outside", "pushed_object"]


def label(D):
    """Folder name -> collection: c101 -> crowd 101, er0 -> expert-rich 0 (other names as they are)."""
    n = Path(D).name
    for short, long in (("expert-rich_s", "expert-rich "), ("crowd_s", "crowd "), ("er", "expert-rich "), ("c", "crowd ")):
        if n.startswith(short) and n[len(short):].isdigit():
            return long + n[len(short):]
    return n


def load(D, sc, m):
    return json.loads((Path(D) / f"scoring_{sc}" / f"detect_{m}.json").read_text())


def recall_at(D, sc, rho):
    """GiB's recall, and its partial closes removed / present, when its scores (scoring sc) remove the rho
    highest-scoring present subtasks."""
    s = np.load(Path(D) / f"scoring_{sc}" / "mask_gib.npz")["scores"].astype(float)
    demos = load_demos(f"{D}/demos.hdf5")["demos"]
    gt = np.stack([np.asarray(d["gt_subtask_good"]) for d in demos])
    pc = np.array([[e == "partial_close" for e in d["gt_errors"]] for d in demos]).reshape(-1)
    present = np.isfinite(s)
    flat = np.flatnonzero(present.reshape(-1))
    removed = np.zeros(s.size, bool)
    removed[flat[np.argsort(-s.reshape(-1)[flat], kind="stable")[:rho]]] = True
    bad = (gt.reshape(-1) == 0) & present.reshape(-1)
    return (removed & bad).sum() / bad.sum(), f"{(removed & bad & pc).sum()}/{(bad & pc).sum()}"


rows1 = ["| collection | GiB scoring | ρ auto / #bad | GiB AUROC | LOF AUROC | GiB precision at ρ | GiB recall at ρ | "
         "GiB recall (partial closes) at the other scoring's ρ | LOF recall at ρ | DemInf recall at ρ |",
         "|---|---|---|---|---|---|---|---|---|---|"]
rows2 = ["| collection | method at ρ | " + " | ".join(KINDS) + " |", "|---|---|" + "---|" * len(KINDS)]
for D in sys.argv[1:]:
    n = label(D)
    for sc in ("paper", "robust"):
        g, l, dm = (load(D, sc, m) for m in ("gib", "lof", "deminf"))
        f = lambda v: "–" if v is None else f"{v:.3f}"  # noqa: E731
        other = "robust" if sc == "paper" else "paper"
        rho_other = load(D, other, "gib")["rho"]
        at = recall_at(D, sc, rho_other)
        rows1.append(f"| {n} | {sc} | {g['rho']}/{g['n_bad']} | {f(g['auroc'])} | {f(l['auroc'])} | "
                     f"{f(g['precision_at_rho'])} | {f(g['recall_at_rho'])} | {at[0]:.3f} ({at[1]}) at ρ = {rho_other} | "
                     f"{f(l['recall_at_rho'])} | {f(dm['recall_at_rho'])} |")
        for name, r in (("GiB", g), ("LOF", l), ("DemInf", dm)):
            per = r["recall_per_error_kind"]
            rows2.append(f"| {n} | {name} ({sc} ρ = {r['rho']}) | " + " | ".join(
                f"{per[k]['removed']}/{per[k]['total']}" if k in per else "–" for k in KINDS) + " |")
print("\n".join(rows1) + "\n\nBad subtasks removed at ρ, by error kind:\n\n" + "\n".join(rows2))

# the held-out collections (seeds 101-103) of each config, summed per method and scoring
sums = ["| held-out collections | method at ρ | " + " | ".join(KINDS) + " | all kinds |", "|---|---|" + "---|" * (len(KINDS) + 1)]
for cfg in ("crowd", "expert-rich"):
    folders = [D for D in sys.argv[1:] if label(D).startswith(cfg + " 10")]
    if not folders:
        continue
    for sc in ("paper", "robust"):
        for name, m in (("GiB", "gib"), ("LOF", "lof"), ("DemInf", "deminf")):
            tot = {k: [0, 0] for k in KINDS}
            for D in folders:
                per = load(D, sc, m)["recall_per_error_kind"]
                for k in KINDS:
                    if k in per:
                        tot[k][0] += per[k]["removed"]; tot[k][1] += per[k]["total"]
            a, b = sum(v[0] for v in tot.values()), sum(v[1] for v in tot.values())
            sums.append(f"| {cfg} {', '.join(label(D).split()[-1] for D in folders)} | {name} (at {sc}'s ρ) | "
                        + " | ".join(f"{v[0]}/{v[1]}" for v in tot.values()) + f" | {a}/{b} |")
print("\nSummed over the held-out collections:\n\n" + "\n".join(sums))


def ranks(D, sc):
    """GiB's recall at rho = #bad (a label: for diagnosis only) and the ranks of the partial closes."""
    s = np.load(Path(D) / f"scoring_{sc}" / "mask_gib.npz")["scores"].astype(float)
    demos = load_demos(f"{D}/demos.hdf5")["demos"]
    gt = np.stack([np.asarray(d["gt_subtask_good"]) for d in demos]).reshape(-1)
    pc = np.array([[e == "partial_close" for e in d["gt_errors"]] for d in demos]).reshape(-1)
    present = np.isfinite(s.reshape(-1))
    flat = np.flatnonzero(present)
    order = flat[np.argsort(-s.reshape(-1)[flat], kind="stable")]
    rank = {int(o): r + 1 for r, o in enumerate(order)}
    n_bad = int(((gt == 0) & present).sum())
    rec, pcs = recall_at(D, sc, n_bad)
    return n_bad, rec, pcs, sorted(rank[int(o)] for o in np.flatnonzero(pc & (gt == 0) & present))


lines = ["| collection | GiB scoring | #bad | GiB recall at ρ = #bad (partial closes) | ranks of the partial closes |",
         "|---|---|---|---|---|"]
for D in sys.argv[1:]:
    for sc in ("paper", "robust"):
        n_bad, rec, pcs, r = ranks(D, sc)
        lines.append(f"| {label(D)} | {sc} | {n_bad} | {rec:.3f} ({pcs}) | {', '.join(map(str, r))} |")
print("\nDiagnosis with a label (ρ = the number of bad subtasks; the ranks count from 1 among the present "
      "subtasks):\n\n" + "\n".join(lines))
