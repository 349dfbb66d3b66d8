"""Count the demos with no bad subtask (the Oracle), the bad subtasks and the good subtasks of demos with errors: python count_good_demos.py DEMOS.hdf5"""
import h5py, json, sys, numpy as np
f=h5py.File(sys.argv[1])
good=0; lay=0; bad_sub=0; good_sub_in_bad=0
for n,g in f['data'].items():
    if not n.startswith('demo_'): continue
    gs=json.loads(g.attrs['gt_subtask_good']) if isinstance(g.attrs['gt_subtask_good'], str) else list(g.attrs['gt_subtask_good'])
    gs=[bool(x) for x in gs]
    if all(gs): good+=1
    else: good_sub_in_bad+=sum(gs); bad_sub+=len(gs)-sum(gs)
print(sys.argv[1], 'all-good demos', good, 'bad subtasks', bad_sub, 'good subtasks in bad demos', good_sub_in_bad)
