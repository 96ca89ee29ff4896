"""Tests of poke_gym.estimation against analytic trajectories and Monte Carlo.

Oracles: closed-form derivatives of the generating motions (or central differences of the
noise-free analytic pose where no closed form is handy), scipy's Rotation for quaternions,
the chi-square distribution for the covariance's calibration, and brute-force checks of the
selection rule.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from scipy.stats import chi2

from poke_gym.belief.observation import Observation
from poke_gym.estimation import (
    EstimationSettings,
    build_observations,
    estimate_kinematics,
    experiment_observations,
    instant_scores,
    label_motion,
    motion_labels,
    select_instants,
)
from poke_gym.estimation.kinematics import Kinematics
from poke_gym.estimation.rotations import so3_exp, so3_log


def _times(rng: np.random.Generator, n: int, dt: float = 0.01) -> np.ndarray:
    """Non-uniform, strictly increasing time stamps (jitter +-30 % of dt)."""
    return np.cumsum(rng.uniform(0.7 * dt, 1.3 * dt, n))


def _quadratic_motion(t: np.ndarray):
    """Marker pose with quadratic position and a fixed-axis, quadratic-angle rotation."""
    p0, v0 = np.array([0.1, -0.2, 0.05]), np.array([0.3, 0.1, -0.05])
    a0 = np.array([1.0, -2.0, 0.5])
    u = np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5])
    th0, w0, al0 = 0.2, 0.8, -1.5
    r0 = so3_exp(np.array([0.3, -0.1, 0.2]))
    pos = p0 + v0 * t[:, None] + 0.5 * a0 * t[:, None] ** 2
    ang = th0 + w0 * t + 0.5 * al0 * t**2
    rot = so3_exp(ang[:, None] * u) @ r0
    vel = v0 + a0 * t[:, None]
    acc = np.broadcast_to(a0, pos.shape)
    omega = (w0 + al0 * t)[:, None] * u
    alpha = np.broadcast_to(al0 * u, pos.shape)
    return pos, rot, np.concatenate([vel, omega, acc, alpha], axis=1)


def _general_pose(t: np.ndarray):
    """Smooth pose with a turning rotation axis (no closed-form twist needed)."""
    pos = np.stack([0.1 * np.sin(2 * t), 0.05 * np.cos(3 * t), 0.02 * t**2], axis=-1)
    r = np.stack([0.4 * np.sin(t), 0.3 * t, 0.2 * np.cos(2 * t)], axis=-1)
    return pos, so3_exp(r)


def _general_truth(t: np.ndarray, h: float = 1e-4) -> np.ndarray:
    """(v, omega, a, alpha) of ``_general_pose`` by central differences of the exact pose."""
    def twist(tt):
        p_m, r_m = _general_pose(tt - h)
        p_p, r_p = _general_pose(tt + h)
        _, r_0 = _general_pose(tt)
        vel = (p_p - p_m) / (2 * h)
        omega = so3_log(r_p @ np.swapaxes(r_m, -1, -2)) / (2 * h)
        return vel, omega
    v_m, w_m = twist(t - h)
    v_p, w_p = twist(t + h)
    v0, w0 = twist(t)
    return np.concatenate([v0, w0, (v_p - v_m) / (2 * h), (w_p - w_m) / (2 * h)], axis=1)


def _noisy(rng, pos, rot, sp, sr, frame="world"):
    pn = pos + rng.normal(0.0, 1.0, pos.shape) * sp
    e = rng.normal(0.0, 1.0, pos.shape) * sr
    rn = so3_exp(e) @ rot if frame == "world" else rot @ so3_exp(e)
    return pn, rn


def _estimate_vector(kin):
    return np.concatenate([kin.velocity, kin.omega, kin.acceleration, kin.alpha], axis=1)


# ----------------------------------------------------------------------------- exactness


@pytest.mark.parametrize("degree", [2, 3])
def test_noise_free_quadratic_motion_is_exact(degree):
    rng = np.random.default_rng(1)
    t = _times(rng, 60)
    pos, rot, truth = _quadratic_motion(t)
    kin = estimate_kinematics(t, pos, rot, 0.0, 0.0, half_window=4, degree=degree)
    est = _estimate_vector(kin)
    np.testing.assert_allclose(est, truth, atol=1e-7, rtol=1e-7)
    np.testing.assert_allclose(kin.position, pos, atol=1e-10)
    np.testing.assert_allclose(kin.rotation, rot, atol=1e-9)


def test_cubic_fit_exact_on_cubic_position():
    rng = np.random.default_rng(2)
    t = _times(rng, 40)
    c = np.array([0.3, -1.0, 2.0])
    pos = c * t[:, None] ** 3
    rot = np.broadcast_to(np.eye(3), (40, 3, 3))
    kin = estimate_kinematics(t, pos, rot, 0.0, 0.0, half_window=3, degree=3)
    np.testing.assert_allclose(kin.velocity, 3 * c * t[:, None] ** 2, atol=1e-9)
    np.testing.assert_allclose(kin.acceleration, 6 * c * t[:, None], atol=1e-7)


def test_quaternion_input_matches_matrices_from_scipy():
    rng = np.random.default_rng(3)
    t = _times(rng, 30)
    pos, rot, _ = _quadratic_motion(t)
    quat_xyzw = Rotation.from_matrix(rot).as_quat()
    quat_wxyz = np.concatenate([quat_xyzw[:, 3:], quat_xyzw[:, :3]], axis=1)
    a = estimate_kinematics(t, pos, rot, 1e-3, 1e-3)
    b = estimate_kinematics(t, pos, quat_wxyz, 1e-3, 1e-3)
    np.testing.assert_allclose(_estimate_vector(a), _estimate_vector(b), atol=1e-9)


def test_general_motion_accuracy_noise_free():
    t = np.arange(200) * 0.005
    pos, rot = _general_pose(t)
    kin = estimate_kinematics(t, pos, rot, 0.0, 0.0, half_window=5, degree=3)
    truth = _general_truth(t)
    err = np.abs(_estimate_vector(kin) - truth)[kin.interior]
    assert err[:, :6].max() < 1e-5  # velocity, omega
    assert err[:, 6:].max() < 5e-3  # accelerations (cubic fit bias of a smooth curve)


# ----------------------------------------------------------------------------- calibration


def _calibration(rng, n_trials, motion, sp, sr, frame, half_window, degree):
    """Normalised squared errors d2 (n_trials,) at the centre instant and per-axis z-scores."""
    d2, zs = [], []
    for _ in range(n_trials):
        t = _times(rng, 2 * half_window + 9)
        if motion == "quadratic":
            pos, rot, truth = _quadratic_motion(t)
        else:
            pos, rot = _general_pose(t)
            truth = _general_truth(t)
        pn, rn = _noisy(rng, pos, rot, sp, sr, frame)
        kin = estimate_kinematics(t, pn, rn, sp, sr, half_window=half_window, degree=degree,
                                  rotation_noise_frame=frame)
        i = len(t) // 2
        e = _estimate_vector(kin)[i] - truth[i]
        c = kin.cov[i]
        d2.append(e @ np.linalg.solve(c, e))
        zs.append(e / np.sqrt(np.diag(c)))
    return np.array(d2), np.array(zs)


@pytest.mark.parametrize(
    ("motion", "frame", "degree"),
    [("quadratic", "world", 2), ("quadratic", "body", 3), ("general", "world", 3)],
)
def test_covariance_is_calibrated_monte_carlo(motion, frame, degree):
    """Normalised errors follow chi2(12): mean, 95 % coverage, per-axis variance."""
    rng = np.random.default_rng(10)
    sp, sr = np.array([1e-3, 2e-3, 5e-4]), np.array([2e-3, 1e-3, 3e-3])
    n = 400
    d2, zs = _calibration(rng, n, motion, sp, sr, frame, half_window=6, degree=degree)
    print(f"\n[{motion}/{frame}/deg{degree}] mean d2 = {d2.mean():.2f} (12 expected), "
          f"coverage95 = {(d2 < chi2.ppf(0.95, 12)).mean():.3f}, "
          f"z var per axis = {np.round(zs.var(axis=0), 2)}")
    # mean of chi2(12) over n draws: sd sqrt(24 / n) = 0.24; allow ~5 sd.
    assert abs(d2.mean() - 12.0) < 1.3
    # 95 % coverage: binomial sd sqrt(.05 .95 / n) = 0.011.
    assert abs((d2 < chi2.ppf(0.95, 12)).mean() - 0.95) < 0.045
    # each axis's z-score variance is 1 (sd of a sample variance ~ sqrt(2 / n) = 0.07).
    assert np.all(np.abs(zs.var(axis=0) - 1.0) < 0.3)


# ----------------------------------------------------------------------------- labels


def _case_motion(case: str, t: np.ndarray):
    """Analytic motions of each case; marker at (0.05, 0.02, 0.03) in a frame on the table."""
    n = len(t)
    off = np.array([0.05, 0.02, 0.03])
    rot0 = so3_exp(np.array([0.0, 0.0, 0.4]))
    if case == "stationary":
        return np.broadcast_to(off, (n, 3)).copy(), np.broadcast_to(rot0, (n, 3, 3)).copy()
    if case == "translating":
        v = np.array([0.04, -0.03, 0.0])
        return off + v * t[:, None], np.broadcast_to(rot0, (n, 3, 3)).copy()
    if case == "rotating":
        axis, rate, pivot = np.array([0.0, 0.0, 1.0]), 0.6, np.array([-0.02, 0.01, 0.0])
    else:  # pivoting about a horizontal edge line through pivot
        axis, rate, pivot = np.array([0.6, 0.8, 0.0]), 0.5, np.array([0.08, 0.0, 0.0])
    r = so3_exp((rate * t)[:, None] * axis)
    pos = pivot + np.einsum("tij,j->ti", r, off - pivot)
    return pos, r @ rot0


@pytest.mark.parametrize("case", ["stationary", "translating", "rotating", "pivoting"])
def test_labels_accurate_on_unambiguous_motion(case):
    rng = np.random.default_rng(20)
    t = _times(rng, 400)
    pos, rot = _case_motion(case, t)
    pn, rn = _noisy(rng, pos, rot, 1e-4, 1e-3)
    # 21-sample windows: the noise's margin (~2 mm/s, ~0.02 rad/s) is well inside the default
    # thresholds, so every instant is unambiguous.
    kin = estimate_kinematics(t, pn, rn, 1e-4, 1e-3, half_window=10)
    labels = np.array(motion_labels(kin), dtype=object)[kin.interior]
    correct = np.mean(labels == case)
    wrong = np.mean([lab is not None and lab != case for lab in labels])
    print(f"\n[{case}] correct {correct:.3f}, wrong {wrong:.3f}, refused {1 - correct - wrong:.3f}")
    assert correct >= 0.95
    assert wrong <= 0.01


def test_ambiguous_speed_is_refused():
    """A slide at exactly the speed threshold: no clear answer, so (almost) all refused."""
    rng = np.random.default_rng(21)
    t = _times(rng, 400)
    thr = 2e-3
    pos = np.stack([thr * t, np.zeros_like(t), np.full_like(t, 0.03)], axis=1)
    rot = np.broadcast_to(np.eye(3), (400, 3, 3))
    pn, rn = _noisy(rng, pos, rot, 1e-4, 1e-3)
    kin = estimate_kinematics(t, pn, rn, 1e-4, 1e-3, half_window=6)
    labels = motion_labels(kin, speed_threshold=thr)
    refused = np.mean([lab is None for lab in labels])
    assert refused >= 0.95


def test_labels_on_speed_ramp_never_wrong():
    """Speed ramps 0 -> 3 thr: labels are right w.r.t. the threshold or refused."""
    rng = np.random.default_rng(22)
    thr = 2e-3
    t = np.linspace(0.0, 4.0, 800)
    speed = 3 * thr * t / t[-1]
    pos = np.stack([np.cumsum(speed) * (t[1] - t[0]), np.zeros_like(t), np.full_like(t, 0.03)], 1)
    rot = np.broadcast_to(np.eye(3), (800, 3, 3))
    pn, rn = _noisy(rng, pos, rot, 5e-5, 1e-3)
    kin = estimate_kinematics(t, pn, rn, 5e-5, 1e-3, half_window=10)
    labels = motion_labels(kin, speed_threshold=thr)
    truth = np.where(speed < thr, "stationary", "translating")
    inter = kin.interior
    wrong = [lab is not None and lab != tr for lab, tr in zip(np.array(labels, object)[inter],
                                                              truth[inter], strict=True)]
    assert np.mean(wrong) <= 0.01
    # far from the threshold (beyond the 3-sd margin plus 4 sd of estimation error, from the
    # reported covariance) the answer is given.
    sd = np.sqrt(np.linalg.eigvalsh(kin.cov[:, :3, :3])[:, -1])
    far = inter & (np.abs(speed - thr) > (3.0 + 4.0) * sd)
    assert np.mean([labels[i] is not None for i in np.flatnonzero(far)]) >= 0.95


def test_labels_refuse_when_noise_swamps_signal():
    """A spin under heavy rotation noise: mostly refused, (almost) never mislabelled."""
    rng = np.random.default_rng(23)
    t = _times(rng, 3000)  # long: mislabels come in clusters of overlapping windows
    pos, rot = _case_motion("rotating", t)
    pn, rn = _noisy(rng, pos, rot, 1e-4, 5e-2)
    kin = estimate_kinematics(t, pn, rn, 1e-4, 5e-2, half_window=4)
    labels = motion_labels(kin)
    assert np.mean([lab not in (None, "rotating") for lab in labels]) <= 0.01
    assert np.mean([lab is None for lab in labels]) > 0.5


# ----------------------------------------------------------------------------- selection


def _experiment(rng, n=300):
    t = _times(rng, n)
    pos, rot = _case_motion("translating", t)
    pn, rn = _noisy(rng, pos, rot, 1e-4, 1e-3)
    kin = estimate_kinematics(t, pn, rn, 1e-4, 1e-3, half_window=5)
    forces = np.stack([2 + np.sin(7 * t), np.cos(3 * t), -0.2 + 0 * t], 1)
    forces += rng.normal(0, 0.05, forces.shape)
    contact = np.sin(2 * t) > -0.5
    return kin, forces, contact


def test_selection_rule_brute_force():
    rng = np.random.default_rng(30)
    kin, forces, contact = _experiment(rng)
    labels = motion_labels(kin)
    fcov = np.eye(3) * 0.05**2
    k = 6
    sel = select_instants(kin, labels, forces, fcov, in_contact=contact, max_instants=k)
    score = instant_scores(kin, forces, fcov)
    assert 0 < len(sel) <= k and np.all(np.diff(sel) > 0)
    for i in sel:
        assert labels[i] is not None and contact[i] and kin.interior[i]
    # windows pairwise disjoint
    spans = [set(range(*kin.window[i])) for i in sel]
    for a in range(len(spans)):
        for b in range(a + 1, len(spans)):
            assert not spans[a] & spans[b]
    # greedy optimality: every better-scored eligible instant left out clashes with a chosen
    # instant of higher score
    worst = min(score[i] for i in sel)
    for j in range(len(labels)):
        ok = labels[j] is not None and contact[j] and kin.interior[j]
        if not ok or j in sel or score[j] <= worst:
            continue
        span = set(range(*kin.window[j]))
        assert any(span & spans[m] and score[sel[m]] >= score[j] for m in range(len(sel)))


def test_selection_per_case_and_separation():
    rng = np.random.default_rng(31)
    kin, forces, _ = _experiment(rng)
    labels = motion_labels(kin)
    sel = select_instants(kin, labels, forces, np.eye(3) * 0.0025, max_instants=10,
                          per_case=3, min_separation=0.3)
    assert len(sel) <= 3
    assert np.all(np.diff(kin.times[sel]) >= 0.3)


def test_build_observations_fields_and_smoothed_force():
    rng = np.random.default_rng(32)
    kin, forces, contact = _experiment(rng)
    labels = motion_labels(kin)
    fcov = np.eye(3) * 0.05**2
    sel = select_instants(kin, labels, forces, fcov, in_contact=contact, max_instants=4)
    tip = kin.position + 0.01
    fp = np.array([[0.0, 0.0], [0.1, 0.0], [0.1, 0.1], [0.0, 0.1]])
    obs = build_observations(kin, sel, labels, tip, forces, fcov, fp)
    assert all(isinstance(o, Observation) for o in obs)
    for o, i in zip(obs, sel, strict=True):
        np.testing.assert_array_equal(o.acceleration, kin.acceleration[i])
        np.testing.assert_array_equal(o.kinematics_cov, kin.cov[i, 6:, 6:])
        # the twist's covariance travels with it: the hull widens the friction directions
        np.testing.assert_array_equal(o.twist_cov, kin.cov[i, :6, :6])
        assert np.trace(o.twist_cov) > 0
        np.testing.assert_array_equal(o.force, forces[i])
        assert o.motion == labels[i]
    # smoothed force: Monte Carlo of a constant force with white noise
    i = int(sel[0])
    f_true = np.array([1.0, -2.0, 0.5])
    sm = []
    for _ in range(400):
        fn = f_true + rng.normal(0, 0.05, forces.shape)
        sm.append(build_observations(kin, [i], labels, tip, fn, fcov, fp,
                                     smooth_force=True)[0])
    emp = np.cov(np.array([o.force for o in sm]).T)
    rep = sm[0].force_cov
    assert np.all(np.abs(np.diag(emp) / np.diag(rep) - 1.0) < 0.25)
    assert np.abs(np.mean([o.force for o in sm], axis=0) - f_true).max() < 5 * np.sqrt(rep[0, 0])


def test_pipeline_on_synthetic_push_recovers_the_motion():
    """Slide push of a known constant acceleration: observations carry it within 4 sd."""
    rng = np.random.default_rng(34)
    t = _times(rng, 300)
    acc = np.array([0.4, -0.2, 0.0])
    pos = np.array([0.0, 0.0, 0.03]) + np.array([0.05, 0.02, 0.0]) * t[:, None] \
        + 0.5 * acc * t[:, None] ** 2
    rot = np.broadcast_to(np.eye(3), (300, 3, 3))
    pn, rn = _noisy(rng, pos, rot, 1e-4, 1e-3)
    forces = np.array([3.0, -1.0, 0.0]) + rng.normal(0, 0.05, (300, 3))
    fp = np.array([[0.0, 0.0], [0.1, 0.0], [0.1, 0.1], [0.0, 0.1]])
    est = experiment_observations(t, pn, rn, 1e-4, 1e-3, pos + 0.02, forces,
                                  np.eye(3) * 0.0025, fp,
                                  settings=EstimationSettings(half_window=8, max_instants=5))
    assert len(est.observations) == 5
    for o in est.observations:
        assert o.motion == "translating"
        sd = np.sqrt(np.diag(o.kinematics_cov)[:3])
        assert np.all(np.abs(o.acceleration - acc) < 4 * sd)


def test_pipeline_label_filter_refuses_instants_and_checks_its_length():
    """A label filter's refusals never become observations, the estimate holds its labels,
    and a filter returning the wrong number of labels is an error."""
    rng = np.random.default_rng(34)
    t = _times(rng, 300)
    pos = np.array([0.0, 0.0, 0.03]) + np.array([0.05, 0.02, 0.0]) * t[:, None]
    rot = np.broadcast_to(np.eye(3), (300, 3, 3))
    pn, rn = _noisy(rng, pos, rot, 1e-4, 1e-3)
    forces = np.array([3.0, -1.0, 0.0]) + rng.normal(0, 0.05, (300, 3))
    fp = np.array([[0.0, 0.0], [0.1, 0.0], [0.1, 0.1], [0.0, 0.1]])
    cfg = EstimationSettings(half_window=8, max_instants=5)

    def second_half_only(labels):
        return [None if i < 150 else lab for i, lab in enumerate(labels)]

    est = experiment_observations(t, pn, rn, 1e-4, 1e-3, pos + 0.02, forces, np.eye(3) * 0.0025,
                                  fp, settings=cfg, label_filter=second_half_only)
    assert est.observations and all(int(i) >= 150 for i in est.indices)
    assert all(lab is None for lab in est.labels[:150])
    with pytest.raises(ValueError, match="label_filter returned 299"):
        experiment_observations(t, pn, rn, 1e-4, 1e-3, pos + 0.02, forces, np.eye(3) * 0.0025,
                                fp, settings=cfg, label_filter=lambda labels: labels[1:])


def test_build_observations_rejects_unlabelled_instant():
    rng = np.random.default_rng(33)
    kin, forces, _ = _experiment(rng, n=60)
    labels = [None] * 60
    with pytest.raises(ValueError, match="label"):
        build_observations(kin, [30], labels, kin.position, forces, np.eye(3), np.zeros((1, 2)))


# ----------------------------------------------------------------------------- bad input


def test_bad_inputs_raise():
    t = np.arange(20) * 0.01
    pos = np.zeros((20, 3))
    rot = np.broadcast_to(np.eye(3), (20, 3, 3))
    with pytest.raises(ValueError, match="increasing"):
        estimate_kinematics(t[::-1], pos, rot, 1e-3, 1e-3)
    bad = pos.copy()
    bad[3, 1] = np.nan
    with pytest.raises(ValueError, match="positions"):
        estimate_kinematics(t, bad, rot, 1e-3, 1e-3)
    with pytest.raises(ValueError, match="rotations"):
        estimate_kinematics(t, pos, np.ones((20, 3)), 1e-3, 1e-3)
    with pytest.raises(ValueError, match="non-zero"):
        estimate_kinematics(t, pos, np.zeros((20, 4)), 1e-3, 1e-3)
    with pytest.raises(ValueError, match="fewer"):
        estimate_kinematics(t[:5], pos[:5], rot[:5], 1e-3, 1e-3, half_window=5)
    with pytest.raises(ValueError, match="degree"):
        estimate_kinematics(t, pos, rot, 1e-3, 1e-3, degree=4)
    with pytest.raises(ValueError, match="position_std"):
        estimate_kinematics(t, pos, rot, -1.0, 1e-3)
    kin = estimate_kinematics(t, pos, rot, 1e-3, 1e-3, half_window=3)
    with pytest.raises(ValueError, match="margin"):
        motion_labels(kin, margin=float("nan"))


def test_a_tumble_within_a_window_raises_too_fast_error():
    """A spin of 25 rad/s turns the body by 5 rad within a +-10-sample window at 100 Hz: the
    rotation fit refuses it with its own error type (the env drops such an experiment)."""
    from poke_gym.estimation import TooFastError

    t = np.arange(60) * 0.01
    quats = Rotation.from_rotvec(np.outer(25.0 * t, [0.0, 0.0, 1.0])).as_quat(scalar_first=True)
    pos = np.zeros((60, 3))
    with pytest.raises(TooFastError, match="turns by more than"):
        estimate_kinematics(t, pos, quats, 1e-4, 1e-3, half_window=10)
    estimate_kinematics(t, pos, quats, 1e-4, 1e-3, half_window=3)  # short windows are fine


def _table(v: np.ndarray, w: np.ndarray, speed: float, spin: float, band: float):
    """Oracle: the module docstring's decision table for one noise-free instant, transcribed
    with scalar comparisons (zero below threshold / band, non-zero above threshold * band)."""
    lo_w, hi_w, lo_v, hi_v = spin / band, spin * band, speed / band, speed * band
    w_h = float(np.hypot(w[0], w[1]))
    if w_h > hi_w:
        return "pivoting"
    if w_h >= lo_w or abs(v[2]) >= lo_v:
        return None
    speed_v = float(np.sqrt(v[0] ** 2 + v[1] ** 2 + v[2] ** 2))
    if abs(w[2]) > hi_w:
        return "rotating"
    if abs(w[2]) < lo_w and speed_v > hi_v:
        return "translating"
    if abs(w[2]) < lo_w and speed_v < lo_v:
        return "stationary"
    return None


@pytest.mark.parametrize("band", [1.0, 1.25, 2.0])
def test_noise_free_labels_with_a_band_brute_force(band):
    rng = np.random.default_rng(5)
    n = 400
    v = rng.normal(size=(n, 3)) * rng.choice([1e-3, 5e-3, 3e-2], size=(n, 1))
    w = rng.normal(size=(n, 3)) * rng.choice([1e-2, 5e-2, 3e-1], size=(n, 1))
    v[: n // 4, 2] = 0.0
    w[: n // 2, :2] = 0.0
    got = label_motion(v, w, 5e-3, 5e-2, band=band)
    assert got == [_table(v[i], w[i], 5e-3, 5e-2, band) for i in range(n)]
    assert {"rotating", "translating", "stationary", "pivoting", None} <= set(got)
    if band == 1.0:  # estimated kinematics with zero covariance: the same labels
        kin = Kinematics(times=np.arange(n, dtype=float), position=np.zeros((n, 3)),
                         rotation=np.tile(np.eye(3), (n, 1, 1)), velocity=v, omega=w,
                         acceleration=np.zeros((n, 3)), alpha=np.zeros((n, 3)),
                         cov=np.zeros((n, 12, 12)), window=np.zeros((n, 2), dtype=np.int64),
                         interior=np.ones(n, dtype=bool))
        assert motion_labels(kin, 5e-3, 5e-2, 3.0) == got


def test_label_band_refuses_only_near_the_thresholds():
    z = np.zeros((1, 3))

    def one(v, w):
        return label_motion(np.atleast_2d(v), np.atleast_2d(w), 5e-3, 5e-2, band=1.25)[0]

    assert one([0.05, 0, 0], [0, 0, 0.07]) == "rotating"
    assert one([0.05, 0, 0], [0, 0, 0.055]) is None
    assert one([0.05, 0, 0], [0, 0, 0.035]) == "translating"
    assert one([0.003, 0, 0], z) == "stationary"
    assert one([0.0045, 0, 0], z) is None
    assert one(z, [0.07, 0, 0]) == "pivoting"
    assert one([0.0, 0, 0.01], z) is None  # lifted, no tilt
    assert label_motion(z, z, 5e-3, 5e-2, interior=np.array([False])) == [None]


def test_label_motion_bad_inputs_raise():
    z = np.zeros((2, 3))
    with pytest.raises(ValueError, match="band"):
        label_motion(z, z, 5e-3, 5e-2, band=0.5)
    with pytest.raises(ValueError, match="speed_threshold"):
        label_motion(z, z, 0.0, 5e-2)
    with pytest.raises(ValueError, match=r"\(T, 3\)"):
        label_motion(z, np.zeros((3, 3)), 5e-3, 5e-2)
    with pytest.raises(ValueError, match="cov"):
        label_motion(z, z, 5e-3, 5e-2, cov=np.zeros((2, 3, 3)))
    with pytest.raises(ValueError, match="interior"):
        label_motion(z, z, 5e-3, 5e-2, interior=np.ones(3, dtype=bool))
