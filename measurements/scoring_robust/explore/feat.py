"""What phi sees: Eq. 4-6 scoring on other features than BED's z (exploration)."""
import sys, numpy as np
sys.path.insert(0,'.'); sys.path.insert(0,'measurements/scoring_crowd'); sys.path.insert(0,'measurements/scoring_robust/explore')
import variants as V
from gib.baselines import standardised_states
import common as C
import sc
def run(D, feat):
    x=C.inputs(sc, D, "lof", "state")
    S=standardised_states(x.demos)
    if feat=="state": F=S
    elif feat=="z+state": F=np.concatenate([x.z, S],1)
    else: F=x.z
    orig=sc.load_inputs
    sc.load_inputs=lambda a2: x
    x.z=F
    x2,din,dout=V.step_distances(D)
    sc.load_inputs=orig
    for an in ["mean","p90"]:
        Sc,O,med,mad=V.aggregate(x,din,dout,V.AGG[an])
        rho=int(((O-med)/mad>3)[x.present].sum())
        print(f"{D.split('/')[-1]:5s} {feat:8s} {an:5s} dim {F.shape[1]:3d} rho {rho:3d} {C.detection(sc, x, Sc, rho)}", flush=True)
for D in sys.argv[2:]:
    for feat in sys.argv[1].split(","):
        run(D, feat)
