"""gib/schema.py: each artifact's one schema rejects each kind of structural lie, on tiny synthetic files
(issue #50): group/dataset swaps, links, huge declared shapes, zero-width arrays, wrong dtypes, shapes that
disagree between fields, and the rules between fields."""
import json
import zipfile

import h5py
import numpy as np
import pytest
import torch

from gib import io
from gib.io import UserError
from gib.schema import (BED, CHECKPOINT, DEMO, DETECT, EVAL, MASK, SEGMENTS, Field, Schema, check, check_h5,
                        check_value, load_json_as, load_npz_as, npz_declared, read_bounds_csv)


def demo_file(path, T=5, edit=None):
    """One good demo (actions (T, 7), two obs keys, signals, states), then `edit(group)` spoils it."""
    with h5py.File(path, "w") as f:
        g = f.create_group("data/demo_0")
        g["actions"] = np.zeros((T, 7), np.float32)
        g["states"] = np.zeros((T, 4))
        g["obs/robot0_eef_pos"] = np.zeros((T, 3))
        g["obs/object"] = np.zeros((T, 6))
        g["datagen_info/subtask_term_signals/pick"] = np.zeros(T, np.int8)
        g.attrs["gt_subtask_good"] = np.array([1, 0, 1])
        if edit:
            edit(f, g)
    return path


def h5_check(path):
    with h5py.File(path, "r") as f:
        return check_h5(DEMO, f["data/demo_0"], path, "data/demo_0", {"k": 3})


def test_a_good_demo_passes_and_binds_its_dims(tmp_path):
    with h5py.File(demo_file(tmp_path / "d.hdf5"), "r") as f:
        dims = {"k": 3}
        attrs = check_h5(DEMO, f["data/demo_0"], "d", "data/demo_0", dims)
    assert dims == {"k": 3, "T": 5, "A": 7} and attrs["gt_subtask_good"].tolist() == [1, 0, 1]
    assert attrs["seed"] is None and attrs["operator"] is None   # absent optional attributes: their defaults


def _swap(key, as_group):
    def edit(f, g):
        del g[key]
        if as_group:
            g.create_group(key)
        else:
            g[key] = np.zeros(5)
    return edit


@pytest.mark.parametrize("edit, message", [
    (_swap("obs", as_group=False), r"data/demo_0/obs is a dataset, expected a group \(robomimic layout\)"),
    (_swap("actions", as_group=True), r"data/demo_0/actions is a group, expected a dataset"),
    (lambda f, g: g["obs"].__setitem__("ghost", h5py.SoftLink("/nowhere")), r"obs/ghost is a link \(SoftLink\)"),
    (lambda f, g: g["obs"].__setitem__("far", h5py.ExternalLink("missing.h5", "/x")), r"obs/far is a link \(ExternalLink\)"),
    (lambda f, g: g["obs"].create_dataset("huge", shape=(5, 10**9), dtype="f8"), r"obs/huge declares shape \(5, 1000000000\)"),
    (lambda f, g: (g.__delitem__("actions"), g.__setitem__("actions", np.zeros((5, 0)))),
     r"actions has rows of shape \(0,\), expected \(A\+?,\)|actions has shape"),
    (lambda f, g: (g.__delitem__("actions"), g.__setitem__("actions", np.zeros((0, 7)))), r"actions has shape \(0, 7\)"),
    (lambda f, g: (g.__delitem__("actions"), g.__setitem__("actions", np.array([b"ab"] * 5))), r"actions holds \|S2 values"),
    (lambda f, g: g["obs"].__setitem__("short", np.zeros((4, 2))), r"obs/short has 4 steps but the demo's actions have 5"),
    (lambda f, g: (g["obs"].__delitem__("robot0_eef_pos"), g["obs"].__setitem__("robot0_eef_pos", np.zeros((5, 2)))),
     r"robot0_eef_pos has rows of shape \(2,\), expected \(3,\)"),
    (lambda f, g: g["datagen_info/subtask_term_signals"].create_group("place"),
     r"subtask_term_signals/place is a group, expected a dataset"),
    (lambda f, g: g.attrs.__setitem__("gt_subtask_good", np.array([1, 5, 1])), r"gt_subtask_good'\] is \[1, 5, 1\]"),
    (lambda f, g: g.attrs.__setitem__("gt_subtask_good", np.array([1, 1])), r"expected integers of shape \(3,\)"),
    (lambda f, g: g.attrs.__setitem__("seed", "abc"), r"attrs\['seed'\] is 'abc', expected an integer"),
    (lambda f, g: g.attrs.__setitem__("gt_errors", "[1"), r"attrs\['gt_errors'\] is not JSON"),
    (lambda f, g: g.attrs.__setitem__("gt_recoveries", json.dumps([["missed_grasp", 2, 99]])),
     r"gt_recoveries.\] must list \[error kind, error step, recovery step\] with 0 <= error step <= recovery step <= 5"),
])
def test_the_demo_schema_rejects_each_structural_lie(tmp_path, edit, message):
    p = demo_file(tmp_path / "d.hdf5", edit=edit)
    with pytest.raises(UserError, match=message) as e:
        h5_check(p)
    assert "\n" not in str(e.value)


def test_a_declared_huge_dataset_is_refused_before_any_read(tmp_path, monkeypatch):
    """The size bound reads the declared shape only: the dataset's data is never touched."""
    p = demo_file(tmp_path / "d.hdf5", edit=lambda f, g: g["obs"].create_dataset("huge", shape=(5, 10**9), dtype="f8"))
    monkeypatch.setattr(h5py.Dataset, "__getitem__", lambda *a: pytest.fail("read data"))
    with pytest.raises(UserError, match="over 8 GiB"):
        h5_check(p)


def test_load_demos_goes_through_the_schema(tmp_path):
    p = demo_file(tmp_path / "d.hdf5", edit=lambda f, g: g["obs"].__setitem__("ghost", h5py.SoftLink("/nowhere")))
    with pytest.raises(UserError, match="obs/ghost is a link"):
        io.load_demos(p)
    p = demo_file(tmp_path / "e.hdf5", edit=lambda f, g: g["obs"].__setitem__("object", np.full((5, 6), np.nan))
                  if g["obs"].__delitem__("object") is None else None)
    with pytest.raises(UserError, match=r"obs/object has 30 NaN/Inf values among 30, expected finite numbers"):
        io.load_demos(p)


def test_an_npz_declared_shape_is_bounded_from_its_header_alone(tmp_path):
    """A member whose .npy header declares (10^9, 10^3) floats is refused from the header (no 8 TB read)."""
    p = tmp_path / "mask.npz"
    io.save_npz(p, beta=np.ones((2, 3)))
    header = np.lib.format
    with zipfile.ZipFile(p, "a") as z, z.open("step_weight.npy", "w") as fh:
        header.write_array_header_2_0(fh, {"descr": "<f8", "fortran_order": False, "shape": (10**9, 1000)})
    assert npz_declared(p)["step_weight"][0] == (10**9, 1000)
    with pytest.raises(UserError, match=r"step_weight declares shape \(1000000000, 1000\)"):
        load_npz_as(MASK, p, "04_score.py")


def good_mask():
    return dict(demo_names=np.array(["demo_0", "demo_1"]), beta=np.array([[1, 0], [1, 1]], np.int8),
                episode_ends=np.array([3, 7]), step_weight=np.array([1, 1, 1, 0, 1, 1, 1], np.float32),
                method=np.array("gib"), rho=np.int64(1))


@pytest.mark.parametrize("key, value, message", [
    ("beta", np.ones((3, 2)), r"beta is .*expected numbers of shape \(2, n\)|beta is .*expected numbers of shape \(2, k\)"),
    ("beta", np.full((2, 2), 2), r"in \[0, 1\]"),
    ("episode_ends", np.array([7, 3]), "episode_ends must be increasing"),
    ("episode_ends", np.array([3.0, 7.0]), "episode_ends is"),                # floats are not step counts
    ("step_weight", np.ones(6, np.float32), "its 6 steps do not match episode_ends, which end at 7"),
    ("step_weight", np.array([np.nan] * 7), "expected finite numbers"),
    ("demo_names", np.array([1, 2]), r"demo_names is \[1, 2\], expected strings"),
    ("rho", np.array("five"), "rho is 'five', expected an integer"),
    ("method", np.int64(5), "method is 5, expected a string"),
])
def test_the_mask_schema_relates_its_fields(tmp_path, key, value, message):
    np.savez(tmp_path / "m.npz", **{**good_mask(), key: value})
    with pytest.raises(UserError, match=message):
        load_npz_as(MASK, tmp_path / "m.npz", "04_score.py")


def test_dims_bind_across_fields_and_plus_means_at_least_one():
    dims = {}
    check(Schema("s", "fix", {"a": Field("array", ("N", "k+")), "b": Field("array", ("N",))}),
          {"a": np.zeros((2, 3)), "b": np.zeros(2)}, "f", dims=dims)
    assert dims == {"N": 2, "k": 3}
    with pytest.raises(UserError, match=r"f: b is \[0.0, 0.0, 0.0\], expected numbers of shape \(2,\)"):
        check(Schema("s", "fix", {"a": Field("array", ("N",)), "b": Field("array", ("N",))}),
              {"a": np.zeros(2), "b": np.zeros(3)}, "f")
    with pytest.raises(UserError, match="expected numbers of shape"):
        check_value(Field("array", ("N", "k+")), np.zeros((2, 0)), "f: z")


def test_segments_must_tile_the_demos_they_describe(tmp_path):
    seg = dict(demo_names=np.array(["demo_0"]), k=np.int64(2), subtask_names=np.array(["a", "b"]),
               bounds=np.array([[[0, 2], [2, 5]]]))
    io.save_npz(tmp_path / "s.npz", **seg)
    assert load_npz_as(SEGMENTS, tmp_path / "s.npz", "03", context=dict(lengths=[5], names=["demo_0"]))["k"] == 2
    with pytest.raises(UserError, match="the subtasks of demo_0 do not tile its 6 steps"):
        load_npz_as(SEGMENTS, tmp_path / "s.npz", "03", context=dict(lengths=[6], names=["demo_0"]))
    io.save_npz(tmp_path / "s.npz", **{**seg, "k": np.int64(3)})
    with pytest.raises(UserError, match=r"subtask_names is \['a', 'b'\], expected strings of shape \(3,\)"):
        load_npz_as(SEGMENTS, tmp_path / "s.npz", "03")


def test_bed_latents_must_be_one_row_per_step(tmp_path):
    bed = dict(demo_names=np.array(["demo_0", "demo_1"]), w=np.array([0.2, 0.9], np.float32),
               w_binary=np.array([0, 1], np.int8), z=np.zeros((7, 4), np.float32), episode_ends=np.array([3, 7]))
    io.save_npz(tmp_path / "b.npz", **bed)
    assert load_npz_as(BED, tmp_path / "b.npz", "02")["run_id"] is None
    for key, value, message in [("z", np.zeros((6, 4), np.float32), "its 6 steps do not match"),
                                ("w", np.array([0.2, 1.5], np.float32), r"in \[0, 1\]"),
                                ("w_binary", np.array([0, 2]), r"w_binary is \[0, 2\]"),
                                ("z", np.zeros((7, 0), np.float32), r"z is an array of shape \(7, 0\).*expected floats of shape \(steps, latent >= 1\)")]:
        np.savez(tmp_path / "b.npz", **{**bed, key: value})
        with pytest.raises(UserError, match=message):
            load_npz_as(BED, tmp_path / "b.npz", "02")


def test_json_artifacts_through_their_schemas(tmp_path):
    p = tmp_path / "e.json"
    good = dict(subtask_success=[1.0, 0.5], full_task_success=0.5, episodes=2, seed=0, mask_method="gib",
                episode_full_task=[1, 0])
    p.write_text(json.dumps(good))
    assert load_json_as(EVAL, p)["variant"] == ""
    for edit, message in [({"episode_full_task": [1, 0, 1]}, r"episode_full_task is \[1, 0, 1\], expected a list of 2"),
                          ({"episode_full_task": [1, 2]}, "among"),
                          ({"denoiser": ["unet"]}, r"denoiser is \['unet'\], expected a string"),
                          ({"subtask_success": []}, r"subtask_success is \[\], expected a list"),
                          ({"full_task_success": True}, "full_task_success is True")]:
        p.write_text(json.dumps({**good, **edit}))
        with pytest.raises(UserError, match=message):
            load_json_as(EVAL, p)
    p.write_text(json.dumps(good))
    with pytest.raises(UserError, match=r"lacks keys \['train_steps'\]"):
        load_json_as(EVAL, p, require=("train_steps",))
    p.write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(UserError, match="nested too deep"):
        load_json_as(DETECT, p)
    p.write_text(json.dumps({"auroc_ci": "xy"}))
    with pytest.raises(UserError, match=r"auroc_ci is 'xy', expected a list of 2 finite numbers in \[0, 1\]"):
        load_json_as(DETECT, p)
    p.write_text(json.dumps({"recall_per_error_kind": {"missed_grasp": {"removed": 1}}}))
    with pytest.raises(UserError, match=r"recall_per_error_kind.missed_grasp lacks keys \['total'\]"):
        load_json_as(DETECT, p)


def test_the_checkpoint_schema_binds_the_normalisers_to_the_config():
    import torch

    from gib.diffusion import DiffusionPolicy, PolicyConfig, Normalizer, make_checkpoint, EMA, check_checkpoint

    cfg = PolicyConfig(obs_dim=3, action_dim=2, width=8, down_dims=(8, 16), n_groups=4)
    pol = DiffusionPolicy(cfg, Normalizer.fit(np.zeros((4, 3))), Normalizer.fit(np.zeros((4, 2))))
    ck = make_checkpoint(pol, EMA(pol), mask_method="gib", seed=0, env_args={"env_name": "GiBDrawer"})
    check_checkpoint(ck, "p.pt")
    bad = {**ck, "obs_norm": {"scale": torch.ones(4), "offset": torch.zeros(4)}}
    with pytest.raises(UserError, match=r"p.pt: obs_norm.scale is not floats of shape \(3,\)"):
        check_checkpoint(bad, "p.pt")
    with pytest.raises(UserError, match=r"p.pt: meta.env_args is \[\], expected a mapping"):
        check_checkpoint({**ck, "meta": {**ck["meta"], "env_args": []}}, "p.pt")
    with pytest.raises(UserError, match=r"p.pt: config.kernel_size is 4, not odd"):
        check_checkpoint({**ck, "config": {**ck["config"], "kernel_size": 4}}, "p.pt")
    assert set(CHECKPOINT.fields) == {"config", "meta", "obs_norm", "act_norm", "ema_state_dict"}


@pytest.mark.parametrize("row, msg", [
    ("demo_0,pick,x,3", r"line 2: start is 'x', expected an integer in \[0, inf\]"),
    ("demo_0,pick,-2,3", r"line 2: start is -2, expected an integer in \[0, inf\]"),
    ("demo_0,pick,4,3", r"line 2: \[4, 3\) is not inside demo_0's 5 steps"),
    ("demo_0,pick,0,6", r"line 2: \[0, 6\) is not inside demo_0's 5 steps"),
    ("demo_9,pick,0,5", r"line 2: demo 'demo_9' is not in the HDF5"),
])
def test_bounds_csv_rows_go_through_their_schema(tmp_path, row, msg):
    p = tmp_path / "b.csv"
    p.write_text("demo,subtask,start,end\n" + row + "\n")
    with pytest.raises(UserError, match=msg):
        read_bounds_csv(p, ["demo_0"], [5], ["pick"])
    p.write_text("demo,subtask,start,end\ndemo_0,pick,0,5\n")
    assert read_bounds_csv(p, ["demo_0"], [5], ["pick"]).tolist() == [[[0, 5]]]


# ---- the second review's cases (each escaped as a traceback, or passed, before) ----
def test_segments_of_more_demos_than_the_hdf5_is_one_line(tmp_path):
    np.savez(tmp_path / "s.npz", demo_names=np.array(["a", "b"]), k=np.array(1), subtask_names=np.array(["x"]),
             bounds=np.array([[[0, 5]], [[0, 5]]]))
    with pytest.raises(UserError, match="bounds describe 2 demos, the HDF5 holds 1"):
        load_npz_as(SEGMENTS, tmp_path / "s.npz", "03", context=dict(lengths=np.array([5]), names=["a"]))


def test_a_json_number_too_large_for_a_float_is_refused(tmp_path):
    p = tmp_path / "eval_x_s0.json"
    p.write_text('{"subtask_success": [1], "full_task_success": 1' + "0" * 400 + ', "episodes": 1, "seed": 0, '
                 '"mask_method": "all"}')
    with pytest.raises(UserError, match="full_task_success is .*expected a finite number"):
        load_json_as(EVAL, p)


def test_a_detect_report_beside_a_junk_mask_is_refused(tmp_path):
    (tmp_path / "detect_gib.json").write_text(json.dumps({"beta_sha256": "x"}))
    for junk in (b"", b"PK\x03\x04garbage"):
        (tmp_path / "mask_gib.npz").write_bytes(junk)
        with pytest.raises(UserError, match="does not describe .*mask_gib.npz"):
            io.load_detect_report(tmp_path / "detect_gib.json", "gib")


def test_odd_hdf5_members_and_attributes(tmp_path):
    p = demo_file(tmp_path / "d.hdf5", edit=lambda f, g: g["obs"].__setitem__("foo", np.dtype("f4")))
    with pytest.raises(UserError, match=r"obs/foo is a Datatype, not data"):
        io.load_demos(p)
    p = demo_file(tmp_path / "e.hdf5", edit=lambda f, g: f["data"].attrs.__setitem__(
        "env_args", '{"env_name": "x", "n": NaN}'))
    with pytest.raises(UserError, match=r"env_args'\] is not JSON"):
        io.load_demos(p)
    p = demo_file(tmp_path / "f.hdf5", edit=lambda f, g: f["data"].attrs.__setitem__("env_args", '{"env_name": 5}'))
    with pytest.raises(UserError, match=r"env_args'\].env_name is 5, expected a string"):
        io.load_demos(p)
    p = demo_file(tmp_path / "g.hdf5", edit=lambda f, g: g.attrs.__setitem__(
        "gt_recoveries", json.dumps([["drop", 4, 2]])))
    with pytest.raises(UserError, match="0 <= error step <= recovery step"):
        io.load_demos(p)


def test_states_and_signals_are_read_finite(tmp_path):
    def nan_states(f, g):
        g["states"][1, 0] = np.nan
    with pytest.raises(UserError, match=r"data/demo_0/states has 1 NaN/Inf value"):
        io.load_demos(demo_file(tmp_path / "d.hdf5", edit=nan_states))

    def nan_signal(f, g):
        del g["datagen_info/subtask_term_signals/pick"]
        g["datagen_info/subtask_term_signals/pick"] = np.array([0, 0, np.inf, 1, 1])
    with pytest.raises(UserError, match=r"subtask_term_signals/pick has 1 NaN/Inf value"):
        io.load_demos(demo_file(tmp_path / "e.hdf5", edit=nan_signal))


def test_a_string_obs_key_is_left_out_not_a_refusal(tmp_path):
    """A robomimic file may hold a text observation (a language goal): it is left out of the low-dim obs, and
    refused only where it is asked for."""
    p = demo_file(tmp_path / "d.hdf5", edit=lambda f, g: g["obs"].__setitem__("lang", np.array([b"open"] * 5)))
    assert "lang" not in io.lowdim_keys(p)[0]
    assert set(io.load_demos(p, obs_keys=["object"])["demos"][0]["obs"]) == {"object"}
    with pytest.raises(UserError, match=r"obs/lang is .*expected numbers"):
        io.load_demos(p, obs_keys=["lang"])


def test_npz_pickles_and_total_size_are_refused_by_name(tmp_path):
    np.savez(tmp_path / "m.npz", **good_mask(), junk=np.array([{"a": 1}], dtype=object))
    with pytest.raises(UserError, match=r"m.npz: junk holds Python objects \(a pickle\)"):
        load_npz_as(MASK, tmp_path / "m.npz", "04_score.py")
    with zipfile.ZipFile(tmp_path / "big.npz", "w") as z:
        for name in ("a", "b", "c"):   # 3 x 4 GiB declared, each under the per-array bound
            with z.open(f"{name}.npy", "w") as fh:
                np.lib.format.write_array_header_1_0(fh, {"descr": "<f8", "fortran_order": False, "shape": (2**29,)})
    with pytest.raises(UserError, match=r"its members declare 12 GiB in all"):
        load_npz_as(MASK, tmp_path / "big.npz", "04_score.py")


def test_small_schema_edges():
    with pytest.raises(UserError, match="is not floats of shape"):   # a sparse tensor is not a normaliser
        check_value(Field("tensor", (3,)), torch.tensor([0.0, 1.0, 2.0]).to_sparse(), "f: scale")
    with pytest.raises(UserError, match=r"f: a is \[\[1\], \[1, 2\]\], expected numbers"):   # ragged
        check_value(Field("array", ("n", "m")), [[1], [1, 2]], "f: a")
    with pytest.raises(UserError, match="episode_ends must be increasing"):   # unsigned: np.diff would wrap
        check(MASK, {**good_mask(), "episode_ends": np.array([10, 5], np.uint64),
                     "step_weight": np.ones(5, np.float32)}, "m")
    with pytest.raises(UserError, match="beta must be 0 or 1"):
        check(MASK, {**good_mask(), "beta": np.array([[1, 0.5], [1, 1]])}, "m")
    a = check(EVAL, {"subtask_success": [1.0], "full_task_success": 1.0, "episodes": 1, "seed": 0,
                     "mask_method": "all"}, "e")
    assert a["variant"] == "" and a["subtask_names"] is None
    d1 = check(DETECT, {}, "d")["recall_per_error_kind"]
    d1["x"] = 1
    assert check(DETECT, {}, "d")["recall_per_error_kind"] == {}   # a default is a copy, never shared


def test_a_checkpoint_config_that_does_not_fit_its_weights_is_refused_before_building(tmp_path):
    """A config of 2.2e12 parameters (MLP width 2^16, depth 256) passes every field's bound; built on the meta
    device it does not match the file's weights, so nothing is allocated."""
    from gib.diffusion import DiffusionPolicy, EMA, Normalizer, PolicyConfig, load_policy, make_checkpoint

    cfg = PolicyConfig(obs_dim=3, action_dim=2, denoiser="mlp", width=8, depth=1)
    pol = DiffusionPolicy(cfg, Normalizer(torch.zeros(3), torch.ones(3)), Normalizer(torch.zeros(2), torch.ones(2)))
    ck = make_checkpoint(pol, EMA(pol), mask_method="all", seed=0, env_args={"env_name": "x"})
    torch.save(ck, tmp_path / "p.pt")
    assert load_policy(tmp_path / "p.pt")[1]["mask_method"] == "all"
    ck["config"].update(width=2**16, depth=256)
    torch.save(ck, tmp_path / "p.pt")
    with pytest.raises(UserError, match="its weights do not fit the network its config builds"):
        load_policy(tmp_path / "p.pt")


def test_a_bed_checkpoint_without_its_standardiser_is_one_line(tmp_path):
    from gib.nets import Encoder, load_bed_encoder

    cfg = {"group_hidden": 8, "fusion_hidden": 8, "latent_dim": 4, "lowdim": {"a": 3}, "images": []}
    enc = Encoder(cfg)
    torch.save({"config": cfg, "encoder": enc.state_dict()}, tmp_path / "bed.pt")
    with pytest.raises(UserError, match="lacks its standardiser"):
        load_bed_encoder(tmp_path / "bed.pt")
