"""Eq. 4-6 per time phase of each subtask (exploration): steps of subtask j split into n equal-progress phases."""
import sys, numpy as np
sys.path.insert(0,'.'); sys.path.insert(0,'measurements/scoring_crowd'); sys.path.insert(0,'measurements/scoring_robust/explore')
import variants as V
from gib.io import subtask_rows
import common as C
import sc
COND=1e6
def phase_of(T, n):
    return np.minimum((np.arange(T) * n) // max(T,1), n-1)
def dists(x, n):
    N,k,_=x.B.shape; din={}; dout={}
    for j in range(k):
        rows=[np.r_[subtask_rows(x.starts,x.B,i,j)] for i in range(N)]
        ph=[phase_of(len(r),n) for r in rows]
        kept=[i for i in range(N) if x.w_binary[i]==1 and len(rows[i])]
        for i in range(N):
            if len(rows[i]): din[i,j]=np.zeros(len(rows[i]))
        for i in kept: dout[i,j]=np.zeros(len(rows[i]))
        for b in range(n):
            X=x.z[np.concatenate([rows[i][ph[i]==b] for i in kept])]
            mu,_,Si,_=sc.gaussian_of_good_steps(X,COND)
            for i in range(N):
                if len(rows[i]): m=ph[i]==b; din[i,j][m]=sc.mahalanobis(x.z[rows[i][m]],mu,Si)
            for i in kept:
                X=x.z[np.concatenate([rows[q][ph[q]==b] for q in kept if q!=i])]
                mu,_,Si,_=sc.gaussian_of_good_steps(X,COND)
                m=ph[i]==b; dout[i,j][m]=sc.mahalanobis(x.z[rows[i][m]],mu,Si)
    return din,dout
def run(D, n, aggs):
    x=C.inputs(sc, D, "gib", "latent")
    din,dout=dists(x,n)
    for an in aggs:
        Sc,O,med,mad=V.aggregate(x,din,dout,V.AGG[an])
        rho=int(((O-med)/mad>3)[x.present].sum())
        print(f"{D.split('/')[-1]:5s} phases {n} {an:5s} rho {rho:3d} nbad {C.labels(x)[2].sum()} {C.detection(sc, x, Sc, rho)}", flush=True)
if __name__=="__main__":
    for D in sys.argv[2:]:
        for n in map(int,sys.argv[1].split(",")):
            run(D,n,["mean"])
