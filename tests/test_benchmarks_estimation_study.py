"""Estimation on simulated pushes: labels against MuJoCo's true kinematics (issue #4).

The oracle is the simulator's own velocities (``BehaviourResult.true_velocity`` /
``true_omega``), never the estimator; small version of ``benchmarks.estimation_study``.
"""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks.estimation_study import (
    EstimationStudySettings,
    run_study,
    true_labels,
    window_mean,
)


@pytest.fixture(scope="module")
def study() -> dict:
    # objects 0 (box) and 2 (prism) of seed 0 slide and topple within two pushes each
    a = run_study(1, 2, seed=0, first=0)
    b = run_study(1, 2, seed=0, first=2)
    return {"a": a, "b": b}


@pytest.mark.parametrize("key", ["a", "b"])
def test_labels_on_unambiguous_instants_are_at_least_95_percent_correct(study, key):
    s = study[key]
    assert s["answered_unambiguous"] > 500  # the labeller answers, the check is not vacuous
    assert s["label_accuracy"] >= 0.95
    assert s["strict"]["answered"] > 500 and s["strict"]["label_accuracy"] >= 0.95


def test_moving_cases_are_labelled_not_only_rest(study):
    conf = {}
    for s in study.values():
        for k, v in s["confusion_unambiguous"].items():
            conf[k] = conf.get(k, 0) + v
    moving = sum(v for k, v in conf.items()
                 if k.split("->")[0] == k.split("->")[1] and not k.startswith("stationary"))
    assert moving > 200


def test_velocity_errors_are_calibrated_on_smooth_instants(study):
    for s in study.values():
        cal = s["calibration_smooth"]
        assert cal["n"] > 500
        zv = np.array(cal["z_variance"][:3])  # linear velocity, per axis
        assert np.all((zv > 0.5) & (zv < 2.0)), zv


def test_true_labels_follow_the_decision_table():
    s = EstimationStudySettings()
    v = np.array([[0, 0, 0], [0.05, 0, 0], [0.02, 0.01, 0], [0, 0, 0], [0.003, 0, 0]], float)
    w = np.array([[0, 0, 0], [0, 0, 0], [0, 0, 1.0], [0.5, 0, 0], [0, 0, 0]], float)
    assert true_labels(v, w, s) == ["stationary", "translating", "rotating", "pivoting", None]


def test_window_mean_matches_a_direct_average():
    rng = np.random.default_rng(3)
    x = rng.normal(size=(30, 3))
    win = np.array([[max(0, i - 4), min(30, max(0, i - 4) + 9)] for i in range(30)])
    ref = np.array([x[a:b].mean(axis=0) for a, b in win])
    np.testing.assert_allclose(window_mean(x, win), ref, atol=1e-12)
