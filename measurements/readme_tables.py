"""The README's numbers, generated from the committed results (issue #49): the glance table, the detection table,
the sentences around them and the top figure's caption. Each block sits between `<!-- generated: NAME -->` and
`<!-- end: NAME -->` in README.md; tests/test_readme.py fails when the README disagrees with this script.

Reads: measurements/crowd_default/v_recipe/evals/eval_<mask>_s<seed>.json and detect/detect_<mask>.json (the default
table), measurements/paper_row/evals/eval_gib_paper_s<seed>.json and detect_gib_paper.json (the paper's scoring),
measurements/crowd_default/v_recipe/lock.md's first line (the lock the tables were checked under).

Usage (repository root): .venv/bin/python measurements/readme_tables.py [--write]   (without --write: prints the
blocks and exits 1 where README.md differs)
"""
from __future__ import annotations

import json
import re
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
from gib.stats import paired_bootstrap_diff  # noqa: E402

V = ROOT / "measurements/crowd_default/v_recipe"
PAPER = ROOT / "measurements/paper_row"
ROWS = [  # (key, label, folder of its evaluations, file stem)
    ("gib", "**GiB** (the default)", V / "evals", "gib"),
    ("paper", "the paper's GiB (`--paper`)", PAPER / "evals", "gib_paper"),
    ("oracle_subtask", "ground-truth subtask mask (`oracle_subtask`, from the labels)", V / "evals", "oracle_subtask"),
    ("bed", "BED (whole demos with w = 0)", V / "evals", "bed"),
    ("oracle", "Oracle (\"Only Good\": the {n_free} error-free demos)", V / "evals", "oracle"),
    ("all", "All data", V / "evals", "all"),
    ("lof", "LOF (per subtask, same ρ)", V / "evals", "lof"),
    ("deminf", "DemInf (whole demos, same ρ)", V / "evals", "deminf"),
    ("s2i", "S2I (same ρ, 3 good demos by label)", V / "evals", "s2i"),
]
DETECT = [("gib", "GiB", V / "detect/detect_gib.json"), ("paper", "the paper's GiB", PAPER / "detect_gib_paper.json"),
          ("lof", "LOF", V / "detect/detect_lof.json"), ("deminf", "DemInf", V / "detect/detect_deminf.json"),
          ("s2i", "S2I", V / "detect/detect_s2i.json"), ("bed", "BED", V / "detect/detect_bed.json")]
T1 = ROOT / "measurements/table1/d12"   # robosuite's Square, D12 (issue #48, docs/table1.md)
PAPER_SQUARE = {"all": (0.34, 0.0), "oracle": (0.45, 0.04), "bed": (0.45, 0.04), "deminf": (0.45, 0.04),
                "s2i": (0.23, 0.02), "lof": (0.37, 0.02), "gib": (0.49, 0.02)}   # the paper's Table I, Square row
KIND_NAMES = {"dropped": "drop", "missed_grasp": "missed grasp", "placed_outside": "place outside",
              "pushed_object": "pushed object", "partial_close": "partial close", "hesitation": "hesitation"}


def runs(folder: Path, stem: str) -> dict:
    """{seed: (episodes,) outcomes} of folder/eval_<stem>_s<seed>.json."""
    out = {}
    for f in sorted(folder.glob(f"eval_{stem}_s*.json")):
        m = re.fullmatch(rf"eval_{re.escape(stem)}_s(\d+)\.json", f.name)
        if m:
            out[int(m.group(1))] = np.asarray(json.loads(f.read_text())["episode_full_task"], float)
    return out


def diff(a: dict, b: dict):
    common = sorted(set(a) & set(b))
    return paired_bootstrap_diff(np.stack([a[s] for s in common]), np.stack([b[s] for s in common])) if common else None


def fmt_diff(d) -> str:
    return "–" if d is None else f"{d[0]:+.2f} [{d[1]:+.2f}, {d[2]:+.2f}]".replace("-", "−")


def detect(path: Path) -> dict:
    return json.loads(path.read_text())


def glance() -> str:
    det = detect(V / "detect/detect_gib.json")
    table = {key: runs(folder, stem) for key, _, folder, stem in ROWS}
    n_seeds = len(table["gib"])
    lines = ["| mask | full-task success | per seed | GiB − it (95% CI) |", "|---|---|---|---|"]
    for key, label, _, _ in ROWS:
        r = table[key]
        if not r:
            continue
        v = np.array([r[s].mean() for s in sorted(r)])
        mean = f"{v.mean():.2f}" + (f" ± {v.std(ddof=1):.2f}" if len(v) > 1 else "")
        d = diff(table["gib"], r) if key != "gib" else None
        cell = fmt_diff(d)
        seeds = "" if len(r) == n_seeds else f" ({len(r)} of {n_seeds} seeds)"
        label = label.format(n_free=error_free_demos())
        lines.append(f"| {label}{seeds} | {'**' + mean + '**' if key == 'gib' else mean} | "
                     + " / ".join(f"{x:.2f}" for x in v) + f" | {cell} |")
    paper = detect(PAPER / "detect_gib_paper.json")
    p = table["paper"]
    d = diff(table["gib"], p) if p else None
    verdict = ("" if d is None else "above 0" if d[1] > 0 else "below 0" if d[2] < 0 else "holding 0")
    buy = ("" if d is None else f"\nWhat the project's additions buy: GiB − the paper's GiB {fmt_diff(d)}, its "
           f"interval {verdict}"
           + ("" if len(p) == n_seeds else f" ({len(p)} of {n_seeds} seeds so far)") + ".\n")
    return (f"Policies of 05's default recipe (11 TFLOP each) on collection 0 (ρ {det['rho']}; the paper's GiB: ρ "
            f"{paper['rho']}, [paper row](measurements/paper_row/)), {n_seeds} training seeds, 100 paired episodes each "
            f"([table](measurements/crowd_default/v_recipe/table.md); more: [crowd default](docs/crowd_default.md)):\n\n"
            + "\n".join(lines) + "\n" + buy)


def error_free_demos() -> int:
    """The Oracle's demos: those whose every subtask is labelled good, so present (its detect JSON keeps their k)."""
    r = detect(V / "detect/detect_oracle.json")
    return (r["n_present"] - r["n_removed"]) // 3


def detection() -> str:
    head = ("| method | ρ | subtask AUROC | precision at ρ | recall at ρ | removed |\n"
            "|---|---|---|---|---|---|")
    rows = []
    for key, label, path in DETECT:
        r = detect(path)
        ci = lambda k: f"{r[k]:.3f} [{r[k + '_ci'][0]:.3f}, {r[k + '_ci'][1]:.3f}]"   # noqa: E731
        rho = "–" if key == "bed" else str(r["rho"])
        rows.append(f"| {label} | {rho} | {ci('auroc')} | {ci('precision_at_rho')} | {ci('recall_at_rho')} | "
                    f"{r['n_removed']} |")
    g = detect(V / "detect/detect_gib.json")
    per = g["recall_per_error_kind"]
    whole = [KIND_NAMES.get(k, k) for k, v in sorted(per.items()) if v["removed"] == v["total"]]
    part = [f"{v['removed']} of {v['total']} {KIND_NAMES.get(k, k)}s" for k, v in sorted(per.items())
            if v["removed"] < v["total"]]
    good = g["n_removed"] - g["true_positives"]
    return (f"Detection of the {g['n_bad']} bad subtasks among the {g['n_present']} present, on the data these "
            "policies used ([detection.md](measurements/crowd_default/v_recipe/detect/detection.md); 95% bootstrap "
            "over demos):\n\n" + head + "\n" + "\n".join(rows) + "\n\n"
            f"GiB removes every {', '.join(whole[:-1])} and {whole[-1]}, {', '.join(part)}, and {good} good "
            f"subtask{'s' * (good != 1)}.\n")


def caption() -> str:
    g = detect(V / "detect/detect_gib.json")
    lock = (V / "lock.md").read_text().splitlines()[0] if (V / "lock.md").is_file() else ""
    lock_id = re.search(r"`([0-9a-f]{16})`", lock)
    return (f"*GiB's score of every present subtask of collection 0, ranked (ρ {g['rho']} removed, subtask AUROC "
            f"{g['auroc']:.3f})" + (f"; built under requirements.lock `{lock_id.group(1)}`" if lock_id else "")
            + ".*\n")


def mean_std(r: dict) -> str:
    if not r:
        return "–"
    v = np.array([r[s].mean() for s in sorted(r)])
    return f"{v.mean():.2f} ± {v.std(ddof=1):.2f}" if len(v) > 1 else f"{v[0]:.2f} (seed {sorted(r)[0]})"


def square() -> str:
    """The paper's Table I layout: a row per task, a column per mask; the drawer's row beside Square's."""
    cols = [("all", "All data"), ("oracle", "Oracle"), ("bed", "BED"), ("deminf", "DemInf"), ("s2i", "S2I"),
            ("lof", "LOF"), ("gib", "GiB"), ("oracle_subtask", "ground truth")]
    sq = {k: runs(T1 / "evals", k) for k, _ in cols}
    drawer = {k: runs(next(f for key, _, f, _ in ROWS if key == k), k) for k, _ in cols}
    cell = lambda r: mean_std(r).replace(" (seed 0)", " (s0)")   # noqa: E731
    lines = ["| task | " + " | ".join(c for _, c in cols) + " |", "|---" * (len(cols) + 1) + "|",
             "| drawer, crowd (ours) | " + " | ".join(cell(drawer[k]) for k, _ in cols) + " |",
             "| Square, D12 (ours) | " + " | ".join(cell(sq[k]) for k, _ in cols) + " |",
             "| Square, D12 (the paper) | " + " | ".join(f"{PAPER_SQUARE[k][0]:.2f} ± {PAPER_SQUARE[k][1]:.2f}"
                                                      if k in PAPER_SQUARE else "–" for k, _ in cols) + " |"]
    lc = {}   # {mask: {steps: (episodes,) outcomes}} of seed 0
    for f in sorted((T1 / "learning_curve").glob("eval_*_n*_s0.json")):
        r = json.loads(f.read_text())
        lc.setdefault(r["mask_method"], {})[r["train_steps"]] = np.asarray(r["episode_full_task"], float)
    g = detect(T1 / "detect/detect_gib.json")
    d = diff(sq["oracle_subtask"], sq["all"])

    def curve(m):   # "11900: 0.49, 24000: 0.55 (+0.06 [..])": the largest budget against the smallest, paired
        c = lc.get(m, {})
        grow = paired_bootstrap_diff(c[max(c)][None], c[min(c)][None]) if len(c) > 1 else None
        return ", ".join(f"{n}: {v.mean():.2f}" for n, v in sorted(c.items())) + (f" ({fmt_diff(grow)})" if grow else ""), grow
    curves = {m: curve(m) for m in ("oracle_subtask", "all") if lc.get(m)}
    short = any(grow is not None and grow[1] > 0 for _, grow in curves.values())
    gt_mean = float(np.mean([r.mean() for r in sq["oracle_subtask"].values()])) if sq["oracle_subtask"] else 0.0
    gap = f"Ground truth − All data {fmt_diff(d)}" if d is not None else "All data not rolled out yet"
    verdict = (f"{gap}; the ground truth is below 0.5 (the bar set before training), so the other masks wait"
               if gt_mean < 0.5 else f"{gap}: no room for curation, so the other masks wait" if d is None or d[1] <= 0
               else gap)
    names = {"oracle_subtask": "ground truth", "all": "All data"}
    by_steps = "; ".join(f"{names[m]} {c[0]}" for m, c in curves.items())
    return ("Table I's analogue (mean ± std over seeds; [Square](docs/table1.md) in robosuite, collection 0, 100 paired "
            "episodes):\n\n" + "\n".join(lines) + "\n\n" + verdict
            + (f". By training steps (seed 0), {by_steps}" + (": 05's recipe is short of Square's plateau" if short else "")
               if by_steps else "")
            + f". GiB's AUROC {g['auroc']:.3f} [{g['auroc_ci'][0]:.3f}, {g['auroc_ci'][1]:.3f}].\n")


BLOCKS = {"caption": caption, "glance": glance, "detection": detection, "square": square}


def render(text: str) -> str:
    """README text with every generated block replaced by this script's output."""
    for name, fn in BLOCKS.items():
        pat = re.compile(rf"(<!-- generated: {name} -->\n)(.*?)(<!-- end: {name} -->)", re.S)
        if not pat.search(text):
            raise SystemExit(f"README.md has no '<!-- generated: {name} -->' block")
        text = pat.sub(lambda m: m.group(1) + fn() + m.group(3), text)
    return text


if __name__ == "__main__":
    readme = ROOT / "README.md"
    old = readme.read_text()
    new = render(old)
    if "--write" in sys.argv:
        readme.write_text(new)
        print(f"wrote {readme}" + ("" if new != old else " (unchanged)"))
    else:
        print(new if new != old else "README.md agrees with the committed results")
        sys.exit(int(new != old))
