"""README "Reliability": every stage refuses bad input before it touches an artifact.

Each case feeds one bad input to a stage and asserts three things:
  1. a nonzero exit,
  2. one line on stderr, no traceback,
  3. every file that existed before is byte-identical afterwards, and no file was added
     (not even a MUJOCO_LOG.TXT in the working folder).
The class tests (CLASS_CASES, one group per failure class of issue #11) run the stage scripts
as subprocesses; the further cases of the hunt (HUNT_CASES) call gib.io.run_cli in-process,
which checks the same three things at a fraction of the cost (no torch import per case).
"""
from __future__ import annotations

import errno
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
import torch

from conftest import ROOT, load_stage
from hostile_cases import nothing, snapshot
from gib import io

pytestmark = pytest.mark.usefixtures("torch_one_thread")

FAST_BED = ["--epochs", "6", "--warmup", "2", "--steps-per-demo", "4", "--path-len", "8", "--latent-dim", "8",
            "--figures", "", "--pool-seeds"]   # one BED run (02's default also trains --pool-seeds 1 2)
FAST_POLICY = ["--steps", "2", "--width", "32", "--depth", "1", "--batch-size", "16", "--threads", "1",
               "--warmup", "0", "--device", "cpu"]


# ----------------------------------------------------------------------------
# a workspace of valid artifacts, made once: ws/demos.hdf5, bed.npz, bed.pt, seg.npz, mask.npz,
# policy.pt, results/eval_all_s0.json
# ----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def workspace(tmp_path_factory):
    from synthetic import write_synthetic_demos

    ws = tmp_path_factory.mktemp("ws")
    h5 = ws / "demos.hdf5"
    write_synthetic_demos(h5, n_good=6, bad_specs=((0,), (1,), (2,)))
    s = load_stage("02_bed")
    s.main(s.build_parser().parse_args(["--data", str(h5), "--out", str(ws / "bed.npz"), *FAST_BED]))
    s = load_stage("03_segment")
    s.main(s.build_parser().parse_args(["--data", str(h5), "--out", str(ws / "seg.npz"), "--source", "env",
                                        "--figure", ""]))
    s = load_stage("04_score")
    s.main(s.build_parser().parse_args(["--method", "all", "--rho", "0", "--data", str(h5), "--bed", str(ws / "bed.npz"),
                                        "--segments", str(ws / "seg.npz"), "--out", str(ws / "mask.npz"),
                                        "--figures", ""]))
    s = load_stage("05_train_policy")
    s.main(s.build_parser().parse_args(["--data", str(h5), "--mask", str(ws / "mask.npz"),
                                        "--out", str(ws / "policy.pt"), *FAST_POLICY]))
    (ws / "results").mkdir()
    (ws / "results" / "eval_all_s0.json").write_text(json.dumps(dict(
        subtask_success=[1.0, 0.5, 0.5], full_task_success=0.5, episodes=2, seed=0, mask_method="all",
        episode_full_task=[1, 0], subtask_names=["pick", "place", "close"])))
    return ws


@pytest.fixture
def ws(workspace, tmp_path):
    """A fresh copy of the workspace for one case to spoil."""
    dst = tmp_path / "ws"
    shutil.copytree(workspace, dst, symlinks=True)
    return dst


def assert_one_line_error(code, err, expect):
    assert code not in (0, None), f"exit {code}: the bad input was accepted"
    lines = err.strip().splitlines()
    assert "Traceback" not in err, err
    assert len(lines) == 1, f"expected one line on stderr, got {len(lines)}:\n{err}"
    assert expect in lines[0], f"{expect!r} not in {lines[0]!r}"


def run_subprocess(ws, script, argv):
    env = dict(os.environ, MUJOCO_GL="egl", MPLBACKEND="Agg")
    r = subprocess.run([sys.executable, str(ROOT / script), *argv], cwd=ws, capture_output=True, text=True,
                       env=env, timeout=120)
    return r.returncode, r.stderr


def run_inprocess(ws, script, argv, capsys, monkeypatch):
    monkeypatch.chdir(ws)
    mod = load_stage(script[:-3])
    capsys.readouterr()
    with pytest.raises(SystemExit) as e:    # any other exception fails the test: a traceback
        io.run_cli(mod.main, mod.build_parser(), argv)
    return e.value.code, capsys.readouterr().err


# ----------------------------------------------------------------------------
# spoilers: each turns the valid workspace into one bad input
# ----------------------------------------------------------------------------
def edit_h5(ws, fn, name="demos.hdf5"):
    with h5py.File(ws / name, "r+") as f:
        fn(f)


def nan_action(ws):
    edit_h5(ws, lambda f: f["data/demo_2/actions"].__setitem__((5, 1), np.nan))


def inf_obs(ws):
    edit_h5(ws, lambda f: f["data/demo_0/obs/robot0_eef_pos"].__setitem__((3, 0), np.inf))


def not_hdf5(ws):
    (ws / "junk.hdf5").write_text("this is not an HDF5 file\n")


def truncated(ws):
    b = (ws / "demos.hdf5").read_bytes()
    (ws / "trunc.hdf5").write_bytes(b[:len(b) // 2])


def subtask_names_not_json(ws):
    edit_h5(ws, lambda f: f["data"].attrs.__setitem__("subtask_names", "pick,place,close"))


def demo_x(ws):
    edit_h5(ws, lambda f: f["data"].move("demo_3", "demo_x"))


def short_actions(ws):
    def fn(f):
        a = f["data/demo_1/actions"][()]
        del f["data/demo_1/actions"]
        f["data/demo_1/actions"] = a[:-4]
    edit_h5(ws, fn)


def truncated_json(ws):
    (ws / "results" / "eval_gib_s0.json").write_text('{"subtask_success": [1.0, ')


def non_object_json(ws):
    (ws / "results" / "eval_gib_s0.json").write_text("[1, 2, 3]\n")


def nan_latents(ws):
    b = dict(np.load(ws / "bed.npz"))
    b["z"][7, 2] = np.nan
    np.savez(ws / "bed.npz", **b)


def nan_policy(ws):
    ck = torch.load(ws / "policy.pt", weights_only=True)
    k = next(k for k, v in ck["ema_state_dict"].items() if v.is_floating_point() and v.numel() > 1)
    ck["ema_state_dict"][k].view(-1)[0] = float("nan")
    torch.save(ck, ws / "policy.pt")


def other_run_pt(ws):
    ck = torch.load(ws / "bed.pt", weights_only=True)
    ck["run_id"] = "0" * 32       # bed.pt from another run (e.g. a kill between 02's two writes)
    torch.save(ck, ws / "bed.pt")


def no_run_id_pt(ws):
    ck = torch.load(ws / "bed.pt", weights_only=True)
    del ck["run_id"]              # an older 02_bed.py's checkpoint beside a new bed.npz
    torch.save(ck, ws / "bed.pt")


def symlink_bed(ws):
    os.symlink("bed.npz", ws / "link.npz")


def contrived_02(ws):
    shutil.copy(ws / "demos.hdf5", ws / "x.pt")


def file_as_folder(ws):
    (ws / "a_file").write_text("x")


D = ["--data", "demos.hdf5"]
SCORE = ["--data", "demos.hdf5", "--bed", "bed.npz", "--segments", "seg.npz", "--figures", "", "--bed-pool", "none"]
TRAIN = ["--data", "demos.hdf5", "--mask", "mask.npz", *FAST_POLICY]

# (id, script, spoiler, argv, expected part of the one-line message)
CLASS_CASES = [
    # 1. an output path that is also an input
    ("1-05-out-is-data", "05_train_policy.py", nothing, [*TRAIN, "--out", "demos.hdf5"], "is also the input --data"),
    ("1-04-out-is-bed-via-symlink", "04_score.py", symlink_bed, [*SCORE, "--rho", "0", "--method", "all",
                                                                 "--out", "link.npz"], "is also the input --bed"),
    ("1-06-out-is-policy", "06_eval.py", nothing, ["--policy", "policy.pt", "--out", "policy.pt"],
     "is also the input --policy"),
    ("1-02-checkpoint-is-data", "02_bed.py", contrived_02, ["--data", "x.pt", "--out", "x.npz", *FAST_BED],
     "the checkpoint beside --out x.pt is also the input --data"),
    # 2. NaN or Inf must not flow through and replace a good artifact
    ("2-02-nan-action", "02_bed.py", nan_action, [*D, "--out", "bed.npz", *FAST_BED], "NaN/Inf"),
    ("2-05-inf-obs", "05_train_policy.py", inf_obs, [*TRAIN, "--out", "policy.pt"], "obs/robot0_eef_pos has 1 NaN/Inf"),
    ("2-04-nan-latents", "04_score.py", nan_latents, [*SCORE, "--rho", "2", "--out", "mask.npz"], "z has 1 NaN/Inf"),
    ("2-06-nan-policy-weights", "06_eval.py", nan_policy, ["--policy", "policy.pt", "--episodes", "2",
                                                          "--out", "results/eval_all_s0.json"], "NaN/Inf"),
    # 3. malformed files and metadata
    ("3-02-not-hdf5", "02_bed.py", not_hdf5, ["--data", "junk.hdf5", "--out", "bed.npz", *FAST_BED],
     "not a readable HDF5"),
    ("3-03-subtask-names-not-json", "03_segment.py", subtask_names_not_json, [*D, "--out", "seg.npz", "--figure", ""],
     "is not JSON"),
    ("3-03-demo-x", "03_segment.py", demo_x, [*D, "--out", "seg.npz", "--figure", ""], "demo_x is not named demo_<integer>"),
    ("3-03-actions-shorter-than-obs", "03_segment.py", short_actions, [*D, "--out", "seg.npz", "--figure", ""],
     "has 74 steps but the demo's actions have 70"),
    ("3-06-summarize-truncated-json", "06_eval.py", truncated_json, ["--summarize", "results", "--figure", "s.png"],
     "is not an evaluation of 06_eval.py"),
    # 4. flags out of range
    ("4-04-lof-neighbors-0", "04_score.py", nothing, [*SCORE, "--method", "lof", "--rho", "2", "--out", "mask.npz",
                                                      "--lof-neighbors", "0"], "--lof-neighbors 0 must be in [1, 10000]"),
    ("4-05-batch-size-0", "05_train_policy.py", nothing, [*TRAIN, "--out", "policy.pt", "--batch-size", "0"],
     "--batch-size 0 must be in [1, "),
    ("4-06-max-steps-minus-10", "06_eval.py", nothing, ["--policy", "policy.pt", "--max-steps", "-10",
                                                         "--out", "results/eval_all_s0.json"], "--max-steps -10"),
    # 5. a pair of artifacts that disagree
    ("5-04-bed-pt-from-another-run", "04_score.py", other_run_pt, [*SCORE, "--rho", "2", "--out", "mask.npz"],
     "come from different runs of 02_bed.py"),
]


@pytest.mark.parametrize("case", CLASS_CASES, ids=[c[0] for c in CLASS_CASES])
def test_class_refused_by_subprocess(ws, case):
    _, script, spoil, argv, expect = case
    spoil(ws)
    before = snapshot(ws)
    code, err = run_subprocess(ws, script, argv)
    assert_one_line_error(code, err, expect)
    assert snapshot(ws) == before, "a pre-existing file changed, or a file was added"


# ----------------------------------------------------------------------------
# the hunt beyond the issue's list: same three assertions, in-process
# ----------------------------------------------------------------------------
def inf_in_bed_w(ws):
    b = dict(np.load(ws / "bed.npz"))
    b["w"][0] = np.inf
    np.savez(ws / "bed.npz", **b)


def w_binary_out_of_range(ws):
    b = dict(np.load(ws / "bed.npz"))
    b["w_binary"][0] = 3
    np.savez(ws / "bed.npz", **b)


def demo_duplicate_number(ws):
    edit_h5(ws, lambda f: f.copy("data/demo_1", "data/demo_01"))


def env_args_not_object(ws):
    edit_h5(ws, lambda f: f["data"].attrs.__setitem__("env_args", "[1, 2]"))


def gt_errors_not_json(ws):
    edit_h5(ws, lambda f: f["data/demo_7"].attrs.__setitem__("gt_errors", "{oops"))


def gt_good_wrong_length(ws):
    edit_h5(ws, lambda f: f["data/demo_7"].attrs.__setitem__("gt_subtask_good", np.array([1, 0])))


def signal_too_short(ws):
    def fn(f):
        del f["data/demo_2/datagen_info/subtask_term_signals/place"]
        f["data/demo_2/datagen_info/subtask_term_signals/place"] = np.zeros(3, np.int64)
    edit_h5(ws, fn)


def obs_width_differs(ws):
    def fn(f):   # robot0_joint_pos: a key whose width robomimic leaves to the robot (eef_pos's is checked as 3)
        v = f["data/demo_4/obs/robot0_joint_pos"][()]
        del f["data/demo_4/obs/robot0_joint_pos"]
        f["data/demo_4/obs/robot0_joint_pos"] = np.concatenate([v, v[:, :1]], 1)
    edit_h5(ws, fn)


def empty_demo(ws):
    def fn(f):
        g = f["data/demo_5"]
        for k in list(g["obs"].keys()):
            del g["obs"][k]
            g[f"obs/{k}"] = np.zeros((0, 3), np.float32)
        del g["actions"]
        g["actions"] = np.zeros((0, 7), np.float32)
    edit_h5(ws, fn)


def no_data_group(ws):
    with h5py.File(ws / "empty.hdf5", "w") as f:
        f.create_group("other")


def empty_subtask_names(ws):
    edit_h5(ws, lambda f: f["data"].attrs.__setitem__("subtask_names", "[]"))


def hardlink_out(ws):
    os.link(ws / "demos.hdf5", ws / "hard.hdf5")


def mask_is_junk(ws):
    (ws / "mask.npz").write_bytes(b"PK not really")


def policy_is_junk(ws):
    (ws / "policy.pt").write_bytes(b"\x80\x04 junk")


def bed_pt_is_junk(ws):
    (ws / "bed.pt").write_bytes(b"\x80\x04 junk")


def nan_in_obs_norm(ws):
    ck = torch.load(ws / "policy.pt", weights_only=True)
    ck["obs_norm"]["scale"][0] = float("inf")
    torch.save(ck, ws / "policy.pt")


HUNT_CASES = [
    ("03-out-under-a-file", "03_segment.py", file_as_folder, [*D, "--out", "a_file/seg.npz", "--figure", ""],
     "cannot create folder"),
    ("02-truncated-hdf5", "02_bed.py", truncated, ["--data", "trunc.hdf5", "--out", "bed.npz", *FAST_BED], "trunc.hdf5"),
    ("04-out-is-segments-via-dot", "04_score.py", nothing, [*SCORE, "--rho", "0", "--method", "all",
                                                              "--out", "./sub/../seg.npz"], "is also the input --segments"),
    # paths
    ("02-out-is-data", "02_bed.py", lambda ws: shutil.copy(ws / "demos.hdf5", ws / "d.npz"),
     ["--data", "d.npz", "--out", "d.npz", *FAST_BED], "--out d.npz is also the input --data"),
    ("02-figures-under-data", "02_bed.py", nothing, [*D, "--out", "b2.npz", "--figures", "demos.hdf5"],
     "cannot create folder demos.hdf5"),
    ("03-out-is-data-hardlink", "03_segment.py", hardlink_out, [*D, "--out", "hard.hdf5", "--figure", ""],
     "is also the input --data"),
    ("03-figure-is-data", "03_segment.py", nothing, [*D, "--out", "seg2.npz", "--figure", "demos.hdf5"],
     "--figure demos.hdf5 is also the input --data"),
    ("03-figure-is-out", "03_segment.py", nothing, [*D, "--out", "s.npz", "--figure", "./s.npz"], "are the same file"),
    ("04-detect-out-is-data", "04_score.py", nothing, [*SCORE, "--method", "all", "--rho", "0", "--out", "m.npz",
                                                        "--detect-out", "demos.hdf5"], "is also the input --data"),
    ("04-out-is-bed-pt", "04_score.py", nothing, [*SCORE, "--method", "all", "--rho", "0", "--out", "bed.pt"],
     "is also the input the checkpoint beside --bed"),
    ("04-out-is-detect-out", "04_score.py", nothing, [*SCORE, "--method", "all", "--rho", "0", "--out", "m.json",
                                                       "--detect-out", "m.json"], "are the same file"),
    ("05-out-is-mask", "05_train_policy.py", nothing, [*TRAIN, "--out", "mask.npz"], "is also the input --mask"),
    ("06-video-is-policy", "06_eval.py", nothing, ["--policy", "policy.pt", "--out", "e.json", "--video", "policy.pt"],
     "--video policy.pt is also the input --policy"),
    ("06-out-is-a-figure", "06_eval.py", nothing, ["--policy", "policy.pt", "--out", "e.png"],
     "an evaluation is a .json file"),
    ("06-video-is-out", "06_eval.py", nothing, ["--policy", "policy.pt", "--out", "e.gif", "--video", "e.gif"],
     "are the same file"),
    ("01-out-is-figure", "01_collect.py", nothing, ["--out", "f/collect_paths.png", "--figures", "f"],
     "end the path in .hdf5"),      # refused before any folder is made (the same-file check would come next)
    ("02-out-under-a-file", "02_bed.py", file_as_folder, [*D, "--out", "a_file/bed.npz", *FAST_BED], "cannot create folder"),
    # non-finite numbers
    ("04-inf-w", "04_score.py", inf_in_bed_w, [*SCORE, "--rho", "2", "--out", "mask.npz"], "w has 1 NaN/Inf"),
    ("03-nan-action", "03_segment.py", nan_action, [*D, "--out", "seg.npz", "--figure", ""], "actions has 1 NaN/Inf"),
    ("04-nan-action", "04_score.py", nan_action, [*SCORE, "--method", "all", "--rho", "0", "--out", "mask.npz"], "NaN/Inf"),
    ("06-inf-obs-normaliser", "06_eval.py", nan_in_obs_norm, ["--policy", "policy.pt", "--out", "e.json"], "NaN/Inf"),
    # malformed files and metadata
    ("04-w-binary-3", "04_score.py", w_binary_out_of_range, [*SCORE, "--rho", "2", "--out", "mask.npz"],
     "w_binary has values in [0, 3], expected integers of shape (9,) in [0, 1]"),
    ("03-demo-1-and-demo-01", "03_segment.py", demo_duplicate_number, [*D, "--out", "seg.npz", "--figure", ""],
     "several demos are numbered 1"),
    ("03-env-args-a-list", "03_segment.py", env_args_not_object, [*D, "--out", "seg.npz", "--figure", ""],
     "data.attrs['env_args'] is [1, 2], expected a mapping (a JSON object)"),
    ("03-gt-errors-not-json", "03_segment.py", gt_errors_not_json, [*D, "--out", "seg.npz", "--figure", ""], "is not JSON"),
    ("03-gt-good-wrong-length", "03_segment.py", gt_good_wrong_length, [*D, "--out", "seg.npz", "--figure", ""],
     "gt_subtask_good'] is [1, 0], expected integers of shape (3,)"),
    ("03-signal-too-short", "03_segment.py", signal_too_short, [*D, "--out", "seg.npz", "--figure", "", "--source", "env"],
     "subtask_term_signals/place has 3 steps but the demo's actions have"),
    ("02-obs-width-differs", "02_bed.py", obs_width_differs, [*D, "--out", "bed.npz", *FAST_BED],
     "every demo must have the same layout"),
    ("03-empty-demo", "03_segment.py", empty_demo, [*D, "--out", "seg.npz", "--figure", ""], "expected (T >= 1"),
    ("03-no-data-group", "03_segment.py", no_data_group, ["--data", "empty.hdf5", "--out", "seg.npz", "--figure", ""],
     "has no 'data' group"),
    ("03-empty-subtask-names", "03_segment.py", empty_subtask_names, [*D, "--out", "seg.npz", "--figure", ""],
     "subtask_names'] is [], expected a list of k >= 1 strings"),
    ("04-truncated-hdf5", "04_score.py", truncated, ["--data", "trunc.hdf5", "--bed", "bed.npz", "--segments", "seg.npz",
                                                     "--rho", "0", "--out", "mask.npz", "--figures", "", "--bed-pool", "none"], "trunc.hdf5"),
    ("05-mask-junk", "05_train_policy.py", mask_is_junk, [*TRAIN, "--out", "policy.pt"], "is not a readable .npz"),
    ("06-policy-junk", "06_eval.py", policy_is_junk, ["--policy", "policy.pt", "--out", "e.json"],
     "is not a checkpoint of 05_train_policy.py"),
    ("04-bed-pt-junk", "04_score.py", bed_pt_is_junk, [*SCORE, "--rho", "2", "--out", "mask.npz"], "is not a BED checkpoint"),
    ("06-summarize-non-object-json", "06_eval.py", non_object_json, ["--summarize", "results", "--figure", "s.png"],
     "is not an evaluation of 06_eval.py"),
    ("05-demo-x", "05_train_policy.py", demo_x, [*TRAIN, "--out", "policy.pt"], "demo_x is not named"),
    # flags
    ("02-lr-minus-1", "02_bed.py", nothing, [*D, "--out", "bed.npz", *FAST_BED, "--lr", "-1"], "--lr -1.0 must be in (0, inf)"),
    ("02-c-nan", "02_bed.py", nothing, [*D, "--out", "bed.npz", *FAST_BED, "--c", "nan"], "--c nan must be in [0, inf)"),
    ("02-lr-w-inf", "02_bed.py", nothing, [*D, "--out", "bed.npz", *FAST_BED, "--lr-w", "inf"], "--lr-w inf"),
    ("02-seed-minus-1", "02_bed.py", nothing, [*D, "--out", "bed.npz", *FAST_BED, "--seed", "-1"],
     "--seed -1 must be in [0, 4294967295]"),
    ("02-warmup-ge-epochs", "02_bed.py", nothing, [*D, "--out", "bed.npz", *FAST_BED, "--warmup", "6"], "--warmup 6"),
    ("02-out-not-npz", "02_bed.py", nothing, [*D, "--out", "bed.h5", *FAST_BED], "must end in .npz"),
    ("03-lift-nan", "03_segment.py", nothing, [*D, "--out", "seg.npz", "--lift", "nan"], "--lift nan must be in (0, inf)"),
    ("03-empty-width-negative", "03_segment.py", nothing, [*D, "--out", "seg.npz", "--empty-width", "-0.5"],
     "--empty-width -0.5"),
    ("03-open-frac-1", "03_segment.py", nothing, [*D, "--out", "seg.npz", "--open-frac", "1"], "--open-frac 1.0 must be in (0, 1)"),
    ("04-cond-max-nan", "04_score.py", nothing, [*SCORE, "--rho", "2", "--out", "mask.npz", "--cond-max", "nan"],
     "--cond-max nan"),
    ("04-rho-negative", "04_score.py", nothing, [*SCORE, "--rho", "-3", "--out", "mask.npz"], "--rho -3 must be in [0, inf)"),
    ("04-rho-too-large", "04_score.py", nothing, [*SCORE, "--rho", "999", "--out", "mask.npz"], "exceeds"),
    ("04-deminf-chunk-0", "04_score.py", nothing, [*SCORE, "--method", "deminf", "--rho", "2", "--out", "mask.npz",
                                                   "--deminf-chunk", "0"], "--deminf-chunk 0"),
    ("04-deminf-steps-0", "04_score.py", nothing, [*SCORE, "--method", "deminf", "--rho", "2", "--out", "mask.npz",
                                                   "--deminf-steps", "0"], "--deminf-steps 0"),
    ("04-seed-huge", "04_score.py", nothing, [*SCORE, "--rho", "2", "--out", "mask.npz", "--seed", str(2**40)], "--seed"),
    ("05-lr-minus-1", "05_train_policy.py", nothing, [*TRAIN, "--out", "policy.pt", "--lr", "-1"], "--lr -1.0"),
    ("05-down-dims-0", "05_train_policy.py", nothing, [*TRAIN, "--out", "policy.pt", "--down-dims", "0"], "--down-dims"),
    ("05-device-tpu", "05_train_policy.py", nothing, [*TRAIN, "--out", "policy.pt", "--device", "tpu"], "--device 'tpu'"),
    ("05-seed-minus-1", "05_train_policy.py", nothing, [*TRAIN, "--out", "policy.pt", "--seed", "-1"], "--seed -1"),
    ("06-max-steps-0", "06_eval.py", nothing, ["--policy", "policy.pt", "--max-steps", "0", "--out", "e.json"],
     "--max-steps 0"),
    ("06-ddim-steps-0", "06_eval.py", nothing, ["--policy", "policy.pt", "--ddim-steps", "0", "--out", "e.json"],
     "--ddim-steps 0"),
    ("06-episodes-0", "06_eval.py", nothing, ["--policy", "policy.pt", "--episodes", "0", "--out", "e.json"],
     "--episodes 0"),
    ("01-image-size-8", "01_collect.py", nothing, ["--out", "d.hdf5", "--image-size", "8", "--figures", ""],
     "--image-size 8 must be in [16, 1024]"),
    ("01-seed-minus-1", "01_collect.py", nothing, ["--out", "d.hdf5", "--seed", "-1", "--figures", ""],
     "--seed -1"),
    ("01-n-lay-negative", "01_collect.py", nothing, ["--out", "d.hdf5", "--n-lay", "-1", "--figures", ""],
     "counts must be in [0, 100000]"),
    # pairs
    ("04-bed-pt-without-run-id", "04_score.py", no_run_id_pt, [*SCORE, "--rho", "2", "--out", "mask.npz"],
     "come from different runs"),
]
if not torch.cuda.is_available():
    HUNT_CASES.append(("05-device-cuda-without-cuda", "05_train_policy.py", nothing,
                       [*TRAIN, "--out", "policy.pt", "--device", "cuda"], "no CUDA device"))


@pytest.mark.parametrize("case", HUNT_CASES, ids=[c[0] for c in HUNT_CASES])
def test_hunt_refused_in_process(ws, case, capsys, monkeypatch):
    _, script, spoil, argv, expect = case
    spoil(ws)
    before = snapshot(ws)
    code, err = run_inprocess(ws, script, argv, capsys, monkeypatch)
    assert_one_line_error(code, err, expect)
    assert snapshot(ws) == before, "a pre-existing file changed, or a file was added"


# ----------------------------------------------------------------------------
# NaN produced by the stage itself never replaces a good artifact (checked before the rename)
# ----------------------------------------------------------------------------
def test_02_nan_latents_of_its_own_leave_the_pair_as_it_was(ws, capsys, monkeypatch):
    s = load_stage("02_bed")
    monkeypatch.setattr(s, "embed_all", lambda *a, **k: np.full((10, 8), np.nan, np.float32))
    before = snapshot(ws)
    code, err = run_inprocess(ws, "02_bed.py", [*D, "--out", "bed.npz", *FAST_BED], capsys, monkeypatch)
    err = "\n".join(x for x in err.splitlines() if not x.lstrip("\r").startswith("BED:"))  # the training's progress bar
    assert_one_line_error(code, err, "refusing to write bed.npz: z has 80 NaN/Inf values")
    assert snapshot(ws) == before


def test_atomic_writers_refuse_nan_and_keep_the_old_file(tmp_path):
    p = io.save_npz(tmp_path / "a.npz", x=np.ones(3))
    old = p.read_bytes()
    with pytest.raises(io.UserError, match=r"refusing to write .*a\.npz: x has 1 NaN/Inf"):
        io.save_npz(p, x=np.array([1.0, np.nan, 2.0]))
    io.save_npz(tmp_path / "b.npz", nan_ok=("s",), s=np.array([np.nan]))      # NaN by contract is allowed
    t = io.save_torch(tmp_path / "c.pt", {"w": torch.ones(2), "meta": {"loss": [1.0, 2.0]}})
    told = t.read_bytes()
    with pytest.raises(io.UserError, match=r"meta\.loss\[1\] has 1 NaN/Inf"):
        io.save_torch(t, {"w": torch.ones(2), "meta": {"loss": [1.0, float("inf")]}})
    with pytest.raises(io.UserError, match=r"w has 1 NaN/Inf"):
        io.save_torch(t, {"w": torch.tensor([0.0, float("nan")])})
    j = io.save_json(tmp_path / "d.json", {"s": 0.5})
    jold = j.read_bytes()
    with pytest.raises(io.UserError, match=r"s has 1 NaN/Inf"):
        io.save_json(j, {"s": float("nan")})
    assert (p.read_bytes(), t.read_bytes(), j.read_bytes()) == (old, told, jold)
    assert sorted(x.name for x in tmp_path.iterdir()) == ["a.npz", "b.npz", "c.pt", "d.json"]


# ----------------------------------------------------------------------------
# the bed.npz / bed.pt pair
# ----------------------------------------------------------------------------
def test_bed_pair_carries_one_run_id_and_load_bed_encoder_checks_it(ws):
    from gib.nets import bed_npz_run_id, load_bed_encoder

    rid = bed_npz_run_id(ws / "bed.npz")
    assert rid and len(rid) == 32
    assert torch.load(ws / "bed.pt", weights_only=True)["run_id"] == rid
    load_bed_encoder(ws / "bed.pt")                      # the matching pair loads
    other_run_pt(ws)
    with pytest.raises(io.UserError, match="come from different runs of 02_bed.py"):
        load_bed_encoder(ws / "bed.pt")
    shutil.copy(ws / "bed.pt", ws / "alone.pt")          # a checkpoint with no bed.npz beside it still loads
    load_bed_encoder(ws / "alone.pt")


def test_run_id_is_the_same_for_a_rerun_and_differs_between_runs(workspace, tmp_path):
    """The id is a hash of w, z and the settings: a rerun of the workspace's 02 (same data, seed and
    settings, another --out) gives the same id, another seed a different one; so a bed.pt of another
    run never passes for this bed.npz's."""
    s = load_stage("02_bed")
    from gib.nets import bed_npz_run_id

    s.main(s.build_parser().parse_args(["--data", str(workspace / "demos.hdf5"), "--out", str(tmp_path / "b.npz"),
                                        *FAST_BED]))
    assert bed_npz_run_id(tmp_path / "b.npz") == bed_npz_run_id(workspace / "bed.npz")
    seed = int(FAST_BED[FAST_BED.index("--seed") + 1]) if "--seed" in FAST_BED else 0
    s.main(s.build_parser().parse_args(["--data", str(workspace / "demos.hdf5"), "--out", str(tmp_path / "c.npz"),
                                        *FAST_BED, "--seed", str(seed + 1)]))
    assert bed_npz_run_id(tmp_path / "c.npz") != bed_npz_run_id(workspace / "bed.npz")


# ----------------------------------------------------------------------------
# the validation helpers themselves
# ----------------------------------------------------------------------------
def test_check_range_names_the_range_and_rejects_nan():
    assert io.check_range("epochs", 3, 1) == 3
    with pytest.raises(io.UserError, match=r"^--batch-size 0 must be in \[1, inf\)$"):
        io.check_range("batch_size", 0, 1)
    with pytest.raises(io.UserError, match=r"^--m nan must be in \(0, 1\]"):
        io.check_range("m", float("nan"), 0.0, 1.0, lo_open=True)
    with pytest.raises(io.UserError, match=r"\(0, 1\)"):
        io.check_range("open_frac", 1.0, 0.0, 1.0, lo_open=True, hi_open=True)


def test_check_paths_resolves_symlinks_dots_and_hard_links(tmp_path):
    a = tmp_path / "a.h5"
    a.write_text("x")
    os.symlink(a, tmp_path / "s.h5")
    os.link(a, tmp_path / "h.h5")
    for same in (a, tmp_path / "s.h5", tmp_path / "h.h5", tmp_path / "sub" / ".." / "a.h5"):
        with pytest.raises(io.UserError, match="is also the input --data"):
            io.check_paths({"--data": a}, {"--out": same})
    assert not (tmp_path / "sub").exists()               # refused before check_writable made a folder
    outs = io.check_paths({"--data": a, "--mask": None}, {"--out": tmp_path / "new" / "o.npz", "--video": ""})
    assert list(outs) == ["--out"] and (tmp_path / "new").is_dir()


# ----------------------------------------------------------------------------
# issue #34's cases and this study's further ones (tests/hostile_cases.py; measurements/hostile/ runs the
# same list as subprocesses against any commit): in-process here, as subprocesses where the case sets the
# environment (MUJOCO_GL is read when mujoco is imported, once per process)
# ----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def hostile_workspace(tmp_path_factory):
    import hostile_cases

    ws = tmp_path_factory.mktemp("hostile") / "ws"
    hostile_cases.make_workspace(ROOT, ws)
    return ws


def _hostile_ids():
    import hostile_cases

    return [c[0] for c in hostile_cases.CASES]


@pytest.mark.parametrize("cid", _hostile_ids())
def test_hostile_case_refused_cleanly(hostile_workspace, tmp_path, cid, capsys, monkeypatch):
    import hostile_cases

    _, _, script, spoil, argv, expect, *env = next(c for c in hostile_cases.CASES if c[0] == cid)
    ws = tmp_path / "ws"
    shutil.copytree(hostile_workspace, ws, symlinks=True)
    spoil(ws)
    before = snapshot(ws)
    if env:
        r = hostile_cases.run(ROOT, ws, script, argv, env=env[0], timeout=120)
        code, err = r.returncode, r.stderr
    else:
        code, err = run_inprocess(ws, script, argv, capsys, monkeypatch)
    assert_one_line_error(code, err, expect)
    assert snapshot(ws) == before, "a pre-existing file changed, or a file was added"
    assert not (ws / "PWNED").exists()


def test_a_killed_writers_temp_file_is_removed_by_the_next_write(tmp_path):
    """kill -9 during an atomic write leaves .<stem>.<pid>.<rand>.tmp<suffix>; the next write of that path
    removes it when its process is gone, and leaves a live writer's file alone."""
    p = tmp_path / "demos.hdf5"
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    stale = tmp_path / f".demos.{int(dead.stdout)}.abc123.tmp.hdf5"
    live = tmp_path / f".demos.{os.getppid()}.xyz789.tmp.hdf5"         # the test runner's parent: alive
    other = tmp_path / f".bed.{int(dead.stdout)}.abc123.tmp.npz"       # another target's: not ours to remove
    for f in (stale, live, other):
        f.write_bytes(b"half a file")
    with io.atomic_path(p) as tmp:
        tmp.write_bytes(b"whole")
    assert p.read_bytes() == b"whole" and not stale.exists() and live.exists() and other.exists()


def test_read_only_folder_is_refused_before_any_work():
    """An output in a read-only folder is refused, before any work, by check_paths. Root ignores permission
    bits, so as root the check runs in a forked child that has dropped to the user 'nobody' (uid 65534),
    for whom the bits hold: the test never skips."""
    import tempfile

    base = Path(tempfile.mkdtemp(prefix="gib_ro_"))
    base.chmod(0o755)                   # reachable by 'nobody'; the folder inside is read-only
    ro = base / "ro"
    ro.mkdir()
    ro.chmod(0o555)

    def attempt() -> str:
        try:
            io.check_paths({}, {"--out": ro / "x.npz"})
        except io.UserError as e:
            return str(e)
        try:                            # accepted: can it really write there?
            (ro / "probe").write_text("x")
            return "accepted, and the folder was writable"
        except OSError:
            return "accepted, though the folder is not writable"

    try:
        if os.geteuid() != 0:
            msg = attempt()
        else:
            r, w = os.pipe()
            pid = os.fork()
            if pid == 0:                # the child: drop root, answer through the pipe, exit at once
                os.close(r)
                try:
                    os.setgid(65534)
                    os.setuid(65534)
                    out = attempt()
                except BaseException as e:   # noqa: BLE001 - reported to the parent
                    out = repr(e)
                os.write(w, out.encode())
                os._exit(0)
            os.close(w)
            msg = os.read(r, 4096).decode()
            os.waitpid(pid, 0)
        assert msg == f"{ro} is not writable: choose another output path for x.npz", msg
        assert list(ro.iterdir()) == []
    finally:
        ro.chmod(0o755)
        shutil.rmtree(base)


def test_a_full_disk_is_one_line_and_keeps_the_old_file(tmp_path, monkeypatch):
    p = io.save_npz(tmp_path / "a.npz", x=np.ones(3))
    old = p.read_bytes()

    def full(*a, **k):
        raise OSError(errno.ENOSPC, "No space left on device")
    monkeypatch.setattr(np, "savez_compressed", full)
    with pytest.raises(io.UserError, match=r"no space left to write .*a\.npz \(No space left on device\)"):
        io.save_npz(p, x=np.zeros(3))
    assert p.read_bytes() == old and sorted(x.name for x in tmp_path.iterdir()) == ["a.npz"]


def test_issue_50_classes_name_real_cases():
    """Every case listed under issue #50's classes exists (a renamed case would drop out of the count), no case
    is listed twice, and the four classes of bad input hold at least the 40 cases the issue asks for."""
    import hostile_cases

    ids = {c[0] for c in hostile_cases.CASES}
    listed = [i for v in hostile_cases.ISSUE_50.values() for i in v]
    assert sorted(set(listed) - ids) == [] and len(listed) == len(set(listed))
    assert sum(len(v) for k, v in hostile_cases.ISSUE_50.items() if k != "flags that size memory or time") >= 40
