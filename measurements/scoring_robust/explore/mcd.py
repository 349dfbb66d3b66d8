"""Phases + MinCovDet fit (exploration): robust mu, Sigma per (subtask, phase) from the w=1 steps."""
import sys, time, numpy as np
sys.path.insert(0,'.'); sys.path.insert(0,'measurements/scoring_crowd')
import variants as V
from gib.io import subtask_rows
from sklearn.metrics import roc_auc_score
from sklearn.covariance import MinCovDet
import sc
def phase_of(T, n): return np.minimum((np.arange(T) * n) // max(T,1), n-1)
def run(D, n, an, support):
    class A: pass
    a=A(); a.data=f"{D}/demos.hdf5"; a.bed=f"{D}/bed.npz"; a.segments=f"{D}/reclose/segments.npz"; a.method="gib"; a.lof_features="latent"
    x=sc.load_inputs(a); f=V.AGG[an]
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
    pres=x.present; lab=pres&(x.gt_good>=0); bad=lab&(x.gt_good==0)
    rho=int(((S-med)/mad>3)[pres].sum())
    s=np.where(pres,S,-np.inf); beta=sc.top_rho_beta(s,pres,rho); rem=pres&(beta==0)
    auc=roc_auc_score(bad[lab].astype(int), s[lab])
    kinds={}
    for i,j in zip(*np.nonzero(bad)):
        e=x.gt_errors[i][j]; kinds.setdefault(e,[0,0]); kinds[e][0]+=int(rem[i,j]); kinds[e][1]+=1
    print(f"{D.split('/')[-1]:5s} MCD ph {n} {an:5s} sup {support} {time.time()-t0:.0f}s rho {rho:3d} nbad {bad.sum()} AUROC {auc:.3f} recall {(rem&bad).sum()/bad.sum():.3f} prec {(rem&bad).sum()/max(1,(rem&lab).sum()):.3f} "+" ".join(f"{e[:7]}={v[0]}/{v[1]}" for e,v in sorted(kinds.items())), flush=True)
if __name__=="__main__":
    for D in sys.argv[4:]:
        for n in map(int,sys.argv[1].split(",")):
            for an in sys.argv[2].split(","):
                for sup in sys.argv[3].split(","): run(D,n,an,None if sup=="None" else float(sup))
