"""Phases + trimming of the fit set (exploration)."""
import sys, numpy as np
sys.path.insert(0,'.'); sys.path.insert(0,'measurements/scoring_crowd'); sys.path.insert(0,'measurements/scoring_robust/explore')
import variants as V
from gib.io import subtask_rows
import common as C
import sc
COND=1e6
def phase_of(T, n): return np.minimum((np.arange(T) * n) // max(T,1), n-1)
def fit(x, rows, ph, fitset, n, targets):
    """per-step d for each i in targets against phase Gaussians fitted on fitset minus i (if i in fitset)."""
    out={}
    for b in range(n):
        Xall=[x.z[rows[i][ph[i]==b]] for i in fitset]
        Xcat=np.concatenate(Xall)
        mu,_,Si,_=sc.gaussian_of_good_steps(Xcat,COND)
        for i in targets:
            m=ph[i]==b
            if i in fitset:
                X=np.concatenate([Xall[q] for q,ii in enumerate(fitset) if ii!=i])
                mu2,_,Si2,_=sc.gaussian_of_good_steps(X,COND)
                dl=sc.mahalanobis(x.z[rows[i][m]],mu2,Si2)
            else: dl=None
            din=sc.mahalanobis(x.z[rows[i][m]],mu,Si)
            o=out.setdefault(i,[np.zeros(len(rows[i])),np.zeros(len(rows[i]))])
            o[0][m]=din; o[1][m]=din if dl is None else dl
    return out
def scores(x, n, f, trim):
    N,k,_=x.B.shape
    S=np.full((N,k),np.nan); O=S.copy(); med=np.zeros(k); mad=np.zeros(k); ntrim=[]
    for j in range(k):
        rows=[np.r_[subtask_rows(x.starts,x.B,i,j)] for i in range(N)]
        ph=[phase_of(len(r),n) for r in rows]
        fitset=[i for i in range(N) if x.w_binary[i]==1 and len(rows[i])]
        pres=[i for i in range(N) if len(rows[i])]
        for r in range(trim+1):
            out=fit(x,rows,ph,fitset,n,pres)
            loo=np.array([f(out[i][1]) for i in fitset]); md=np.median(loo); ma=1.4826*np.median(np.abs(loo-md))
            if r==trim: break
            new=[i for i,l in zip(fitset,loo) if l<=md+3*ma]
            if new==fitset: break
            fitset=new
        ntrim.append(sum(1 for i in range(N) if x.w_binary[i]==1 and len(rows[i]))-len(fitset))
        for i in pres: S[i,j]=f(out[i][0]); O[i,j]=f(out[i][1])
        med[j]=md; mad[j]=ma
    return S,O,med,mad,ntrim
def run(D, n, an, trim, tag=""):
    x=C.inputs(sc, D, "gib", "latent")
    S,O,med,mad,ntrim=scores(x,n,V.AGG[an],trim)
    rho=int(((O-med)/mad>3)[x.present].sum())
    print(f"{D.split('/')[-1]:5s} ph {n} {an:5s} trim {trim} ntrim {ntrim} rho {rho:3d} nbad {C.labels(x)[2].sum()} {C.detection(sc, x, S, rho)}", flush=True)
if __name__=="__main__":
    ns=list(map(int,sys.argv[1].split(","))); ans=sys.argv[2].split(","); trims=list(map(int,sys.argv[3].split(",")))
    for D in sys.argv[4:]:
        for n in ns:
            for an in ans:
                for t in trims: run(D,n,an,t)
