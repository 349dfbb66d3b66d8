"""gib.io: atomic artifacts, one-line errors, the HDF5 reader."""
import argparse
import os

import numpy as np
import pytest

from gib import io


def test_atomic_write_keeps_old_file_on_crash(tmp_path):
    p = tmp_path / "a.npz"
    io.save_npz(p, x=np.arange(3))
    with pytest.raises(RuntimeError):
        with io.atomic_path(p) as tmp:
            tmp.write_bytes(b"half a file")
            raise RuntimeError("crash mid-write")
    assert np.array_equal(np.load(p)["x"], np.arange(3))
    assert sorted(os.listdir(tmp_path)) == ["a.npz"], "temporary file left behind"


def test_load_npz_errors_name_file_and_fix(tmp_path):
    from gib.schema import BED, load_npz_as

    with pytest.raises(io.UserError, match=r"bed\.npz not found: run 02_bed\.py first"):
        load_npz_as(BED, tmp_path / "bed.npz", "02_bed.py")
    io.save_npz(tmp_path / "bed.npz", w=np.ones(2))
    with pytest.raises(io.UserError, match=r"lacks keys \['demo_names', 'w_binary', 'z', 'episode_ends'\]"):
        load_npz_as(BED, tmp_path / "bed.npz", "02_bed.py")
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(io.UserError, match="not a readable"):
        load_npz_as(BED, tmp_path / "junk.npz", "02_bed.py")


def test_run_cli_prints_one_line_and_exits_2(capsys):
    def main(args):
        raise io.UserError("data/x.npz not found: run 02_bed.py first")

    with pytest.raises(SystemExit) as e:
        io.run_cli(main, argparse.ArgumentParser(prog="t"), [])
    assert e.value.code == 2
    err = capsys.readouterr().err.strip()
    assert err.endswith("error: data/x.npz not found: run 02_bed.py first")
    assert len(err.splitlines()) == 1


def test_check_writable_rejects_folder(tmp_path):
    with pytest.raises(io.UserError, match="is a folder"):
        io.check_writable(tmp_path)
    # a read-only folder: tests/test_reliability.py::test_read_only_folder_is_refused_before_any_work
    # (which drops root in a forked child, so it never skips)


def test_load_demos_round_trip(synth_h5):
    from synthetic import write_synthetic_demos

    written = write_synthetic_demos(synth_h5, n_good=3, bad_specs=((1,),), seed=3)
    D = io.load_demos(synth_h5)
    assert D["demo_names"] == ["demo_0", "demo_1", "demo_2", "demo_3"]
    assert D["subtask_names"] == ["pick", "place", "close"]
    for w, d in zip(written, D["demos"]):
        assert np.array_equal(d["actions"], w["actions"])
        assert np.array_equal(d["obs"]["robot0_eef_pos"], w["obs"]["robot0_eef_pos"])
        assert d["operator"] == w["operator"]
        assert list(d["gt_subtask_good"]) == list(w["good"])
    assert list(D["demos"][3]["gt_subtask_good"]) == [1, 0, 1]
    with pytest.raises(io.UserError, match="lacks"):
        io.load_demos(synth_h5, obs_keys=["no_such_key"])


def test_demo_names_sort_numerically():
    names = ["demo_10", "demo_2", "demo_1"]
    assert sorted(names, key=io.demo_sort_key) == ["demo_1", "demo_2", "demo_10"]


def test_episode_ends():
    assert io.episode_ends([3, 0, 2]).tolist() == [3, 3, 5]


def test_demo_starts_and_subtask_rows():
    ends = io.episode_ends([3, 0, 2])
    starts = io.demo_starts(ends)
    assert starts.tolist() == [0, 3, 3] and starts.dtype == np.int64
    rows = np.arange(5)
    B = np.array([[[0, 1], [1, 3]], [[0, 0], [0, 0]], [[0, 2], [2, 2]]])      # (N=3, k=2, 2)
    assert [rows[io.subtask_rows(starts, B, i, j)].tolist() for i in range(3) for j in range(2)] == \
        [[0], [1, 2], [], [], [3, 4], []]


def test_signal_bounds_tile_and_match_the_first_rise():
    names = io.SUBTASK_NAMES
    T = 20
    rng = np.random.default_rng(0)
    for _ in range(50):                       # against a direct reading of the rule, on random signals
        sig = {n: (rng.random(T) < 0.1).astype(int) for n in names}
        b = io.signal_bounds(sig, names, T)
        assert b[0, 0] == 0 and b[-1, 1] == T and np.all(b[1:, 0] == b[:-1, 1])
        start = 0
        for j, n in enumerate(names[:-1]):
            hit = [t for t in range(start, T) if sig[n][t]]
            end = hit[0] + 1 if hit else T
            assert b[j].tolist() == [min(start, T), end if start < T else T]
            start = end


def test_atomic_write_has_umask_permissions(tmp_path):
    p = io.save_npz(tmp_path / "b.npz", x=np.zeros(1))
    assert (p.stat().st_mode & 0o777) == (0o666 & ~io._UMASK)


def test_a_figure_path_matplotlib_cannot_write_is_refused_before_any_work(tmp_path, stage):
    """check_paths refuses a figure whose format matplotlib cannot write (03, 06 --summarize used to write
    their table first, then fail in savefig); 06 --summarize leaves no table.md behind."""
    with pytest.raises(io.UserError, match="matplotlib cannot write a .txt figure"):
        io.check_paths({}, {"--figure": tmp_path / "s.txt"})
    assert io.check_paths({}, {"--figure": tmp_path / "s.PDF", "--out": tmp_path / "x.txt"})
    ev = stage("06_eval")
    (tmp_path / "res").mkdir()
    (tmp_path / "res" / "eval_gib_s0.json").write_text("{}")
    with pytest.raises(io.UserError, match="matplotlib cannot write"):
        ev.main(ev.build_parser().parse_args(["--summarize", str(tmp_path / "res"), "--figure", str(tmp_path / "s.txt")]))
    assert not (tmp_path / "res" / "table.md").exists()


@pytest.mark.parametrize("field,value", [("full_task_success", "NaN"), ("full_task_success", '"high"'),
                                         ("full_task_success", "1.5"), ("episodes", "null"), ("subtask_success", "0.5")])
def test_a_summary_refuses_a_malformed_or_non_finite_evaluation_and_keeps_the_old_one(tmp_path, stage, field, value):
    """06 --summarize refuses an eval JSON with NaN, a string, an out-of-range rate or a wrong type in a field
    (in one line naming the file and field), and leaves the previous table.md and figure as they were."""
    import json

    ev = stage("06_eval")
    d = tmp_path / "res"
    d.mkdir()
    good = dict(subtask_success=[1.0, 0.5, 0.5], full_task_success=0.5, episodes=2, seed=0, mask_method="gib",
                episode_full_task=[1, 0], episode_subtasks=[[1, 1, 1], [1, 0, 0]], episode_env_seeds=[10000, 10001])
    text = json.dumps(good)
    (d / "eval_gib_s0.json").write_text(text.replace(f'"{field}": {json.dumps(good[field])}', f'"{field}": {value}'))
    (d / "table.md").write_text("the old table\n")
    with pytest.raises(io.UserError, match=f"eval_gib_s0.json.*(not an evaluation|{field})"):
        ev.main(ev.build_parser().parse_args(["--summarize", str(d), "--figure", str(tmp_path / "s.png")]))
    assert (d / "table.md").read_text() == "the old table\n" and not (tmp_path / "s.png").exists()


def test_a_detection_summary_refuses_nan_and_keeps_the_old_one(tmp_path, stage):
    score = stage("04_score")
    d = tmp_path / "data"
    d.mkdir()
    (d / "detect_gib.json").write_text('{"rho": 3, "auroc": NaN, "precision_at_rho": 0.5, "recall_at_rho": 0.5, '
                                       '"n_removed": 3, "n_labelled": 9, "n_bad": 4, "recall_per_error_kind": {}}')
    (d / "detection.md").write_text("the old table\n")
    with pytest.raises(io.UserError, match="detect_gib.json is not a detection JSON .*NaN is not a finite number"):
        score.main(score.build_parser().parse_args(["--summarize", str(d)]))
    (d / "detect_gib.json").write_text('{"rho": "five", "auroc": 0.9, "precision_at_rho": 0.5, "recall_at_rho": 0.5, '
                                       '"n_removed": 3, "n_labelled": 9, "n_bad": 4, "recall_per_error_kind": {}}')
    with pytest.raises(io.UserError, match="rho is 'five', expected an integer"):
        score.main(score.build_parser().parse_args(["--summarize", str(d)]))
    assert (d / "detection.md").read_text() == "the old table\n"


def test_check_value_types_shapes_ranges_and_finiteness():
    from gib.schema import Field, check_value

    def cf(value, where, kind, lo=None, hi=None, shape=None, choices=None, fix=""):
        return check_value(Field(kind, shape, lo, hi, choices=choices), value, where, fix)
    assert cf(np.int64(3), "f.npz: rho", "int", 0) == 3 and isinstance(cf(np.array(3), "x", "int"), int)
    assert cf(np.array("gib"), "f.npz: method", "str") == "gib"
    assert cf(0.5, "x", "real", 0, 1) == 0.5
    a = cf(np.array([0.0, 1.0]), "x", "array", 0, 1, shape=(2,))
    assert a.tolist() == [0.0, 1.0]
    for value, kind, kw, msg in [
        ("five", "int", {}, r"^f: rho is 'five', expected an integer: rerun 04$"),
        (True, "int", {}, r"is True, expected an integer"),           # a bool is not a count
        (-1, "int", {"lo": 0}, r"is -1, expected an integer in \[0, inf\]"),
        (float("nan"), "real", {}, r"expected a finite number"),
        (5, "str", {}, r"is 5, expected a string"),
        ("x", "str", {"choices": ("a", "b")}, r"expected a string among \['a', 'b'\]"),
        ([], "dict", {}, r"is \[\], expected a mapping"),
        (["a", 1], "str_list", {}, r"expected a list of strings"),
        (np.array([b"x"]), "array", {"shape": (1,)}, r"expected numbers of shape \(1,\)"),
        (np.zeros(3), "array", {"shape": (4,)}, r"expected numbers of shape \(4,\)"),
        (np.array([0.5, np.inf]), "array", {"shape": (None,)}, r"has 1 NaN/Inf value among 2, expected finite numbers of shape \(n,\)"),
        (np.array([0.5, 2.0]), "array", {"shape": (2,), "lo": 0, "hi": 1}, r"in \[0, 1\]"),
    ]:
        with pytest.raises(io.UserError, match=msg):
            cf(value, "f: rho", kind, fix="rerun 04", **kw)


def test_load_mask_checks_every_field(tmp_path):
    good = dict(demo_names=np.array(["demo_0", "demo_1"]), beta=np.ones((2, 3), np.int8),
                step_weight=np.ones(5, np.float32), episode_ends=np.array([2, 5]), method=np.array("gib"),
                rho=np.int64(1), scoring=np.array(""))
    np.savez(tmp_path / "m.npz", **good)
    m = io.load_mask(tmp_path / "m.npz")
    assert m["method"] == "gib" and m["rho"] == 1 and m["demo_names"] == ["demo_0", "demo_1"]
    for key, value, msg in [("step_weight", np.array([1, 1, 1, 1, 1e30]), "step_weight"),
                            ("step_weight", np.ones(4), r"4 steps do not match episode_ends, which end at 5"),
                            ("episode_ends", np.array([5, 2]), "increasing"),
                            ("rho", np.array("five"), "rho is 'five'"),
                            ("method", np.array(5), "method is 5"),
                            ("beta", np.full((2, 3), 2), "beta")]:
        np.savez(tmp_path / "bad.npz", **{**good, key: value})
        with pytest.raises(io.UserError, match=msg):
            io.load_mask(tmp_path / "bad.npz")


def test_a_full_disk_is_a_one_line_refusal_before_writing(tmp_path, monkeypatch):
    """Disk full (issue #50): the writers check the room for what they write before they start; the old file stays,
    no temporary file is left (the HDF5 library can crash, not raise, when a disk fills mid-write)."""
    import shutil
    from collections import namedtuple

    from gib.io import save_json, save_npz

    old = tmp_path / "m.npz"
    save_npz(old, x=np.zeros(3))
    before = old.read_bytes()
    usage = namedtuple("usage", "total used free")
    monkeypatch.setattr(shutil, "disk_usage", lambda p: usage(10**9, 10**9, 1000))
    with pytest.raises(io.UserError, match=r"not enough disk space to write .*m\.npz: 0 MiB free"):
        save_npz(old, x=np.zeros(10**5))
    with pytest.raises(io.UserError, match="not enough disk space"):
        save_json(tmp_path / "r.json", {"x": 1})
    from conftest import load_stage

    c = load_stage("01_collect")
    with pytest.raises(io.UserError, match=r"not enough disk space to write .*d\.hdf5"):
        c.main(c.build_parser().parse_args(["--config", "expert-rich", "--n-expert", "1", "--n-lay", "0",
                                            "--out", str(tmp_path / "d.hdf5"), "--figures", ""]))
    assert old.read_bytes() == before and sorted(p.name for p in tmp_path.iterdir()) == ["m.npz"]
