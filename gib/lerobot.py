"""A LeRobotDataset v3.0 folder as demos (issue #51): what gib.io.load_demos gives for a robomimic HDF5.

The layout (LeRobot's own writer, lerobot 0.4.4: measurements/lerobot/):

    meta/info.json                  codebase_version "v3.0", fps, features {name: {dtype, shape, names}},
                                    total_episodes, total_frames, data_path, video_path
    meta/episodes/chunk-*/file-*.parquet   one row per episode: episode_index, length, dataset_from_index,
                                    dataset_to_index, data/chunk_index, data/file_index, videos/<key>/...
    data/chunk-*/file-*.parquet     one row per frame: every non-video feature, timestamp, frame_index,
                                    episode_index, index (global), task_index
    meta/tasks.parquet, meta/stats.json, videos/<key>/chunk-*/file-*.mp4

Episodes become demos `demo_<episode_index>`; the observation features become obs keys (obs_columns: a
vector whose `names` read `<group>.<part>` splits into one key per group, so a folder converted from this
project's HDF5 gives back its keys, and an SO-100's `observation.state` the keys shoulder_pan, ..., gripper;
any other feature `observation.<key>` is the key `<key>`); `action` the actions. Video and image features are cameras: left out
of the low-dim obs, with the stages' one-line note. A LeRobot folder has no subtask signals, labels or
env_args: 03 segments it by its heuristics (`--subtasks`) or `--source file --bounds`. Nothing is written.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from gib.io import UserError
from gib.schema import MAX_DATASET_BYTES, Field, Schema, check, check_value, read_text

FIX = "write it with LeRobot's own writer (a LeRobotDataset v3.0: meta/info.json, meta/episodes/, data/)"
FRAME_KEYS = ("timestamp", "frame_index", "episode_index", "index", "task_index")

_FEATURE = Field("dict", fields=Schema("a feature", FIX, {
    "dtype": Field("str"), "shape": Field("int_list", lo=0, hi=2**20)}))
INFO = Schema("LeRobot's meta/info.json", FIX, {
    "codebase_version": Field("str", choices=("v3.0",)),
    "fps": Field("real", lo=1e-3, hi=1e5),
    "total_episodes": Field("int", lo=1, dim="episodes"),
    "total_frames": Field("int", lo=1, hi=MAX_DATASET_BYTES, dim="frames"),
    "data_path": Field("str"),
    "features": Field("dict", each=_FEATURE),
}, rules=(lambda r, c: None if "action" in r["features"] else "features lacks 'action'",))
# one row of meta/episodes/*.parquet (the columns this reader uses; LeRobot adds stats/* and videos/*)
EPISODE = Schema("a row of LeRobot's meta/episodes", FIX, {
    "episode_index": Field("int", lo=0), "length": Field("int", lo=1),
    "dataset_from_index": Field("int", lo=0), "dataset_to_index": Field("int", lo=1),
}, rules=(lambda r, c: None if r["dataset_to_index"] - r["dataset_from_index"] == r["length"] else
          f"episode {r['episode_index']}: dataset_to_index - dataset_from_index is not its length {r['length']}",))


def is_lerobot(path) -> bool:
    """A folder with meta/info.json: read as a LeRobotDataset."""
    p = Path(path)
    return p.is_dir() and (p / "meta" / "info.json").is_file()


def _pq():
    try:
        import pyarrow.parquet as pq
    except ImportError:   # pragma: no cover - pyarrow is in requirements.txt
        raise UserError("reading a LeRobotDataset needs pyarrow: make venv (requirements.lock has it)") from None
    return pq


def read_info(path) -> dict:
    p = Path(path)
    text = read_text(p / "meta" / "info.json", INFO.name, FIX)
    try:
        info = json.loads(text)
    except (ValueError, RecursionError) as e:
        raise UserError(f"{p}/meta/info.json is not JSON ({e.__class__.__name__}): {FIX}") from None
    return {**info, **check(INFO, info, f"{p}/meta/info.json", sep=": ")} if isinstance(info, dict) else check(
        INFO, info, f"{p}/meta/info.json")


def obs_columns(info) -> dict:
    """{obs key: (feature, first column, last column + 1, row shape, dtype kind)} of the folder's observation
    features. A vector feature whose `names` all read `<group>.<part>` is split into one obs key per group, in
    order (names ["robot0_eef_pos.x", "robot0_eef_pos.y", ..., "gripper.pos"]: keys robot0_eef_pos, ...,
    gripper); any other feature is one key, its name without `observation.` (`observation.state`: state).
    Video and image features are cameras: ('images.cam', (H, W, C), 'u')."""
    out = {}
    for name, f in info["features"].items():
        if not name.startswith("observation."):
            continue
        kind = "u" if f["dtype"] in ("video", "image") else np.dtype(f["dtype"]).kind if f["dtype"] in (
            "float32", "float64", "int64", "int32", "bool") else "O"
        shape, names = tuple(f["shape"]), f.get("names")
        groups = [str(n).split(".")[0] for n in names] if isinstance(names, list) and len(shape) == 1 and \
            len(names) == shape[0] and all(isinstance(n, str) and "." in n for n in names) else None
        if groups and all(groups[i] == groups[i - 1] or groups[i] not in groups[:i] for i in range(1, len(groups))):
            for g in dict.fromkeys(groups):
                cols = [i for i, x in enumerate(groups) if x == g]
                out[g] = (name, cols[0], cols[-1] + 1, (len(cols),), kind)
        else:
            out[name[len("observation."):]] = (name, 0, int(np.prod(shape)), shape, kind)
    return out


def feature_layout(info) -> dict:
    """{obs key: (row shape, dtype kind)}, as gib.io.obs_layout_of gives for an HDF5."""
    return {k: (v[3], v[4]) for k, v in obs_columns(info).items()}


def _table(files, columns, where):
    pq = _pq()
    import pyarrow as pa

    try:
        tables = [pq.read_table(f, columns=columns) for f in files]
        return pa.concat_tables(tables) if tables else None
    except Exception as e:   # not parquet, a column missing, files of different schemas
        raise UserError(f"{where} cannot be read ({e.__class__.__name__}: {' '.join(str(e).split())[:80]}): "
                        f"{FIX}") from None


def _column(table, name, width, where):
    """A parquet column as a float32 (frames, width) array: a fixed-size list per frame (LeRobot's vectors)."""
    import pyarrow as pa
    import pyarrow.compute as pc

    col = table.column(name).combine_chunks()
    if pa.types.is_list(col.type) or pa.types.is_large_list(col.type):   # a list per frame: each of the width
        n = pc.list_value_length(col).to_numpy(zero_copy_only=False)
        if col.null_count or not np.all(n == width):
            raise UserError(f"{where}: {name} has frames of other lengths than its width {width}: {FIX}")
    try:
        flat = np.asarray(col.flatten() if hasattr(col, "flatten") else col, dtype=np.float64)
    except (TypeError, ValueError) as e:
        raise UserError(f"{where}: {name} is not numbers ({e.__class__.__name__}): {FIX}") from None
    if flat.size != len(table) * width:
        raise UserError(f"{where}: {name} holds {flat.size} values for {len(table)} frames of width {width}: {FIX}")
    a = check_value(Field("array", (len(table), width), dtype="f"), flat.reshape(len(table), width),   # finite
                    f"{where}: {name}", "drop or repair those frames")
    return a.astype(np.float32)


def load_demos(path, obs_keys=None) -> dict:
    """The folder's episodes as demos (gib.io.load_demos' dict): actions (T, A) and obs {key: (T, n)} float32."""
    p = Path(path)
    info = read_info(p)
    layout = feature_layout(info)
    keys = [k for k, (shape, kind) in layout.items() if kind in "iufb" and len(shape) == 1] if obs_keys is None \
        else list(obs_keys)
    missing = [k for k in keys if k not in layout]
    if missing:
        raise UserError(f"{p}: no observation {missing[0]!r} (its observations: {' '.join(sorted(layout))})")
    if any(layout[k][1] not in "iufb" or len(layout[k][0]) != 1 for k in keys):
        bad = next(k for k in keys if layout[k][1] not in "iufb" or len(layout[k][0]) != 1)
        raise UserError(f"{p}: observation {bad!r} is {layout[bad][0]} of kind {layout[bad][1]!r}, not a vector of "
                        "numbers (a camera? GiB reads the low-dim observations)")
    ep_files = sorted((p / "meta" / "episodes").glob("chunk-*/file-*.parquet"))
    data_files = sorted((p / "data").glob("chunk-*/file-*.parquet"))
    if not ep_files or not data_files:
        raise UserError(f"{p} has no {'meta/episodes' if not ep_files else 'data'}/chunk-*/file-*.parquet: {FIX}")
    eps = _table(ep_files, list(EPISODE.fields), f"{p}/meta/episodes")
    rows = sorted((check(EPISODE, r, f"{p}/meta/episodes", sep=": ") for r in eps.to_pylist()),
                  key=lambda r: r["episode_index"])
    n_frames = info["total_frames"]
    idx = [r["episode_index"] for r in rows]
    if len(set(idx)) != len(idx):
        raise UserError(f"{p}/meta/episodes lists episode {next(i for i in idx if idx.count(i) > 1)} twice: {FIX}")
    if len(rows) != info["total_episodes"] or sum(r["length"] for r in rows) != n_frames:
        raise UserError(f"{p}: meta/episodes lists {len(rows)} episodes of {sum(r['length'] for r in rows)} frames, "
                        f"meta/info.json {info['total_episodes']} of {n_frames}: {FIX}")
    cols = obs_columns(info)
    feats = list(dict.fromkeys(cols[k][0] for k in keys))
    table = _table(data_files, ["index", "episode_index", "action", *feats], f"{p}/data")
    if len(table) != n_frames:
        raise UserError(f"{p}/data holds {len(table)} frames, meta/info.json says {n_frames}: {FIX}")
    index = np.asarray(table.column("index").to_numpy(), np.int64)
    order = np.argsort(index, kind="stable")
    if not np.array_equal(index[order], np.arange(n_frames)):
        raise UserError(f"{p}/data: the frames' index is not 0 ... {n_frames - 1}, each once: {FIX}")
    table = table.take(order)
    episode = np.asarray(table.column("episode_index").to_numpy(), np.int64)
    action = _column(table, "action", int(np.prod(info["features"]["action"]["shape"])), f"{p}/data")
    whole = {f: _column(table, f, int(np.prod(info["features"][f]["shape"])), f"{p}/data") for f in feats}
    obs = {k: whole[cols[k][0]][:, cols[k][1]:cols[k][2]] for k in keys}
    demos, names = [], []
    for r in rows:
        a, b = r["dataset_from_index"], r["dataset_to_index"]
        if b > n_frames or np.any(episode[a:b] != r["episode_index"]):
            raise UserError(f"{p}: episode {r['episode_index']}'s frames [{a}, {b}) are not its own in data/: {FIX}")
        names.append(f"demo_{r['episode_index']}")
        demos.append(dict(actions=action[a:b], obs={k: v[a:b] for k, v in obs.items()}, signals={}, states=None,
                          operator=None, seed=None, gt_subtask_good=None, gt_errors=None, gt_recoveries=None,
                          lerobot_range=(a, b)))
    from gib.io import SUBTASK_NAMES

    return dict(demo_names=names, demos=demos, subtask_names=list(SUBTASK_NAMES), has_subtask_names=False,
                env_args={}, lerobot_info=info)


# ----------------------------------------------------------------------------
# 04 --export DIR: the curated data set as a LeRobotDataset v3.0 folder
# ----------------------------------------------------------------------------
STATS_Q = (0.01, 0.10, 0.50, 0.90, 0.99)


def _stats(a: np.ndarray) -> dict:
    """LeRobot's per-feature stats of a (frames, n) array: min, max, mean, std, count, q01 ... q99."""
    a = np.asarray(a, np.float64).reshape(len(a), -1)
    out = dict(min=a.min(0), max=a.max(0), mean=a.mean(0), std=a.std(0), count=np.array([len(a)]))
    out.update({f"q{int(round(q * 100)):02d}": np.quantile(a, q, axis=0) for q in STATS_Q})
    return {k: v.tolist() for k, v in out.items()}


def _aggregate(parts: list) -> dict:
    """Stats of a union from each part's stats, count-weighted, as LeRobot aggregates its episodes' stats
    (lerobot.datasets.compute_stats.aggregate_feature_stats): pooled mean and variance, min of mins, max of
    maxes, quantiles count-weighted."""
    n = np.array([float(np.asarray(q["count"]).reshape(-1)[0]) for q in parts])
    arr = {k: np.stack([np.asarray(q[k], np.float64) for q in parts]) for k in parts[0] if k != "count"}
    w = n.reshape((-1,) + (1,) * (arr["mean"].ndim - 1))
    mean = (arr["mean"] * w).sum(0) / n.sum()
    var = ((arr["std"] ** 2 + (arr["mean"] - mean) ** 2) * w).sum(0) / n.sum()
    out = dict(min=arr["min"].min(0), max=arr["max"].max(0), mean=mean, std=np.sqrt(var), count=np.array([int(n.sum())]))
    out.update({k: (v * w).sum(0) / n.sum() for k, v in arr.items() if k.startswith("q")})
    return {k: v.tolist() for k, v in out.items()}


def export_lerobot(src, dst, names, step_weight, ends, mask_label, beta=None, scores=None, subtask_names=()) -> dict:
    """Write the curated copy of the LeRobot folder src to the folder dst, atomically (a temporary folder beside
    it, then a rename). Each maximal run of kept frames of a source episode becomes an episode: its frames copied
    with new episode_index, frame_index, index and timestamp, and a per-frame `beta` (the mask's step weight);
    videos are copied as they are and each new episode's from/to timestamps point into them (no re-encoding);
    meta/episodes records each episode's source episode and frame range (gib_source_*); meta/info.json, stats
    and tasks follow. gib_report.md lists each source episode's subtask scores and what was removed, and the
    lerobot-edit-dataset command that removes the wholly removed episodes instead. Returns counts."""
    import shutil

    import pyarrow as pa
    import pyarrow.parquet as pq

    from gib.export import kept_runs
    from gib.io import atomic_path, demo_starts

    src, dst = Path(src), Path(dst)
    info = read_info(src)
    raw_info = json.loads((src / "meta" / "info.json").read_text())   # as LeRobot wrote it (fps an int)
    fps = float(info["fps"])
    videos = [k for k, f in info["features"].items() if f["dtype"] == "video"]
    pictures = [k for k, f in info["features"].items() if f["dtype"] in ("video", "image")]
    data = _table(sorted((src / "data").glob("chunk-*/file-*.parquet")), None, f"{src}/data")
    data = data.take(np.argsort(np.asarray(data.column("index").to_numpy()), kind="stable"))
    eps = {r["episode_index"]: r for r in _table(sorted((src / "meta" / "episodes").glob("chunk-*/file-*.parquet")),
                                                  None, f"{src}/meta/episodes").to_pylist()}
    starts = demo_starts(ends)
    rows, new_eps, removed_whole, n = [], [], [], 0
    for i, name in enumerate(names):
        ep = eps[int(name.split("_")[1])]
        w = np.asarray(step_weight[starts[i]:ends[i]], np.float32)
        runs = kept_runs(w)
        if not runs:
            removed_whole.append(ep["episode_index"])
        for a, b in runs:
            e = len(new_eps)
            rows.append((ep["dataset_from_index"] + a, b - a, e, n, w[a:b]))
            rec = {"episode_index": e, "tasks": ep["tasks"], "length": b - a, "data/chunk_index": 0,
                   "data/file_index": 0, "dataset_from_index": n, "dataset_to_index": n + b - a,
                   "meta/episodes/chunk_index": 0, "meta/episodes/file_index": 0,
                   "gib_source_episode": ep["episode_index"], "gib_source_from_frame": a, "gib_source_to_frame": b}
            for v in pictures:   # their stats: the source episode's (GiB decodes no frame)
                rec.update({k: x for k, x in ep.items() if k.startswith(f"stats/{v}/")})
            for v in videos:   # the same video file; this episode's part of it
                t0 = ep[f"videos/{v}/from_timestamp"]
                rec.update({f"videos/{v}/chunk_index": ep[f"videos/{v}/chunk_index"],
                            f"videos/{v}/file_index": ep[f"videos/{v}/file_index"],
                            f"videos/{v}/from_timestamp": t0 + a / fps, f"videos/{v}/to_timestamp": t0 + b / fps})
            new_eps.append(rec)
            n += b - a
    if not new_eps:
        raise UserError(f"--export {dst}: the mask keeps no frame of {src}, so there is nothing to export")
    take = np.concatenate([np.arange(s, s + L) for s, L, *_ in rows])
    out = data.take(pa.array(take))
    frame = np.concatenate([np.arange(L) for _, L, *_ in rows])
    cols = {"episode_index": np.concatenate([np.full(L, e) for _, L, e, *_ in rows]).astype(np.int64),
            "frame_index": frame.astype(np.int64), "index": np.arange(n, dtype=np.int64),
            "timestamp": (frame / fps).astype(np.float32),
            "beta": np.concatenate([wk for *_, wk in rows]).astype(np.float32)
            * (np.asarray(out.column("beta").to_numpy(), np.float32) if "beta" in out.column_names else 1)}
    for k, v in cols.items():
        arr = pa.array(v)
        out = out.set_column(out.schema.get_field_index(k), k, arr) if k in out.column_names else out.append_column(k, arr)
    features = {**info["features"], "beta": {"dtype": "float32", "shape": [1], "names": None}}
    # stats.json, as LeRobot keeps it: the aggregate of every episode's stats (meta/episodes' stats/* columns).
    # Numeric features: exact, per episode and in all. Videos (GiB decodes no frame): each episode carries its
    # source episode's stats, count-weighted by its kept frames; without them, the source's stats.json.
    src_stats = _source_stats(src)
    stats = {}
    for k, f in features.items():
        c = out.column(k).combine_chunks() if k in out.column_names else None
        while c is not None and (pa.types.is_list(c.type) or pa.types.is_fixed_size_list(c.type)
                                 or pa.types.is_large_list(c.type)):
            c = c.flatten()
        if c is not None and f["dtype"] not in ("video", "image") and (pa.types.is_integer(c.type) or
                                                                       pa.types.is_floating(c.type) or pa.types.is_boolean(c.type)):
            flat = np.asarray(c, np.float64).reshape(len(out), -1)
            stats[k] = _stats(flat)
            for e in new_eps:
                a, b = e["dataset_from_index"], e["dataset_to_index"]
                e.update({f"stats/{k}/{q}": x for q, x in _stats(flat[a:b]).items()})
    for v in pictures:
        names_v = [q for q in ("min", "max", "mean", "std", "count") if f"stats/{v}/{q}" in new_eps[0]]
        if len(names_v) == 5:
            parts = [{k.split("/")[-1]: x for k, x in e.items() if k.startswith(f"stats/{v}/")} for e in new_eps]
            for part, e in zip(parts, new_eps):
                part["count"] = [e["length"]]
                e[f"stats/{v}/count"] = [e["length"]]
            stats[v] = _aggregate(parts)
        elif v in src_stats:
            stats[v] = src_stats[v]
    new_info = {**raw_info, "features": {**raw_info["features"], "beta": features["beta"]}, "total_episodes": len(new_eps), "total_frames": n,
                "splits": {"train": f"0:{len(new_eps)}"}}
    size = sum(p.stat().st_size for p in src.rglob("*") if p.is_file())
    with atomic_path(dst, size, folder=True) as tmp:
        (tmp / "data" / "chunk-000").mkdir(parents=True)
        pq.write_table(out, tmp / "data" / "chunk-000" / "file-000.parquet")
        (tmp / "meta" / "episodes" / "chunk-000").mkdir(parents=True)
        pq.write_table(pa.Table.from_pylist(new_eps), tmp / "meta" / "episodes" / "chunk-000" / "file-000.parquet")
        if (src / "meta" / "tasks.parquet").is_file():
            shutil.copy2(src / "meta" / "tasks.parquet", tmp / "meta" / "tasks.parquet")
        (tmp / "meta" / "info.json").write_text(json.dumps(new_info, indent=4))
        (tmp / "meta" / "stats.json").write_text(json.dumps(stats, indent=4))
        if (src / "videos").is_dir():
            shutil.copytree(src / "videos", tmp / "videos")
        (tmp / "gib_report.md").write_text(_report(src, names, new_eps, removed_whole, beta, scores, subtask_names,
                                                   mask_label))
    return dict(episodes=len(new_eps), from_episodes=len({e["gib_source_episode"] for e in new_eps}), frames=n,
                removed_whole=removed_whole)


def _source_stats(src) -> dict:
    f = Path(src) / "meta" / "stats.json"
    if not f.is_file():
        return {}
    try:
        r = json.loads(read_text(f, "LeRobot's meta/stats.json", FIX))
    except (ValueError, RecursionError) as e:
        raise UserError(f"{f} is not JSON ({e.__class__.__name__}): {FIX}") from None
    return r if isinstance(r, dict) else {}


def plain_text(text: str) -> str:
    """Text from a file in Markdown, as text: every character Markdown or HTML would read as markup escaped."""
    return "".join("\\" + c if c in "\\`*_{}[]()<>#+-!|$~" else " " if c in "\r\n" else c for c in str(text))


def _report(src, names, new_eps, removed_whole, beta, scores, subtask_names, mask_label) -> str:
    lines = [f"# GiB's curation of {plain_text(str(src))}", "", f"Mask: {plain_text(mask_label)}. "
             f"{len(new_eps)} episodes cut from {len(names)}; each row: a source episode, its subtask scores "
             "(higher = worse; - where absent), what was removed, and the new episodes it gave.", "",
             "| source episode | " + " | ".join(f"{plain_text(s)} score" for s in subtask_names) + " | removed | new episodes |",
             "|---|" + "---|" * (len(subtask_names) + 2)]
    for i, name in enumerate(names):
        e = int(name.split("_")[1])
        sc = ["-" if scores is None or not np.isfinite(scores[i, j]) else f"{scores[i, j]:.3g}"
              for j in range(len(subtask_names))]
        gone = [s for j, s in enumerate(subtask_names) if beta is not None and beta[i, j] == 0]
        mine = [str(r["episode_index"]) for r in new_eps if r["gib_source_episode"] == e]
        lines.append(f"| {e} | " + " | ".join(sc) + f" | {', '.join(map(plain_text, gone)) or '-'} | "
                     f"{', '.join(mine) or 'none (removed whole)'} |")
    if removed_whole:
        lines += ["", "To remove only the whole episodes instead (LeRobot's own tool):", "",
                  "    lerobot-edit-dataset --repo_id <your/repo> --root <the source folder> --new_repo_id <your/new_repo> "
                  f"--operation.type delete_episodes --operation.episode_indices \"{removed_whole}\""]
    return "\n".join(lines) + "\n"


def check_export_source(src, fix) -> None:
    """Before 04 writes anything: every numeric column of the frames the export copies is finite, and every
    episode says where in its video files its frames are (the export points into them)."""
    import pyarrow as pa

    info = read_info(src)
    src = Path(src)
    _source_stats(src)
    eps = _table(sorted((src / "meta" / "episodes").glob("chunk-*/file-*.parquet")), None, f"{src}/meta/episodes")
    if "tasks" not in eps.column_names:
        raise UserError(f"--export: {src}/meta/episodes lacks the column tasks: {fix}")
    links = [q for q in (src / "videos").rglob("*") if q.is_symlink()] if (src / "videos").is_dir() else []
    if links:
        raise UserError(f"--export: {links[0]} is a link: the export copies the videos, so store the files themselves")
    rows = eps.to_pylist()
    for v in [k for k, f in info["features"].items() if f["dtype"] == "video"]:
        for col in ("chunk_index", "file_index", "from_timestamp", "to_timestamp"):
            if f"videos/{v}/{col}" not in eps.column_names:
                raise UserError(f"--export: {src}/meta/episodes lacks the column videos/{v}/{col}: {fix}")
        for r in rows:   # where LeRobot will decode this episode's frames: a file there, a span of its length
            c, i, t0, t1 = (r[f"videos/{v}/{col}"] for col in ("chunk_index", "file_index", "from_timestamp", "to_timestamp"))
            ok = all(isinstance(x, int) and x >= 0 for x in (c, i)) and all(
                isinstance(x, float) and np.isfinite(x) for x in (t0, t1)) and 0 <= t0 < t1
            ok = ok and "/" not in v and "\\" not in v and v not in (".", "..")   # a name, never a path
            path = src / "videos" / v / f"chunk-{c:03d}" / f"file-{i:03d}.mp4" if ok else None   # v3.0's layout
            if not ok or abs((t1 - t0) * float(info["fps"]) - r["length"]) > 1 or not path.is_file():
                raise UserError(f"--export: {src}/meta/episodes: episode {r['episode_index']}'s {v} is chunk {c}, file "
                                f"{i}, [{t0}, {t1}) s: " + ("no such video file" if ok and not path.is_file() else
                                                            f"not a span of its {r['length']} frames") + f": {fix}")
    data = _table(sorted((Path(src) / "data").glob("chunk-*/file-*.parquet")), None, f"{src}/data")
    for name in data.column_names:
        c = data.column(name).combine_chunks()
        while pa.types.is_list(c.type) or pa.types.is_fixed_size_list(c.type) or pa.types.is_large_list(c.type):
            c = c.flatten()
        if pa.types.is_floating(c.type):
            a = np.asarray(c, np.float64)
            if not np.isfinite(a).all():
                raise UserError(f"--export: {src}/data: {name} has {int((~np.isfinite(a)).sum())} NaN/Inf values: {fix}")
