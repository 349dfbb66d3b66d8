"""Stage 04's functions under the names and signatures the measurement scripts were written against.

Before issue #31, 04_score.py held the project's scoring additions and the detection metrics too; they
now live in gib/scoring.py and gib/detection.py, and the additions take the paper's Eq. 5 and Eq. 6
from 04 as arguments. The studies' scripts call `sc.<name>(...)` with the old signatures; this module
gives them those names, each a thin adapter that calls the stage's own functions (nothing here
re-implements a method). Importing it registers it as the module "sc".

Usage (from the repository root, as every measurement script runs):
    sys.path.insert(0, "measurements"); import stage04 as sc
"""
from __future__ import annotations

import importlib.util
import sys

sys.path.insert(0, ".")
_spec = importlib.util.spec_from_file_location("stage04_score", "04_score.py")
S = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(S)

from gib import detection, scoring  # noqa: E402
from gib.io import subtask_rows  # noqa: E402,F401
from gib.score_cli import load_inputs  # noqa: E402,F401

# the paper's method, from 04_score.py
floored_inverse, gaussian_of_good_steps, mahalanobis = S.floored_inverse, S.gaussian_of_good_steps, S.mahalanobis
gib_scores, top_rho_beta, step_weights, MASKS, build_parser = (S.gib_scores, S.top_rho_beta, S.step_weights, S.MASKS,
                                                               S.build_parser)
# the project's additions and the metrics, from gib/
SCORINGS, phase_index, step_phases, aggregate_d = scoring.SCORINGS, scoring.phase_index, scoring.step_phases, scoring.aggregate_d
hampel_tolerance, hampel_tolerances, uses_own_scores = (scoring.hampel_tolerance, scoring.hampel_tolerances,
                                                        scoring.uses_own_scores)
otsu_upper_count, otsu_rho = scoring.otsu_upper_count, scoring.otsu_rho
detection_metrics = detection.detection_metrics


def out_of_sample_scores(z, B, w_binary, starts, cond_max, aggregate="mean", phases=1, fit="sample", seed=0,
                         scored=None):
    """The old signature of gib.scoring.out_of_sample_scores: (scores (N, k), reference (N, k))."""
    scored = scored or gib_scores(z, B, w_binary, starts, cond_max, aggregate, phases, fit, seed)
    return scoring.out_of_sample_scores(z, B, w_binary, starts, scored,
                                        lambda X: gaussian_of_good_steps(X, cond_max)[::2], mahalanobis,
                                        aggregate, phases)


def label_free_rho(z, B, w_binary, starts, present, cond_max, n_mad=3.0, aggregate="mean", phases=1,
                   fit="sample", seed=0, scored=None):
    """The old signature of the tolerance rule: (rho, tolerance per subtask)."""
    O, reference = out_of_sample_scores(z, B, w_binary, starts, cond_max, aggregate, phases, fit, seed, scored)
    return scoring.label_free_rho(O, reference, present, n_mad)


def pooled_scores(runs, B, starts, present, cond_max, n_mad=3.0, aggregate="mean", phases=1, fit="sample",
                  seed=0, with_rho=True):
    """The old signature of gib.scoring.pooled_scores: (scores, rho or None, tau or None)."""
    return scoring.pooled_scores(
        runs, present, lambda z, wb: gib_scores(z, B, wb, starts, cond_max, aggregate, phases, fit, seed),
        lambda z, wb, s: out_of_sample_scores(z, B, wb, starts, cond_max, aggregate, phases, fit, seed, s),
        n_mad, with_rho)


sys.modules["sc"] = sys.modules[__name__]
