"""What phi sees: Eq. 4-6 scoring on other features than BED's z (exploration)."""
import sys, numpy as np
sys.path.insert(0,'.'); sys.path.insert(0,'measurements/scoring_crowd')
import variants as V
from gib.baselines import standardised_states
from sklearn.metrics import roc_auc_score
import sc
def run(D, feat):
    class A: pass
    a=A(); a.data=f"{D}/demos.hdf5"; a.bed=f"{D}/bed.npz"; a.segments=f"{D}/reclose/segments.npz"; a.method="lof"; a.lof_features="state"
    x=sc.load_inputs(a)
    S=standardised_states(x.demos)
    if feat=="state": F=S
    elif feat=="z+state": F=np.concatenate([x.z, S],1)
    else: F=x.z
    orig=sc.load_inputs
    sc.load_inputs=lambda a2: x
    x.z=F
    x2,din,dout=V.step_distances(D)
    sc.load_inputs=orig
    pres=x.present; lab=pres&(x.gt_good>=0); bad=lab&(x.gt_good==0)
    for an in ["mean","p90"]:
        Sc,O,med,mad=V.aggregate(x,din,dout,V.AGG[an])
        rho=int(((O-med)/mad>3)[pres].sum())
        s=np.where(pres,Sc,-np.inf)
        beta=sc.top_rho_beta(s,pres,rho); rem=pres&(beta==0)
        auc=roc_auc_score(bad[lab].astype(int), s[lab])
        kinds={}
        for i,j in zip(*np.nonzero(bad)):
            e=x.gt_errors[i][j]; kinds.setdefault(e,[0,0]); kinds[e][0]+=int(rem[i,j]); kinds[e][1]+=1
        print(f"{D.split('/')[-1]:5s} {feat:8s} {an:5s} dim {F.shape[1]:3d} rho {rho:3d} AUROC {auc:.3f} recall {(rem&bad).sum()/bad.sum():.3f} prec {(rem&bad).sum()/max(1,(rem&lab).sum()):.3f} "+" ".join(f"{e[:7]}={v[0]}/{v[1]}" for e,v in sorted(kinds.items())), flush=True)
for D in sys.argv[2:]:
    for feat in sys.argv[1].split(","):
        run(D, feat)
