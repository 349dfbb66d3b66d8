"""LeRobot itself reads GiB's export (issue #51): every frame and camera loads, the frame count is the mask's
kept steps, and the export's decoded frames equal the source's at the same source index.

Runs in the lerobot venv:
    .lr-venv/bin/python measurements/lerobot/check_export.py --source lr/crowd_lerobot --export lr/curated \
        --mask lr/from_lerobot/mask_gib.npz
"""
from __future__ import annotations

import argparse
import time

import numpy as np
import torch


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--source", required=True)
    ap.add_argument("--export", required=True)
    ap.add_argument("--mask", required=True, help="the mask 04 wrote beside the export")
    ap.add_argument("--samples", type=int, default=50, help="export frames whose decoded images are compared")
    a = ap.parse_args()
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    t = time.time()
    src = LeRobotDataset("gib/crowd", root=a.source, video_backend="pyav")
    out = LeRobotDataset("gib/curated", root=a.export, video_backend="pyav")
    kept = int((np.load(a.mask)["step_weight"] > 0).sum())
    cams = list(out.meta.video_keys)
    print(f"LeRobot loads the export: {out.num_episodes} episodes, {out.num_frames} frames (the mask keeps {kept}: "
          f"{'equal' if out.num_frames == kept else 'DIFFERENT'}), cameras {cams}, features {sorted(out.features)}")
    n_bad, t1 = 0, time.time()
    for i in range(len(out)):   # every frame, every camera, decoded by LeRobot's own reader
        item = out[i]
        n_bad += any(item[c].shape[0] != 3 or not torch.isfinite(item[c]).all() for c in cams)
        n_bad += not (0 <= float(item["beta"]) <= 1)
    print(f"every frame read: {len(out)} frames x {len(cams)} cameras in {time.time() - t1:.0f} s, {n_bad} bad")
    eps = out.meta.episodes
    src_eps = src.meta.episodes
    rng = np.random.default_rng(0)
    worst = 0.0
    for i in rng.choice(len(out), size=min(a.samples, len(out)), replace=False):
        item = out[int(i)]
        e = eps[int(item["episode_index"])]
        s_ep = src_eps[int(e["gib_source_episode"])]
        j = s_ep["dataset_from_index"] + e["gib_source_from_frame"] + int(item["frame_index"])
        ref = src[int(j)]
        assert torch.equal(item["action"], ref["action"]), f"frame {i}: action differs from source frame {j}"
        worst = max(worst, *(float((item[c] - ref[c]).abs().max()) for c in cams))
    print(f"{a.samples} export frames against the source frame at the same source index: actions equal, "
          f"largest decoded-pixel difference {worst:.4f} (0: the same frames)")
    print(f"total {time.time() - t:.0f} s")


if __name__ == "__main__":
    main()
