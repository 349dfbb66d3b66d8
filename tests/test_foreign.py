"""GiB on someone else's robomimic file (issue #35): other obs keys, other action sizes, no labels; 03's own
bounds and two-subtask heuristic; 04's --export of the curated data set."""
import hashlib

import h5py
import numpy as np
import pytest

from gib.export import export_curated, kept_runs
from gib.io import LOWDIM_KEYS, UserError, describe_keys, load_demos, lowdim_keys, save_npz


def md5(p):
    return hashlib.md5(open(p, "rb").read()).hexdigest()


@pytest.fixture
def foreign(tmp_path):
    from synthetic import write_foreign_demos

    p = tmp_path / "foreign.hdf5"
    demos, labels = write_foreign_demos(p)
    return p, demos, labels


def main(stage, name, *argv):
    m = stage(name)
    return m.main(m.build_parser().parse_args([str(a) for a in argv]))


# ---------------------------------------------------------------- which obs keys a stage reads
def test_lowdim_keys_are_01s_five_on_its_files_and_the_files_own_elsewhere(synth_h5, foreign):
    assert lowdim_keys(synth_h5) == (LOWDIM_KEYS, {})              # 01's files: exactly as before
    keys, left = lowdim_keys(foreign[0])
    # this project's names first, in their order, then the file's others sorted; the camera left out, with why
    assert keys == ["robot0_eef_pos", "robot0_gripper_qpos", "object-state", "robot0_joint_pos_cos",
                    "robot0_joint_pos_sin"]
    assert list(left) == ["agentview_image"] and "not a vector" in left["agentview_image"]
    assert "agentview_image (rows of shape (8, 8, 3)" in describe_keys(keys, left)
    keys, left = lowdim_keys(foreign[0], ["object-state", "robot0_eef_pos"])
    assert keys == ["object-state", "robot0_eef_pos"] and left["robot0_gripper_qpos"] == "not in --obs-keys"
    with pytest.raises(UserError, match="--obs-keys object: not a low-dim obs key"):
        lowdim_keys(foreign[0], ["object"])


# ---------------------------------------------------------------- 03
def test_two_subtask_heuristic_ends_pick_at_the_lift_and_gives_place_the_rest(stage):
    seg = stage("03_segment")
    z = np.array([0.10, 0.05, 0.02, 0.02, 0.03, 0.06, 0.08, 0.08, 0.08, 0.08])
    w = np.array([0.08, 0.08, 0.08, 0.04, 0.04, 0.04, 0.04, 0.08, 0.08, 0.08])
    pos = np.stack([0 * z, 0 * z, z], 1)
    # closes at t=3 (z=0.02); z >= 0.05 first at t=5 -> pick [0, 6); place the rest, whatever follows
    b = seg.heuristic_bounds(pos, w, open_width=0.064, empty_width=0.005, lift=0.03, k=2)
    assert b.tolist() == [[0, 6], [6, 10]]
    with pytest.raises(UserError, match="not k=4"):
        seg.heuristic_bounds(pos, w, open_width=0.064, empty_width=0.005, lift=0.03, k=4)


def test_03_takes_the_subtasks_from_the_flag_and_notes_a_file_without_them(stage, foreign, tmp_path, capsys):
    p, demos, _ = foreign
    b = main(stage, "03_segment", "--data", p, "--out", tmp_path / "s.npz", "--subtasks", "pick", "place",
             "--figure", "")
    s = np.load(tmp_path / "s.npz")
    assert list(s["subtask_names"]) == ["pick", "place"] and int(s["k"]) == 2 and b.shape == (len(demos), 2, 2)
    # every synthetic pick ends one step after the carried object first rises 3 cm above the grasp
    assert (b[:, 0, 1] > 10).all() and (b[:, 1, 1] == [d["T"] for d in demos]).all()
    main(stage, "03_segment", "--data", p, "--out", tmp_path / "s3.npz", "--figure", "")
    assert "names no subtasks" in capsys.readouterr().out
    with pytest.raises(UserError, match="not k=4"):
        main(stage, "03_segment", "--data", p, "--out", tmp_path / "s4.npz", "--subtasks", "a", "b", "c", "d")


def test_03_reads_the_users_own_bounds(stage, foreign, tmp_path):
    p, demos, _ = foreign
    csv = tmp_path / "b.csv"
    rows = ["demo,subtask,start,end"] + [f"demo_{i + 1},{s},{a},{b}" for i, d in enumerate(demos)
                                         for s, a, b in (("pick", 0, 10), ("place", 10, d["T"]))]
    csv.write_text("\n".join(rows[:-1]) + "\n")            # the last demo without its place: absent
    with pytest.raises(UserError, match="do not tile"):
        main(stage, "03_segment", "--data", p, "--out", tmp_path / "s.npz", "--source", "file", "--bounds", csv,
             "--subtasks", "pick", "place")
    csv.write_text("\n".join(rows) + "\n")
    b = main(stage, "03_segment", "--data", p, "--out", tmp_path / "s.npz", "--source", "file", "--bounds", csv,
             "--subtasks", "pick", "place")
    assert b.tolist() == [[[0, 10], [10, d["T"]]] for d in demos]
    for bad, msg in ((rows[:1], "no row for 11 demos"), (rows + ["demo_1,pick,0,10"], "given twice"),
                     (rows[:1] + ["demo_1,lift,0,10"], "not one of pick place"),
                     (rows[:1] + ["demo_1,pick,0,9999"], "is not inside"), (["a,b"], "header")):
        csv.write_text("\n".join(bad) + "\n")
        with pytest.raises(UserError, match=msg):
            main(stage, "03_segment", "--data", p, "--out", tmp_path / "s.npz", "--source", "file", "--bounds", csv,
                 "--subtasks", "pick", "place")
    with pytest.raises(UserError, match="goes with --source file"):
        main(stage, "03_segment", "--data", p, "--out", tmp_path / "s.npz", "--bounds", csv)


# ---------------------------------------------------------------- --export
def test_kept_runs_by_hand():
    assert kept_runs([1, 1, 0, 0, 1, 0, 1, 1]) == [(0, 2), (4, 5), (6, 8)]
    assert kept_runs([0, 0]) == [] and kept_runs([1, 1, 1]) == [(0, 3)]


def test_export_splits_at_removed_subtasks_and_leaves_the_input_alone(synth_h5, tmp_path):
    D = load_demos(synth_h5)
    T = [len(d["actions"]) for d in D["demos"]]
    ends = np.cumsum(T)
    sw = [np.ones(t, np.float32) for t in T]
    sw[1][:] = 0                                      # demo_1: everything removed -> no demo
    sw[2][10:20] = 0                                  # demo_2: a middle stretch removed -> two demos
    sw[3][:5] = 0                                     # demo_3: its head removed -> one demo, [5, T)
    before = md5(synth_h5)
    c = export_curated(synth_h5, tmp_path / "cur.hdf5", D["demo_names"], np.concatenate(sw), ends, "test")
    assert md5(synth_h5) == before
    n_demos = len(T) - 1 + 1
    assert c == dict(demos=n_demos, from_demos=len(T) - 1, steps=int(sum(w.sum() for w in sw)))
    with h5py.File(tmp_path / "cur.hdf5") as f, h5py.File(synth_h5) as src:
        got = [(f["data"][n].attrs["source_demo"], int(f["data"][n].attrs["source_start"]),
                int(f["data"][n].attrs["source_end"])) for n in sorted(f["data"], key=lambda n: int(n[5:]))]
        want = [("demo_0", 0, T[0]), ("demo_2", 0, 10), ("demo_2", 20, T[2]), ("demo_3", 5, T[3])]
        want += [(f"demo_{i}", 0, T[i]) for i in range(4, len(T))]
        assert got == want
        assert f["data"].attrs["total"] == c["steps"] and f["data"].attrs["env_args"] == src["data"].attrs["env_args"]
        a, b = f["data/demo_0"], src["data/demo_0"]                # nothing removed: copied whole
        for key in ("actions", "states", "rewards", "dones", "obs/robot0_eef_pos", "obs/object",
                    "datagen_info/subtask_term_signals/pick"):
            np.testing.assert_array_equal(a[key][()], b[key][()])
        assert a.attrs["num_samples"] == T[0] and a.attrs["operator"] == "expert"
        assert "gt_subtask_good" not in a.attrs and "gt_errors" not in a.attrs     # labels of the source demo
        c2, s2 = f["data/demo_2"], src["data/demo_2"]              # the second run of demo_2: rows 20..T
        np.testing.assert_array_equal(c2["obs/robot0_eef_pos"][()], s2["obs/robot0_eef_pos"][20:])
        np.testing.assert_array_equal(c2["actions"][()], s2["actions"][20:])
        assert c2["beta"].shape == (T[2] - 20,) and (c2["beta"][()] == 1).all()
        # filter keys carried over to the new names: demo_1 (expert, all removed) is gone, demo_2 is two demos
        assert [n.decode() for n in f["mask/expert"][()]] == [f"demo_{i}" for i in range(8)]   # 8 - 1 + 1
        assert [n.decode() for n in f["mask/lay"][()]] == [f"demo_{i}" for i in range(8, n_demos)]
    with pytest.raises(UserError, match="keeps no step"):
        export_curated(synth_h5, tmp_path / "none.hdf5", D["demo_names"], np.zeros(ends[-1]), ends, "test")
    assert not (tmp_path / "none.hdf5").exists()


# ---------------------------------------------------------------- the whole path on a foreign file
def test_02_to_05_run_on_a_foreign_file_and_export_its_curated_copy(stage, foreign, tmp_path, capsys,
                                                                    torch_one_thread):
    p, demos, labels = foreign
    before = md5(p)
    main(stage, "02_bed", "--data", p, "--out", tmp_path / "bed.npz", "--epochs", "120", "--warmup", "30",
         "--steps-per-demo", "8", "--path-len", "16", "--latent-dim", "8", "--pool-seeds", "--figures", "", "--obs", "lowdim")
    out = capsys.readouterr().out
    assert "low-dim obs used: robot0_eef_pos robot0_gripper_qpos object-state" in out
    assert "left out: agentview_image (a camera; --obs lowdim)" in out         # left out, and said so
    main(stage, "03_segment", "--data", p, "--out", tmp_path / "seg.npz", "--subtasks", "pick", "place",
         "--figure", "")
    res = main(stage, "04_score", "--data", p, "--bed", tmp_path / "bed.npz", "--bed-pool", "none",
               "--segments", tmp_path / "seg.npz", "--out", tmp_path / "mask_gib.npz", "--figures", "",
               "--rho", "3", "--scoring", "paper", "--export", tmp_path / "cur.hdf5")
    out = capsys.readouterr().out
    assert "detection metrics skipped" in out and res["metrics"] is None
    assert not (tmp_path / "detect_gib.json").exists()
    kept = int((res["step_weight"] > 0).sum())
    with h5py.File(tmp_path / "cur.hdf5") as f:
        assert sum(len(f["data"][n]["actions"]) for n in f["data"]) == kept == f["data"].attrs["total"]
        assert set(f["mask"]) == {"train", "valid"}
        assert all(f["data"][n]["actions"].shape[1] == 4 for n in f["data"])
    assert md5(p) == before
    from test_policy import train_args

    pol = stage("05_train_policy")
    pol.main(train_args(stage, p, tmp_path / "mask_gib.npz", tmp_path / "pol.pt"))
    from gib.diffusion import load_policy

    policy, meta = load_policy(tmp_path / "pol.pt")
    assert policy.cfg.action_dim == 4 and policy.cfg.obs_keys == lowdim_keys(p)[0]
    # 06 rolls a robosuite policy (env_args type 1) out in robosuite: without robosuite, one line says how to install it
    ev = stage("06_eval")
    with pytest.raises(UserError, match="make robosuite-venv"):
        ev.main(ev.build_parser().parse_args(["--policy", str(tmp_path / "pol.pt"), "--episodes", "1",
                                              "--out", str(tmp_path / "e.json")]))


def test_what_a_foreign_file_lacks_is_refused_in_one_line(stage, tmp_path):
    from synthetic import write_foreign_demos

    p = tmp_path / "f.hdf5"
    write_foreign_demos(p)
    with h5py.File(p, "a") as f:                      # no finger opening, and no vector obs but the hand
        for n in f["data"]:
            del f["data"][n]["obs/robot0_gripper_qpos"]
    with pytest.raises(UserError, match="no obs robot0_gripper_qpos, the heuristic's cues.*--source file"):
        main(stage, "03_segment", "--data", p, "--out", tmp_path / "s.npz", "--subtasks", "pick", "place")
    with h5py.File(p, "a") as f:
        for n in f["data"]:
            for k in list(f["data"][n]["obs"]):
                if k != "agentview_image":
                    del f["data"][n]["obs"][k]
    with pytest.raises(UserError, match="obs has no low-dim key"):
        main(stage, "02_bed", "--data", p, "--out", tmp_path / "bed.npz", "--obs", "lowdim", "--figures", "")


def test_export_path_must_be_hdf5_and_not_the_input(stage, foreign, tmp_path):
    p, _, _ = foreign
    base = ["--data", p, "--bed", tmp_path / "bed.npz", "--segments", tmp_path / "seg.npz", "--figures", ""]
    save_npz(tmp_path / "bed.npz", demo_names=np.array(["x"]), w=np.ones(1, np.float32))
    for export, msg in ((tmp_path / "cur.npz", "give a .hdf5 path"), (p, "is also the input --data")):
        with pytest.raises(UserError, match=msg):
            main(stage, "04_score", *base, "--method", "all", "--rho", "0", "--export", export)


def test_review_fixes_bom_env_source_repeated_flags_and_drawer_files(stage, synth_h5, foreign, tmp_path):
    p, demos, _ = foreign
    # a spreadsheet's CSV: a byte-order mark and blank lines
    rows = ["demo,subtask,start,end", ""] + [f"demo_{i + 1},pick,0,10\ndemo_{i + 1},place,10,{d['T']}"
                                             for i, d in enumerate(demos)]
    (tmp_path / "b.csv").write_bytes(("\n".join(rows) + "\n  \n").encode("utf-8-sig"))
    b = main(stage, "03_segment", "--data", p, "--out", tmp_path / "s.npz", "--source", "file", "--bounds",
             tmp_path / "b.csv", "--subtasks", "pick", "place")
    assert b.shape == (len(demos), 2, 2)
    # --source env on a file without the heuristic's cues: the env's bounds, nothing to compare with
    with h5py.File(synth_h5, "a") as f:
        for n in f["data"]:
            del f["data"][n]["obs/robot0_gripper_qpos"]
    main(stage, "03_segment", "--data", synth_h5, "--out", tmp_path / "e.npz", "--source", "env", "--figure", "")
    # --obs-keys given twice adds up
    args = stage("05_train_policy").build_parser().parse_args(["--obs-keys", "a", "b", "--obs-keys", "c"])
    assert args.obs_keys == ["a", "b", "c"]
    # a file that claims the drawer task must hold its five keys (05 refuses, naming the missing one)
    from test_policy import train_args

    with h5py.File(synth_h5, "a") as f:
        f["data"].attrs["env_args"] = '{"env_name": "GiBDrawer", "env_kwargs": {}}'
    from test_policy import write_mask

    write_mask(synth_h5, tmp_path / "m.npz", lambda d: np.ones(3))
    with pytest.raises(UserError, match=r"obs lack \['robot0_gripper_qpos'\]"):
        stage("05_train_policy").main(train_args(stage, synth_h5, tmp_path / "m.npz", tmp_path / "p.pt"))


def test_export_keeps_compression_multiplies_a_source_beta_and_refuses_before_04_writes(stage, synth_h5, tmp_path):
    D = load_demos(synth_h5)
    T = [len(d["actions"]) for d in D["demos"]]
    with h5py.File(synth_h5, "a") as f:                # a curated file again: its own beta, a gzip camera
        g = f["data/demo_0"]
        g["beta"] = np.full(T[0], 0.5, np.float32)
        g.create_dataset("obs/cam", data=np.zeros((T[0], 4, 4, 3), np.uint8), compression="gzip")
    ends = np.cumsum(T)
    export_curated(synth_h5, tmp_path / "c.hdf5", D["demo_names"], np.ones(ends[-1]), ends, "test")
    with h5py.File(tmp_path / "c.hdf5") as f:
        assert (f["data/demo_0/beta"][()] == 0.5).all() and f["data/demo_0/obs/cam"].compression == "gzip"
    # a mask that keeps nothing: 04 refuses before it writes its mask (the export would be empty)
    from test_score import synth_bed

    synth_bed(synth_h5, tmp_path / "bed.npz")
    main(stage, "03_segment", "--data", synth_h5, "--out", tmp_path / "seg.npz", "--source", "env", "--figure", "")
    n_present = int((np.load(tmp_path / "seg.npz")["bounds"][:, :, 1] > np.load(tmp_path / "seg.npz")["bounds"][:, :, 0]).sum())
    with pytest.raises(UserError, match="keeps no step"):
        main(stage, "04_score", "--data", synth_h5, "--bed", tmp_path / "bed.npz", "--bed-pool", "none", "--segments",
             tmp_path / "seg.npz", "--method", "lof", "--rho", n_present, "--out", tmp_path / "mask_lof.npz",
             "--figures", "", "--export", tmp_path / "x.hdf5")
    assert not (tmp_path / "mask_lof.npz").exists() and not (tmp_path / "x.hdf5").exists()
