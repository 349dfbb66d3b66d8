"""gib/detection.py: detection metrics against the labels, their intervals, and 04 --summarize."""
import numpy as np
import pytest
from scipy.stats import mannwhitneyu

from gib import detection
from gib.io import UserError
from test_score import pipeline, run, score  # noqa: F401  (fixtures)

def test_detection_metrics_hand_example(score):
    gt = np.array([[1, 0, 1], [0, 1, -1], [1, 1, 0]])
    s = np.array([[0.1, 0.9, 0.3], [0.5, 0.2, 0.99], [0.4, 0.6, 0.35]])
    present = np.ones((3, 3), bool)
    errors = [["", "drop", ""], ["missed_grasp", "", ""], ["", "", "drop"]]
    beta = score.top_rho_beta(s, present, 3)                     # removes 0.99 (unlabelled), 0.9, 0.6
    m = detection.detection_metrics(s, beta, present, gt, errors, 3)
    lab = gt >= 0
    y, x = (gt[lab] == 0), s[lab]
    u = mannwhitneyu(x[y], x[~y]).statistic                      # AUROC = U / (n_pos * n_neg)
    assert m["auroc"] == pytest.approx(u / (y.sum() * (~y).sum()))
    assert m["n_labelled"] == 8 and m["n_bad"] == 3
    assert m["precision_at_rho"] == pytest.approx(1 / 2) and m["recall_at_rho"] == pytest.approx(1 / 3)
    assert m["recall_per_error_kind"]["drop"] == dict(removed=1, total=2, recall=0.5)
    assert m["recall_per_error_kind"]["missed_grasp"]["recall"] == 0.0

def test_auroc_matches_sklearn_with_ties():
    from sklearn.metrics import roc_auc_score
    from gib.stats import auroc

    rng = np.random.default_rng(3)
    y = rng.random(200) < 0.3
    s = np.round(rng.normal(size=200) + y, 1)                    # rounded: many ties
    assert auroc(y, s) == pytest.approx(roc_auc_score(y, s), abs=1e-12)
    assert auroc(np.zeros(5, bool), s[:5]) is None

def test_detection_intervals_resample_whole_demos(score):
    """Demo 0's three bad subtasks are all removed, demo 1's four all kept. Resampling the two demos
    gives recall 1, 3/7 or 0 (1/4, 1/2, 1/4), so the 95% interval is exactly [0, 1]; resampling
    the seven bad subtasks one by one would rarely draw recall 0 ((4/7)^7 < 2.5 %). Demo 0 also has
    an unlabelled subtask that is removed: it must count in neither precision nor recall."""
    gt = np.zeros((2, 4), int)
    gt[0, 3] = -1                                                  # never attempted: unlabelled
    present = np.ones((2, 4), bool)
    s = np.array([[3.0, 2.0, 1.0, 5.0], [0.3, 0.2, 0.1, 0.0]])
    errors = [["drop"] * 3 + [""], ["drop"] * 4]
    beta = score.top_rho_beta(s, present, 4)                       # removes demo 0's four, the unlabelled one too
    m = detection.detection_metrics(s, beta, present, gt, errors, 4)
    assert m["recall_at_rho"] == pytest.approx(3 / 7)
    # demo 0 alone: 3/3; demo 1 alone: 0/4; both: 3/7 (or 6/10, 3/7 ...): the interval spans 0 to 1
    assert m["recall_at_rho_ci"] == (0.0, 1.0)
    assert m["auroc"] is None and m["auroc_ci"] is None         # no good subtask: no AUROC
    gt2 = np.array([[0, 0, 1, -1], [1, 1, 1, 1]])                  # scores separate bad from good perfectly
    m = detection.detection_metrics(s, beta, present, gt2, errors, 4)
    assert m["auroc"] == 1.0 and m["auroc_ci"] == (1.0, 1.0)
    # every removal is in demo 0 (2 bad of 3): a resample holding demo 0 has precision 2/3, one
    # without it removes nothing and is left out, so the interval is the point
    assert m["precision_at_rho"] == pytest.approx(2 / 3) and m["precision_at_rho_ci"] == pytest.approx((2 / 3, 2 / 3))

def test_summarize_detection_tabulates_every_method_with_recall_by_kind(score, tmp_path):
    import json

    def detect(auroc, p, r, removed, kinds):
        return dict(rho=3, n_present=12, n_labelled=10, n_bad=4, n_removed=removed, true_positives=2, auroc=auroc,
                    precision_at_rho=p, recall_at_rho=r,
                    recall_per_error_kind={k: dict(removed=a, total=b, recall=a / b) for k, (a, b) in kinds.items()})
    gib = detect(0.9, 2 / 3, 0.5, 3, {"dropped": (2, 2), "hesitation": (0, 2)})
    gib.update(auroc_ci=[0.8, 0.95], precision_at_rho_ci=[0.5, 1.0], recall_at_rho_ci=None)  # 04's interval keys
    (tmp_path / "detect_gib.json").write_text(json.dumps(gib))
    (tmp_path / "detect_all.json").write_text(json.dumps(detect(0.5, None, 0.0, 0, {"dropped": (0, 2)})))
    (tmp_path / "detect_gib_rho10.json").write_text("{}")  # a rho-sweep file: not one of the methods, ignored
    score.main(score.build_parser().parse_args(["--summarize", str(tmp_path)]))
    lines = (tmp_path / "detection.md").read_text().splitlines()
    table = [ln for ln in lines if ln.startswith("| ")]
    assert table[0] == ("| method | rho | subtask AUROC | precision at rho | recall at rho | removed | dropped "
                        "| hesitation |")
    assert table[1] == "| All data | – | 0.500 | – | 0.000 | 0 | 0/2 | – |"  # baselines first; All ignores rho; a kind absent: –
    assert table[2] == "| GiB (Eq. 4-6) | 3 | 0.900 [0.800, 0.950] | 0.667 [0.500, 1.000] | 0.500 | 3 | 2/2 | 0/2 |"
    assert len(table) == 3

def test_summarize_refuses_a_malformed_detection_json(score, tmp_path):
    for bad in ("{}", "[1, 2]", '{"rho": 1, "auroc": 0.5, "precision_at_rho": null, "recall_at_rho": 0, '
                                '"n_removed": 0, "n_labelled": 3, "n_bad": 1, "recall_per_error_kind": [1]}'):
        (tmp_path / "detect_gib.json").write_text(bad)
        with pytest.raises(UserError, match=r"detect_gib.json( lacks keys| is not a detection JSON|: recall_per_error_kind is \[1\], expected a mapping)"):
            score.main(score.build_parser().parse_args(["--summarize", str(tmp_path)]))
    assert not (tmp_path / "detection.md").exists()

def test_summarize_refuses_a_detection_json_from_another_run_than_its_mask(score, pipeline):
    """A kill between 04's two writes could leave a new mask beside an old detect JSON: --summarize
    checks the JSON's beta fingerprint against the mask beside it."""
    run(score, pipeline, "gib", 3)
    score.main(score.build_parser().parse_args(["--summarize", str(pipeline["tmp"])]))  # a matching pair: fine
    first = (pipeline["tmp"] / "detect_gib.json").read_text()
    run(score, pipeline, "gib", 5)                                   # another run: a new pair
    (pipeline["tmp"] / "detect_gib.json").write_text(first)         # ... with the old report put back
    with pytest.raises(UserError, match="detect_gib.json does not describe .*mask_gib.npz"):
        score.main(score.build_parser().parse_args(["--summarize", str(pipeline["tmp"])]))
