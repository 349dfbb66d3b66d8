"""Read 04's --export with robomimic's own SequenceDataset; check its windows against the mask's kept steps.

Runs in the robosuite environment (robomimic 0.3.0 installed there with --no-deps: its dataset reader needs
only numpy, h5py, torch and tqdm). Nothing of gib/ is imported.

  python check_robomimic.py CURATED.hdf5 MASK.npz [--seq-length 16]

Checks, each printed; exit 1 if one fails:
  - SequenceDataset (all demos, and mask/train, mask/valid) opens the file and counts one window per step
    (robomimic pads sequences at the ends of each demo, so windows = steps);
  - that count equals the mask's kept steps (step_weight > 0) and the file's data.attrs['total'];
  - a window reads: every obs key, actions, rewards and dones have the expected shapes.
"""
import argparse
import sys

import h5py
import numpy as np
import robomimic
import robomimic.utils.obs_utils as ObsUtils
from robomimic.utils.dataset import SequenceDataset


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("curated")
    p.add_argument("mask")
    p.add_argument("--seq-length", type=int, default=16, help="action chunk, as robomimic's Diffusion Policy uses")
    args = p.parse_args()
    with h5py.File(args.curated, "r") as f:
        first = sorted(f["data"].keys())[0]
        keys = [k for k in f["data"][first]["obs"].keys() if f["data"][first]["obs"][k].ndim == 2]
        total = int(f["data"].attrs["total"])
        split = {k: [n.decode() for n in f["mask"][k][()]] for k in f["mask"]} if "mask" in f else {}
        lengths = {n: len(f["data"][n]["actions"]) for n in f["data"]}
    kept = int((np.load(args.mask)["step_weight"] > 0).sum())
    ObsUtils.initialize_obs_utils_with_obs_specs({"obs": {"low_dim": keys}})
    ok = True

    def dataset(filter_key=None):
        return SequenceDataset(hdf5_path=args.curated, obs_keys=keys, dataset_keys=("actions", "rewards", "dones"),
                               frame_stack=1, seq_length=args.seq_length, pad_frame_stack=True, pad_seq_length=True,
                               hdf5_cache_mode="low_dim", filter_by_attribute=filter_key, load_next_obs=True)

    ds = dataset()
    print(f"robomimic {robomimic.__version__} SequenceDataset(seq_length={args.seq_length}): {len(ds)} windows over "
          f"{len(lengths)} demos; the mask keeps {kept} steps; data.attrs['total'] {total}")
    ok &= len(ds) == kept == total
    for key, names in split.items():
        n = len(dataset(key))
        want = sum(lengths[m] for m in names)
        print(f"  filter_by_attribute={key!r}: {n} windows, its demos hold {want} steps")
        ok &= n == want
    item = ds[0]
    shapes = {k: tuple(v.shape) for k, v in item["obs"].items()}
    print(f"  one window: actions {item['actions'].shape}, rewards {item['rewards'].shape}, "
          f"dones {item['dones'].shape}, obs {shapes}")
    ok &= item["actions"].shape[0] == args.seq_length and all(s[0] == args.seq_length for s in shapes.values())
    print("all checks pass" if ok else "A CHECK FAILED")
    sys.exit(0 if ok else 1)


if __name__ == "__main__":
    main()
