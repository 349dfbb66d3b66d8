"""What the schema checks (gib/schema.py, issue #50) cost each stage's reads on the default data.

Each artifact is read twice, the best of --repeats runs each: by the reader the stages use (its schema
checks included) and plainly (h5py, np.load, json, torch.load, no checks). The difference is the checks'
cost. A stage's cost is the sum over the artifacts it reads.

    make data/mask_gib.npz        # the default data set: demos, three BED runs, segments, the GiB mask
    .venv/bin/python 05_train_policy.py --steps 2 --out /tmp/p2.pt            # a checkpoint of the default size
    .venv/bin/python 06_eval.py --policy /tmp/p2.pt --episodes 1 --out /tmp/e2.json
    .venv/bin/python measurements/hostile/schema_time.py --policy /tmp/p2.pt --eval /tmp/e2.json
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from collections import Counter
from pathlib import Path

import h5py
import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))
from gib import io  # noqa: E402
from gib.diffusion import DiffusionPolicy, Normalizer, PolicyConfig, check_checkpoint  # noqa: E402
from gib.nets import bed_checkpoint_run_id  # noqa: E402
from gib.report import load_results  # noqa: E402
from gib.schema import BED, SEGMENTS, check_weights_fit, load_npz_as  # noqa: E402


def check_policy(ck, path):
    """What load_policy checks before it builds the policy: the fields, then the weights on the meta device."""
    check_checkpoint(ck, path)
    cfg = PolicyConfig.from_dict(ck["config"])
    norms = Normalizer.from_state_dict(ck["obs_norm"]), Normalizer.from_state_dict(ck["act_norm"])
    check_weights_fit(lambda: DiffusionPolicy(cfg, *norms).net, ck["ema_state_dict"], str(path), "")


def best(fn, repeats):
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


def plain_h5(path):
    with h5py.File(path, "r") as f:
        for n in f["data"]:
            g = f["data"][n]
            g["actions"][()]
            [g["obs"][k][()] for k in g["obs"]]
            if "states" in g:
                g["states"][()]
            if "datagen_info/subtask_term_signals" in g:
                [v[()] for v in g["datagen_info/subtask_term_signals"].values()]
            dict(g.attrs)
        dict(f["data"].attrs)


def plain_npz(path):
    with np.load(path) as f:
        {k: f[k] for k in f.files}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default="data", help="the folder of the default data set")
    ap.add_argument("--policy", required=True, help="a checkpoint of 05 (the default size)")
    ap.add_argument("--eval", required=True, help="an evaluation JSON of 06")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--out", default="measurements/hostile/schema_time.md")
    a = ap.parse_args()
    d = Path(a.data)
    demos = io.load_demos(d / "demos.hdf5")
    T = [len(x["actions"]) for x in demos["demos"]]
    names = demos["demo_names"]
    ck = torch.load(a.policy, map_location="cpu", weights_only=True)

    rows = {   # artifact: (checked read, plain read)
        "demos.hdf5": (lambda: io.load_demos(d / "demos.hdf5"), lambda: plain_h5(d / "demos.hdf5")),
        "bed.npz (one run)": (lambda: load_npz_as(BED, d / "bed.npz", "02_bed.py"), lambda: plain_npz(d / "bed.npz")),
        "bed.pt (one run)": (lambda: bed_checkpoint_run_id(d / "bed.pt"), lambda: torch.load(d / "bed.pt", weights_only=True)),
        "segments.npz": (lambda: load_npz_as(SEGMENTS, d / "segments.npz", "03_segment.py",
                                             context=dict(lengths=T, names=names)),
                         lambda: plain_npz(d / "segments.npz")),
        "mask_gib.npz": (lambda: io.load_mask(d / "mask_gib.npz"), lambda: plain_npz(d / "mask_gib.npz")),
        "detect_gib.json": (lambda: io.load_detect_report(d / "detect_gib.json", "gib"),
                            lambda: json.loads((d / "detect_gib.json").read_text())),
        "policy checkpoint (fields, and its weights against its config)": (lambda: check_policy(ck, a.policy), lambda: None),
        "eval JSON": (lambda: load_results([Path(a.eval)]), lambda: json.loads(Path(a.eval).read_text())),
    }
    cost, lines = {}, []
    for name, (checked, plain) in rows.items():
        tc, tp = best(checked, a.repeats), best(plain, a.repeats)
        cost[name] = tc - tp
        lines.append(f"| {name} | {tc * 1e3:.1f} | {tp * 1e3:.1f} | {(tc - tp) * 1e3:+.1f} |")
    reads = {"02_bed.py": ["demos.hdf5"], "03_segment.py": ["demos.hdf5"],
             "04_score.py": ["demos.hdf5", *["bed.npz (one run)", "bed.pt (one run)"] * 3, "segments.npz"],
             "05_train_policy.py": ["demos.hdf5", "mask_gib.npz"],
             "06_eval.py": ["policy checkpoint (fields, and its weights against its config)"],
             "04 --summarize (one JSON)": ["detect_gib.json"], "06 --summarize (one JSON)": ["eval JSON"]}
    stage = [f"| {s} | {' + '.join(f'{n} × {x}' if n > 1 else x for x, n in Counter(r).items())} | {sum(cost[x] for x in r) * 1e3:+.1f} |" for s, r in reads.items()]
    sizes = {n: (d / n.split(" ")[0]).stat().st_size >> 10 for n in ("demos.hdf5", "bed.npz", "segments.npz", "mask_gib.npz")}
    text = "\n".join([
        f"Schema checks' cost on the default data ({len(names)} demos, {sum(T)} steps; "
        + ", ".join(f"{n} {kb} KiB" for n, kb in sizes.items()) + f"), best of {a.repeats}, "
        + time.strftime("%Y-%m-%d") + ". Made by `measurements/hostile/schema_time.py`.", "",
        "| artifact | checked read (ms) | plain read (ms) | the checks (ms) |", "|---|---|---|---|", *lines, "",
        "| stage | reads | the checks add (ms) |", "|---|---|---|", *stage, ""])
    Path(a.out).write_text(text)
    print(text)


if __name__ == "__main__":
    main()
