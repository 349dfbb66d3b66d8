"""A robomimic HDF5 of 01_collect.py as a LeRobotDataset v3.0, written by LeRobot's own writer (issue #51).

Runs in the lerobot venv (lerobot 0.4.4, torch 2.10; see this folder's README), not in the project's:

    .lr-venv/bin/python measurements/lerobot/convert.py --data lr/demos.hdf5 --out lr/crowd_lerobot

Each demo becomes an episode, in demo order: the robot's low-dim obs keys one float32 vector
`observation.state` and the others (the object) `observation.environment_state`, as LeRobot's policies read
them, their `names` "<obs key>.<i>" (so GiB's reader splits them back into the HDF5's keys); the actions
`action`; each camera <name>_image a video feature `observation.images.<name>` (h264, decoded with pyav). The labels stay in
the HDF5 (GiB never reads them from the LeRobot folder; they are for measuring only).
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import h5py
import numpy as np


def demo_order(names):
    return sorted(names, key=lambda n: int(n.split("_")[1]))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", required=True, help="an HDF5 of 01_collect.py (--obs image for the cameras)")
    ap.add_argument("--out", required=True, help="the LeRobotDataset folder to create (must not exist)")
    ap.add_argument("--fps", type=int, default=20, help="the drawer env's control rate")
    ap.add_argument("--task", default="pick the broccoli, place it in the drawer, close the drawer")
    a = ap.parse_args()
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    t0 = time.time()
    with h5py.File(a.data, "r") as f:
        names = demo_order(list(f["data"].keys()))
        g0 = f["data"][names[0]]
        lowdim = [k for k in g0["obs"] if g0["obs"][k].ndim == 2 and g0["obs"][k].dtype.kind == "f"]
        cams = [k for k in g0["obs"] if k.endswith("_image")]
        # LeRobot's policies read observation.state (the robot) and observation.environment_state (the scene);
        # names "<obs key>.<i>" let GiB's reader split them back into the HDF5's keys (gib/lerobot.py)
        robot, scene = [k for k in lowdim if k.startswith("robot0_")], [k for k in lowdim if not k.startswith("robot0_")]
        groups = {"observation.state": robot, "observation.environment_state": scene}
        features = {f: {"dtype": "float32", "shape": (sum(g0["obs"][k].shape[1] for k in ks),),
                        "names": [f"{k}.{i}" for k in ks for i in range(g0["obs"][k].shape[1])]}
                    for f, ks in groups.items() if ks}
        features["action"] = {"dtype": "float32", "shape": (g0["actions"].shape[1],), "names": None}
        for k in cams:
            h, w, c = g0["obs"][k].shape[1:]
            features[f"observation.images.{k[:-len('_image')]}"] = {"dtype": "video", "shape": (h, w, c),
                                                                    "names": ["height", "width", "channels"]}
        ds = LeRobotDataset.create(repo_id="gib/crowd", fps=a.fps, features=features, root=a.out,
                                   robot_type="gib_drawer_panda", use_videos=bool(cams), vcodec="h264")
        for n in names:
            g = f["data"][n]
            obs = {k: g["obs"][k][()] for k in lowdim + cams}
            act = g["actions"][()].astype(np.float32)
            for t in range(len(act)):
                frame = {f: np.concatenate([obs[k][t] for k in ks]).astype(np.float32) for f, ks in groups.items() if ks}
                frame["action"] = act[t]
                for k in cams:
                    frame[f"observation.images.{k[:-len('_image')]}"] = obs[k][t]
                frame["task"] = a.task
                ds.add_frame(frame)
            ds.save_episode()
        ds.finalize()
    took = time.time() - t0
    info = json.loads((Path(a.out) / "meta" / "info.json").read_text())
    print(f"wrote {a.out}: {info['total_episodes']} episodes, {info['total_frames']} frames, features "
          f"{sorted(features)}, {took:.0f} s")


if __name__ == "__main__":
    main()
