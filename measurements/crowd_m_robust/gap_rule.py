"""A label-free rho candidate tried and rejected on held-out crowd collections 101-103 (m = 0.3 and 0.5,
--scoring robust): rho = the rank after the largest gap in the sorted log subtask scores. Prints the four
largest gaps per collection with precision / recall / F1 had rho stopped there (labels measure only).
Usage (repository root, after run.sh): .venv/bin/python measurements/crowd_m_robust/gap_rule.py /tmp/crowd_m/crowd_s10{1,2,3}/m0.{3,5}"""
import sys, numpy as np, h5py
def gt(demos, names):
    with h5py.File(demos) as f:
        return np.array([np.asarray(f["data"][n].attrs["gt_subtask_good"]) for n in names])
for D in sys.argv[1:]:
    demos = D.rsplit('/m', 1)[0] + '/demos.hdf5' if '/m0' in D else D + '/demos.hdf5'
    mk = np.load(D + '/mask_gib.npz'); names = [str(n) for n in mk['demo_names']]
    s = mk['scores']; g = gt(demos, names); present = np.isfinite(s) & (g >= 0)
    v = s[present]; bad = (g[present] == 0)
    order = np.argsort(-v); ls = np.log(v[order]); gaps = ls[:-1] - ls[1:]
    n = len(v)
    top = np.argsort(-gaps)[:4]
    def f1(r):
        rem = np.zeros(n, bool); rem[order[:r]] = True
        p = (rem & bad).sum() / max(r, 1); rc = (rem & bad).sum() / bad.sum(); return p, rc, 2*p*rc/(p+rc) if p+rc else 0
    print(D, 'n', n, 'bad', bad.sum(), 'rho auto', int(mk['rho']), 'F1 %.2f' % f1(int(mk['rho']))[2])
    for i in top:
        print('   gap after rank %d: log ratio %.3f (%.1f -> %.1f)  P %.2f R %.2f F1 %.2f' % ((i+1, gaps[i], v[order][i], v[order][i+1]) + f1(i+1)))
