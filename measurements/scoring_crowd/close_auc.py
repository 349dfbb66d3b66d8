"""Within the close subtask only: AUROC of partial closes against good closes for several
aggregates of GiB's per-step d (does phi see what makes a partial close an error?).
Usage (repository root): .venv/bin/python measurements/scoring_crowd/close_auc.py /tmp/close_rule/crowd_s101 ...
"""
import sys, tempfile, numpy as np, subprocess
sys.path.insert(0,'.')
from gib.io import load_demos, demo_starts, episode_ends
from sklearn.metrics import roc_auc_score
tmp = tempfile.mkdtemp()
for s in sys.argv[1:]:
    D=s
    subprocess.run(f".venv/bin/python 04_score.py --bed-pool none --scoring paper --method gib --rho 0 --data {D}/demos.hdf5 --bed {D}/bed.npz --segments {D}/reclose/segments.npz --figures '' --out {tmp}/g.npz > /dev/null", shell=True)
    d=np.load(f'{tmp}/g.npz')['d']; B=np.load(f'{D}/reclose/segments.npz')['bounds']; dm=load_demos(f'{D}/demos.hdf5')
    T=np.array([len(x['actions']) for x in dm['demos']]); st=demo_starts(episode_ends(T))
    y=[]; f={k:[] for k in ['mean','p90','last10','max','len']}
    for i,x in enumerate(dm['demos']):
        g=x['gt_subtask_good'][2]
        if B[i,2,1]>B[i,2,0] and g>=0:
            dd=d[st[i]+B[i,2,0]:st[i]+B[i,2,1]]
            y.append(int(g==0 and x['gt_errors'][2]=='partial_close')); 
            if g==0 and x['gt_errors'][2]!='partial_close': y[-1]=-1
            f['mean'].append(dd.mean()); f['p90'].append(np.percentile(dd,90)); f['last10'].append(dd[-10:].mean()); f['max'].append(dd.max()); f['len'].append(-len(dd))
    y=np.array(y); ok=y>=0
    print(s, 'close: %d partial, %d good'%((y==1).sum(),(y==0).sum()), ' '.join(f"{k} {roc_auc_score(y[ok],np.array(v)[ok]):.2f}" for k,v in f.items()))
