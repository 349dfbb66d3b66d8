"""Mean over collections of explore.py's rows (heldout.md): F1, lowest F1, partial closes and hesitations
found, per method; "one seed (mean of 3)" averages the three single-seed rows of each collection first,
the F1 a user with one BED run gets in expectation. Usage: python measurements/bed_ensemble/summary.py heldout.md"""
import re
import sys
from collections import defaultdict

rows = defaultdict(dict)   # method -> collection -> (F1, pc found, pc total, hes found, hes total, AUROC)
for line in open(sys.argv[1]):
    c = [x.strip() for x in line.strip().strip("|").split("|")]
    if len(c) < 14 or not c[0].startswith("crowd_s"):
        continue
    coll, meth = c[0].split(" ", 1)
    pc, he = (tuple(map(int, x.split("/"))) for x in (c[8], c[9]))
    rows[meth][coll] = (float(c[7]), pc[0], pc[1], he[0], he[1], float(c[4]))
colls = sorted(rows["seed 0"])
single = {coll: tuple(sum(rows[f"seed {b}"][coll][i] for b in range(3)) / 3 for i in range(6)) for coll in colls}
print(f"Over {len(colls)} collections ({', '.join(c[7:] for c in colls)}); F1 of Eq. 2's removals at each method's "
      "label-free rho. Made by summary.py from " + sys.argv[1].split("/")[-1] + ".\n")
print("| method | mean F1 | lowest F1 | mean AUROC | partial closes found | hesitations found |")
print("|---|---|---|---|---|---|")
order = ["seed 0", "seed 1", "seed 2", "one seed (mean of 3)", "seed 0 log(S/tau)", "seed 1 log(S/tau)",
         "seed 2 log(S/tau)", "ens_w", "ens_score", "ens_raw", "ens_both", "ens_both_raw"]
for meth in order:
    r = single if meth.startswith("one seed") else rows.get(meth)
    if not r or set(r) != set(colls):
        continue
    v = [r[c] for c in colls]
    lowest = (min(rows[f"seed {b}"][c][0] for b in range(3) for c in colls) if meth.startswith("one seed")
              else min(x[0] for x in v))
    fmt = (lambda a: f"{a:.1f}") if meth.startswith("one seed") else (lambda a: f"{a:.0f}")
    print(f"| {meth} | {sum(x[0] for x in v) / len(v):.3f} | {lowest:.3f} | {sum(x[5] for x in v) / len(v):.3f} | "
          f"{fmt(sum(x[1] for x in v))}/{sum(x[2] for x in v):.0f} | {fmt(sum(x[3] for x in v))}/{sum(x[4] for x in v):.0f} |")
