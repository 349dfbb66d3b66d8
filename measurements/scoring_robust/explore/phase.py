"""Eq. 4-6 per time phase of each subtask (exploration): steps of subtask j split into n equal-progress phases."""
import sys, numpy as np
sys.path.insert(0,'.'); sys.path.insert(0,'measurements/scoring_crowd')
import variants as V
from gib.io import subtask_rows
from sklearn.metrics import roc_auc_score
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
    class A: pass
    a=A(); a.data=f"{D}/demos.hdf5"; a.bed=f"{D}/bed.npz"; a.segments=f"{D}/reclose/segments.npz"; a.method="gib"; a.lof_features="latent"
    x=sc.load_inputs(a)
    din,dout=dists(x,n)
    pres=x.present; lab=pres&(x.gt_good>=0); bad=lab&(x.gt_good==0)
    for an in aggs:
        Sc,O,med,mad=V.aggregate(x,din,dout,V.AGG[an])
        rho=int(((O-med)/mad>3)[pres].sum())
        s=np.where(pres,Sc,-np.inf)
        beta=sc.top_rho_beta(s,pres,rho); rem=pres&(beta==0)
        auc=roc_auc_score(bad[lab].astype(int), s[lab])
        kinds={}
        for i,j in zip(*np.nonzero(bad)):
            e=x.gt_errors[i][j]; kinds.setdefault(e,[0,0]); kinds[e][0]+=int(rem[i,j]); kinds[e][1]+=1
        print(f"{D.split('/')[-1]:5s} phases {n} {an:5s} rho {rho:3d} nbad {bad.sum()} AUROC {auc:.3f} recall {(rem&bad).sum()/bad.sum():.3f} prec {(rem&bad).sum()/max(1,(rem&lab).sum()):.3f} "+" ".join(f"{e[:7]}={v[0]}/{v[1]}" for e,v in sorted(kinds.items())), flush=True)
if __name__=="__main__":
    for D in sys.argv[2:]:
        for n in map(int,sys.argv[1].split(",")):
            run(D,n,["mean"])
