"""Phases + MinCovDet fit (exploration): robust mu, Sigma per (subtask, phase) from the w=1 steps."""
import sys, time, numpy as np
sys.path.insert(0,'.'); sys.path.insert(0,'measurements/scoring_crowd'); sys.path.insert(0,'measurements/scoring_robust/explore')
import variants as V
from gib.io import subtask_rows
import common as C
from sklearn.covariance import MinCovDet
import sc
def phase_of(T, n): return np.minimum((np.arange(T) * n) // max(T,1), n-1)
def run(D, n, an, support):
    x=C.inputs(sc, D); f=V.AGG[an]
    N,k,_=x.B.shape; S=np.full((N,k),np.nan); med=np.zeros(k); mad=np.zeros(k)
    t0=time.time()
    for j in range(k):
        rows=[np.r_[subtask_rows(x.starts,x.B,i,j)] for i in range(N)]
        ph=[phase_of(len(r),n) for r in rows]
        fitset=[i for i in range(N) if x.w_binary[i]==1 and len(rows[i])]
        d={i:np.zeros(len(rows[i])) for i in range(N) if len(rows[i])}
        for b in range(n):
            X=np.concatenate([x.z[rows[i][ph[i]==b]] for i in fitset]).astype(np.float64)
            mcd=MinCovDet(support_fraction=support, random_state=0).fit(X)
            Si=np.linalg.pinv(mcd.covariance_)
            for i in d:
                m=ph[i]==b; d[i][m]=sc.mahalanobis(x.z[rows[i][m]],mcd.location_,Si)
        for i in d: S[i,j]=f(d[i])
        v=S[fitset,j]; med[j]=np.median(v); mad[j]=1.4826*np.median(np.abs(v-med[j]))
    rho=int(((S-med)/mad>3)[x.present].sum())
    print(f"{D.split('/')[-1]:5s} MCD ph {n} {an:5s} sup {support} {time.time()-t0:.0f}s rho {rho:3d} nbad {C.labels(x)[2].sum()} {C.detection(sc, x, S, rho)}", flush=True)
if __name__=="__main__":
    for D in sys.argv[4:]:
        for n in map(int,sys.argv[1].split(",")):
            for an in sys.argv[2].split(","):
                for sup in sys.argv[3].split(","): run(D,n,an,None if sup=="None" else float(sup))
