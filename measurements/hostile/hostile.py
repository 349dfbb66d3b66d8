"""Hostile-input cases over the six stages (issue #34): each case spoils a fresh copy of a good workspace,
runs one stage as a subprocess, and is *clean* when
  1. the exit status is nonzero,
  2. stderr is one line with no traceback,
  3. every file that existed before is byte-identical afterwards and no file was added.

The cases are the ones the issue names (its classes 1-6 and the minor list) and further ones of this study
(`new`). The stages under test come from --repo, so the same cases can be run against an older commit:

    .venv/bin/python measurements/hostile/hostile.py                         # this checkout
    git worktree add /tmp/old 8280712 && .venv/bin/python measurements/hostile/hostile.py --repo /tmp/old

Writes a table (id, class, clean or why not) to stdout; `--out F` also writes it to F.
The workspace is made by --repo's own stages on tests/synthetic.py's tiny data (about 30 s).
"""
from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
sys.path.insert(0, str(ROOT / "tests"))
from hostile_cases import CASES, ISSUE_50, make_workspace, run, snapshot  # noqa: E402

def check(ws: Path, r, before) -> str:
    err = r.stderr.strip().splitlines()
    if r.returncode == 0:
        return "accepted (exit 0)"
    if "Traceback" in r.stderr:
        return "traceback: " + (err[-1][:100] if err else "")
    if len(err) != 1:
        return f"{len(err)} stderr lines: " + " | ".join(x[:60] for x in err[:3])
    after = snapshot(ws)
    if after != before:
        changed = sorted(k for k in set(before) | set(after) if before.get(k) != after.get(k))
        return "workspace changed: " + ", ".join(changed[:4])
    return "clean: " + err[0].split("error: ", 1)[-1]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repo", default=str(ROOT), help="checkout whose stages are tested")
    ap.add_argument("--only", default="", help="run the cases whose id contains this")
    ap.add_argument("--start", default="", help="start at this case id")
    ap.add_argument("--out", default=None, help="also write the table here")
    a = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="hostile_"))
    base = tmp / "base"
    make_workspace(a.repo, base)
    rows, n_clean, n_other = [], 0, 0
    cases = [c for c in CASES if a.only in c[0]]
    if a.start:
        cases = cases[[c[0] for c in cases].index(a.start):]
    for case in cases:
        cid, cls, script, spoil, argv, expect = case[:6]
        env = case[6] if len(case) > 6 else None
        ws = tmp / cid
        shutil.copytree(base, ws, symlinks=True)
        spoil(ws)
        before = snapshot(ws)
        try:
            r = run(a.repo, ws, script, argv, env=env, timeout=600)
            res = check(ws, r, before)
            if res.startswith("clean") and expect not in res:
                res = "clean, another reason: " + res[7:]   # refused cleanly, by a check before the one named
                n_other += 1
        except subprocess.TimeoutExpired:
            res = "timeout"
        n_clean += res.startswith("clean")
        rows.append(f"| {cid} | {cls} | {res.replace('|', '/')} |")
        print(rows[-1], flush=True)
        shutil.rmtree(ws, ignore_errors=True)
    head = ["| case | class | result |", "|---|---|---|"]
    tail = (f"\n{n_clean} of {len(cases)} clean (repo {a.repo}); {n_clean - n_other} of them refused by the check "
            f"the case names, {n_other} by an earlier one")
    by_id = {r.split(" | ")[0][2:]: r for r in rows}
    classes = ["", "Issue #50's classes (each case's refusal above; every file byte-identical, none added):", "",
               "| class | cases | clean by the check named |", "|---|---|---|"]
    for name, ids in ISSUE_50.items():
        ran = [by_id[i] for i in ids if i in by_id]
        classes.append(f"| {name} | {len(ran)} | {sum(' | clean: ' in r for r in ran)} |")
    print(tail + "\n".join(classes))
    if a.out:
        Path(a.out).write_text("\n".join(head + rows) + "\n" + tail + "\n" + "\n".join(classes) + "\n")
    shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
