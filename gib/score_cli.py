"""04_score.py's plumbing: its flags, and its three input artifacts checked to describe the same demos.

The method itself (Eq. 4-6, Eq. 2, the masks) is in 04_score.py; the project's scoring additions
in gib/scoring.py; the detection metrics in gib/detection.py.
"""
from __future__ import annotations

import argparse
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gib import names, scoring
from gib.io import (HelpFormatter, UserError, check_demo_names, check_paths, check_range, demo_starts, describe_keys, episode_ends,
                    load_demos, lowdim_keys)
from gib.schema import BED, SEGMENTS, load_npz_as
from gib.detection import RHO_METHODS
from gib.scoring import DEFAULT_SCORING, PAPER_RHO_RULE, POOL_SEEDS, RHO_RULES, SCORINGS, bed_run_path


@dataclass
class Inputs:
    """The three input artifacts, checked to describe the same demos (see load_inputs)."""
    names: list            # demo names, (N,)
    demos: list            # gib.io.load_demos' per-demo dicts (obs only where a method needs them)
    z: np.ndarray          # (sum T_i, latent_dim) BED latents, float64
    w: np.ndarray          # (N,) BED's w
    w_binary: np.ndarray   # (N,) BED's rounded w, int
    B: np.ndarray          # (N, k, 2) subtask bounds [start, end) inside each demo
    starts: np.ndarray     # (N,) each demo's first row (gib.io.demo_starts)
    ends: np.ndarray       # (N,) episode ends
    present: np.ndarray    # (N, k) bool: the subtask has steps
    subtask_names: list
    operators: list        # "expert" / "lay" / "lay_1".. / None per demo
    has_gt: bool           # every demo has gt_subtask_good
    gt_good: np.ndarray    # (N, k) 1 good, 0 bad, -1 never attempted (all -1 without ground truth)
    gt_errors: list        # (N, k) error kind names, "" where none
    cache: dict = field(default_factory=dict)   # gib_scored's results
    bed_run_id: str | None = None               # --bed's run_id (02), where it has one
    pool: list = field(default_factory=list)    # --bed-pool: [(path, z, w_binary)] of the other BED runs


def load_inputs(args) -> Inputs:
    needs_obs = args.method in ("deminf", "s2i") or (args.method == "lof" and args.lof_features == "state")
    obs_keys = []
    if needs_obs:
        obs_keys, left_out = lowdim_keys(args.data)
        if not obs_keys:
            raise UserError(f"{args.data}: obs has no low-dim key (one vector per step), which {args.method} embeds")
        print(f"{args.method}: " + describe_keys(obs_keys, left_out))
    D = load_demos(args.data, obs_keys=obs_keys)
    names, demos = D["demo_names"], D["demos"]
    T = np.array([len(dm["actions"]) for dm in demos], dtype=np.int64)
    ends = episode_ends(T)
    bed = load_bed_run(args.bed, args.data, names, ends)
    seg = load_npz_as(SEGMENTS, args.segments, "03_segment.py", context=dict(lengths=T, names=names))
    check_demo_names(names, seg["demo_names"], args.data, args.segments)
    B, N, k = seg["bounds"].astype(np.int64), len(T), seg["k"]
    has_gt = all(dm["gt_subtask_good"] is not None and len(dm["gt_subtask_good"]) == k for dm in demos)
    return Inputs(
        bed_run_id=bed["run_id"],
        names=names, demos=demos, z=np.asarray(bed["z"], dtype=np.float64), w=np.asarray(bed["w"]),
        w_binary=np.asarray(bed["w_binary"]).astype(int), B=B, starts=demo_starts(ends), ends=ends,
        present=B[:, :, 1] > B[:, :, 0], subtask_names=[str(s) for s in seg["subtask_names"]],
        operators=[dm["operator"] for dm in demos], has_gt=has_gt,
        gt_good=np.stack([np.asarray(dm["gt_subtask_good"], int) for dm in demos]) if has_gt else np.full((N, k), -1),
        gt_errors=[list(dm["gt_errors"] or [""] * k) for dm in demos] if has_gt else [[""] * k] * N)


def load_bed_run(path, data_path, names, ends) -> dict:
    """One 02_bed.py run (--bed or a --bed-pool member), checked against the demos of data_path."""
    bed = load_npz_as(BED, path, "02_bed.py")
    check_bed_pair_of(path, bed)
    check_demo_names(names, bed["demo_names"], data_path, path)
    if len(bed["episode_ends"]) != len(ends) or np.any(bed["episode_ends"] != ends):
        raise UserError(f"{path} latents do not match the demo lengths in {data_path}: rerun 02_bed.py")
    return bed


def load_pool(args, x: Inputs) -> list:
    """--bed-pool's BED runs, each checked as --bed is (load_bed_run), none the same run twice:
    [(path, z, w_binary)]."""
    pool, run_ids = [], {x.bed_run_id: str(args.bed)} if x.bed_run_id else {}
    for path in args.bed_pool or []:
        if Path(path).resolve() == Path(args.bed).resolve() or any(Path(path).resolve() == Path(p).resolve() for p, _, _ in pool):
            raise UserError(f"--bed-pool {path} is given twice (or is --bed itself): pool different BED runs")
        bed = load_bed_run(path, args.data, x.names, x.ends)
        run_id = bed["run_id"]
        if run_id in run_ids:
            raise UserError(f"--bed-pool {path} is the same BED run as {run_ids[run_id]} (run_id "
                            f"{run_id[:12]}): pool runs of different 02_bed.py --seed")
        if run_id:
            run_ids[run_id] = str(path)
        check_same_settings(args.bed, path)
        pool.append((str(path), np.asarray(bed["z"], dtype=np.float64), np.asarray(bed["w_binary"]).astype(int)))
    return pool


SEED_ONLY = ("seed", "data", "out", "figures", "threads", "pool_seeds")   # what may differ between pooled runs


def check_same_settings(bed_path, pool_path):
    """Runs are pooled only if 02 trained them with the same settings but the seed: where both checkpoints
    lie beside their .npz, their stored 02 arguments must agree (a stale bed_s1.npz of another --m must
    not be pooled with a new bed.npz)."""
    from gib.nets import _load_ck

    pts = [Path(bed_path).with_suffix(".pt"), Path(pool_path).with_suffix(".pt")]
    if not all(pt.is_file() for pt in pts):
        return
    a, b = ({k: v for k, v in (_load_ck(pt).get("args") or {}).items() if k not in SEED_ONLY} for pt in pts)
    differ = sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))
    if differ:
        raise UserError(f"--bed-pool {pool_path} was trained with other settings than --bed {bed_path} ("
                        + ", ".join(f"{k} {b.get(k)} vs {a.get(k)}" for k in differ[:3])
                        + "): rerun 02_bed.py, which trains the pool runs with --bed's settings")


def check_bed_pair_of(bed_path, bed):
    """Where 02's checkpoint lies beside --bed, it must come from the same run as --bed (run id).
    Without it the latents alone are used (a bed.npz made by other means has no checkpoint)."""
    from gib.nets import bed_checkpoint_run_id, check_bed_pair

    pt = Path(bed_path).with_suffix(".pt")
    if pt.is_file():
        npz_id = bed["run_id"]
        check_bed_pair(bed_path, npz_id, bed_checkpoint_run_id(pt), pt)


def print_gaussians(x: Inputs, args, gaussians):
    """04's log of GiB's Gaussians (Eq. 5): how many w = 1 demos, and |X^j| and cond(Sigma^j) of each."""
    print(f"GiB ({args.scoring_label}): Gaussians from the {int(x.w_binary.sum())}/{len(x.names)} demos "
          f"with w = 1 (latent size {x.z.shape[1]})" + (f"; pooled with {len(x.pool)} more BED runs, w = 1 demos "
          + ", ".join(str(int(wb.sum())) for _, _, wb in x.pool) if x.pool else ""))
    for j, per_phase in enumerate(gaussians):
        for b, g in enumerate(per_phase):
            where = x.subtask_names[j] + (f" {b + 1}/{len(per_phase)}" if len(per_phase) > 1 else "")
            print(f"  {where:<12} |X^j| = {g['n']:>6}  cond(Sigma^j) = {g['cond']:.3g}  "
                  f"eigenvalues floored: {g['n_floored']} {g['note']}")


def rho_arg(v: str):
    if v == "auto":
        return v
    try:
        return int(v)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{v!r} is neither an integer nor 'auto'") from None


def build_parser(methods) -> argparse.ArgumentParser:
    """04's flags. With none at all it builds the default GiB mask of the default data set, the crowd:
    --scoring robust, BED runs pooled (--bed-pool auto), rho by Otsu's rule (--rho auto)."""
    p = argparse.ArgumentParser(
        description="Stage 04: GiB subtask scores (Eq. 4-6) and the beta mask of Eq. 2, or a baseline's mask.",
        formatter_class=HelpFormatter)
    p.add_argument("--method", default="gib", choices=methods, help="which mask to make")
    p.add_argument("--paper", action="store_true",
                   help="the paper's GiB exactly: --scoring paper --bed-pool none (Eq. 4-6 on one BED run); rho "
                        f"given by --rho, or by --rho auto's rule ({PAPER_RHO_RULE} for the paper's scores)")
    p.add_argument("--rho", type=rho_arg, default="auto",
                   help="number of subtasks to remove (Eq. 2), or 'auto': a label-free rule, needing no labels "
                        "and no policy (--rho-rule says which)")
    p.add_argument("--rho-rule", default=None, choices=list(RHO_RULES),
                   help=f"--rho auto's rule (default {RHO_RULES[0]}" + (", for --paper too" if PAPER_RHO_RULE == RHO_RULES[0] else
                        f"; with --paper {PAPER_RHO_RULE}") + ", chosen on held-out collections: measurements/paper_row/): 'otsu' sums the upper classes of Otsu's split "
                        "of each subtask's log scores (gib.scoring.otsu_rho; docs/rho_rule.md); 'tolerance' counts "
                        "the subtasks above a tolerance from the w = 1 demos' out-of-sample scores "
                        "(gib.scoring.label_free_rho; the expert-rich set's)")
    p.add_argument("--summarize", metavar="DIR", default=None,
                   help="instead of scoring: tabulate DIR/detect_<method>.json of every method (with the "
                        "recall of each error kind) into DIR/detection.md")
    p.add_argument("--data", default="data/demos.hdf5", help="demonstrations (01_collect.py)")
    p.add_argument("--bed", default=None, help="BED latents z and weights w (02_bed.py; default: bed.npz beside --data, "
                   "bed_<variant>.npz for data/demos_<variant>.hdf5)")
    p.add_argument("--bed-pool", nargs="+", metavar="BED", default=["auto"],
                   help="gib and --rho auto: more BED runs of the same demos, pooled with --bed "
                        "(gib.scoring.pooled_scores; NOT the paper; docs/pooling.md). 'auto': the runs 02_bed.py "
                        f"writes beside --bed by default (seeds {' '.join(map(str, POOL_SEEDS))}, e.g. "
                        f"{bed_run_path('data/bed.npz', POOL_SEEDS[0])}); 'none': --bed alone (the paper); or "
                        "paths. The other methods and the figures' latents use --bed")
    p.add_argument("--segments", default=None, help="subtask bounds (03_segment.py; default: segments.npz beside --data, "
                   "as --bed)")
    p.add_argument("--out", default=None, help="output mask (default: mask_<method>.npz beside --data, with a token for "
                   "each setting that differs from the default, e.g. mask_gib_rho40.npz; gib.names)")
    p.add_argument("--detect-out", default=None,
                   help="detection metrics JSON; default detect_<out stem minus 'mask_'>.json beside --out")
    p.add_argument("--export", default=None, metavar="HDF5|DIR",
                   help="also write the curated data set: a copy of --data holding only the kept steps, one demo "
                        "per run of kept steps, for any learner: a robomimic HDF5 for an HDF5 (gib/export.py), a "
                        "LeRobotDataset folder for a LeRobot folder (gib/lerobot.py; docs/own_data.md)")
    p.add_argument("--figures", default="figures", help="folder for the gib figures ('' to skip them); a variant "
                   "run's default is figures/<mask name>/")
    p.add_argument("--plot-demos", default="auto",
                   help="comma-separated demo names for <figures>/mahalanobis_<demo>.png, or 'auto': "
                        "mahalanobis_contrast.png (the clearest good-vs-bad demo) and mahalanobis_expert.png")
    p.add_argument("--cond-max", type=float, default=1e6,
                   help="gib: cap on the condition number of Sigma^j (eigenvalues floored at max/cond-max)")
    p.add_argument("--scoring", default=None, choices=list(SCORINGS),
                   help=f"gib (default {DEFAULT_SCORING}; with --paper paper): 'paper' is Eq. 4-6 exactly (one Gaussian per subtask, sample mean and "
                        "covariance, a subtask's score its mean d); 'robust' (NOT the paper; docs/scoring.md; "
                        "for data where BED must keep demos with errors, e.g. the crowd) is "
                        "--phases 4 --fit mcd --aggregate p90. The three flags below override the preset")
    p.add_argument("--phases", type=int, default=None,
                   help="gib: Gaussians per subtask, one per equal share of its duration (1 = the paper; default: "
                        "the --scoring preset's, robust 4, paper 1)")
    p.add_argument("--fit", default=None, choices=["sample", "mcd"],
                   help="gib: Eq. 5's mu and Sigma as the sample mean and covariance (the paper) or "
                        "scikit-learn's MinCovDet (robust to the bad steps among the w = 1 demos; default: the "
                        "--scoring preset's, robust mcd, paper sample)")
    p.add_argument("--aggregate", default=None, choices=["mean", "p90", "sum"],
                   help="gib: a subtask's score is the mean d over its steps (the paper) or, as variants "
                        "that are NOT the paper, the 90th percentile or the sum over its steps per "
                        "median good-subtask length (gib.scoring.aggregate_d; default: the --scoring preset's, robust "
                        "p90, paper mean)")
    p.add_argument("--put-back", metavar="KIND", default=None,
                   help="oracle_subtask: keep the bad subtasks of this error kind (the harm study, make harm); "
                        "the mask's method becomes oracle_subtask+KIND")
    p.add_argument("--keep-recoveries", action="store_true",
                   help="gib: keep the recovered tail of each removed subtask (where d(t) is back at its nominal "
                        "level after its peak, gib.recovery) with step weight 1; NOT the paper; off by default")
    p.add_argument("--s2i-good", type=int, default=3,
                   help="s2i: a-priori good demos, drawn from the error-free ones by label (S2I's requirement)")
    p.add_argument("--s2i-steps", type=int, default=1500, help="s2i: training steps of its contrastive encoder")
    p.add_argument("--lof-neighbors", type=int, default=20, help="lof: n_neighbors")
    p.add_argument("--lof-features", default="latent", choices=["latent", "state"],
                   help="lof: per-subtask mean of the BED latents z, or of the standardised low-dim observations")
    p.add_argument("--deminf-steps", type=int, default=1000, help="deminf: VAE training steps")
    p.add_argument("--deminf-chunk", type=int, default=8, help="deminf: action chunk length H")
    p.add_argument("--seed", type=int, default=0, help="seed (deminf's VAEs, gib's MinCovDet, s2i's encoder; s2i's good demos "
                   "are drawn with seed 0 whatever it is)")
    return p


def pool_paths(args) -> list:
    """--bed-pool's paths: 'auto' -> 02's default pool runs beside --bed, 'none' -> []."""
    if args.bed_pool == ["auto"]:
        return [bed_run_path(args.bed, s) for s in POOL_SEEDS]
    if args.bed_pool == ["none"]:
        return []
    if "auto" in args.bed_pool or "none" in args.bed_pool:
        raise UserError(f"--bed-pool {' '.join(args.bed_pool)}: 'auto' and 'none' stand alone, not among paths")
    return list(args.bed_pool)


def resolve_presets(args):
    """--paper, --scoring and --rho-rule resolved: --paper is --scoring paper --bed-pool none (and the paper
    scoring's rho rule under --rho auto); without it, the defaults are the crowd's (robust, pooled, otsu)."""
    overrides = [f"--{k}" for k in ("phases", "fit", "aggregate") if getattr(args, k) is not None] + \
        ["--keep-recoveries"] * bool(args.keep_recoveries)
    if args.paper and (args.scoring not in (None, "paper") or args.bed_pool not in (["auto"], ["none"]) or overrides):
        raise UserError("--paper is --scoring paper --bed-pool none, exactly: drop "
                        + " ".join([f"--scoring {args.scoring}"] * (args.scoring not in (None, "paper"))
                                   + [f"--bed-pool {' '.join(args.bed_pool)}"] * (args.bed_pool not in (["auto"], ["none"]))
                                   + overrides) + " (or drop --paper)")
    paper = args.paper or (args.scoring == "paper" and args.bed_pool == ["none"] and not overrides)
    args.scoring = args.scoring or ("paper" if args.paper else DEFAULT_SCORING)
    args.bed_pool = ["none"] if args.paper else args.bed_pool
    if args.rho != "auto" and args.rho_rule is not None:
        raise UserError(f"--rho-rule {args.rho_rule} sets rho under --rho auto; it cannot change --rho {args.rho}")
    args.rho_rule = args.rho_rule or (PAPER_RHO_RULE if paper else RHO_RULES[0])
    args.scoring_label = scoring.resolve_scoring(args)
    args.paper = paper
    return paper


def variant(args, parser, paper: bool) -> str:
    """This run's name tokens (gib.names): the settings that differ from the default run, with the
    presets collapsed (--paper and --scoring paper --bed-pool none give the same name, 'paper'), and the
    settings the chosen method never reads left out."""
    n = argparse.Namespace(**vars(args))
    uses_scores = args.method == "gib" or args.rho == "auto"
    preset = SCORINGS[args.scoring]
    n.paper = paper and uses_scores
    n.scoring = None if paper or args.scoring == DEFAULT_SCORING or not uses_scores else args.scoring
    n.bed_pool = ["auto"] if paper or not uses_scores else args.bed_pool
    for key, value in preset.items():
        if not uses_scores or getattr(args, key) == value:
            setattr(n, key, None)
    if not uses_scores:
        n.cond_max, n.seed = parser.get_default("cond_max"), (args.seed if args.method in ("deminf", "s2i") else 0)
    if args.rho != "auto" or args.rho_rule == (PAPER_RHO_RULE if paper else RHO_RULES[0]):
        n.rho_rule = None
    if args.method not in RHO_METHODS and args.rho != "auto":   # all, oracle, oracle_subtask and bed ignore rho
        n.rho = "auto"
    for prefix in ("lof", "deminf", "s2i"):   # a baseline's own flags, where that baseline runs
        if args.method != prefix:
            for dest in [a.dest for a in parser._actions if a.dest.startswith(prefix + "_")]:
                setattr(n, dest, parser.get_default(dest))
    if isinstance(args.bed_pool, list) and args.bed_pool not in (["auto"], ["none"]) and uses_scores:
        n.bed_pool = ["pool" + names.safe("-".join(Path(p).stem for p in args.bed_pool))]
    skip = ("method", "data", "bed", "segments", "out", "detect_out", "export", "figures", "plot_demos", "summarize",
            "put_back", "keep_recoveries", "scoring_label")
    home = Path(args.data).parent
    pool = [p for p in args.bed_pool if p not in ("auto", "none")] if uses_scores else []
    away = [names.elsewhere(p, home, base) for p, base in [(args.bed, "bed"), (args.segments, "segments")]
            + [(p, "pool") for p in pool]]   # an input outside --data's folder: its own token
    return names.join([names.suffix_of(args.data, "demos"), names.suffix_of(args.bed, "bed"),
                       names.suffix_of(args.segments, "segments")], [*names.tokens(parser, n, skip), *away])


def validate(args, parser=None):
    """Every flag and every output path, before any work; returns (mask name, out, detect_out, figure paths)."""
    if args.put_back and args.method != "oracle_subtask":
        raise UserError(f"--put-back is for --method oracle_subtask (the harm study), not {args.method}")
    if args.keep_recoveries and args.method != "gib":
        raise UserError(f"--keep-recoveries is for --method gib (it reads GiB's d(t)), not {args.method}")
    name = args.method + (f"+{args.put_back}" if args.put_back else "") + ("+recoveries" * args.keep_recoveries)
    if args.out == "" or args.detect_out == "":
        raise UserError(f"--{'out' if args.out == '' else 'detect-out'} is empty: give a file path (or leave the "
                        "flag out for its default)")
    data = Path(args.data)
    args.bed = args.bed or str(data.parent / f"bed{names.suffix_of(data, 'demos')}.npz")
    args.segments = args.segments or str(data.parent / f"segments{names.suffix_of(data, 'demos')}.npz")
    check_range("cond_max", args.cond_max, 1.0, lo_open=True)
    if args.rho != "auto":
        check_range("rho", args.rho, 0, what="the number of subtasks to remove")
    paper = resolve_presets(args)
    for flag, hi in (("phases", 64), ("lof_neighbors", 10**4), ("deminf_steps", 10**6), ("deminf_chunk", 256),
                     ("s2i_good", 10**4), ("s2i_steps", 10**6)):
        check_range(flag, getattr(args, flag), 1, hi)
    tag = args.variant = variant(args, parser or build_parser(["gib"]), paper)
    out = Path(args.out if args.out is not None else data.parent / f"mask_{names.safe(name)}{'_' * bool(tag)}{tag}.npz")
    stem = out.stem[5:] if out.stem.startswith("mask_") else out.stem
    detect_out = Path(args.detect_out or out.parent / f"detect_{stem}.json")
    args.figures = names.figures_folder("figures", args.figures, out.stem, "mask_" + name, out)
    # the pool only matters where GiB's scores do: the gib mask, or rho set from them
    args.bed_pool = pool_paths(args) if args.method == "gib" or args.rho == "auto" else []
    for p in args.bed_pool if Path(args.bed).is_file() else []:  # (a missing --bed is named first, by load_inputs)
        if not Path(p).is_file():
            raise UserError(f"--bed-pool {p} not found: run 02_bed.py (it trains the pool runs, --pool-seeds, by "
                            f"default) or pass --bed-pool none for one BED run")
    from gib.figures import score_figure_paths

    figs = score_figure_paths(args.figures, args.plot_demos) if args.figures and args.method == "gib" else {}
    from gib.export import check_export_path

    args.export = check_export_path(args.export, args.data)
    pt = Path(args.bed).with_suffix(".pt")
    check_paths({"--data": args.data, "--bed": args.bed, "--segments": args.segments,
                 "the checkpoint beside --bed": pt if pt.is_file() else None,
                 **{f"--bed-pool {p}": p for p in args.bed_pool}},
                {"--out": out, "--detect-out": detect_out, "--export": args.export, **{f"--figures {f.name}": f for f in figs.values()}})
    return name, out, detect_out, figs
