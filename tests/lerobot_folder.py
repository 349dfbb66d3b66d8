"""A tiny LeRobotDataset v3.0 folder written from the documented layout with pyarrow alone (CI has no lerobot),
with the columns LeRobot 0.4.4's own writer makes (measurements/lerobot/: its output was read to fix them)."""
from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq


def _vectors(a):
    a = np.asarray(a, np.float32)
    return pa.FixedSizeListArray.from_arrays(pa.array(a.reshape(-1)), a.shape[1])


def write_lerobot_from_h5(h5_path, out, fps=20, camera=True, grouped=True):
    """Every demo of a robomimic HDF5 as an episode, actions -> action, and (camera) a video feature whose mp4 is
    a placeholder (the reader never decodes it). grouped: as measurements/lerobot/convert.py writes it, the
    robot0_* keys one observation.state and the rest observation.environment_state, names "<key>.<i>"; else
    obs/<key> -> observation.<key>."""
    out = Path(out)
    with h5py.File(h5_path, "r") as f:
        names = sorted(f["data"].keys(), key=lambda n: int(n.split("_")[1]))
        demos = [{"actions": f["data"][n]["actions"][()],
                  "obs": {k: v[()] for k, v in f["data"][n]["obs"].items() if v.ndim == 2}} for n in names]
    keys = list(demos[0]["obs"])
    width = {k: demos[0]["obs"][k].shape[1] for k in keys}
    groups = ({"observation.state": [k for k in keys if k.startswith("robot0_")],
               "observation.environment_state": [k for k in keys if not k.startswith("robot0_")]} if grouped
              else {f"observation.{k}": [k] for k in keys})
    features = {f: {"dtype": "float32", "shape": [sum(width[k] for k in ks)],
                    "names": [f"{k}.{i}" for k in ks for i in range(width[k])] if grouped else None}
                for f, ks in groups.items()}
    features["action"] = {"dtype": "float32", "shape": [demos[0]["actions"].shape[1]], "names": None}
    if camera:
        features["observation.images.agentview"] = {"dtype": "video", "shape": [8, 8, 3],
                                                    "names": ["height", "width", "channels"]}
    for k in ("timestamp", "frame_index", "episode_index", "index", "task_index"):
        features[k] = {"dtype": "float32" if k == "timestamp" else "int64", "shape": [1], "names": None}
    lengths = [len(d["actions"]) for d in demos]
    starts = np.concatenate([[0], np.cumsum(lengths)[:-1]])
    cols = {f: _vectors(np.concatenate([np.concatenate([d["obs"][k] for k in ks], 1) for d in demos]))
            for f, ks in groups.items()}
    cols["action"] = _vectors(np.concatenate([d["actions"] for d in demos]))
    cols["timestamp"] = pa.array(np.concatenate([np.arange(T) / fps for T in lengths]).astype(np.float32))
    cols["frame_index"] = pa.array(np.concatenate([np.arange(T) for T in lengths]).astype(np.int64))
    cols["episode_index"] = pa.array(np.repeat(np.arange(len(demos)), lengths).astype(np.int64))
    cols["index"] = pa.array(np.arange(sum(lengths), dtype=np.int64))
    cols["task_index"] = pa.array(np.zeros(sum(lengths), np.int64))
    (out / "data" / "chunk-000").mkdir(parents=True)
    pq.write_table(pa.table(cols), out / "data" / "chunk-000" / "file-000.parquet")
    ep = {"episode_index": np.arange(len(demos)), "tasks": [["do it"]] * len(demos), "length": lengths,
          "data/chunk_index": [0] * len(demos), "data/file_index": [0] * len(demos),
          "dataset_from_index": starts, "dataset_to_index": starts + np.array(lengths)}
    if camera:   # where each episode's frames lie in the one video file, as LeRobot's writer records it
        v = "videos/observation.images.agentview"
        ep.update({f"{v}/chunk_index": [0] * len(demos), f"{v}/file_index": [0] * len(demos),
                   f"{v}/from_timestamp": starts / fps, f"{v}/to_timestamp": (starts + np.array(lengths)) / fps})
    (out / "meta" / "episodes" / "chunk-000").mkdir(parents=True)
    pq.write_table(pa.table({k: pa.array(np.asarray(v).tolist() if k != "tasks" else v) for k, v in ep.items()}),
                   out / "meta" / "episodes" / "chunk-000" / "file-000.parquet")
    pq.write_table(pa.table({"task_index": [0], "task": ["do it"]}), out / "meta" / "tasks.parquet")
    info = {"codebase_version": "v3.0", "robot_type": None, "total_episodes": len(demos), "total_frames": sum(lengths),
            "total_tasks": 1, "chunks_size": 1000, "fps": fps, "splits": {"train": f"0:{len(demos)}"},
            "data_path": "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet",
            "video_path": "videos/{video_key}/chunk-{chunk_index:03d}/file-{file_index:03d}.mp4", "features": features}
    (out / "meta" / "info.json").write_text(json.dumps(info, indent=4))
    if camera:
        (out / "videos" / "observation.images.agentview" / "chunk-000").mkdir(parents=True)
        (out / "videos" / "observation.images.agentview" / "chunk-000" / "file-000.mp4").write_bytes(b"not decoded")
    return out
