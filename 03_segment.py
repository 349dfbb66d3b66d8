"""Stage 03: split every demonstration into its k subtasks (the drawer task's pick, place, close).

Paper: section "Identifying Good Subtasks in Demonstrations", paragraph
"Subtask segmentation". GiB scores subtasks, so each trajectory tau_i is cut into
k segments tau_i^j. The paper uses MimicGen's subtask annotations in simulation
and, on the real robot, "a heuristic-based script to segment demonstrations into
subtasks directly from low-level trajectory data (end-effector poses and gripper
states). The script detects cues such as gripper opening or the end-effector
exceeding a height threshold". Both are here:

  --source heuristic (default)  low-level cues only, usable on any robomimic dataset:
      a "grasp and lift" is a run of steps with the gripper closed on something
            (fingers neither open nor shut empty) during which the end effector
            rises --lift metres above the height where it closed;
      pick  ends when the first grasp-and-lift reaches that height;
      place ends at the release of the last grasp-and-lift;
      close is the rest of the demo, if the fingers close again after that release
            (the push); a demo that ends with the fingers open after the release gave
            up before close: its tail stays in place and close is absent.
  (k = 2, e.g. robosuite's PickPlaceCan with --subtasks pick place: pick as above, place the rest.)
  --source file --bounds CSV    boundaries you already have: a CSV `demo,subtask,start,end`
  --source env                  the simulator's subtask signals stored in the HDF5
      (datagen_info/subtask_term_signals, as MimicGen gives them): subtask j ends
      one step after its signal first turns 1 (searching from the end of j-1), the
      last one at T (gib.io.signal_bounds, which 01_collect.py labels with too).

Every step of a demo belongs to exactly one subtask: the segments tile [0, T).
A subtask that is never reached (an incomplete demo) has start == end == T; the
tail of an incomplete demo belongs to the subtask being attempted.

When the HDF5 has the env signals, the heuristic boundaries are compared with
them (mean absolute error in steps, per subtask and per error kind), printed and
drawn in figures/segments.png. The paper's Limitations warn that retries break a
heuristic segmenter; the per-error-kind table measures where it does.

The subtasks' number and names come from --subtasks, else the HDF5's data.attrs['subtask_names'],
else the drawer task's three.

Reads:  data/demos.hdf5 (01_collect.py, or any robomimic-layout file), --bounds CSV (--source file)
Writes: data/segments.npz  demo_names (N,) str, bounds (N, k, 2) int64 [start, end),
                           k (int), subtask_names (k,) str
        figures/segments.png

Example:
    python 03_segment.py --data data/demos.hdf5 --out data/segments.npz --source heuristic
"""
from __future__ import annotations

import argparse
from pathlib import Path
from collections import defaultdict

import numpy as np

from gib import names
from gib.names import figures_folder
from gib.io import HelpFormatter, UserError, check_paths, check_range, is_lay, load_demos, obs_keys_of, run_cli, save_npz, signal_bounds
from gib.schema import read_bounds_csv

MADE_BY = "01_collect.py"


# ----------------------------------------------------------------------------
# the heuristic script: low-level cues only
# ----------------------------------------------------------------------------
def gripper_width(gripper_qpos: np.ndarray) -> np.ndarray:
    """Finger opening (m): the sum of the absolute finger joint positions."""
    q = np.asarray(gripper_qpos, dtype=np.float64)
    return np.abs(q).sum(axis=1) if q.ndim == 2 else np.abs(q)


def heuristic_bounds(eef_pos, width, open_width, empty_width, lift, k=3, place_rule="last_lift",
                     close_rule="reclose") -> np.ndarray:
    """bounds (k, 2) from the end-effector height and the gripper opening only.

    held[t]   the gripper is closed (width < open_width) but not shut on nothing
              (width > empty_width): it holds something.
    a grasp   a maximal run of held steps [a, b); it is a "grasp and lift" when the
              end effector rises `lift` above its height at the closing, z[a].
    pick      ends one step after the end effector first reaches z[a] + lift in the
              first grasp-and-lift.
    place     ends one step after the release (first not-held step b) of the LAST
              grasp-and-lift: a drop and re-pick stays inside 'place', while holds
              that never lift (pressing on the drawer with closed fingers) are ignored.
              place_rule="first_release" is the naive script instead: place ends at
              the release of the FIRST grasp-and-lift (a drop then ends it early).
    close     is the rest, when the fingers close again (width < open_width) after that release:
              the push of the drawer. If they stay open to the end, the demo gave up after
              the release (a drop or a place outside left as it is): close was never
              attempted, so it is absent and place runs to T, as the labels have it (and
              the env signals, but for a demo that ends holding the broccoli in the drawer).
              close_rule="rest" is the first script instead: close is always the rest, so
              such a demo gets a close "stub" of the few steps after its release.
    k = 2 (a pick-and-place task, e.g. robosuite's PickPlaceCan): pick as above, place the rest.
    Written for these two shapes of task; others need their own cues (--source file or env).
    """
    if k not in (2, 3):
        raise UserError(f"the heuristic segmenter knows pick-place (k=2) and pick-place-close (k=3), not k={k}: "
                        "use --source file (your own bounds) or --source env")
    T = len(width)
    z = np.asarray(eef_pos, dtype=np.float64)[:, 2]
    held = (np.asarray(width) < open_width) & (np.asarray(width) > empty_width)
    bounds = np.full((k, 2), T, dtype=np.int64)

    # the grasps: runs [a, b) of held steps, and which of them lift the object
    edges = np.flatnonzero(np.diff(np.concatenate([[0], held.astype(np.int8), [0]])))
    lifts = []                                   # (first lifted step, release step b)
    for a, b in zip(edges[::2], edges[1::2]):
        up = np.flatnonzero(z[a:b] >= z[a] + lift)
        if len(up):
            lifts.append((a + int(up[0]), int(b)))
    if not lifts:
        bounds[0] = (0, T)                       # never picked: the whole demo is an attempt at pick
        return bounds
    pick_end = lifts[0][0] + 1
    bounds[0] = (0, pick_end)
    if pick_end >= T:
        return bounds
    if k == 2:
        bounds[1] = (pick_end, T)
        return bounds
    release = lifts[-1][1] if place_rule == "last_lift" else lifts[0][1]
    place_end = min(release + 1, T)
    bounds[1] = (pick_end, place_end)
    # Deviation: the paper's cues are "gripper opening" and height; which of them starts 'close'
    # is not given. Here the fingers closing again after the release does (the push), found
    # against the env signals and labels on five collections (docs/data_sets.md).
    if place_end >= T or (close_rule == "reclose" and not np.any(np.asarray(width)[place_end:] < open_width)):
        bounds[1] = (pick_end, T)
        return bounds
    bounds[2] = (place_end, T)
    return bounds


def estimate_widths(widths, open_frac, empty_width):
    """open_width and empty_width for the whole dataset (one gripper, one object)."""
    allw = np.concatenate(widths)
    open_width = open_frac * float(np.percentile(allw, 99))
    if empty_width < 0:
        # Deviation: the paper gives no thresholds. "Shut on nothing" is taken as
        # within 10% of the full opening range above the narrowest opening seen,
        # and only when that narrowest opening is clearly below the common
        # closed-on-object width (else no step counts as shut empty).
        lo = float(np.percentile(allw, 0.5))
        closed = allw[allw < open_width]
        typical_closed = float(np.median(closed)) if len(closed) else lo
        full = float(np.percentile(allw, 99))
        empty_width = lo + 0.1 * (full - lo) if typical_closed - lo > 0.2 * (full - lo) else -np.inf
    return open_width, empty_width


# ----------------------------------------------------------------------------
# comparison with the env signals
# ----------------------------------------------------------------------------
def compare(hb: np.ndarray, eb: np.ndarray):
    """Per subtask: |start error|, |end error| (steps) where both sources have it present; IoU."""
    N, k, _ = hb.shape
    out = []
    for j in range(k):
        both = (hb[:, j, 1] > hb[:, j, 0]) & (eb[:, j, 1] > eb[:, j, 0])
        ds = np.abs(hb[both, j, 0] - eb[both, j, 0])
        de = np.abs(hb[both, j, 1] - eb[both, j, 1])
        inter = np.clip(np.minimum(hb[both, j, 1], eb[both, j, 1]) - np.maximum(hb[both, j, 0], eb[both, j, 0]), 0, None)
        union = np.maximum(hb[both, j, 1], eb[both, j, 1]) - np.minimum(hb[both, j, 0], eb[both, j, 0])
        only_one = int(np.sum((hb[:, j, 1] > hb[:, j, 0]) != (eb[:, j, 1] > eb[:, j, 0])))
        out.append(dict(n=int(both.sum()), mae_start=float(ds.mean()) if both.any() else float("nan"),
                        mae_end=float(de.mean()) if both.any() else float("nan"),
                        iou=float((inter / np.maximum(union, 1)).mean()) if both.any() else float("nan"),
                        presence_mismatch=only_one))
    return out


def demo_groups(demos):
    """Each demo's groups for the per-error-kind table: 'expert', each error kind it contains, or
    'lay, error-free' (a labelled lay demo with no error)."""
    groups = []
    for d in demos:
        kinds = sorted({e for e in (d["gt_errors"] or []) if e})
        if d["operator"] == "expert" or not kinds:
            labelled = d["gt_errors"] is not None
            groups.append(["lay, error-free" if is_lay(d["operator"]) and labelled else d["operator"] or "unlabelled"])
        else:
            groups.append(kinds)
    return groups


def boundary_error_by_group(hb, eb, groups):
    """Mean |heuristic - env| over the k-1 inner boundaries (ends of pick and place), by demo group."""
    N, k, _ = hb.shape
    err = np.abs(hb[:, :k - 1, 1] - eb[:, :k - 1, 1]).astype(float)   # (N, k-1)
    by = defaultdict(list)
    for i, gs in enumerate(groups):
        for g in gs:
            by[g].append(i)
    return {g: dict(n=len(ix), mae=err[ix].mean(axis=0).tolist(), worst=float(err[ix].max())) for g, ix in by.items()}


def print_comparison(subtask_names, stats, by_group, by_group_alt, rule, alt_rule):
    print("\nheuristic vs env signals (steps; demos where both have the subtask):")
    print(f"  {'subtask':<8} {'n':>4} {'MAE start':>10} {'MAE end':>9} {'IoU':>6} {'presence differs':>17}")
    for n, st in zip(subtask_names, stats):
        print(f"  {n:<8} {st['n']:>4} {st['mae_start']:>10.2f} {st['mae_end']:>9.2f} {st['iou']:>6.3f} "
              f"{st['presence_mismatch']:>17}")
    print(f"\nboundary error by demo kind (mean |heuristic - env| of each inner boundary, steps; "
          f"--place-rule {rule}, and {alt_rule} for comparison):")
    print(f"  {'kind':<16} {'n':>3} " + " ".join(f"{'end ' + n:>10}" for n in subtask_names[:-1])
          + f" {'worst':>6} {'end ' + subtask_names[-2] + ' (' + alt_rule + ')':>28} {'worst':>6}")
    for g in sorted(by_group, key=lambda g: (g != "expert", g)):
        b, a = by_group[g], by_group_alt[g]
        print(f"  {g:<16} {b['n']:>3} " + " ".join(f"{m:>10.2f}" for m in b["mae"])
              + f" {b['worst']:>6.0f} {a['mae'][-1]:>28.2f} {a['worst']:>6.0f}")


# ----------------------------------------------------------------------------
# the stage
# ----------------------------------------------------------------------------
def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        description="Stage 03: segment each demo into subtasks [start, end) (GiB, 'Subtask segmentation').",
        formatter_class=HelpFormatter)
    p.add_argument("--data", default="data/demos.hdf5", help="robomimic-layout HDF5 from 01_collect.py")
    p.add_argument("--out", default=None, help="output segments artifact (default: segments.npz beside --data, "
                   "segments_<variant>.npz for data/demos_<variant>.hdf5, with a token per non-default flag, gib.names)")
    p.add_argument("--source", default="heuristic", choices=["heuristic", "env", "file"],
                   help="heuristic: gripper and end-effector-height cues only; env: the HDF5's subtask signals; "
                        "file: your own boundaries (--bounds)")
    p.add_argument("--subtasks", nargs="+", default=None, metavar="NAME",
                   help="the task's subtasks in order; default: the HDF5's data.attrs['subtask_names'], else the "
                        "drawer task's pick place close (the heuristic knows 2: pick place, and 3)")
    p.add_argument("--bounds", default=None, metavar="CSV",
                   help="--source file: a CSV with the header demo,subtask,start,end (steps [start, end) per "
                        "demo and subtask; a subtask without a row is absent)")
    p.add_argument("--lift", type=float, default=0.03,
                   help="heuristic: metres the end effector must rise, gripper closed on the object, to end 'pick'")
    p.add_argument("--open-frac", type=float, default=0.8,
                   help="heuristic: the gripper counts as closed below this fraction of its open width")
    p.add_argument("--empty-width", type=float, default=-1.0,
                   help="heuristic: finger opening (m) below which the gripper is shut on nothing; "
                        "-1 = estimate from the data (see Deviation in the code)")
    p.add_argument("--place-rule", default="last_lift", choices=["last_lift", "first_release"],
                   help="heuristic: 'place' ends at the release of the last grasp-and-lift, or (naive, "
                        "breaks on retries) of the first")
    p.add_argument("--close-rule", default="reclose", choices=["reclose", "rest"],
                   help="heuristic: 'close' is present only if the fingers close again after the place "
                        "release (else the demo gave up and its tail stays in 'place'), or (the first script) "
                        "is always the rest of the demo")
    p.add_argument("--figure", default="figures/segments.png", help="figure path ('' to skip); a variant run's "
                   "default is figures/segments_<variant>.png")
    return p


def default_out(args) -> str:
    """segments<data variant>[_<token>...].npz beside --data (gib.names); --bounds names its CSV's stem."""
    p = build_parser()
    n = argparse.Namespace(**vars(args))
    n.bounds = f"{names.safe(Path(args.bounds).stem)}-{names.path_hash(args.bounds)}" if args.bounds else None
    if args.source != "heuristic":   # the heuristic's own flags, read only by it
        for dest in ("lift", "open_frac", "empty_width", "place_rule", "close_rule"):
            setattr(n, dest, p.get_default(dest))
    tag = names.join([names.suffix_of(args.data, "demos")], names.tokens(p, n, ("data", "out", "figure")))
    return str(Path(args.data).parent / f"segments{'_' * bool(tag)}{tag}.npz")


def main(args):
    if args.out is None:
        args.out = default_out(args)
    if args.figure == "figures/segments.png":   # figures/<out stem>.png; beside an output outside data/ (gib.names)
        folder = figures_folder("figures", "figures", "segments", "segments", args.out)
        args.figure = str(Path(folder) / f"{Path(args.out).stem}.png")
    check_range("lift", args.lift, 0.0, lo_open=True, what="metres")
    check_range("open_frac", args.open_frac, 0.0, 1.0, lo_open=True, hi_open=True)
    if args.empty_width != -1.0:
        check_range("empty_width", args.empty_width, 0.0, what="metres, or -1 to estimate it")
    if (args.source == "file") != (args.bounds is not None):
        raise UserError("--bounds CSV goes with --source file (and --source file needs --bounds)")
    if args.subtasks is not None and len(set(args.subtasks)) != len(args.subtasks):
        raise UserError(f"--subtasks {' '.join(args.subtasks)}: the names must differ")
    check_paths({"--data": args.data, "--bounds": args.bounds}, {"--out": args.out, "--figure": args.figure})
    cues = [] if args.source == "file" else ["robot0_eef_pos", "robot0_gripper_qpos"]
    missing = [c for c in cues if c not in obs_keys_of(args.data, MADE_BY)]
    if missing and args.source == "heuristic":
        raise UserError(f"{args.data} has no obs {' '.join(missing)}, the heuristic's cues (hand position, finger "
                        "opening): pass your own boundaries with --source file --bounds CSV")
    cues = [] if missing else cues              # --source env without the cues: no heuristic to compare with
    D = load_demos(args.data, obs_keys=cues, made_by=MADE_BY)
    names, demos = D["demo_names"], D["demos"]
    subtask_names = list(args.subtasks or D["subtask_names"])
    if args.subtasks is None and not D["has_subtask_names"]:
        print(f"note: {args.data} names no subtasks (data.attrs['subtask_names']): using the drawer task's "
              f"{' '.join(subtask_names)}; pass --subtasks for another task")
    k, N = len(subtask_names), len(names)
    T = [len(d["actions"]) for d in demos]
    have_signals = all(all(s in d["signals"] for s in subtask_names) for d in demos)
    if args.source == "env" and not have_signals:
        raise UserError(f"{args.data} has no datagen_info/subtask_term_signals for {subtask_names}: "
                        "use --source heuristic")

    if not cues:
        widths, open_width, empty_width = None, float("nan"), float("nan")
    else:
        widths = [gripper_width(d["obs"]["robot0_gripper_qpos"]) for d in demos]
        open_width, empty_width = estimate_widths(widths, args.open_frac, args.empty_width)
    alt_rule = "first_release" if args.place_rule == "last_lift" else "last_lift"

    def heuristic(rule):
        return np.stack([heuristic_bounds(d["obs"]["robot0_eef_pos"], w, open_width, empty_width, args.lift, k, rule,
                                          args.close_rule) for d, w in zip(demos, widths)])
    if args.source == "heuristic" and k not in (2, 3):
        raise UserError(f"the heuristic segmenter knows pick-place (k=2) and pick-place-close (k=3), not k={k} "
                        f"({' '.join(subtask_names)}): use --source file (your own bounds) or --source env")
    hb = heuristic(args.place_rule) if cues and k in (2, 3) else None
    eb = np.stack([signal_bounds(d["signals"], subtask_names, t) for d, t in zip(demos, T)]) if have_signals else None
    bounds = {"heuristic": hb, "env": eb}.get(args.source)
    if args.source == "file":
        bounds = read_bounds_csv(args.bounds, names, T, subtask_names)

    # every step in exactly one subtask: the segments tile [0, T)
    for i in range(N):
        if not (bounds[i, 0, 0] == 0 and bounds[i, -1, 1] == T[i] and np.all(bounds[i, 1:, 0] == bounds[i, :-1, 1])):
            fix = ("give every subtask a row, a missing middle one with start == end" if args.source == "file"
                   else "check its subtask signals")
            raise UserError(f"{args.data}: the subtasks of {names[i]} do not tile its {T[i]} steps "
                            f"(bounds {bounds[i].tolist()}): {fix}")

    present = bounds[:, :, 1] > bounds[:, :, 0]
    print(f"{N} demos, k={k} subtasks {subtask_names}, source={args.source}"
          + (f"; gripper open >= {open_width:.4f} m, shut-empty <= {empty_width:.4f} m" if widths else ""))
    print("subtasks present: " + ", ".join(f"{n} {int(present[:, j].sum())}/{N}" for j, n in enumerate(subtask_names)))
    if args.source == "heuristic" and args.close_rule == "reclose" and k == 3:
        placed = present[:, 1]                     # a user's task that pushes with open fingers has no close at all
        if placed.sum() >= 4 and present[placed, 2].mean() < 0.5:
            print(f"note: 'close' is present in only {int(present[placed, 2].sum())} of the {int(placed.sum())} demos "
                  "that reach place: --close-rule reclose expects the fingers to close again for the push; "
                  "if this task closes with open fingers, use --close-rule rest")
    if hb is not None and eb is not None and args.source != "file":
        stats = compare(hb, eb)
        groups = demo_groups(demos)
        by_group = boundary_error_by_group(hb, eb, groups)
        by_group_alt = boundary_error_by_group(heuristic(alt_rule), eb, groups)
        print_comparison(subtask_names, stats, by_group, by_group_alt, args.place_rule, alt_rule)
        if args.figure:
            from gib.figures import plot_segments

            plot_segments(args.figure, names, demos, hb, eb, widths, subtask_names, stats, by_group, by_group_alt,
                          args.place_rule, alt_rule)
            print(f"wrote {args.figure}")
    elif args.figure and args.source != "file":
        print("no env signals in --data: nothing to compare the heuristic with, no figure")

    save_npz(args.out, demo_names=np.array(names, dtype=str), bounds=bounds.astype(np.int64),
             k=np.int64(k), subtask_names=np.array(subtask_names, dtype=str))
    print(f"wrote {args.out}: bounds {bounds.shape}")
    return bounds


if __name__ == "__main__":
    run_cli(main, build_parser())
