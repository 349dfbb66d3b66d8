"""What each mask keeps, beside what its policy scores (issue #13 item 2; the crowd default, collection 0).

For every mask with a trained policy: its full-task success (mean ± std over training seeds, from
table.md and harm_table.md), the bad subtasks it keeps per error kind, and the good subtasks it
removes (from detection.md, detection_m0.5.md: BED seed 0, the tolerance rule's rho; detect_pooled/detection.md:
the three BED runs pooled, the tolerance rule's rho 53; detect_otsu/detection.md: pooled, --rho-rule otsu's rho 77,
the crowd's default, with LOF and DemInf at that rho). Reads only the committed
tables in this folder, so it reruns anywhere; labels measure only.
Usage (repository root): .venv/bin/python measurements/crowd_default/kept_errors.py > measurements/crowd_default/kept_errors.md
"""
from pathlib import Path

M = Path("measurements/crowd_default")
# policy-table label -> (detection table, its row label); harm masks are handled below
DETECTION = {
    "All data": ("detection.md", "All data"),
    "Oracle masked": ("detection.md", "Oracle (only good demos)"),
    "Oracle (subtask) masked": ("detection.md", "Oracle (subtask)"),
    "BED masked": ("detection.md", "BED (whole demos with w = 0)"),
    "BED masked (m 0.5)": ("detection_m0.5.md", "BED (whole demos with w = 0)"),
    "DemInf masked": ("detection.md", "DemInf (whole demos, ~rho subtasks)"),
    "LOF masked": ("detection.md", "LOF (per-subtask mean latent)"),
    "GiB masked": ("detection.md", "GiB [robust: phases 4, fit mcd, aggregate p90]"),
    "GiB masked (m 0.5)": ("detection_m0.5.md", "GiB [robust: phases 4, fit mcd, aggregate p90]"),
    "GiB masked (pooled, rho 53)": ("detect_pooled/detection.md",
                                    "GiB [robust: phases 4, fit mcd, aggregate p90, pooled over 3 BED runs]"),
    "GiB masked (pooled, rho otsu)": ("detect_otsu/detection.md", "GiB [robust: phases 4, fit mcd, aggregate p90, "
                                      "pooled over 3 BED runs, rho rule otsu]"),
    "LOF masked (pooled, rho otsu)": ("detect_otsu/detection.md", "LOF (per-subtask mean latent)"),
    "DemInf masked (pooled, rho otsu)": ("detect_otsu/detection.md", "DemInf (whole demos, ~rho subtasks)"),
}


def rows(path):
    """{first cell: [cells]} of a markdown table, and its header cells."""
    lines = [ln for ln in (M / path).read_text().splitlines() if ln.startswith("| ")]
    split = [[c.strip() for c in ln.strip("|").split("|")] for ln in lines]
    return split[0], {r[0]: r for r in split[1:]}


def point(cell):
    """'0.695 [0.598, 0.787]' or '0.695' -> 0.695; '–' -> None."""
    return None if cell.strip() == "–" else float(cell.split()[0])


def detection(path, label):
    """(kept bad per kind {kind: (kept, total)}, good removed, bad total) of one detection row."""
    head, table = rows(path)
    r = dict(zip(head, table[label]))
    kinds = head[head.index("removed") + 1:]
    per = {k: tuple(int(v) for v in r[k].split("/")) for k in kinds}
    n_bad = sum(t for _, t in per.values())
    tp = sum(a for a, _ in per.values())
    precision = point(r["precision at rho"])
    removed_labelled = round(tp / precision) if precision else 0
    return {k: (t - a, t) for k, (a, t) in per.items()}, removed_labelled - tp, n_bad


def main():
    head, policy = rows("table.md")
    _, harm = rows("harm_table.md")
    policy.update({k: v for k, v in harm.items() if k.startswith("GT mask,")})
    full, per_seed = head.index("Full task"), head.index("Full task per seed")
    kinds = None
    out = []
    for label, r in policy.items():
        if label.startswith("GT mask, "):  # the ground-truth mask with one kind put back
            kept, good_removed, _ = detection("detection.md", "Oracle (subtask)")
            kind = label.split(", ")[1].replace(" put back", "")
            kept = {k: ((t if k == kind else 0), t) for k, (_, t) in kept.items()}
        elif label in DETECTION:
            kept, good_removed, _ = detection(*DETECTION[label])
        else:
            continue
        kinds = kinds or list(kept)
        out.append((label, r[full], r[per_seed], kept, good_removed))
    print("What each mask keeps, beside its policy's full-task success (crowd default, collection 0; "
          "detection at BED seed 0 and the tolerance rule's rho, or with the three BED runs pooled for '(pooled, rho 53)' "
          "and, the crowd's default, '(pooled, rho otsu)' (rho 77); 76 good subtasks labelled). Made by kept_errors.py "
          "from table.md, harm_table.md, detection.md, detection_m0.5.md, detect_pooled/ and detect_otsu/detection.md.\n")
    print("| mask | full task | per seed | " + " | ".join(f"{k} kept" for k in kinds)
          + " | bad kept | good removed |")
    print("|---|---|---|" + "---|" * len(kinds) + "---|---|")
    for label, f, ps, kept, good_removed in sorted(out, key=lambda o: -float(o[1].split()[0])):
        cells = [f"{kept[k][0]}/{kept[k][1]}" for k in kinds]
        print(f"| {label} | {f} | {ps} | " + " | ".join(cells)
              + f" | {sum(v[0] for v in kept.values())} | {good_removed} |")


if __name__ == "__main__":
    main()
