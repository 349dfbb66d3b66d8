"""Default output names: a run whose settings differ from the default never overwrites the default's result.

Every stage's default output is named after the settings that differ from the stage's defaults, and after
the variant of the input it reads (issue #49):

    python 04_score.py                 data/mask_gib.npz
    python 04_score.py --rho 40        data/mask_gib_rho40.npz
    python 04_score.py --paper         data/mask_gib_paper.npz
    python 02_bed.py --m 0.5           data/bed_m0.5.npz   (04 --bed data/bed_m0.5.npz -> data/mask_gib_m0.5.npz)
    python 05_train_policy.py --mask data/mask_bed.npz --seed 3      runs/policy_bed_s3.pt
    python 06_eval.py --policy runs/policy_bed_s3.pt                 results/eval_bed_s3.json

A token is the flag and its value (`rho40`, `m0.5`, `config-expert-rich`, `paper`), in the parser's order;
paths, figure folders and other settings that do not change the artifact are not tokens. A name is made
of safe characters only (letters, digits, `.`, `_`, `+`, `-`): text from a file never becomes a path.
An explicit --out is always taken as given.
"""
from __future__ import annotations

import argparse
import hashlib
import re
from pathlib import Path

SAFE = re.compile(r"[^A-Za-z0-9._+\-]")


def safe(text: str, limit: int = 60) -> str:
    """Text as a file-name part: unsafe characters become '-', a long one is cut and hashed."""
    s = re.sub("-+", "-", SAFE.sub("-", str(text))).strip(".-") or "x"
    if len(s) > limit:
        s = s[:limit - 9] + "-" + hashlib.sha256(str(text).encode()).hexdigest()[:8]
    return s


def _value(v) -> str:
    if isinstance(v, (list, tuple)):
        return "-".join(_value(x) for x in v) or "none"
    if isinstance(v, float):
        return f"{v:g}"
    return str(v)


def tokens(parser: argparse.ArgumentParser, args, skip=(), reference=None) -> list:
    """The settings of args that differ from the parser's defaults (or from those of the namespace
    `reference`), as name tokens ('rho40', 'paper').

    skip: dests that never change the artifact (paths, figures, logging). A flag that is True where its
    default is False gives its name alone; a value starting with a digit follows the flag directly
    (rho40), any other after a '-' (config-expert-rich)."""
    out = []
    for a in parser._actions:
        if a.dest in skip or a.dest == "help" or a.default is argparse.SUPPRESS:
            continue
        default = a.default if reference is None else getattr(reference, a.dest, a.default)
        v = getattr(args, a.dest, a.default)
        if v == default or (isinstance(v, (list, tuple)) and isinstance(default, (list, tuple))
                            and list(v) == list(default)):
            continue
        flag = a.dest.replace("_", "-")
        if v is True:
            out.append(safe(flag))
        else:
            text = _value(v)
            out.append(safe(flag + ("" if text[:1].isdigit() else "-") + text))
    return out


def suffix_of(path, base: str) -> str:
    """The variant part of an input's name: data/bed_m0.5.npz with base 'bed' -> '_m0.5'; a file not
    named after base gives its whole stem (foo.npz -> '_foo'); the default name gives ''."""
    stem = Path(path).stem
    if stem == base:
        return ""
    if stem.startswith(base + "_"):
        return "_" + safe(stem[len(base) + 1:], 120)
    return "_" + safe(stem, 120)


def join(suffixes=(), tokens=()) -> str:
    """suffix_token...: the inputs' variant suffixes, each token of them once ('_seed101' of the data and of the
    BED run it made is one), then this run's own setting tokens, always (so `--seed 101` on data/demos_seed101.hdf5
    is bed_seed101_seed101.npz, never the name of a run without that setting)."""
    seen, out = set(), []
    for part in suffixes:
        new = [t for t in str(part).split("_") if t and t not in seen]
        seen.update(new)
        out += new
    return "_".join(out + [t for t in tokens if t])


def path_hash(path) -> str:
    """6 hex digits of the input's resolved path: two inputs of one stem in two folders get two names."""
    return hashlib.sha256(str(Path(path).resolve()).encode()).hexdigest()[:6]


def elsewhere(path, home, base: str) -> str:
    """A token for an input that lies outside `home` (the folder of --data): its stem and a hash of its resolved
    path, so that --bed /tmp/other/bed.npz never gives the name of --bed data/bed.npz; '' inside `home`."""
    p = Path(path)
    if p.parent.resolve() == Path(home).resolve():
        return ""
    return f"{base}-{path_hash(p)}"


def sibling_folder(path, name: str) -> Path:
    """Where a stage writes beside its input's folder: data/mask_gib.npz -> runs/ (data's sibling), and a
    file in any other folder -> that folder (so expert-rich/data/ -> expert-rich/runs/, /tmp/x/ -> /tmp/x/)."""
    parent = Path(path).parent
    return parent.parent / name if parent.name in ("data", "runs") else parent


def figures_folder(default: str, given: str, stem: str, base: str, out=None) -> str:
    """A stage's --figures when it is not given: figures/ for an output in data/ of the default name,
    figures/<stem>/ for a variant's; an output elsewhere (your own data) gets its own, <its folder>/figures/
    (/<stem>/ for a variant), so no run on other data writes over the default run's figures."""
    if given != default:
        return given
    root = Path(default) if out is None or Path(out).parent.resolve() == Path("data").resolve() else \
        Path(out).parent / default
    return str(root if stem == base else root / stem)
