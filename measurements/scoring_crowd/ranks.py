"""Where the partial closes rank among all present subtasks (mean and p90 aggregates, raw and
normalised per subtask). Usage: .venv/bin/python measurements/scoring_crowd/ranks.py DIR ...  (from the repository root; ranks count from 1; labels measure only)"""
import sys, numpy as np
exec(open('measurements/scoring_crowd/variants.py').read().split("def run(D):")[0])
def ranks(D, an):
    class A: pass
    a = A(); a.data=f"{D}/demos.hdf5"; a.bed=f"{D}/bed.npz"; a.segments=f"{D}/reclose/segments.npz"; a.method="gib"; a.lof_features="latent"
    x = sc.load_inputs(a); cond=1e6; N,k,_=x.B.shape; f=AGG[an]
    S=np.full((N,k),np.nan); O=S.copy()
    for j in range(k):
        rows=[np.r_[subtask_rows(x.starts,x.B,i,j)] for i in range(N)]
        kept=[i for i in range(N) if x.w_binary[i]==1 and len(rows[i])]
        mu,_,Si,_=sc.gaussian_of_good_steps(x.z[np.concatenate([rows[i] for i in kept])],cond)
        for i in range(N):
            if len(rows[i]): S[i,j]=f(sc.mahalanobis(x.z[rows[i]],mu,Si))
        for i in kept:
            mu,_,Si,_=sc.gaussian_of_good_steps(x.z[np.concatenate([rows[m] for m in kept if m!=i])],cond); O[i,j]=f(sc.mahalanobis(x.z[rows[i]],mu,Si))
    for nm, s in [("raw",S)] + [("norm",(S-np.nanmedian(O,0))/(1.4826*np.nanmedian(np.abs(O-np.nanmedian(O,0)),0)))]:
        s=np.where(x.present,s,-np.inf); order=np.dstack(np.unravel_index(np.argsort(-s,axis=None),s.shape))[0]
        r=[n for n,(i,j) in enumerate(order, 1) if x.gt_errors[i][j]=='partial_close']
        nb=int(((x.gt_good==0)&x.present).sum())
        print(D.rstrip('/').split('/')[-1], an, nm, 'n_bad',nb,'partial-close ranks', r)
for D in sys.argv[1:]:
    for an in ["mean","p90"]: ranks(D, an)
