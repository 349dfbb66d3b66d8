"""Detection metrics of a mask against the data's ground-truth labels, and their summary table.

04_score.py writes detect_<method>.json beside each mask where the HDF5 has ground truth
(gt_subtask_good); labels only ever measure a mask, they never make one. `04_score.py --summarize
DIR` tabulates every method's report (summarize_detection).
"""
from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np

from gib.io import UserError, beta_digest, load_detect_report
from gib.provenance import lock_line
from gib.stats import auroc as stats_auroc, demo_bootstrap


def detection_metrics(scores, beta, present, gt_good, gt_errors, rho):
    """AUROC of scores vs bad subtasks, precision and recall of beta = 0 (at rho), recall per error kind,
    and a 95% interval for each of the three (gib.stats.demo_bootstrap: the demos resampled).

    Only subtasks that are present in the segmentation and have a label (gt 0 or 1) count.
    """
    labelled = present & (gt_good >= 0)
    bad = labelled & (gt_good == 0)
    removed = present & (beta == 0)
    finite = labelled & np.isfinite(scores)
    hit, removed_labelled = removed & bad, removed & labelled

    # each statistic on the demos idx: all of them for the value, resampled ones for its interval
    def auroc_of(idx):
        return stats_auroc(bad[idx][finite[idx]], scores[idx][finite[idx]])

    def precision_of(idx):
        n = removed_labelled[idx].sum()
        return float(hit[idx].sum() / n) if n else None

    def recall_of(idx):
        n = bad[idx].sum()
        return float(hit[idx].sum() / n) if n else None

    per_kind = defaultdict(lambda: [0, 0])
    for i, j in zip(*np.nonzero(bad)):
        kind = gt_errors[i][j] or "unnamed"
        per_kind[kind][0] += int(removed[i, j])
        per_kind[kind][1] += 1
    every = np.arange(len(scores))
    out = dict(rho=int(rho), n_present=int(present.sum()), n_labelled=int(labelled.sum()), n_bad=int(bad.sum()),
               n_removed=int(removed.sum()), true_positives=int(hit.sum()))
    for name, stat in (("auroc", auroc_of), ("precision_at_rho", precision_of), ("recall_at_rho", recall_of)):
        out[name], out[name + "_ci"] = stat(every), demo_bootstrap(stat, len(scores))
    out["ci"] = "95% bootstrap over demos, 2000 resamples"
    out["recall_per_error_kind"] = {k: dict(removed=v[0], total=v[1], recall=v[0] / v[1])
                                    for k, v in sorted(per_kind.items())}
    return out


def with_ci(m, key) -> str:
    """'0.912 [0.871, 0.950]': a detection metric and its 95% interval over demos ('–' if undefined;
    the point alone for a report written before 04 gave intervals)."""
    v, ci = m.get(key), m.get(key + "_ci")
    if v is None:
        return "–"
    return f"{v:.3f}" + (f" [{ci[0]:.3f}, {ci[1]:.3f}]" if ci else "")


def print_metrics(method, m):
    print(f"\ndetection against ground truth ({m['n_labelled']} labelled subtasks, {m['n_bad']} bad; "
          f"[95% bootstrap interval over demos]):")
    print(f"  {method}: rho {m['rho']}, removed {m['n_removed']}, AUROC {with_ci(m, 'auroc')}, "
          f"precision at rho {with_ci(m, 'precision_at_rho')}, recall at rho {with_ci(m, 'recall_at_rho')}")
    if m["recall_per_error_kind"]:
        print("  recall per error kind: " + ", ".join(
            f"{k} {v['removed']}/{v['total']}" for k, v in m["recall_per_error_kind"].items()))


METHOD_LABELS = {"all": "All data", "oracle": "Oracle (only good demos)", "oracle_subtask": "Oracle (subtask)",
                 "bed": "BED (whole demos with w = 0)", "deminf": "DemInf (whole demos, ~rho subtasks)",
                 "lof": "LOF (per-subtask mean latent)", "s2i": "S2I (contrastive vote, 3 labelled good demos)",
                 "gib": "GiB (Eq. 4-6)"}


RHO_METHODS = {"gib", "lof", "deminf", "s2i"}  # the masks that remove about rho subtasks; the others ignore it


def summarize_detection(folder: Path) -> str:
    """One table of folder/detect_<method>.json for each of 04's methods: AUROC, precision and recall
    at rho, and the recall of every error kind (bad subtasks removed / bad subtasks of that kind)."""
    files = {m: folder / f"detect_{m}.json" for m in METHOD_LABELS if (folder / f"detect_{m}.json").is_file()}
    if not files:
        raise UserError(f"no detect_<method>.json in {folder}: run 04_score.py --method <m> --rho <rho> first")
    need = ("rho", "auroc", "precision_at_rho", "recall_at_rho", "n_removed", "n_labelled", "n_bad")
    runs = {name: load_detect_report(f, name, need) for name, f in files.items()}
    order = list(runs)  # METHOD_LABELS' order: the baselines, then GiB
    kinds = sorted({k for r in runs.values() for k in r.get("recall_per_error_kind", {})})
    head = ["method", "rho", "subtask AUROC", "precision at rho", "recall at rho", "removed"] + kinds
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for m in order:
        r = runs[m]
        per = r.get("recall_per_error_kind", {})
        rho = str(r["rho"]) if m in RHO_METHODS else "–"  # the other masks do not use rho
        label = METHOD_LABELS.get(m, m)
        if m == "gib" and r.get("scoring") and not r["scoring"].startswith("paper"):
            label = f"GiB [{r['scoring']}]"  # not the paper's Eq. 4-6 scoring
        cells = [label, rho, with_ci(r, "auroc"), with_ci(r, "precision_at_rho"), with_ci(r, "recall_at_rho"),
                 str(r["n_removed"])] + [f"{per[k]['removed']}/{per[k]['total']}" if k in per else "–" for k in kinds]
        lines.append("| " + " | ".join(cells) + " |")
    any_run = runs[order[0]]
    text = (f"Detection of bad subtasks ({folder}; {any_run['n_labelled']} labelled present subtasks, "
            f"{any_run['n_bad']} bad). In brackets: 95% bootstrap interval over demos (2000 resamples of "
            f"the demos, the scores and rho fixed: neither BED's seed nor another collection is in it, and a "
            f"rate of 0 or 1 gets a zero-width interval). Error-kind columns: bad subtasks of that kind "
            f"removed / present.\n\n"
            + "\n".join(lines) + "\n\n" + lock_line([r.get("made_with") for r in runs.values()]) + "\n")
    return text


def detection_report(x, args, name, scores, beta, recs, scoring_used):
    """04's detection metrics of a mask against the labels, printed, with what made the mask (its run, its
    beta's digest, GiB's recoveries); None (and a line saying so) where the HDF5 has no labels."""
    if not x.has_gt:
        print("no ground truth in --data (gt_subtask_good): detection metrics skipped")
        return None
    metrics = detection_metrics(scores, beta, x.present, x.gt_good, x.gt_errors, args.rho)
    if recs is not None:
        metrics["recoveries"] = [dict(r, demo=x.names[r["demo"]], subtask=x.subtask_names[r["subtask"]]) for r in recs]
    metrics.update(method=name, data=str(args.data), segments=str(args.segments), mask=Path(args.out).name,
                   beta_sha256=beta_digest(beta), scoring=scoring_used or None, bed=str(args.bed),
                   bed_pool=[p for p, _, _ in x.pool] if scoring_used and x.pool else None)
    print_metrics(name, metrics)
    return metrics
