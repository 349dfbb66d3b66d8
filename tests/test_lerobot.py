"""gib/lerobot.py: a LeRobotDataset v3.0 folder read as demos (issue #51), on a tiny folder written by
tests/lerobot_folder.py from the documented layout (CI has no lerobot; LeRobot's own loader is the judge
only in measurements/lerobot/)."""
import hashlib
import json

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from gib import io
from gib.io import UserError
from lerobot_folder import write_lerobot_from_h5
from synthetic import write_synthetic_demos


@pytest.fixture
def pair(tmp_path):
    h5 = tmp_path / "d.hdf5"
    write_synthetic_demos(h5, n_good=3, bad_specs=((0,), (2,)))
    return h5, write_lerobot_from_h5(h5, tmp_path / "lr")


def checksums(folder):
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def test_a_lerobot_folder_reads_as_the_same_demos_as_its_hdf5(pair):
    h5, lr = pair
    before = checksums(lr)
    a, b = io.load_demos(h5), io.load_demos(lr)
    assert b["demo_names"] == a["demo_names"] and len(b["demos"]) == 5
    for x, y in zip(a["demos"], b["demos"]):
        assert np.array_equal(x["actions"], y["actions"]) and x["actions"].dtype == y["actions"].dtype
        assert set(y["obs"]) == set(x["obs"]) and all(np.array_equal(x["obs"][k], y["obs"][k]) for k in x["obs"])
        assert y["gt_subtask_good"] is None and y["signals"] == {}   # no labels, no signals in a LeRobot folder
    assert checksums(lr) == before   # the input folder is never written


def test_an_ungrouped_state_is_one_key_per_feature(pair, tmp_path):
    """Features without "<group>.<part>" names (an SO-100's observation.state has "shoulder_pan.pos", ...; a
    converted file may have none) are one obs key each, the name without `observation.`."""
    lr = write_lerobot_from_h5(pair[0], tmp_path / "flat", grouped=False, camera=False)
    a, b = io.load_demos(pair[0]), io.load_demos(lr)
    assert set(b["demos"][0]["obs"]) == set(a["demos"][0]["obs"])   # observation.<key> -> <key>
    info = json.loads((lr / "meta" / "info.json").read_text())
    n = info["features"]["observation.object"]["shape"][0]
    info["features"]["observation.object"]["names"] = [f"joint_{i}.pos" for i in range(n)]
    (lr / "meta" / "info.json").write_text(json.dumps(info))
    obs = io.load_demos(lr)["demos"][0]["obs"]
    assert "object" not in obs and [obs[f"joint_{i}"].shape for i in range(n)] == [(obs["robot0_eef_pos"].shape[0], 1)] * n
    assert np.array_equal(np.concatenate([obs[f"joint_{i}"] for i in range(n)], 1), a["demos"][0]["obs"]["object"])


def test_the_camera_is_left_out_with_the_stages_note(pair):
    keys, left_out = io.lowdim_keys(pair[1])
    assert "images.agentview" in left_out and "a camera" in left_out["images.agentview"]
    assert keys == io.lowdim_keys(pair[0])[0]   # the same low-dim keys, in the same order, as the HDF5's


def _edit_info(lr, **kv):
    info = json.loads((lr / "meta" / "info.json").read_text())
    info.update(kv)
    (lr / "meta" / "info.json").write_text(json.dumps(info))


@pytest.mark.parametrize("spoil, message", [
    (lambda lr: _edit_info(lr, codebase_version="v2.1"), r"codebase_version is 'v2.1', expected a string among \['v3.0'\]"),
    (lambda lr: _edit_info(lr, total_frames=3), "meta/episodes lists 5 episodes of"),
    (lambda lr: _edit_info(lr, fps="fast"), "fps is 'fast', expected a finite number"),
    (lambda lr: (lr / "meta" / "info.json").write_text("{"), "meta/info.json is not JSON"),
    (lambda lr: (lr / "data" / "chunk-000" / "file-000.parquet").write_bytes(b"PAR1 junk"), "/data cannot be read"),
    (lambda lr: [p.unlink() for p in (lr / "meta" / "episodes").rglob("*.parquet")], "has no meta/episodes"),
])
def test_a_malformed_folder_is_one_line(pair, spoil, message):
    spoil(pair[1])
    with pytest.raises(UserError, match=message):
        io.load_demos(pair[1])


def test_nan_frames_and_foreign_indices_are_refused(pair):
    lr = pair[1]
    f = lr / "data" / "chunk-000" / "file-000.parquet"
    t = pq.read_table(f)
    act = np.array(t.column("action").combine_chunks().flatten(), np.float32).reshape(len(t), -1)
    act[5, 0] = np.nan
    t2 = t.set_column(t.schema.get_field_index("action"), "action",
                      pa.FixedSizeListArray.from_arrays(pa.array(act.reshape(-1)), act.shape[1]))
    pq.write_table(t2, f)
    with pytest.raises(UserError, match="action has 1 NaN/Inf value"):
        io.load_demos(lr)
    idx = np.array(t.column("index").to_numpy())
    idx[3] = idx[4]
    pq.write_table(t.set_column(t.schema.get_field_index("index"), "index", pa.array(idx)), f)
    with pytest.raises(UserError, match=r"the frames' index is not 0 \.\.\."):
        io.load_demos(lr)


def test_the_export_splits_episodes_at_removed_frames_and_points_into_the_source_videos(pair, tmp_path):
    from gib.export import export_curated

    lr = pair[1]
    before = checksums(lr)
    D = io.load_demos(lr)
    T = [len(d["actions"]) for d in D["demos"]]
    ends = np.cumsum(T)
    w = np.ones(ends[-1], np.float32)
    w[10:20] = 0                        # episode 0: two runs, [0, 10) and [20, T0)
    w[ends[0]:ends[1]] = 0              # episode 1: removed whole
    beta = np.ones((5, 3), np.int8)
    beta[1] = 0
    c = export_curated(lr, tmp_path / "cur", D["demo_names"], w, ends, "test", beta, np.zeros((5, 3)),
                       ["pick", "place", "close"])
    assert c == dict(demos=5, from_demos=4, steps=int(w.sum()))
    out = tmp_path / "cur"
    info = json.loads((out / "meta" / "info.json").read_text())
    assert info["total_episodes"] == 5 and info["total_frames"] == int(w.sum()) and "beta" in info["features"]
    eps = pq.read_table(out / "meta" / "episodes" / "chunk-000" / "file-000.parquet").to_pylist()
    assert [(e["gib_source_episode"], e["gib_source_from_frame"], e["gib_source_to_frame"]) for e in eps] == \
        [(0, 0, 10), (0, 20, T[0]), (2, 0, T[2]), (3, 0, T[3]), (4, 0, T[4])]
    src_eps = pq.read_table(lr / "meta" / "episodes" / "chunk-000" / "file-000.parquet").to_pylist()
    v = "videos/observation.images.agentview"
    assert eps[1][f"{v}/from_timestamp"] == pytest.approx(src_eps[0][f"{v}/from_timestamp"] + 20 / 20)
    assert eps[2][f"{v}/from_timestamp"] == pytest.approx(src_eps[2][f"{v}/from_timestamp"])
    data = pq.read_table(out / "data" / "chunk-000" / "file-000.parquet")
    assert data.column("index").to_pylist() == list(range(int(w.sum())))
    for e in eps:   # each episode's frames: contiguous, from 0, timestamps at the fps
        a, b = e["dataset_from_index"], e["dataset_to_index"]
        assert data.column("frame_index").to_pylist()[a:b] == list(range(b - a))
        assert np.allclose(data.column("timestamp").to_numpy()[a:b], np.arange(b - a) / 20)
        assert set(data.column("episode_index").to_pylist()[a:b]) == {e["episode_index"]}
    assert np.all(data.column("beta").to_numpy() == 1)
    back = io.load_demos(out)   # the export reads back: its frames are the source's kept frames
    assert np.array_equal(back["demos"][1]["actions"], D["demos"][0]["actions"][20:])
    report = (out / "gib_report.md").read_text()
    assert "none (removed whole)" in report and '--operation.episode_indices "[1]"' in report
    assert checksums(lr) == before


def test_export_paths_for_a_lerobot_source(pair, tmp_path):
    from gib.export import check_export_path

    lr = pair[1]
    with pytest.raises(UserError, match="is a LeRobot folder: give a folder path"):
        check_export_path(str(tmp_path / "cur.hdf5"), lr)
    with pytest.raises(UserError, match="lies inside the input"):
        check_export_path(str(lr / "cur"), lr)
    (tmp_path / "afile").write_text("x")
    for there in ("afile", "lr2"):   # a file, or an earlier export: never replaced
        if there == "lr2":
            write_lerobot_from_h5(pair[0], tmp_path / "lr2", camera=False)
        with pytest.raises(UserError, match="exists: give a new folder"):
            check_export_path(str(tmp_path / there), lr)


def test_02_to_05_run_on_a_lerobot_folder_and_04_exports_one(stage, pair, tmp_path, capsys, torch_one_thread):
    """The stages take the folder as --data with no other flag; 04 --export DIR writes a LeRobot folder, and the
    masks from the folder and from the HDF5 of the same demos are the same (the same arrays in, the same beta)."""
    from test_foreign import main

    h5, lr = pair
    before = checksums(lr)
    masks = {}
    for src, data in (("h5", h5), ("lr", lr)):
        d = tmp_path / f"out_{src}"
        main(stage, "02_bed", "--data", data, "--out", d / "bed.npz", "--epochs", "40", "--warmup", "10",
             "--steps-per-demo", "4", "--path-len", "8", "--latent-dim", "8", "--pool-seeds", "--figures", "")
        main(stage, "03_segment", "--data", data, "--out", d / "seg.npz", "--figure", "")
        extra = ["--export", d / "cur"] if src == "lr" else []
        main(stage, "04_score", "--data", data, "--bed", d / "bed.npz", "--bed-pool", "none", "--segments",
             d / "seg.npz", "--out", d / "mask_gib.npz", "--figures", "", "--rho", "2", *extra)
        masks[src] = np.load(d / "mask_gib.npz")
    assert "images.agentview (rows of shape (8, 8, 3), not a vector (a camera?))" in capsys.readouterr().out
    assert np.array_equal(masks["h5"]["beta"], masks["lr"]["beta"])
    assert np.array_equal(masks["h5"]["step_weight"], masks["lr"]["step_weight"])
    info = json.loads((tmp_path / "out_lr" / "cur" / "meta" / "info.json").read_text())
    assert info["total_frames"] == int((masks["lr"]["step_weight"] > 0).sum())
    from test_policy import train_args

    pol = stage("05_train_policy")
    pol.main(train_args(stage, lr, tmp_path / "out_lr" / "mask_gib.npz", tmp_path / "pol.pt"))
    assert (tmp_path / "pol.pt").is_file() and checksums(lr) == before


def test_frames_split_over_several_parquet_files_read_the_same(pair):
    """LeRobot starts a new data file past data_files_size_in_mb: the frames of all files, in index order."""
    lr = pair[1]
    before = io.load_demos(lr)
    f = lr / "data" / "chunk-000" / "file-000.parquet"
    t = pq.read_table(f)
    half = len(t) // 2
    pq.write_table(t.slice(half), lr / "data" / "chunk-001" / "file-000.parquet") if (
        lr / "data" / "chunk-001").mkdir() is None else None
    pq.write_table(t.slice(0, half), f)
    after = io.load_demos(lr)
    assert all(np.array_equal(a["actions"], b["actions"]) for a, b in zip(before["demos"], after["demos"]))


def test_stats_aggregate_as_lerobot_does():
    """Pooled from two parts, mean, std, min, max and count are those of the whole (a hand check of the
    parallel-variance formula LeRobot's aggregate_feature_stats uses)."""
    from gib.lerobot import _aggregate, _stats

    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(7, 3)), rng.normal(2, 3, size=(20, 3))
    agg, whole = _aggregate([_stats(a), _stats(b)]), _stats(np.concatenate([a, b]))
    for k in ("mean", "std", "min", "max", "count"):
        assert np.allclose(agg[k], whole[k]), k


def test_the_export_stats_are_the_aggregate_of_its_episodes(pair, tmp_path):
    from gib.export import export_curated

    lr = pair[1]
    f = lr / "meta" / "episodes" / "chunk-000" / "file-000.parquet"   # per-episode video stats, as LeRobot writes
    t = pq.read_table(f)
    v = "stats/observation.images.agentview"
    for q, val in (("min", 0.0), ("max", 1.0), ("mean", 0.5), ("std", 0.1)):
        vals = [[[[val + 0.1 * e]]] * 3 for e in range(len(t))]
        t = t.append_column(f"{v}/{q}", pa.array(vals))
    t = t.append_column(f"{v}/count", pa.array([[n] for n in t.column("length").to_pylist()]))
    pq.write_table(t, f)
    D = io.load_demos(lr)
    ends = np.cumsum([len(d["actions"]) for d in D["demos"]])
    w = np.ones(ends[-1], np.float32)
    w[:ends[0]] = 0                                   # episode 0 removed
    export_curated(lr, tmp_path / "cur", D["demo_names"], w, ends, "t")
    stats = json.loads((tmp_path / "cur" / "meta" / "stats.json").read_text())
    eps = pq.read_table(tmp_path / "cur" / "meta" / "episodes" / "chunk-000" / "file-000.parquet").to_pylist()
    n = [e["length"] for e in eps]
    assert np.isclose(stats["observation.images.agentview"]["mean"][0][0][0],
                      sum(k * (0.5 + 0.1 * (i + 1)) for i, k in enumerate(n)) / sum(n))   # episodes 1-4, weighted
    act = np.concatenate([d["actions"] for d in D["demos"][1:]])
    assert np.allclose(stats["action"]["mean"], act.mean(0)) and stats["action"]["count"] == [len(act)]
    assert np.allclose(eps[0]["stats/action/mean"], D["demos"][1]["actions"].mean(0))


# ---- the second review's cases (each escaped, passed silently or exported a broken folder before) ----
def _rewrite(lr, where, fn):
    f = lr / where / "chunk-000" / "file-000.parquet"
    pq.write_table(fn(pq.read_table(f)), f)


def _setcol(t, name, arr):
    return t.set_column(t.schema.get_field_index(name), name, arr)


def test_ragged_or_duplicated_rows_are_refused(pair):
    lr = pair[1]
    D = io.load_demos(lr)
    rows = [list(map(float, r)) for r in np.concatenate([d["actions"] for d in D["demos"]])]
    rows[0], rows[1] = rows[0][:3], rows[1] + rows[0][3:]          # the same total, one row short, one long
    _rewrite(lr, "data", lambda t: _setcol(t, "action", pa.array(rows, pa.list_(pa.float32()))))
    with pytest.raises(UserError, match="action has frames of other lengths than its width 7"):
        io.load_demos(lr)


def test_an_episode_listed_twice_is_refused(pair):
    lr = pair[1]
    _rewrite(lr, "meta/episodes", lambda t: pa.Table.from_pylist(t.to_pylist()[:4] + [t.to_pylist()[3]]))
    with pytest.raises(UserError, match="lists episode 3 twice"):
        io.load_demos(lr)


def test_parquet_files_of_different_schemas_are_one_line(pair):
    lr = pair[1]
    t = pq.read_table(lr / "data" / "chunk-000" / "file-000.parquet")
    pq.write_table(t.slice(0, 100), lr / "data" / "chunk-000" / "file-000.parquet")
    rest = t.slice(100)
    pq.write_table(_setcol(rest, "index", pa.array(rest.column("index").to_numpy().astype(np.int32))),
                   lr / "data" / "chunk-000" / "file-001.parquet")
    with pytest.raises(UserError, match=r"/data cannot be read \(ArrowInvalid") as e:
        io.load_demos(lr)
    assert "\n" not in str(e.value)
    _rewrite(lr, "meta/episodes", lambda t: t.drop_columns(["length"]))
    with pytest.raises(UserError) as e:
        io.load_demos(lr)
    assert "\n" not in str(e.value)


def _export(lr, dst, keep=None):
    from gib.export import check_export_source, export_curated

    D = io.load_demos(lr)
    ends = np.cumsum([len(d["actions"]) for d in D["demos"]])
    w = np.ones(ends[-1], np.float32) if keep is None else keep(ends)
    check_export_source(lr, [], ends)
    return export_curated(lr, dst, D["demo_names"], w, ends, "t")


@pytest.mark.parametrize("spoil, message", [
    (lambda lr: _rewrite(lr, "meta/episodes", lambda t: t.drop_columns(["tasks"])), "lacks the column tasks"),
    (lambda lr: (lr / "meta" / "stats.json").write_text("{bad"), "stats.json is not JSON"),
    (lambda lr: (lr / "videos" / "observation.images.agentview" / "chunk-000" / "ghost.mp4").symlink_to("/nowhere"),
     "ghost.mp4 is a link"),
    (lambda lr: _rewrite(lr, "meta/episodes", lambda t: _setcol(
        t, "videos/observation.images.agentview/file_index", pa.array([7] * len(t)))), "no such video file"),
    (lambda lr: _rewrite(lr, "meta/episodes", lambda t: _setcol(
        t, "videos/observation.images.agentview/from_timestamp", pa.array([-5.0] * len(t)))), "not a span of its"),
    (lambda lr: [p.unlink() for p in (lr / "videos").rglob("*.mp4")], "no such video file"),
])
def test_the_export_refuses_what_lerobot_could_not_read(pair, tmp_path, spoil, message):
    lr = pair[1]
    spoil(lr)
    with pytest.raises(UserError, match=message):
        _export(lr, tmp_path / "cur")
    assert not (tmp_path / "cur").exists() and not list(tmp_path.glob(".cur*"))


def test_the_export_keeps_list_and_string_columns_fps_and_a_source_beta(pair, tmp_path):
    lr = pair[1]
    _rewrite(lr, "data", lambda t: t.append_column("note", pa.array(["x"] * len(t))).append_column(
        "beta", pa.array(np.full(len(t), 0.5, np.float32))))
    info = json.loads((lr / "meta" / "info.json").read_text())
    info["features"]["note"] = {"dtype": "string", "shape": [1], "names": None}
    (lr / "meta" / "info.json").write_text(json.dumps(info))
    _export(lr, tmp_path / "cur")
    out = json.loads((tmp_path / "cur" / "meta" / "info.json").read_text())
    assert out["fps"] == 20 and isinstance(out["fps"], int)   # LeRobot's writer needs an int (Fraction(1, fps))
    data = pq.read_table(tmp_path / "cur" / "data" / "chunk-000" / "file-000.parquet")
    assert np.allclose(data.column("beta").to_numpy(), 0.5) and set(data.column("note").to_pylist()) == {"x"}
