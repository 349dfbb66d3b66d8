"""Hostile inputs over the six stages (issue #34), shared by tests/test_reliability.py (in-process, on
this checkout) and measurements/hostile/hostile.py (as subprocesses, on any checkout).

A case spoils a fresh copy of a good workspace (make_workspace) and runs one stage; it is *clean* when
the exit status is nonzero, stderr is one line with no traceback, and every file that existed before is
byte-identical afterwards with no file added (snapshot). CASES: (id, class, script, spoiler, argv,
expected part of the message[, extra environment]); the classes are the issue's 1-6, its minor list,
and `new` (further cases).
"""
from __future__ import annotations

import json
import os
import pickle
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import h5py
import numpy as np
import torch

from lerobot_folder import write_lerobot_from_h5
from synthetic import write_synthetic_demos

FAST_BED = ["--epochs", "6", "--warmup", "2", "--steps-per-demo", "4", "--path-len", "8", "--latent-dim", "8",
            "--figures", "", "--pool-seeds"]
FAST_POLICY = ["--steps", "2", "--width", "32", "--depth", "1", "--batch-size", "16", "--threads", "1",
               "--warmup", "0", "--device", "cpu", "--denoiser", "mlp"]
D = ["--data", "demos.hdf5"]
SCORE = [*D, "--bed", "bed.npz", "--segments", "seg.npz", "--figures", "", "--bed-pool", "none"]
TRAIN = [*D, "--mask", "mask.npz", *FAST_POLICY]
EVAL_OK = dict(subtask_success=[1.0, 0.5, 0.5], full_task_success=0.5, episodes=2, seed=0, mask_method="all",
               episode_full_task=[1, 0], subtask_names=["pick", "place", "close"])


def run(repo, cwd, script, argv, env=None, timeout=300):
    e = {**os.environ, "MUJOCO_GL": "egl", "MPLBACKEND": "Agg", **(env or {})}
    return subprocess.run([sys.executable, str(Path(repo) / script), *argv], cwd=cwd, capture_output=True,
                          text=True, env=e, timeout=timeout)


def make_workspace(repo, ws: Path):
    """demos.hdf5, bed.npz + bed.pt, seg.npz, mask.npz (all data), mask_gib.npz, policy.pt and policy_drawer.pt,
    results/ (one eval, table.md, success.png), figs/ (04's figures), det/ (a detect report and detection.md),
    made by `repo`'s stages."""
    ws.mkdir(parents=True)
    write_synthetic_demos(ws / "demos.hdf5", n_good=6, bad_specs=((0,), (1,), (2,)))
    write_lerobot_from_h5(ws / "demos.hdf5", ws / "lr")   # the same demos as a LeRobotDataset v3.0 folder (issue #51)
    # three waves of independent stages, each wave's subprocesses side by side (the suite's time, 2 cores)
    waves = [[("02_bed.py", [*D, "--out", "bed.npz", *FAST_BED]),
              ("03_segment.py", [*D, "--out", "seg.npz", "--source", "env", "--figure", ""])],
             [("04_score.py", [*SCORE, "--method", "all", "--rho", "0", "--out", "mask.npz"]),
              ("04_score.py", [*SCORE[:-4], "--figures", "figs", "--bed-pool", "none", "--rho", "2", "--method", "gib",
                               "--out", "mask_gib.npz", "--detect-out", "det/detect_gib.json"])],
             [("05_train_policy.py", [*TRAIN, "--out", "policy.pt"]),
              ("06_eval.py", ["--summarize", "results", "--figure", "results/success.png"]),
              ("04_score.py", ["--summarize", "det"])]]
    (ws / "results").mkdir()
    (ws / "results" / "eval_all_s0.json").write_text(json.dumps(EVAL_OK))
    for wave in waves:
        with ThreadPoolExecutor(len(wave)) as pool:
            done = list(pool.map(lambda step: (step, run(repo, ws, *step)), wave))
        for (script, argv), r in done:
            if r.returncode:
                sys.exit(f"making the workspace: {script} {' '.join(argv)} failed:\n{r.stderr[-2000:]}")
    ck = torch.load(ws / "policy.pt", weights_only=True)
    ck["meta"]["env_args"] = {"env_name": "GiBDrawer", "type": "gib_mujoco", "env_kwargs": {"obs": "lowdim"}}
    torch.save(ck, ws / "policy_drawer.pt")   # the same policy, claiming the drawer task (06 reaches its rollout)


# ----------------------------------------------------------------------------
# spoilers
# ----------------------------------------------------------------------------
def h5(ws, fn, name="demos.hdf5"):
    with h5py.File(ws / name, "r+") as f:
        fn(f)


def replace(f, key, value):
    del f[key]
    f[key] = value


def cut_in_every_demo(ws, key, cut):
    """data/<demo>/<key> replaced by cut(its values) in every demo."""
    def fn(f):
        for n in f["data"]:
            replace(f, f"data/{n}/{key}", cut(f[f"data/{n}/{key}"][()]))
    h5(ws, fn)


def npz(ws, name, **changes):
    d = dict(np.load(ws / name))
    for k, v in changes.items():
        if v is None:
            d.pop(k)
        else:
            d[k] = v(d[k]) if callable(v) else v
    np.savez(ws / name, **d)


def policy(ws, fn, name="policy.pt"):
    ck = torch.load(ws / name, weights_only=True)
    fn(ck)
    torch.save(ck, ws / name)


def eval_json(ws, name="eval_all_s0.json", folder="results", **changes):
    d = dict(EVAL_OK, **changes)
    d = {k: v for k, v in d.items() if v is not DROP}
    (ws / folder / name).write_text(json.dumps(d))


DROP = object()


class Payload:
    """Unpickling this calls open(path, 'w'): a data file that runs code."""

    def __init__(self, path):
        self.path = path

    def __reduce__(self):
        return (open, (self.path, "w"))


def bed_pt_payload(ws):
    with open(ws / "bed.pt", "wb") as f:
        pickle.dump({"run_id": Payload(str(ws / "PWNED"))}, f)


def bed_pt_payload_torch(ws):
    torch.save({"state_dict": {}, "run_id": Payload(str(ws / "PWNED"))}, ws / "bed.pt")


def policy_payload(ws):
    torch.save({"config": Payload(str(ws / "PWNED"))}, ws / "policy.pt")


def nothing(ws):
    """No tampering: the workspace as made (for cases whose bad input is a flag alone)."""


def eval_other_task(ws):
    eval_json(ws, name="eval_x_s0.json", subtask_success=[1.0, 0.5], subtask_names=["reach", "push"],
              mask_method="x")


def plot_into_data(ws):
    (ws / "figx").mkdir()
    shutil.copy(ws / "demos.hdf5", ws / "figx" / "mahalanobis_demo_6.png")


def detect_nan(ws):
    p = ws / "det" / "detect_gib.json"
    d = json.loads(p.read_text())
    d["auroc"] = float("nan")
    p.write_text(json.dumps(d))      # json.dumps writes NaN


def obs_bytes(ws):
    h5(ws, lambda f: replace(f, "data/demo_1/obs/robot0_eef_pos",
                             np.array([b"x" * 8] * f["data/demo_1/actions"].shape[0] * 3).reshape(-1, 3)))


def eef_two_columns(ws):
    cut_in_every_demo(ws, "obs/robot0_eef_pos", lambda v: v[:, :2])


def seg_k_string(ws):
    npz(ws, "seg.npz", k=np.array("three"))


def bed_z_1d(ws):
    npz(ws, "bed.npz", z=lambda z: z.reshape(-1))


def mask_rho_string(ws):
    npz(ws, "mask.npz", rho=np.array("five"))


def seed_attr_string(ws):
    h5(ws, lambda f: f["data/demo_0"].attrs.__setitem__("seed", "abc"))


def policy_unknown_obs_key(ws):
    policy(ws, lambda ck: ck["config"].__setitem__("obs_keys", ["robot0_eef_pos", "no_such_key"]),
           name="policy_drawer.pt")


def policy_no_mask_method(ws):
    policy(ws, lambda ck: ck["meta"].pop("mask_method"))


def policy_env_args_list(ws):
    policy(ws, lambda ck: ck["meta"].__setitem__("env_args", []))


def lc_dir(ws, **changes):
    (ws / "lc").mkdir(exist_ok=True)
    eval_json(ws, name="eval_unet_all_n100_s0.json", folder="lc", train_steps=100, denoiser="unet")
    eval_json(ws, name="eval_unet_all_n200_s0.json", folder="lc", **{"train_steps": 200, "denoiser": "unet", **changes})


def step_weight(ws, fn):
    npz(ws, "mask.npz", step_weight=lambda w: fn(w.astype(np.float32)))


def set_first(v):
    def fn(w):
        w = w.copy()
        w[0] = v
        return w
    return fn


def sub(ws, folder="sub"):
    (ws / folder).mkdir()


def seg_bounds(ws, fn):
    npz(ws, "seg.npz", bounds=fn)


def detect_list(ws):
    (ws / "det" / "detect_lof.json").write_text("[1, 2]")


def detect_field(**kv):
    """det/detect_gib.json with fields replaced (None removes a field)."""
    def spoil(ws):
        f = ws / "det" / "detect_gib.json"
        r = json.loads(f.read_text())
        r.update(kv)
        f.write_text(json.dumps({k: v for k, v in r.items() if v is not None}))
    return spoil


def export_nan_states(ws):
    def fn(f):
        g = f["data/demo_1"]
        s = (g["states"][()] if "states" in g else g["actions"][()]).astype(np.float64)
        s[3, 0] = np.nan
        if "states" in g:
            del g["states"]
        g.create_dataset("states", data=s)
    h5(ws, fn)


def export_soft_link(ws):
    h5(ws, lambda f: f["data/demo_2"].__setitem__("extra", h5py.SoftLink("/nowhere")))


def export_beta_nan(ws):
    def fn(f):
        b = np.ones(len(f["data/demo_0/actions"]), np.float32)
        b[0] = np.nan
        f.create_dataset("data/demo_0/beta", data=b)
    h5(ws, fn)


def obs_as_dataset(ws):
    def fn(f):
        del f["data/demo_3/obs"]
        f.create_dataset("data/demo_3/obs", data=np.zeros(3))
    h5(ws, fn)


def obs_soft_link(ws):
    h5(ws, lambda f: f["data/demo_2/obs"].__setitem__("ghost", h5py.SoftLink("/nowhere")))


def obs_external_link(ws):
    h5(ws, lambda f: f["data/demo_0/obs"].__setitem__("far", h5py.ExternalLink("missing.hdf5", "/x")))


def huge_declared_shape(ws):
    def fn(f):
        T = len(f["data/demo_1/actions"])
        f.create_dataset("data/demo_1/obs/huge", shape=(T, 10**9), dtype="f4")   # declared, never allocated
    h5(ws, fn)


def actions_zero_width(ws):
    def fn(f):
        T = len(f["data/demo_1/actions"])
        del f["data/demo_1/actions"]
        f.create_dataset("data/demo_1/actions", data=np.zeros((T, 0), np.float32))
    h5(ws, fn)


def swap_to_dataset(key):
    """data/demo_1/<key> replaced by a dataset (where a group belongs), or a group (where a dataset belongs)."""
    def spoil(ws):
        def fn(f):
            g = f["data/demo_1"]
            was_group = key in g and isinstance(g[key], h5py.Group)
            if key in g:
                del g[key]
            g.create_dataset(key, data=np.zeros(3)) if was_group or key in ("next_obs",) else g.create_group(key)
        h5(ws, fn)
    return spoil


def demo_as_dataset(ws):
    def fn(f):
        del f["data/demo_2"]
        f.create_dataset("data/demo_2", data=np.zeros(3))
    h5(ws, fn)


def signal_as_group(ws):
    def fn(f):
        sg = f["data/demo_0/datagen_info/subtask_term_signals"]
        name = list(sg.keys())[0]
        del sg[name]
        sg.create_group(name)
    h5(ws, fn)


def demo_level_link(ws):
    h5(ws, lambda f: f["data/demo_1"].__setitem__("rewards_link", h5py.SoftLink("/data/demo_0/actions")))


def huge_actions(ws):
    def fn(f):
        T = len(f["data/demo_0/actions"])
        del f["data/demo_0/actions"]
        f.create_dataset("data/demo_0/actions", shape=(T, 10**9), dtype="f4")
    h5(ws, fn)


def export_inf_rewards(ws):
    def fn(f):
        g = f["data/demo_2"]
        r = np.zeros(len(g["actions"]))
        r[-1] = np.inf
        if "rewards" in g:
            del g["rewards"]
        g.create_dataset("rewards", data=r)
    h5(ws, fn)


def export_beta_above_1(ws):
    h5(ws, lambda f: f.create_dataset("data/demo_0/beta", data=np.full(len(f["data/demo_0/actions"]), 2.0, np.float32)))


def export_beta_short(ws):
    h5(ws, lambda f: f.create_dataset("data/demo_0/beta", data=np.ones(3, np.float32)))


def npz_huge_header(name, key):
    """<name>'s member <key> rewritten with an .npy header that declares 10^12 float64 values (8 TB) over a few
    bytes of data: np.load would try to allocate it."""
    def spoil(ws):
        import zipfile

        members = dict(np.load(ws / name))
        with zipfile.ZipFile(ws / name, "w") as z:
            for k, v in members.items():
                with z.open(f"{k}.npy", "w") as fh:
                    if k == key:
                        np.lib.format.write_array_header_1_0(fh, {"descr": "<f8", "fortran_order": False,
                                                                  "shape": (10**6, 10**6)})
                        fh.write(b"\0" * 64)
                    else:
                        np.lib.format.write_array(fh, v, allow_pickle=False)
    return spoil


def obs_rows_short(ws):
    h5(ws, lambda f: replace(f, "data/demo_2/obs/robot0_eef_pos", f["data/demo_2/obs/robot0_eef_pos"][()][:-1]))


def next_obs_link(ws):
    def fn(f):
        g = f["data/demo_1"]
        if "next_obs" not in g:
            g.create_group("next_obs")
        g["next_obs"]["far"] = h5py.ExternalLink("missing.hdf5", "/x")
    h5(ws, fn)


def export_nan_next_obs(ws):
    def fn(f):
        g = f["data/demo_3"]
        v = g["obs/robot0_eef_pos"][()].astype(np.float64)
        v[-1, 1] = np.nan
        if "next_obs" in g:
            del g["next_obs"]
        g.create_dataset("next_obs/robot0_eef_pos", data=v)
    h5(ws, fn)


def export_huge_extra(ws):
    h5(ws, lambda f: f.create_dataset("data/demo_1/extra", shape=(len(f["data/demo_1/actions"]), 10**9), dtype="f4"))


def export_object_dataset(ws):
    h5(ws, lambda f: f.create_dataset("data/demo_0/notes", data=np.zeros(2, dtype=[("a", "f4"), ("b", "i4")])))


def obs_norm_nan(ws):
    policy(ws, lambda ck: ck["obs_norm"]["offset"].__setitem__(0, float("nan")))


def lr_info(**kv):
    """lr/meta/info.json with fields replaced."""
    def spoil(ws):
        f = ws / "lr" / "meta" / "info.json"
        f.write_text(json.dumps({**json.loads(f.read_text()), **kv}))
    return spoil


def lr_data(fn, where="data"):
    """The LeRobot folder's data (or meta/episodes) parquet, rewritten by fn(table)."""
    def spoil(ws):
        import pyarrow.parquet as pq

        f = ws / "lr" / where / "chunk-000" / "file-000.parquet"
        pq.write_table(fn(pq.read_table(f)), f)
    return spoil


def _set(table, name, values):
    import pyarrow as pa

    return table.set_column(table.schema.get_field_index(name), name, values if isinstance(values, pa.Array)
                            else pa.array(values))


def _nan_first_action(t):
    import pyarrow as pa

    a = np.array(t.column("action").combine_chunks().flatten(), np.float32).reshape(len(t), -1)
    a[4, 0] = np.nan
    return _set(t, "action", pa.FixedSizeListArray.from_arrays(pa.array(a.reshape(-1)), a.shape[1]))


def _nan_timestamp(t):
    v = np.array(t.column("timestamp").to_numpy(), np.float32)
    v[7] = np.nan
    return _set(t, "timestamp", v)


def _dup_index(t):
    v = np.array(t.column("index").to_numpy())
    v[3] = v[4]
    return _set(t, "index", v)


def _length_lie(t):
    v = np.array(t.column("length").to_numpy())
    v[2] += 1
    return _set(t, "length", v)


def _no_video_column(t):
    return t.drop_columns(["videos/observation.images.agentview/from_timestamp"])


def deep_json(path):
    """A JSON list nested 100,000 deep (a RecursionError for a bare json.loads)."""
    return lambda ws: (ws / path).write_text("[" * 100_000 + "]" * 100_000)


def cfg(**kv):
    return lambda ws: policy(ws, lambda ck: ck["config"].update(kv))


def meta(name="policy.pt", **kv):
    return lambda ws: policy(ws, lambda ck: ck["meta"].update(kv), name=name)


def widen_obs(ws):
    """The drawer policy reading fewer obs keys than its obs_dim holds: the env gives other dims."""
    policy(ws, lambda ck: ck["config"].__setitem__("obs_keys", ck["config"]["obs_keys"][:-1]),
           name="policy_drawer.pt")


def drop_ema_key(ws):
    policy(ws, lambda ck: ck["ema_state_dict"].pop(next(iter(ck["ema_state_dict"]))))


def short_obs_norm(ws):
    policy(ws, lambda ck: ck["obs_norm"].update({k: v[:-1] for k, v in ck["obs_norm"].items()}))


def no_gripper(ws):
    def fn(f):
        for n in f["data"]:
            del f[f"data/{n}/obs/robot0_gripper_qpos"]
    h5(ws, fn)


def actions_6d(ws):
    cut_in_every_demo(ws, "actions", lambda v: v[:, :6])


def drawer_actions_6d(ws):
    """6-D actions in a file that says it holds the drawer task's (7-D) demos."""
    actions_6d(ws)
    h5(ws, lambda f: f["data"].attrs.__setitem__("env_args", json.dumps({"env_name": "GiBDrawer", "env_kwargs": {}})))


def subtask_names_ints(ws):
    h5(ws, lambda f: f["data"].attrs.__setitem__("subtask_names", "[1, 2, 3]"))


def obs_3d(ws):
    h5(ws, lambda f: replace(f, "data/demo_2/obs/robot0_eef_pos",
                             np.repeat(f["data/demo_2/obs/robot0_eef_pos"][()][:, :, None], 2, 2)))


def no_obs(ws):
    def fn(f):
        for n in f["data"]:
            del f[f"data/{n}/obs"]
            f.create_group(f"data/{n}/obs")
    h5(ws, fn)


def actions_strings(ws):
    h5(ws, lambda f: replace(f, "data/demo_3/actions", np.array([[b"a"] * 7] * f["data/demo_3/actions"].shape[0])))


def gt_good_5(ws):
    h5(ws, lambda f: f["data/demo_7"].attrs.__setitem__("gt_subtask_good", np.array([1, 5, 1])))


def eval_field(**kv):
    return lambda ws: eval_json(ws, name="eval_gib_s0.json", **{"mask_method": "gib", **kv})


def bed_as_mask(ws):
    shutil.copy(ws / "bed.npz", ws / "m2.npz")


def seg_as_mask(ws):
    shutil.copy(ws / "mask.npz", ws / "s2.npz")


def bed_pt_as_policy(ws):
    shutil.copy(ws / "bed.pt", ws / "p2.pt")


def a_folder(ws):
    (ws / "adir.hdf5").mkdir()


def a_file(ws):
    (ws / "afile").write_text("x")


# (id, class, script, spoiler, argv, expected part of the one-line message[, extra environment])
EV = ["--policy", "policy.pt", "--episodes", "1", "--out", "e.json"]
EVD = ["--policy", "policy_drawer.pt", "--episodes", "1", "--out", "e.json"]   # a policy that claims the drawer task
SUM = ["--summarize", "results", "--figure", "results/success.png"]
M2 = ["--rho", "2", "--out", "m.npz"]
LR = ["--data", "lr"]   # the workspace's demos as a LeRobot folder
LR_SCORE = [*LR, "--bed", "bed.npz", "--segments", "seg.npz", "--figures", "", "--bed-pool", "none"]
NOT_EVAL = "not what 06_eval.py writes"
CASES = [
    # class 1: a data file runs code
    ("1-bed-pt-pickle-payload-04", "1", "04_score.py", bed_pt_payload, [*SCORE, *M2], "bed.pt is not a BED checkpoint"),
    ("1-bed-pt-torch-payload-04", "1", "04_score.py", bed_pt_payload_torch, [*SCORE, *M2],
     "bed.pt is not a BED checkpoint"),
    ("1-policy-payload-06", "1", "06_eval.py", policy_payload, EV, "policy.pt is not a checkpoint of 05"),
    # class 2: written before refused
    ("2-04-plot-demos-unknown", "2", "04_score.py", nothing,
     [*SCORE[:-4], "--figures", "figs", "--bed-pool", "none", *M2, "--plot-demos", "demo_999"],
     "['demo_999'] not in the dataset"),
    ("2-06-summarize-other-task", "2", "06_eval.py", eval_other_task, SUM, "summarise evaluations of one task"),
    ("2-06-summarize-figure-txt", "2", "06_eval.py", nothing, ["--summarize", "results", "--figure", "s.txt"],
     "matplotlib cannot write a .txt figure"),
    # class 3: a derived output path escapes check_paths
    ("3-04-plot-over-data", "3", "04_score.py", plot_into_data,
     ["--data", "figx/mahalanobis_demo_6.png", "--bed", "bed.npz", "--segments", "seg.npz", "--bed-pool", "none",
      "--figures", "figx", "--plot-demos", "demo_6", *M2], "is also the input --data"),
    # class 4: NaN from a JSON input reaches a summary
    ("4-04-summarize-auroc-nan", "4", "04_score.py", detect_nan, ["--summarize", "det"], "NaN is not a finite number"),
    ("4-06-summarize-success-nan", "4", "06_eval.py", eval_field(full_task_success=float("nan")), SUM,
     "is not an evaluation of 06_eval.py"),
    # class 5: field contents unchecked
    ("5-02-obs-byte-strings", "5", "02_bed.py", obs_bytes, [*D, "--out", "bed.npz", *FAST_BED],
     "obs/robot0_eef_pos holds |S8 values, not numbers"),
    ("5-03-eef-pos-2-columns", "5", "03_segment.py", eef_two_columns, [*D, "--out", "seg.npz", "--figure", ""],
     "robot0_eef_pos has rows of shape (2,), expected (3,)"),
    ("5-04-segments-k-string", "5", "04_score.py", seg_k_string, [*SCORE, *M2], "seg.npz: k is 'three', expected an integer in [1, inf]"),
    ("5-04-bed-z-1d", "5", "04_score.py", bed_z_1d, [*SCORE, *M2], "z is an array of shape (5304,) and type float32, expected floats of shape (steps, latent >= 1)"),
    ("5-05-mask-rho-string", "5", "05_train_policy.py", mask_rho_string, [*TRAIN, "--out", "policy.pt"],
     "mask.npz: rho is 'five', expected an integer"),
    ("5-05-seed-attr-string", "5", "05_train_policy.py", seed_attr_string, [*TRAIN, "--out", "policy.pt"],
     "attrs['seed'] is 'abc', expected an integer"),
    ("5-06-config-unknown-obs-key", "5", "06_eval.py", policy_unknown_obs_key, EVD,
     "config.obs_keys names ['no_such_key']"),
    ("5-06-meta-no-mask-method", "5", "06_eval.py", policy_no_mask_method, EV, "meta lacks keys ['mask_method']"),
    ("5-06-meta-env-args-list", "5", "06_eval.py", policy_env_args_list, EV, "meta.env_args is [], expected a mapping"),
    ("5-06-summarize-success-high", "5", "06_eval.py", eval_field(full_task_success="high"), SUM,
     "full_task_success is 'high'"),
    ("5-06-summarize-subtasks-float", "5", "06_eval.py", eval_field(subtask_success=0.5), SUM,
     "subtask_success is 0.5"),
    ("5-06-summarize-episodes-null", "5", "06_eval.py", eval_field(episodes=None), SUM, "episodes is None"),
    ("5-06-lc-success-high", "5", "06_eval.py", lambda ws: lc_dir(ws, full_task_success="high"),
     ["--learning-curve", "lc", "--out", "lc.png"], "full_task_success is 'high'"),
    ("5-06-lc-episodes-float-list", "5", "06_eval.py", lambda ws: lc_dir(ws, episode_full_task=0.5),
     ["--learning-curve", "lc", "--out", "lc.png"], "episode_full_task is 0.5"),
    ("5-06-lc-success-null", "5", "06_eval.py", lambda ws: lc_dir(ws, full_task_success=None),
     ["--learning-curve", "lc", "--out", "lc.png"], "full_task_success is None"),
    # class 6: flags that pass the range check, then crash
    ("6-05-down-dims-3", "6", "05_train_policy.py", nothing,
     [*TRAIN[:-2], "--denoiser", "unet", "--down-dims", "3", "--out", "policy.pt"], "GroupNorm needs every width"),
    ("6-03-figure-xyz", "6", "03_segment.py", nothing, [*D, "--out", "s.npz", "--figure", "s.xyz"],
     "cannot write a .xyz figure"),
    ("6-06-lc-out-xyz", "6", "06_eval.py", lambda ws: lc_dir(ws), ["--learning-curve", "lc", "--out", "lc.xyz"],
     "cannot write a .xyz figure"),
    # the issue's minor list
    ("m-05-step-weight-nan", "minor", "05_train_policy.py", lambda ws: step_weight(ws, set_first(np.nan)),
     [*TRAIN, "--out", "policy.pt"], "step_weight has 1 NaN/Inf value among 663, expected finite"),
    ("m-05-step-weight-negative", "minor", "05_train_policy.py", lambda ws: step_weight(ws, set_first(-1.0)),
     [*TRAIN, "--out", "policy.pt"], "in [0, 1]"),
    ("m-05-step-weight-1e30", "minor", "05_train_policy.py", lambda ws: step_weight(ws, set_first(1e30)),
     [*TRAIN, "--out", "policy.pt"], "in [0, 1]"),
    ("m-01-out-empty", "minor", "01_collect.py", nothing, ["--out", "", "--figures", ""], "--out is empty"),
    ("m-05-out-empty", "minor", "05_train_policy.py", nothing, [*TRAIN, "--out", ""], "--out is empty"),
    ("m-04-out-empty", "minor", "04_score.py", nothing, [*SCORE, "--rho", "2", "--out", ""], "--out is empty"),
    ("m-01-n-expert-1e12", "minor", "01_collect.py", nothing, ["--n-expert", "1000000000000", "--out", "d.hdf5",
                                                              "--figures", ""], "counts must be in [0, 100000]"),
    ("m-05-width-1e12", "minor", "05_train_policy.py", nothing, [*TRAIN, "--width", "1000000000000", "--out", "p.pt"],
     "--width 1000000000000 must be in [1, 65536]"),
    ("m-06-mujoco-gl-bogus", "minor", "06_eval.py", nothing, EVD, "MUJOCO_GL", {"MUJOCO_GL": "bogus"}),
    ("m-01-mujoco-gl-bogus", "minor", "01_collect.py", nothing, ["--out", "d.hdf5", "--figures", ""], "MUJOCO_GL",
     {"MUJOCO_GL": "bogus"}),
    # further cases of this study
    ("n-02-data-missing", "new", "02_bed.py", nothing, ["--data", "nope.hdf5", "--out", "b.npz", *FAST_BED],
     "nope.hdf5 not found"),
    ("n-02-data-is-folder", "new", "02_bed.py", a_folder, ["--data", "adir.hdf5", "--out", "b.npz", *FAST_BED],
     "adir.hdf5 is a folder"),
    ("n-02-latent-dim-0", "new", "02_bed.py", nothing, [*D, "--out", "b.npz", *FAST_BED, "--latent-dim", "0"],
     "--latent-dim 0"),
    ("n-02-path-len-0", "new", "02_bed.py", nothing, [*D, "--out", "b.npz", *FAST_BED, "--path-len", "0"],
     "--path-len 0"),
    ("n-02-obs-3d", "new", "02_bed.py", obs_3d, [*D, "--out", "b.npz", *FAST_BED], "has rows of shape (3, 2)"),
    ("n-02-no-obs-keys", "new", "02_bed.py", no_obs, [*D, "--out", "b.npz", *FAST_BED], "available: []"),
    ("n-02-actions-strings", "new", "02_bed.py", actions_strings, [*D, "--out", "b.npz", *FAST_BED],
     "actions holds |S1 values"),
    ("n-02-delta-key-unknown", "new", "02_bed.py", nothing, [*D, "--out", "b.npz", *FAST_BED, "--delta-keys", "nokey"],
     "--delta-keys nokey"),
    ("n-02-m-2", "new", "02_bed.py", nothing, [*D, "--out", "b.npz", *FAST_BED, "--m", "2"], "--m 2.0 must be in"),
    ("n-02-epochs-word", "new", "02_bed.py", nothing, [*D, "--out", "b.npz", *FAST_BED, "--epochs", "many"],
     "invalid int value: 'many'"),
    ("n-03-data-is-npz", "new", "03_segment.py", nothing, ["--data", "seg.npz", "--out", "s.npz", "--figure", ""],
     "not a readable HDF5"),
    ("n-03-no-gripper", "new", "03_segment.py", no_gripper, [*D, "--out", "s.npz", "--figure", ""],
     "has no obs robot0_gripper_qpos, the heuristic's cues"),
    ("n-03-subtask-names-ints", "new", "03_segment.py", subtask_names_ints, [*D, "--out", "s.npz", "--figure", ""],
     "subtask_names'] is [1, 2, 3], expected a list of k >= 1 strings"),
    ("n-03-gt-good-5", "new", "03_segment.py", gt_good_5, [*D, "--out", "s.npz", "--figure", ""], "is [1, 5, 1]"),
    ("n-03-figure-is-folder", "new", "03_segment.py", lambda ws: sub(ws, "f.png"),
     [*D, "--out", "s.npz", "--figure", "f.png"], "f.png is a folder"),
    ("n-04-bounds-past-end", "new", "04_score.py", lambda ws: seg_bounds(ws, lambda b: b + 1000), [*SCORE, *M2],
     "do not tile its"),
    ("n-04-bounds-one-demo-short", "new", "04_score.py", lambda ws: seg_bounds(ws, lambda b: b[:-1]), [*SCORE, *M2],
     "bounds is an array of shape (8, 3, 2) and type int64, expected integers of shape (9, 3, 2)"),
    ("n-04-bounds-negative", "new", "04_score.py", lambda ws: seg_bounds(ws, lambda b: b - 5), [*SCORE, *M2],
     "seg.npz: bounds has values in [-5, "),
    ("n-04-bed-no-w", "new", "04_score.py", lambda ws: npz(ws, "bed.npz", w=None), [*SCORE, *M2], "lacks keys ['w']"),
    ("n-04-bed-z-rows", "new", "04_score.py", lambda ws: npz(ws, "bed.npz", z=lambda z: z[:-3]), [*SCORE, *M2],
     "bed.npz: its 660 steps do not match episode_ends, which end at 663"),
    ("n-04-w-above-1", "new", "04_score.py", lambda ws: npz(ws, "bed.npz", w=lambda w: w + 1.5), [*SCORE, *M2],
     "w has values in"),
    ("n-04-method-bogus", "new", "04_score.py", nothing, [*SCORE, "--method", "bogus", "--out", "m.npz"],
     "invalid choice: 'bogus'"),
    ("n-04-rho-fraction", "new", "04_score.py", nothing, [*SCORE, "--rho", "1.5", "--out", "m.npz"],
     "'1.5' is neither an integer nor 'auto'"),
    ("n-04-summarize-empty", "new", "04_score.py", lambda ws: sub(ws, "empty"), ["--summarize", "empty"],
     "no detect_<method>.json in empty"),
    ("n-04-summarize-list-json", "new", "04_score.py", detect_list, ["--summarize", "det"],
     "det/detect_lof.json is not a detection JSON of 04_score.py (a JSON object)"),
    ("n-04-bed-pool-missing", "new", "04_score.py", nothing,
     [*SCORE[:-2], "--bed-pool", "nope.npz", *M2], "--bed-pool nope.npz not found"),
    ("n-04-plot-demos-path", "new", "04_score.py", nothing,
     [*SCORE[:-4], "--figures", "figs", "--bed-pool", "none", *M2, "--plot-demos", "../demo_1"],
     "--plot-demos '../demo_1'"),
    ("n-04-segments-is-mask", "new", "04_score.py", seg_as_mask,
     [*D, "--bed", "bed.npz", "--segments", "s2.npz", "--figures", "", "--bed-pool", "none", *M2],
     "s2.npz lacks keys"),
    ("n-04-figures-is-file", "new", "04_score.py", a_file,
     [*SCORE[:-4], "--figures", "afile", "--bed-pool", "none", *M2], "cannot create folder afile"),
    ("n-05-mask-other-demos", "new", "05_train_policy.py",
     lambda ws: npz(ws, "mask.npz", demo_names=lambda n: n[::-1]), [*TRAIN, "--out", "policy.pt"],
     "describe different demos"),
    ("n-05-step-weight-short", "new", "05_train_policy.py", lambda ws: step_weight(ws, lambda w: w[:-1]),
     [*TRAIN, "--out", "policy.pt"], "mask.npz: its 662 steps do not match episode_ends, which end at 663"),
    ("n-05-keeps-nothing", "new", "05_train_policy.py", lambda ws: step_weight(ws, lambda w: 0 * w),
     [*TRAIN, "--out", "policy.pt"], "keeps no step"),
    ("n-05-mask-method-number", "new", "05_train_policy.py", lambda ws: npz(ws, "mask.npz", method=np.array(5)),
     [*TRAIN, "--out", "policy.pt"], "method is 5, expected a string"),
    ("n-05-steps-0", "new", "05_train_policy.py", nothing, [*TRAIN, "--steps", "0", "--out", "p.pt"], "--steps 0"),
    ("n-05-warmup-minus-1", "new", "05_train_policy.py", nothing, [*TRAIN, "--warmup", "-1", "--out", "p.pt"],
     "--warmup -1"),
    ("n-05-threads-0", "new", "05_train_policy.py", nothing, [*TRAIN, "--threads", "0", "--out", "p.pt"],
     "--threads 0"),
    # (05 trains on a file's own obs keys and action size, issue #35: these refuse what contradicts the file)
    ("n-05-no-gripper-obs", "new", "05_train_policy.py", no_gripper,
     [*TRAIN, "--obs-keys", "robot0_gripper_qpos", "--out", "p.pt"], "--obs-keys robot0_gripper_qpos: not a low-dim"),
    ("n-05-actions-6d", "new", "05_train_policy.py", drawer_actions_6d, [*TRAIN, "--out", "p.pt"],
     "actions are 7-D, but its actions have 6 dims"),
    ("n-05-mask-is-bed", "new", "05_train_policy.py", bed_as_mask, [*D, "--mask", "m2.npz", *FAST_POLICY,
                                                                   "--out", "p.pt"], "m2.npz lacks keys"),
    ("n-05-lr-nan", "new", "05_train_policy.py", nothing, [*TRAIN, "--lr", "nan", "--out", "p.pt"], "--lr nan"),
    # (issue #49: flags that size memory or time are bounded above; --paper is one preset)
    ("n-02-latent-dim-huge", "new", "02_bed.py", nothing, [*D, "--out", "b.npz", *FAST_BED, "--latent-dim", "1000000"],
     "--latent-dim 1000000 must be in [1, 4096]"),
    ("n-02-path-len-huge", "new", "02_bed.py", nothing, [*D, "--out", "b.npz", *FAST_BED, "--path-len", "100000000"],
     "--path-len 100000000 must be in [2, 10000]"),
    ("n-04-s2i-steps-huge", "new", "04_score.py", nothing, [*SCORE, "--method", "s2i", *M2, "--s2i-steps", "1000000000"],
     "--s2i-steps 1000000000 must be in [1, 1000000]"),
    ("n-04-deminf-chunk-huge", "new", "04_score.py", nothing, [*SCORE, "--method", "deminf", *M2, "--deminf-chunk",
                                                               "100000"], "--deminf-chunk 100000 must be in [1, 256]"),
    ("n-04-paper-and-robust", "new", "04_score.py", nothing, [*SCORE[:-2], "--paper", "--scoring", "robust", *M2],
     "--paper is --scoring paper --bed-pool none"),
    ("n-06-episodes-huge", "new", "06_eval.py", nothing, [*EVD[:-4], "--episodes", "10000000", "--out", "e.json"],
     "--episodes 10000000 must be in [1, 100000]"),
    # (issue #50's class "reports trust their JSON")
    ("n-04-summarize-ci-string", "new", "04_score.py", detect_field(auroc_ci="xy"), ["--summarize", "det"],
     "det/detect_gib.json: auroc_ci is 'xy', expected a list of 2 finite numbers in [0, 1]"),
    ("n-04-summarize-scoring-number", "new", "04_score.py", detect_field(scoring=5), ["--summarize", "det"],
     "det/detect_gib.json: scoring is 5, expected a string"),
    ("n-04-summarize-deep-json", "new", "04_score.py", deep_json("det/detect_gib.json"), ["--summarize", "det"],
     "nested too deep"),
    ("n-06-summarize-deep-json", "new", "06_eval.py", deep_json("results/eval_all_s0.json"), SUM,
     "is not an evaluation of 06_eval.py"),
    ("n-06-lc-denoiser-list", "new", "06_eval.py", lambda ws: lc_dir(ws, denoiser=["unet"]),
     ["--learning-curve", "lc", "--out", "lc.png"], "denoiser is ['unet'], expected a string"),
    # (issue #50's class "the export writes first and checks last": now it checks, then writes the mask)
    ("n-04-export-nan-states", "new", "04_score.py", export_nan_states, [*SCORE, "--method", "all", "--rho", "0", "--out", "m.npz", "--export", "cur.hdf5"],
     "data/demo_1/states has 1 NaN/Inf value"),
    ("n-04-export-soft-link", "new", "04_score.py", export_soft_link, [*SCORE, "--method", "all", "--rho", "0", "--out", "m.npz", "--export", "cur.hdf5"],
     "data/demo_2/extra is a link (SoftLink), not data"),
    ("n-04-export-beta-nan", "new", "04_score.py", export_beta_nan, [*SCORE, "--method", "all", "--rho", "0", "--out", "m.npz", "--export", "cur.hdf5"], "data/demo_0/beta holds NaN/Inf"),
    # (issue #50's class "structure taken on trust")
    ("n-02-obs-is-dataset", "new", "02_bed.py", obs_as_dataset, [*D, "--out", "b.npz", *FAST_BED],
     "data/demo_3/obs is a dataset, expected a group"),
    ("n-02-obs-soft-link", "new", "02_bed.py", obs_soft_link, [*D, "--out", "b.npz", *FAST_BED],
     "data/demo_2/obs/ghost is a link (SoftLink), not data"),
    ("n-04-obs-external-link", "new", "04_score.py", obs_external_link, [*SCORE, *M2],
     "data/demo_0/obs/far is a link (ExternalLink), not data"),
    ("n-05-huge-declared-shape", "new", "05_train_policy.py", huge_declared_shape, [*TRAIN, "--out", "p.pt"],
     "declares shape"),
    ("n-05-actions-zero-width", "new", "05_train_policy.py", actions_zero_width, [*TRAIN, "--out", "p.pt"],
     "actions has shape"),
    # (more of issue #50's classes: structure, export, report JSON)
    ("n-02-actions-is-group", "new", "02_bed.py", swap_to_dataset("actions"), [*D, "--out", "b.npz", *FAST_BED],
     "data/demo_1/actions is a group, expected a dataset"),
    ("n-03-next-obs-is-dataset", "new", "03_segment.py", swap_to_dataset("next_obs"), [*D, "--out", "s.npz", "--figure", ""],
     "data/demo_1/next_obs is a dataset, expected a group"),
    ("n-04-datagen-info-is-dataset", "new", "04_score.py", swap_to_dataset("datagen_info"), [*SCORE, *M2],
     "data/demo_1/datagen_info is a dataset, expected a group"),
    ("n-05-demo-is-dataset", "new", "05_train_policy.py", demo_as_dataset, [*TRAIN, "--out", "p.pt"],
     "data/demo_2 is a dataset, not a group"),
    ("n-02-signal-is-group", "new", "02_bed.py", signal_as_group, [*D, "--out", "b.npz", *FAST_BED],
     "is a group, expected a dataset (robomimic layout)"),
    ("n-04-demo-level-link", "new", "04_score.py", demo_level_link, [*SCORE, *M2],
     "data/demo_1/rewards_link is a link (SoftLink), not data"),
    ("n-03-huge-actions", "new", "03_segment.py", huge_actions, [*D, "--out", "s.npz", "--figure", ""],
     "data/demo_0/actions declares shape"),
    ("n-04-export-inf-rewards", "new", "04_score.py", export_inf_rewards, [*SCORE, "--method", "all", "--rho", "0", "--out", "m.npz", "--export", "cur.hdf5"], "data/demo_2/rewards holds NaN/Inf"),
    ("n-04-export-beta-above-1", "new", "04_score.py", export_beta_above_1, [*SCORE, "--method", "all", "--rho", "0", "--out", "m.npz", "--export", "cur.hdf5"], "data/demo_0/beta must be"),
    ("n-04-export-beta-short", "new", "04_score.py", export_beta_short, [*SCORE, "--method", "all", "--rho", "0", "--out", "m.npz", "--export", "cur.hdf5"], "data/demo_0/beta has 3 steps but the demo's actions have 77"),
    ("n-04-summarize-ci-one-value", "new", "04_score.py", detect_field(precision_at_rho_ci=[0.5]), ["--summarize", "det"],
     "precision_at_rho_ci is [0.5], expected a list of 2 finite numbers in [0, 1]"),
    ("n-04-summarize-ci-above-1", "new", "04_score.py", detect_field(recall_at_rho_ci=[0.5, 7]), ["--summarize", "det"],
     "recall_at_rho_ci is [0.5, 7], expected a list of 2 finite numbers in [0, 1]"),
    ("n-06-summarize-variant-number", "new", "06_eval.py", eval_field(variant=5), SUM, "variant is 5"),
    ("n-06-lc-no-denoiser", "new", "06_eval.py", lambda ws: lc_dir(ws, denoiser=DROP),
     ["--learning-curve", "lc", "--out", "lc.png"], "lc/eval_unet_all_n200_s0.json lacks keys ['denoiser']"),
    # (issues #50 and #51: a LeRobotDataset folder, read and exported through its schemas)
    ("n-02-lr-codebase-v21", "new", "02_bed.py", lr_info(codebase_version="v2.1"), [*LR, "--out", "b.npz", *FAST_BED],
     "lr/meta/info.json: codebase_version is 'v2.1', expected a string among ['v3.0']"),
    ("n-03-lr-features-list", "new", "03_segment.py", lr_info(features=[]), [*LR, "--out", "s.npz", "--figure", ""],
     "lr/meta/info.json: features is [], expected a mapping"),
    ("n-05-lr-total-frames-huge", "new", "05_train_policy.py", lr_info(total_frames=10**12),
     [*LR, "--mask", "mask.npz", *FAST_POLICY, "--out", "p.pt"], "total_frames is 1000000000000, expected an integer"),
    ("n-04-lr-data-junk", "new", "04_score.py", lambda ws: (ws / "lr/data/chunk-000/file-000.parquet").write_bytes(b"PAR1"),
     [*LR_SCORE, *M2], "lr/data cannot be read (ArrowInvalid"),
    ("n-02-lr-action-nan", "new", "02_bed.py", lr_data(_nan_first_action), [*LR, "--out", "b.npz", *FAST_BED],
     "lr/data: action has 1 NaN/Inf value"),
    ("n-05-lr-index-duplicate", "new", "05_train_policy.py", lr_data(_dup_index),
     [*LR, "--mask", "mask.npz", *FAST_POLICY, "--out", "p.pt"], "lr/data: the frames' index is not 0"),
    ("n-04-lr-episode-length-lie", "new", "04_score.py", lr_data(_length_lie, "meta/episodes"), [*LR_SCORE, *M2],
     "episode 2: dataset_to_index - dataset_from_index is not its length"),
    ("n-04-lr-export-inside-input", "new", "04_score.py", nothing, [*LR_SCORE, *M2, "--export", "lr/cur"],
     "--export lr/cur lies inside the input lr"),
    ("n-04-lr-export-hdf5", "new", "04_score.py", nothing, [*LR_SCORE, *M2, "--export", "cur.hdf5"],
     "the curated copy of the LeRobot folder lr is a LeRobot folder"),
    ("n-04-lr-export-exists", "new", "04_score.py", lambda ws: sub(ws, "cur"), [*LR_SCORE, *M2, "--export", "cur"],
     "--export cur exists: give a new folder"),
    ("n-04-lr-export-no-video-column", "new", "04_score.py", lr_data(_no_video_column, "meta/episodes"),
     [*LR_SCORE, *M2, "--export", "cur"], "lacks the column videos/observation.images.agentview/from_timestamp"),
    ("n-04-lr-export-nan-timestamp", "new", "04_score.py", lr_data(_nan_timestamp), [*LR_SCORE, *M2, "--export", "cur"],
     "lr/data: timestamp has 1 NaN/Inf values"),
    # (issue #50, a third round: npz headers, rows, links, report and checkpoint fields; each message as measured)
    ("n-05-mask-huge-header", "new", "05_train_policy.py", npz_huge_header("mask.npz", "step_weight"),
     [*TRAIN, "--out", "p.pt"], "step_weight declares shape (1000000, 1000000)"),
    ("n-04-bed-huge-header", "new", "04_score.py", npz_huge_header("bed.npz", "z"), [*SCORE, *M2],
     "z declares shape (1000000, 1000000)"),
    ("n-04-seg-huge-header", "new", "04_score.py", npz_huge_header("seg.npz", "bounds"), [*SCORE, *M2],
     "bounds declares shape (1000000, 1000000)"),
    ("n-04-bed-z-zero-width", "new", "04_score.py", lambda ws: npz(ws, "bed.npz", z=lambda z: z[:, :0]), [*SCORE, *M2],
     "z is an array of shape"),
    ("n-05-obs-rows-short", "new", "05_train_policy.py", obs_rows_short, [*TRAIN, "--out", "p.pt"],
     "but the demo's actions have"),
    ("n-02-states-is-group", "new", "02_bed.py", swap_to_dataset("states"), [*D, "--out", "b.npz", *FAST_BED],
     "data/demo_1/states is a group, expected a dataset"),
    ("n-05-next-obs-external-link", "new", "05_train_policy.py", next_obs_link, [*TRAIN, "--out", "p.pt"],
     "data/demo_1/next_obs/far is a link (ExternalLink), not data"),
    ("n-04-export-nan-next-obs", "new", "04_score.py", export_nan_next_obs, [*SCORE, "--method", "all", "--rho", "0", "--out", "m.npz", "--export", "cur.hdf5"],
     "data/demo_3/next_obs/robot0_eef_pos holds NaN/Inf"),
    ("n-04-export-huge-extra", "new", "04_score.py", export_huge_extra, [*SCORE, "--method", "all", "--rho", "0", "--out", "m.npz", "--export", "cur.hdf5"], "data/demo_1/extra declares shape"),
    ("n-04-export-compound-dataset", "new", "04_score.py", export_object_dataset, [*SCORE, "--method", "all", "--rho", "0", "--out", "m.npz", "--export", "cur.hdf5"],
     "data/demo_0/notes holds"),
    ("n-04-summarize-kind-no-total", "new", "04_score.py",
     detect_field(recall_per_error_kind={"missed_grasp": {"removed": 1}}), ["--summarize", "det"],
     "recall_per_error_kind.missed_grasp lacks keys ['total']"),
    ("n-04-summarize-kind-negative", "new", "04_score.py",
     detect_field(recall_per_error_kind={"missed_grasp": {"removed": -1, "total": 3}}), ["--summarize", "det"],
     "recall_per_error_kind.missed_grasp.removed is -1"),
    ("n-04-summarize-n-removed-string", "new", "04_score.py", detect_field(n_removed="x"), ["--summarize", "det"],
     "n_removed is 'x'"),
    ("n-06-summarize-subtask-strings", "new", "06_eval.py", eval_field(subtask_success=["a", "b", "c"]), SUM,
     "subtask_success is ['a', 'b', 'c']"),
    ("n-06-summarize-episodes-0", "new", "06_eval.py", eval_field(episodes=0, episode_full_task=DROP), SUM,
     "episodes is 0"),
    ("n-06-summarize-names-short", "new", "06_eval.py", eval_field(subtask_names=["pick"]), SUM,
     "subtask_names is ['pick']"),
    ("n-06-lc-train-steps-0", "new", "06_eval.py", lambda ws: lc_dir(ws, train_steps=0),
     ["--learning-curve", "lc", "--out", "lc.png"], "train_steps is 0"),
    ("n-06-collection-seeds-strings", "new", "06_eval.py", meta(collection_seeds=["x"]), EV,
     "meta.collection_seeds is ['x']"),
    ("n-06-train-flops-string", "new", "06_eval.py", meta(train_flops="many"), EV, "meta.train_flops is 'many'"),
    ("n-06-obs-norm-nan", "new", "06_eval.py", obs_norm_nan, EV, "obs_norm.offset holds NaN/Inf"),
    ("n-06-pred-horizon-0", "new", "06_eval.py", cfg(pred_horizon=0), EV, "config.pred_horizon is 0"),
    ("n-06-down-dims-string", "new", "06_eval.py", cfg(down_dims="abc"), EV, "config.down_dims is 'abc'"),
    ("n-06-action-horizon-99", "new", "06_eval.py", cfg(action_horizon=99), EV, "config.action_horizon is 99"),
    ("n-06-denoiser-bogus", "new", "06_eval.py", cfg(denoiser="transformer"), EV, "config.denoiser is 'transformer'"),
    ("n-06-kernel-even", "new", "06_eval.py", cfg(kernel_size=4), EV, "config.kernel_size is 4, not odd"),
    ("n-06-loss-weight-bogus", "new", "06_eval.py", cfg(loss_weight="huber"), EV, "config.loss_weight is 'huber'"),
    ("n-06-obs-dim-string", "new", "06_eval.py", cfg(obs_dim="x"), EV, "config.obs_dim is 'x'"),
    ("n-06-step-limit-negative", "new", "06_eval.py", meta(step_limit=-5), EV, "meta.step_limit is -5"),
    ("n-06-step-limit-string", "new", "06_eval.py", meta(step_limit="x"), EV, "meta.step_limit is 'x'"),
    ("n-06-env-kwargs-junk", "new", "06_eval.py", meta(env_args={"env_name": "GiBDrawer", "env_kwargs": [1]},
                                                       name="policy_drawer.pt"), EVD, "env_args.env_kwargs is [1]"),
    ("n-06-env-horizon-string", "new", "06_eval.py",
     meta(env_args={"env_name": "GiBDrawer", "env_kwargs": {"horizon": "x"}}, name="policy_drawer.pt"), EVD,
     "env_args.env_kwargs.horizon is 'x'"),
    ("n-06-seed-string", "new", "06_eval.py", meta(seed="abc"), EV, "meta.seed is 'abc'"),
    ("n-06-ema-key-missing", "new", "06_eval.py", drop_ema_key, EV, "policy.pt: its weights do not fit the network its config builds"),
    ("n-06-obs-norm-short", "new", "06_eval.py", short_obs_norm, EV, "obs_norm.scale is not"),
    ("n-06-policy-is-bed-pt", "new", "06_eval.py", bed_pt_as_policy, ["--policy", "p2.pt", "--out", "e.json"],
     "p2.pt lacks keys ['meta', 'obs_norm', 'act_norm', 'ema_state_dict']"),
    ("n-06-video-txt", "new", "06_eval.py", nothing, [*EVD, "--video", "v.txt"], "the video is a GIF"),
    ("n-06-obs-dim-not-the-env", "new", "06_eval.py", widen_obs, EVD, "observation dims but the environment gives"),
    ("n-06-summarize-empty", "new", "06_eval.py", lambda ws: sub(ws, "empty"), ["--summarize", "empty",
                                                                              "--figure", "s.png"],
     "no empty/eval_*_s*.json found"),
    ("n-06-summarize-episodes-mismatch", "new", "06_eval.py", eval_field(episode_full_task=[1, 0, 1]), SUM,
     "episode_full_task is [1, 0, 1]"),
    ("n-06-summarize-success-1.5", "new", "06_eval.py", eval_field(full_task_success=1.5), SUM,
     "full_task_success is 1.5"),
    ("n-06-summarize-no-method", "new", "06_eval.py", eval_field(mask_method=DROP), SUM,
     "results/eval_gib_s0.json lacks keys ['mask_method']"),
    ("n-06-episodes-word", "new", "06_eval.py", nothing, [*EV, "--episodes", "ten"], "invalid int value: 'ten'"),
    ("n-01-config-bogus", "new", "01_collect.py", nothing, ["--config", "bogus", "--out", "d.hdf5", "--figures", ""],
     "invalid choice: 'bogus'"),
    ("n-01-error-rate-1.5", "new", "01_collect.py", nothing, ["--error-rate", "1.5", "--out", "d.hdf5",
                                                              "--figures", ""], "--error-rate 1.5"),
    ("n-01-out-is-folder", "new", "01_collect.py", a_folder, ["--out", "adir.hdf5", "--figures", ""],
     "adir.hdf5 is a folder"),
    ("n-01-figures-is-file", "new", "01_collect.py", a_file, ["--out", "d.hdf5", "--figures", "afile"],
     "cannot create folder afile"),
    ("n-01-out-not-hdf5", "new", "01_collect.py", nothing, ["--out", "d.npz", "--figures", ""],
     "end the path in .hdf5"),
]


# issue #50's classes, each case of them by id (measurements/hostile/hostile.py reports them class by class)
ISSUE_50 = {
    "structure taken on trust": [
        "n-02-obs-is-dataset", "n-02-obs-soft-link", "n-04-obs-external-link", "n-05-huge-declared-shape",
        "n-05-actions-zero-width", "n-02-actions-is-group", "n-03-next-obs-is-dataset", "n-04-datagen-info-is-dataset",
        "n-05-demo-is-dataset", "n-02-signal-is-group", "n-04-demo-level-link", "n-03-huge-actions",
        "n-05-mask-huge-header", "n-04-bed-huge-header", "n-04-seg-huge-header", "n-04-bed-z-zero-width",
        "n-05-obs-rows-short", "n-02-states-is-group", "n-05-next-obs-external-link",
        "n-02-lr-codebase-v21", "n-03-lr-features-list", "n-05-lr-total-frames-huge", "n-04-lr-data-junk",
        "n-02-lr-action-nan", "n-05-lr-index-duplicate", "n-04-lr-episode-length-lie"],
    "the export writes first and checks last": [
        "n-04-export-nan-states", "n-04-export-soft-link", "n-04-export-beta-nan", "n-04-export-inf-rewards",
        "n-04-export-beta-above-1", "n-04-export-beta-short", "n-04-export-nan-next-obs", "n-04-export-huge-extra",
        "n-04-export-compound-dataset", "n-04-lr-export-inside-input", "n-04-lr-export-hdf5", "n-04-lr-export-exists",
        "n-04-lr-export-no-video-column", "n-04-lr-export-nan-timestamp"],
    "reports trust their JSON": [
        "n-04-summarize-ci-string", "n-04-summarize-scoring-number", "n-04-summarize-deep-json",
        "n-06-summarize-deep-json", "n-06-lc-denoiser-list", "n-04-summarize-ci-one-value", "n-04-summarize-ci-above-1",
        "n-06-summarize-variant-number", "n-06-lc-no-denoiser", "n-04-summarize-kind-no-total",
        "n-04-summarize-kind-negative", "n-04-summarize-n-removed-string", "n-06-summarize-subtask-strings",
        "n-06-summarize-episodes-0", "n-06-summarize-names-short", "n-06-lc-train-steps-0"],
    "checkpoint fields": ["n-06-collection-seeds-strings", "n-06-train-flops-string", "n-06-obs-norm-nan"],
    "flags that size memory or time": ["n-02-latent-dim-huge", "n-02-path-len-huge", "n-04-s2i-steps-huge",
                                       "n-04-deminf-chunk-huge", "n-06-episodes-huge"],
}


def snapshot(folder: Path) -> dict:
    return {str(p.relative_to(folder)): (p.read_bytes() if not p.is_symlink() else os.readlink(p))
            for p in sorted(folder.rglob("*")) if p.is_file() or p.is_symlink()}
