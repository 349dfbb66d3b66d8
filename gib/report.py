"""06_eval.py's reports: the Table II analogue, the rho sweep (Fig. 5) and the learning curve, from evaluation
JSONs; and 04_score.py's detection summary. 06 evaluates (its rollouts are the paper's evaluation); each of its
report modes (--summarize, --rho-sweep, --learning-curve) calls one function here, and 04 --summarize calls
write_detection_summary. Every input is checked before any output is written.
"""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from gib.figures import plot_learning_curve, plot_rho_sweep, plot_success
from gib.provenance import lock_line
from gib.io import (SUBTASK_NAMES, UserError, atomic_path, check_paths, load_detect_report, require_file)

METHOD_ORDER = ["all", "oracle", "oracle_subtask", "bed", "deminf", "lof", "s2i", "gib"]
METHOD_LABEL = {"all": "All data", "oracle": "Oracle masked", "oracle_subtask": "Oracle (subtask) masked",
                "bed": "BED masked", "deminf": "DemInf masked", "lof": "LOF masked", "s2i": "S2I masked",
                "gib": "GiB masked"}


def write_detection_summary(folder) -> str:
    """04 --summarize DIR: DIR/detect_<method>.json of every method tabulated into DIR/detection.md."""
    from gib.detection import summarize_detection

    folder = Path(folder)
    out = folder / "detection.md"
    check_paths({}, {"DIR/detection.md": out})
    text = summarize_detection(folder)
    with atomic_path(out) as tmp:
        Path(tmp).write_text(text)
    print(text + f"\nwrote {out}")
    return text


# ----------------------------------------------------------------------------
# summary table (Table II analogue) and figures
# ----------------------------------------------------------------------------
def load_results(files, require=()):
    """The evaluation JSONs, each through its schema (gib.schema.EVAL) before any summary is written; require:
    optional fields this report needs (the learning curve: train_steps, denoiser, episode_full_task)."""
    from gib.schema import EVAL, load_json_as

    rows = []
    for f in files:
        r = load_json_as(EVAL, f, require=require)
        names = r["subtask_names"] or list(SUBTASK_NAMES)
        if len(names) != len(r["subtask_success"]):
            raise UserError(f"{f}: subtask_names {names!r} do not name its {len(r['subtask_success'])} subtask "
                            "success rates: rerun 06_eval.py --policy ...")
        r["subtask_names"] = names
        if rows and names != rows[0]["subtask_names"]:
            raise UserError(f"{f} evaluates the subtasks {names}, {rows[0]['_file']} evaluates "
                            f"{rows[0]['subtask_names']}: summarise evaluations of one task "
                            "(move the others to their own folder)")
        r["_file"] = str(f)
        rows.append(r)
    return rows


def eval_files(folder, pattern, out, fix, name_re=None):
    """The evaluations DIR/pattern (names matching name_re, if given), and the figure path `out`,
    checked to be none of them. A one-line error when there are none."""
    d = Path(folder)
    files = sorted(f for f in d.glob(pattern) if name_re is None or name_re.search(f.name)) if d.is_dir() else []
    if not files:
        raise UserError(f"no {d}/{pattern} found: {fix}")
    check_paths({f.name: f for f in files}, {"--out (a figure)": out})
    return files, out


def method_sort_key(m):
    """Table order: METHOD_ORDER; a variant 'METHOD@NOTE' right after its METHOD; others last."""
    base = m.split("@", 1)[0]
    natural = [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", m)]   # 'gib@rho 30' before 'gib@rho 120'
    return (METHOD_ORDER.index(base) if base in METHOD_ORDER else len(METHOD_ORDER), natural)


def method_label(m):
    """A mask's name in tables and figures. 'oracle_subtask+KIND' is the harm study's mask;
    'METHOD@NOTE' a variant of METHOD (e.g. 'gib@m 0.5', from another BED m), labelled 'LABEL (NOTE)'."""
    if "@" in m:
        base, note = m.split("@", 1)
        return f"{method_label(base)} ({note})"
    if m.startswith("oracle_subtask+"):
        return f"GT mask, {m.split('+', 1)[1]} put back"
    return METHOD_LABEL.get(m, m)


def harm_detection_cells(agg, detect_dir):
    """For each harm-study mask oracle_subtask+KIND: GiB's, LOF's and DemInf's recall of KIND at
    their rho, from detect_dir/detect_<method>.json (04); {} without detect_dir."""
    if not detect_dir:
        return {}
    rec = {}
    for m in ("gib", "lof", "deminf"):
        f = Path(detect_dir) / f"detect_{m}.json"
        if f.is_file():
            rec[m] = load_detect_report(f, m, need=("recall_per_error_kind",))["recall_per_error_kind"]
    cells = {}
    for name in agg:
        if name.startswith("oracle_subtask+"):
            kind = name.split("+", 1)[1]
            cells[name] = " / ".join(f"{rec[m][kind]['removed']}/{rec[m][kind]['total']}"
                                     if m in rec and kind in rec[m] else "–" for m in ("gib", "lof", "deminf"))
    return cells


def aggregate(rows):
    """{method: dict(values (S, k+1), seeds, episodes, full (S, E) per-episode outcomes or None)}
    with value columns subtasks..., full task."""
    by = {}
    for r in rows:   # a mask made or trained with other settings (its variant, gib.names) is its own row
        by.setdefault(r["mask_method"] + (f"@{r['variant']}" if r.get("variant") else ""), []).append(r)
    for m, rs in by.items():
        seen = {}
        for r in rs:
            if r["seed"] in seen:
                raise UserError(f"{seen[r['seed']]} and {r['_file']} both evaluate {m}, seed {r['seed']}: summarise one "
                                "evaluation per mask and seed (move the other to its own folder)")
            seen[r["seed"]] = r["_file"]
    out = {}
    for m in sorted(by, key=method_sort_key):
        rs = sorted(by[m], key=lambda r: r["seed"])
        vals = np.array([list(r["subtask_success"]) + [r["full_task_success"]] for r in rs], float)
        per_ep = [r.get("episode_full_task") for r in rs]
        full = None
        if all(p is not None for p in per_ep) and len({len(p) for p in per_ep}) == 1:
            full = np.array(per_ep, float)
        out[m] = dict(values=vals, seeds=[r["seed"] for r in rs], episodes=sorted({r["episodes"] for r in rs}),
                      full=full)
    return out


def paired_difference(agg, a, b):
    """Full-task success of mask a minus mask b with its 95% paired bootstrap interval over the
    training seeds both have and the episodes (same starts and noise in every evaluation);
    None when the evaluations lack per-episode outcomes or share no seed."""
    from gib.stats import paired_bootstrap_diff

    A, B = agg.get(a), agg.get(b)
    if A is None or B is None or A["full"] is None or B["full"] is None or A["full"].shape[1] != B["full"].shape[1]:
        return None
    common = sorted(set(A["seeds"]) & set(B["seeds"]))
    if not common:
        return None
    rows_a = A["full"][[A["seeds"].index(s) for s in common]]
    rows_b = B["full"][[B["seeds"].index(s) for s in common]]
    return paired_bootstrap_diff(rows_a, rows_b)


def fmt(vals):
    """mean +- std over seeds (sample std); a single seed has no spread to show."""
    if len(vals) == 1:
        return f"{vals[0]:.2f}"
    return f"{vals.mean():.2f} ± {vals.std(ddof=1):.2f}"


def fmt_diff(d):
    return "–" if d is None else f"{d[0]:+.2f} [{d[1]:+.2f}, {d[2]:+.2f}]"


def fmt_rate(v):
    """A detection rate from 04's JSON; 04 writes None where it is undefined (precision with nothing removed)."""
    return "–" if v is None else f"{v:.2f}"


def table_markdown(agg, names, ref="gib", extra=None) -> str:
    """extra: {method: cell} for a last column (the harm study's detection recalls)."""
    cols = [n.capitalize() for n in names] + ["Full task"]
    ref_label = method_label(ref).replace(" masked", "")
    last = " GiB / LOF / DemInf removed of that kind |" if extra else ""
    lines = ["| Method | " + " | ".join(cols) + f" | Full task per seed | {ref_label} − method (95% CI) | Seeds | "
             f"Episodes/seed |" + last,
             "|---|" + "---|" * len(cols) + "---|---|---|---|" + ("---|" if extra else "")]
    for m, a in agg.items():
        cells = [fmt(a["values"][:, c]) for c in range(a["values"].shape[1])]
        per_seed = " / ".join(f"{v:.2f}" for v in a["values"][:, -1])
        diff = "(reference)" if m == ref else fmt_diff(paired_difference(agg, ref, m))
        lines.append(f"| {method_label(m)} | " + " | ".join(cells) + f" | {per_seed} | {diff}"
                     + f" | {len(a['seeds'])} ({', '.join(str(s) for s in a['seeds'])}) | "
                     + ", ".join(str(e) for e in a["episodes"]) + " |"
                     + (f" {extra.get(m, '')} |" if extra else ""))
    return "\n".join(lines) + "\n"


def summarize(args):
    """06 --summarize DIR: DIR/table.md and --figure from DIR/eval_*_s*.json."""
    d = Path(args.summarize)
    if not d.is_dir():
        raise UserError(f"--summarize {d}: not a folder of evaluations (run 06_eval.py --policy ... first)")
    files = sorted(f for f in d.glob("eval_*_s*.json"))
    if not files:
        raise UserError(f"no {d}/eval_*_s*.json found: run 06_eval.py --policy runs/policy_<m>_s<s>.pt first")
    table_path = d / "table.md"
    check_paths({f.name: f for f in files}, {"table": table_path, "--figure": args.figure})
    rows = load_results(files)
    names = rows[0].get("subtask_names", list(SUBTASK_NAMES))
    agg = aggregate(rows)
    ref = args.reference
    if ref not in agg and ref != "gib":  # the default, absent, leaves the difference column empty ('–')
        raise UserError(f"--reference {ref}: no evaluation in {d} has that mask (masks there: {', '.join(agg)})")
    eps = sorted({r["episodes"] for r in rows})
    extra = harm_detection_cells(agg, args.detect)
    text = ("Success rate of the Diffusion Policy trained on each mask (subtasks counted in order; "
            f"mean ± std over training seeds, {'/'.join(map(str, eps))} episodes per seed). The last columns: "
            f"full-task success of {method_label(ref).replace(' masked', '')} minus each method, paired by episode "
            "(same initial states and sampler noise), with a 95% bootstrap interval resampling training seeds and "
            "episodes; an interval that holds 0 ranks neither method above the other."
            + (" Last column: the bad subtasks of that kind that GiB, LOF and DemInf remove at their rho "
               f"({args.detect}/detect_<method>.json)." if extra else "")
            + "\n\n" + table_markdown(agg, names, ref, extra) + "\n" + lock_line([r.get("made_with") for r in rows]) + "\n")
    labels = {m: method_label(m) + (f"\n(GiB / LOF / DemInf remove {extra[m]})" if extra.get(m) else "")
              for m in agg}   # the harm study: what each detector removes of the kind put back
    plot_success(agg, names, args.figure, eps, labels, paired_difference, ref)   # first: a failed plot writes nothing
    with atomic_path(table_path) as tmp:
        tmp.write_text(text)
    print(text, end="")
    print(f"wrote {table_path} and {args.figure}")


# ----------------------------------------------------------------------------
# learning curve: full-task success against the training budget
# ----------------------------------------------------------------------------
def learning_curve(args):
    """Plot DIR/eval_*.json (each with train_steps, denoiser) as full-task success against training
    steps, one line per (denoiser, mask), mean and 95% bootstrap interval over seeds and episodes; and
    name the smallest budget on the plateau: the smallest whose interval holds the best point's mean,
    for every line of the default denoiser (or say that the plateau was not reached)."""
    from gib.stats import bootstrap_mean

    files, out = eval_files(args.learning_curve, "eval_*.json", args.out or "figures/learning_curve.png",
                            "run make learning-curve (or 05 --steps N, then 06, per budget) first")
    rows = load_results(files, require=("train_steps", "denoiser", "episode_full_task"))
    by = {}
    for r in rows:
        if r["episode_full_task"] is None:
            raise UserError(f"{r['_file']} has no episode_full_task: re-evaluate it with this 06_eval.py")
        by.setdefault((r["denoiser"], r["mask_method"]), {}).setdefault(r["train_steps"], []).append(r)
    curves = {}
    for key, per_budget in sorted(by.items()):
        pts = []
        for n in sorted(per_budget):
            rs = sorted(per_budget[n], key=lambda r: r["seed"])
            if len({len(r["episode_full_task"]) for r in rs}) != 1:
                raise UserError(f"the evaluations of {key} at {n} steps differ in episode count: rerun them alike")
            full = np.array([r["episode_full_task"] for r in rs], float)
            mean, lo, hi = bootstrap_mean(full)
            pts.append(dict(steps=n, mean=mean, lo=lo, hi=hi, per_seed=full.mean(1).tolist(), seeds=[r["seed"] for r in rs],
                            episodes=full.shape[1]))
        curves[key] = pts
    from gib.diffusion import PolicyConfig, denoiser_label

    # the line of 05's default recipe; else the same denoiser at Diffusion Policy's epsilon objective (the
    # committed curves, made before v-prediction became the default); else the first
    labels = {k[0] for k in curves}
    default = next((lab for lab in (denoiser_label(PolicyConfig(obs_dim=0)),
                                    denoiser_label(PolicyConfig(obs_dim=0, prediction="epsilon", loss_weight="uniform")))
                    if lab in labels), sorted(labels)[0])
    # A budget is on the plateau when its interval holds the best point's mean. When only the largest
    # budget measured qualifies, the curve is still rising there: the plateau was not reached.
    plateau, reached = {}, {}
    for (den, m), pts in curves.items():
        best = max(pts, key=lambda p: p["mean"])
        plateau[(den, m)] = min(p["steps"] for p in pts if p["lo"] <= best["mean"] <= p["hi"])
        reached[(den, m)] = len(pts) > 1 and plateau[(den, m)] < pts[-1]["steps"]
    chosen = max(v for (den, _), v in plateau.items() if den == default)
    all_reached = all(r for (den, _), r in reached.items() if den == default)

    plot_learning_curve(curves, default, chosen, all_reached, out, METHOD_LABEL)
    for (den, m), pts in curves.items():
        print(f"{den:15s} {m:8s} " + "  ".join(f"{p['steps']}: {p['mean']:.2f} [{p['lo']:.2f}, {p['hi']:.2f}]"
                                             for p in pts)
              + (f"  -> plateau from {plateau[(den, m)]}" if reached[(den, m)] else "  -> plateau not reached"))
    if all_reached:
        print(f"smallest budget on the plateau of every {default} curve: {chosen} steps")
    else:
        print(f"plateau not reached by every {default} curve within the budgets measured (largest: {chosen} steps)")
    print(f"wrote {out}")
    return dict(curves={f"{k[0]}/{k[1]}": v for k, v in curves.items()}, chosen=chosen, reached=all_reached)


RHO_FILE = re.compile(r"eval_gib_rho(\d+)_s(\d+)\.json$")


def rho_sweep(args):
    """06 --rho-sweep DIR: full-task success against rho from DIR/eval_gib_rho<r>_s<s>.json (Fig. 5)."""
    files, out = eval_files(args.rho_sweep, "eval_gib_rho*_s*.json", args.out or "figures/rho_sweep.png",
                            "run make rho-sweep (or 04-06 per rho) first", RHO_FILE)
    rows = load_results(files)
    by = {}
    for f, r in zip(files, rows):
        rho = int(RHO_FILE.search(f.name).group(1))
        by.setdefault(rho, []).append(r)
    rhos = sorted(by)
    names = rows[0].get("subtask_names", list(SUBTASK_NAMES))
    full = [np.array([r["full_task_success"] for r in by[x]]) for x in rhos]
    sub = [np.array([r["subtask_success"] for r in by[x]]) for x in rhos]

    # With --detect: where GiB's default rho (04's detect_gib.json, e.g. --rho auto) and the number of
    # bad subtasks (the labels: a measurement a user without labels cannot make) fall on the axis,
    # and each rho's detection precision and recall, so success can be read against what was removed
    marks, det = {}, {}
    if args.detect:
        d = Path(args.detect)
        require_file(d / "detect_gib.json", "04_score.py --method gib on labelled data (it writes detect_gib.json "
                                            "only when the HDF5 has subtask labels)")
        ref = load_detect_report(d / "detect_gib.json", "gib", need=("rho", "n_bad"))
        marks = {"GiB's default rho": ref["rho"], "bad subtasks (labels)": ref["n_bad"]}
        for x in rhos:
            f = d / f"detect_gib_rho{x}.json"
            if f.is_file():
                det[x] = load_detect_report(f, "gib", need=("precision_at_rho", "recall_at_rho"))

    plot_rho_sweep(rhos, full, sub, names, out, marks)
    for name, x in marks.items():
        print(f"{name}: {x}")
    for x, a in zip(rhos, full):
        extra = (f"; precision {fmt_rate(det[x]['precision_at_rho'])}, recall {fmt_rate(det[x]['recall_at_rho'])}"
                 if x in det else "")
        print(f"rho {x:3d}: full-task success {a.mean():.2f} over {len(a)} seed(s){extra}")
    print(f"wrote {out}")
