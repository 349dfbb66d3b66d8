"""runs.csv for the ingest scripts: one row per policy, its steps, batch, FLOPs (05's FlopCounterMode count) and
training seconds, read from its checkpoint's meta.

Usage (repository root): .venv/bin/python measurements/runs_csv.py OUT KEYS CKPT_PATTERN EVAL_GLOB EVAL_REGEX
  OUT           the runs.csv to (re)write;
  KEYS          its key columns, comma-separated (e.g. mask,seed): the named groups of EVAL_REGEX;
  CKPT_PATTERN  each policy's checkpoint, a str.format pattern over KEYS (e.g. /work/run/runs/policy_{mask}_s{seed}.pt);
  EVAL_GLOB     the committed evaluations that make the rows, one per policy;
  EVAL_REGEX    pulls the KEYS out of an evaluation's path.
A policy whose checkpoint is absent (trained in an earlier session's folder) keeps its row of the OUT already committed.
"""
import csv
import glob
import os
import re
import sys

import torch

META = ("steps", "batch_size", "flops_per_step", "train_flops", "train_time_s")


def main(out, keys, ckpt_pattern, eval_glob, eval_regex):
    keys = keys.split(",")
    try:
        kept = {tuple(r[k] for k in keys): r for r in csv.DictReader(open(out))}
    except FileNotFoundError:
        kept = {}
    rows = []
    for f in sorted(glob.glob(eval_glob)):
        hit = re.match(eval_regex, f)
        if hit is None:
            sys.exit(f"runs_csv: {f} does not match {eval_regex!r}: rename it <...>_s<seed>.json as the ingest script expects")
        key = hit.groupdict()
        ckpt = ckpt_pattern.format(**key)
        if os.path.exists(ckpt):
            m = torch.load(ckpt, weights_only=True)["meta"]
            rows.append({**key, **{k: m[k] for k in META}, "train_time_s": round(m["train_time_s"])})
        elif tuple(key[k] for k in keys) in kept:
            rows.append(kept[tuple(key[k] for k in keys)])
        else:
            sys.exit(f"runs_csv: {ckpt} is missing and {out} has no row for {f}: pass the folder that trained it")
    with open(out, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=keys + list(META))
        w.writeheader()
        w.writerows(rows)


if __name__ == "__main__":
    main(*sys.argv[1:6])
