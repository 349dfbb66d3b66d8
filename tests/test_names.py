"""The output-name rule (gib/names.py, issue #49): each stage's default output follows every setting that differs
from its default run, so a hand variant never overwrites the default's result (nor make's, which names the
default run's files)."""
from pathlib import Path

import pytest

from conftest import load_stage
from gib import names


@pytest.fixture
def in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return tmp_path


def collect_out(*argv):
    st = load_stage("01_collect")
    return st.default_out(st.resolve_config(st.build_parser().parse_args(list(argv))))


def test_collect_names():
    assert collect_out() == "data/demos.hdf5"
    assert collect_out("--seed", "101") == "data/demos_seed101.hdf5"
    assert collect_out("--config", "expert-rich") == "data/demos_config-expert-rich.hdf5"
    assert collect_out("--error-rate", "0.5") == "data/demos.hdf5"          # the crowd's own value
    assert collect_out("--error-rate", "0.3", "--seed", "7") == "data/demos_error-rate0.3_seed7.hdf5"
    assert collect_out("--figures", "") == "data/demos.hdf5"                  # figures never change the data
    assert collect_out("--image-size", "64") == "data/demos.hdf5"             # read only with --obs image
    assert collect_out("--image-size", "64", "--obs", "image") == "data/demos_obs-image_image-size64.hdf5"


def stage_out(stage, *argv):
    st = load_stage(stage)
    return st.default_out(st.build_parser().parse_args(list(argv)))


def bed_out(*argv):
    return stage_out("02_bed", *argv)


def test_bed_names():
    assert bed_out() == "data/bed.npz"
    assert bed_out("--m", "0.5") == "data/bed_m0.5.npz"
    assert bed_out("--data", "data/demos_seed101.hdf5") == "data/bed_seed101.npz"
    assert bed_out("--data", "x/demos_seed101.hdf5", "--m", "0.5", "--seed", "2") == "x/bed_seed101_seed2_m0.5.npz"
    assert bed_out("--pool-seeds", "--verbose") == "data/bed.npz"             # neither changes bed.npz
    assert bed_out("--data", "data/demos_seed101.hdf5", "--seed", "101") == "data/bed_seed101_seed101.npz"
    assert bed_out("--data", "mine/robosuite.hdf5") == "mine/bed_robosuite.npz"


def segments_out(*argv):
    return stage_out("03_segment", *argv)


def test_segment_names():
    assert segments_out() == "data/segments.npz"
    assert segments_out("--source", "env") == "data/segments_source-env.npz"
    a, b = segments_out("--source", "file", "--bounds", "/a/b.csv"), segments_out("--source", "file", "--bounds", "/c/b.csv")
    assert a.startswith("data/segments_source-file_bounds-b-") and a != b      # two b.csv, two names
    assert segments_out("--source", "env", "--lift", "0.05") == "data/segments_source-env.npz"   # a heuristic flag


def score_out(*argv):
    """04's validate on the flags: (out, detect_out, figures folder); nothing is read."""
    st = load_stage("04_score")
    args = st.build_parser().parse_args(list(argv))
    _, out, detect, _ = st.validate(args)
    return str(out), str(detect), args.figures


def test_score_names(in_tmp):
    assert score_out() == ("data/mask_gib.npz", "data/detect_gib.json", "figures")
    assert score_out("--rho", "40") == ("data/mask_gib_rho40.npz", "data/detect_gib_rho40.json",
                                        "figures/mask_gib_rho40")
    assert score_out("--paper")[0] == "data/mask_gib_paper.npz"
    assert score_out("--scoring", "paper", "--bed-pool", "none")[0] == "data/mask_gib_paper.npz"   # the same run
    assert score_out("--paper", "--rho", "40")[0] == "data/mask_gib_paper_rho40.npz"
    assert score_out("--scoring", "paper")[0] == "data/mask_gib_scoring-paper.npz"     # pooled: not the paper
    assert score_out("--bed-pool", "none")[0] == "data/mask_gib_bed-pool-none.npz"
    assert score_out("--rho-rule", "otsu", "--phases", "4", "--fit", "mcd")[0] == "data/mask_gib.npz"  # the defaults
    assert score_out("--rho-rule", "tolerance")[0] == "data/mask_gib_rho-rule-tolerance.npz"
    assert score_out("--phases", "2")[0] == "data/mask_gib_phases2.npz"
    assert score_out("--method", "lof")[0] == "data/mask_lof.npz"
    assert score_out("--method", "lof", "--rho", "75", "--lof-neighbors", "10")[0] == \
        "data/mask_lof_rho75_lof-neighbors10.npz"
    assert score_out("--lof-neighbors", "10")[0] == "data/mask_gib.npz"         # gib never reads it
    assert score_out("--method", "bed", "--rho", "5", "--scoring", "paper")[0] == "data/mask_bed.npz"   # bed reads neither
    assert score_out("--bed", "data/bed_m0.5.npz")[0] == "data/mask_gib_m0.5.npz"
    assert score_out("--data", "x/demos_seed101.hdf5")[0] == "x/mask_gib_seed101.npz"   # bed, segments beside it
    assert score_out("--out", "here.npz", "--rho", "3")[:2] == ("here.npz", "detect_here.json")   # --out as given
    other = score_out("--bed", "/tmp/other/bed.npz")[0]                       # an input outside data/: its own token
    assert other.startswith("data/mask_gib_bed-") and other != score_out("--bed", "/tmp/else/bed.npz")[0]


def test_paper_conflicts_with_other_scoring(in_tmp):
    from gib.io import UserError

    with pytest.raises(UserError, match="--paper is --scoring paper --bed-pool none"):
        score_out("--paper", "--scoring", "robust")
    with pytest.raises(UserError, match="exactly: drop --phases"):
        score_out("--paper", "--phases", "4")


def train_out(*argv):
    st = load_stage("05_train_policy")
    return st.default_out(st.build_parser().parse_args(list(argv)))


def test_train_names():
    assert train_out() == "runs/policy_gib_s0.pt"
    assert train_out("--seed", "3", "--mask", "data/mask_bed.npz") == "runs/policy_bed_s3.pt"
    assert train_out("--mask", "data/mask_gib_paper.npz", "--seed", "4") == "runs/policy_gib_paper_s4.pt"
    assert train_out("--steps", "3000") == "runs/policy_gib_steps3000_s0.pt"
    assert train_out("--threads", "2") == "runs/policy_gib_threads2_s0.pt"
    assert train_out("--mask", "expert-rich/data/mask_gib.npz") == "expert-rich/runs/policy_gib_s0.pt"
    assert train_out("--mask", "/tmp/x/mine.npz", "--device", "cpu") == "/tmp/x/policy_mine_s0.pt"
    assert train_out("--mask", "data/mask_gib_s1.npz", "--seed", "1") == "runs/policy_gib_s1_s1.pt" != train_out("--seed", "1")


def eval_out(*argv):
    st = load_stage("06_eval")
    return st.default_out(st.build_parser().parse_args(list(argv)))


def test_eval_names():
    assert eval_out("--policy", "runs/policy_gib_s0.pt") == "results/eval_gib_s0.json"
    assert eval_out("--policy", "runs/policy_bed_s3.pt") == "results/eval_bed_s3.json"
    assert eval_out("--policy", "runs/policy_gib_s0.pt", "--episodes", "20") == "results/eval_gib_s0_episodes20.json"
    assert eval_out("--policy", "expert-rich/runs/policy_gib_s0.pt") == "expert-rich/results/eval_gib_s0.json"


def test_names_are_safe_file_names():
    """Text never becomes a path or markup: separators, '..' and mathtext are replaced; long text is cut and hashed."""
    assert names.safe("/../../../ESCAPED") == "ESCAPED"
    assert names.safe(r"$\frac{a}{b}$") == "frac-a-b"
    long = names.safe("x" * 500)
    assert len(long) == 60 and long != names.safe("x" * 499)
    assert names.join(["gib_s0", "_s0"], ["rho40", "s0"]) == "gib_s0_rho40_s0"   # suffixes once, own tokens always
    assert names.suffix_of("data/bed_m0.5.npz", "bed") == "_m0.5" and names.suffix_of("data/bed.npz", "bed") == ""
    assert str(names.sibling_folder("data/mask_gib.npz", "runs")) == "runs"
    assert Path(names.figures_folder("figures", "figures", "mask_gib_rho40", "mask_gib")) == Path("figures/mask_gib_rho40")


def test_labels_from_files_are_drawn_not_parsed_as_mathtext(tmp_path):
    """A method name with '$' (from an evaluation JSON) is drawn as text, not parsed as mathtext (issue #50)."""
    import argparse
    import json

    from gib import report

    d = tmp_path / "results"
    d.mkdir()
    r = dict(subtask_success=[1.0, 0.5, 0.5], full_task_success=0.5, episodes=2, seed=0, mask_method=r"$\frac{$",
             episode_full_task=[1, 0], subtask_names=["pick", "pl$ce", "close"])
    (d / "eval_x_s0.json").write_text(json.dumps(r))
    report.summarize(argparse.Namespace(summarize=str(d), figure=str(tmp_path / "s.png"), reference="gib", detect=None))
    assert "$\\frac{$" in (d / "table.md").read_text() and (tmp_path / "s.png").read_bytes()[:4] == b"\x89PNG"


def test_summary_keeps_variants_apart_and_refuses_one_seed_twice(tmp_path):
    """06 --summarize: a mask of other settings (its `variant`) is its own row; two evaluations of one mask and
    seed (e.g. a --steps 3000 policy beside make's) are refused, not averaged."""
    import argparse
    import json

    from gib import report
    from gib.io import UserError

    d = tmp_path / "results"
    d.mkdir()
    ok = dict(subtask_success=[1.0, 0.5, 0.5], full_task_success=0.5, episodes=2, seed=0, mask_method="gib",
              episode_full_task=[1, 0], subtask_names=["pick", "place", "close"])
    (d / "eval_gib_s0.json").write_text(json.dumps(ok))
    (d / "eval_gib_paper_s0.json").write_text(json.dumps(dict(ok, variant="paper", episode_full_task=[0, 0],
                                                              full_task_success=0.0)))
    args = argparse.Namespace(summarize=str(d), figure=str(tmp_path / "s.png"), reference="gib", detect=None)
    report.summarize(args)
    table = (d / "table.md").read_text()
    assert "| GiB masked (paper) |" in table and "| GiB masked |" in table
    (d / "eval_gib_steps3000_s0.json").write_text(json.dumps(ok))
    with pytest.raises(UserError, match="both evaluate gib, seed 0"):
        report.summarize(args)


def test_make_rebuilds_a_file_that_another_run_wrote_under_its_name(tmp_path):
    """make stamps every file it writes (<file>.made); a file whose bytes differ from its stamp (a run by hand under
    make's name, as in make's expert-rich tree) gets the oldest time stamp when make starts, so make rebuilds it."""
    import os
    import shutil
    import subprocess

    from conftest import ROOT

    if shutil.which("make") is None:
        pytest.skip("make is not installed")
    (tmp_path / "data").mkdir()
    mine, theirs = tmp_path / "data" / "bed.npz", tmp_path / "data" / "segments.npz"
    for f in (mine, theirs):
        f.write_text("as make wrote it\n")
        subprocess.run(f"sha256sum data/{f.name} > data/{f.name}.made", shell=True, cwd=tmp_path, check=True)
    theirs.write_text("a hand run's other bytes\n")
    out = subprocess.run(["make", "-n", "-f", str(ROOT / "Makefile"), "-C", str(tmp_path), "venv"],
                         capture_output=True, text=True)
    assert "./data/segments.npz: other bytes than make wrote there" in out.stdout + out.stderr
    assert os.stat(theirs).st_mtime == 0 and os.stat(mine).st_mtime > 0


def test_a_run_on_other_data_gets_its_own_figures_folder():
    """The default run's figures/ is never the default of a run whose output lies outside data/ (issue #49's rule:
    no run writes over another's result; found running 04 on a LeRobot folder, issue #51)."""
    from gib.names import figures_folder

    assert figures_folder("figures", "figures", "mask_gib", "mask_gib", "data/mask_gib.npz") == "figures"
    assert figures_folder("figures", "figures", "mask_gib_rho40", "mask_gib", "data/mask_gib_rho40.npz") == \
        "figures/mask_gib_rho40"
    assert figures_folder("figures", "figures", "mask_gib", "mask_gib", "my/mask_gib.npz") == "my/figures"
    assert figures_folder("figures", "figures", "bed_m5", "bed", "lr/bed_m5.npz") == "lr/figures/bed_m5"
    assert figures_folder("figures", "mine", "mask_gib", "mask_gib", "my/mask_gib.npz") == "mine"   # given: kept
