"""Choose a few informative instants of an experiment and turn them into observations.

The filter treats observations as independent, so the chosen instants never share samples
of their fit windows (their kinematic errors are then independent); only instants with a
clear motion label, in contact and with a centred window are eligible, and the ones with the
largest force and acceleration signal-to-noise ratio are taken first.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poke_gym.belief.observation import MOTION_CASES, Observation
from poke_gym.estimation.kinematics import Kinematics, window_filter


def _per_instant(name: str, x: ArrayLike, n: int, shape: tuple[int, ...]) -> NDArray[np.float64]:
    a = np.asarray(x, dtype=np.float64)
    if a.shape == shape:
        a = np.broadcast_to(a, (n,) + shape)
    if a.shape != (n,) + shape:
        raise ValueError(f"{name}: expected shape {shape} or {(n,) + shape}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: contains NaN or inf")
    return a


def _snr(x: NDArray[np.float64], cov: NDArray[np.float64]) -> NDArray[np.float64]:
    """sqrt(x^T cov^+ x) per row; x (T, k), cov (T, k, k)."""
    pinv = np.linalg.pinv(cov, hermitian=True)
    return np.sqrt(np.maximum(np.einsum("ti,tij,tj->t", x, pinv, x), 0.0))


def instant_scores(
    kin: Kinematics, forces: ArrayLike, force_cov: ArrayLike
) -> NDArray[np.float64]:
    """Signal-to-noise score of every instant.

    Parameters
    ----------
    kin : estimated kinematics.
    forces : (T, 3) measured tip force on the object, world frame, N.
    force_cov : (3, 3) or (T, 3, 3) force noise covariance, N^2.

    Returns
    -------
    (T,) ``hypot(force SNR, acceleration SNR)``, each SNR the Mahalanobis norm of the signal
    (force; (acceleration, alpha)) under its covariance (pseudo-inverse where singular).
    """
    return _scores_at(kin, forces, force_cov, np.arange(len(kin.times)))


def _scores_at(kin: Kinematics, forces: ArrayLike, force_cov: ArrayLike,
               at: NDArray[np.int64]) -> NDArray[np.float64]:
    """:func:`instant_scores` of the instants ``at`` (k,) alone: (k,), row by row the same
    numbers (each row's pseudo-inverse and quadratic form is computed on its own)."""
    n = len(kin.times)
    f = _per_instant("instant_scores: forces", forces, n, (3,))[at]
    fc = _per_instant("instant_scores: force_cov", force_cov, n, (3, 3))[at]
    acc = np.concatenate([kin.acceleration[at], kin.alpha[at]], axis=1)
    return np.hypot(_snr(f, fc), _snr(acc, kin.accel_cov[at]))


def select_instants(
    kin: Kinematics,
    labels: Sequence[str | None],
    forces: ArrayLike,
    force_cov: ArrayLike,
    in_contact: ArrayLike | None = None,
    max_instants: int = 8,
    per_case: int | None = None,
    min_separation: float = 0.0,
) -> NDArray[np.int64]:
    """Indices of up to ``max_instants`` informative instants, in time order.

    Parameters
    ----------
    kin : estimated kinematics.
    labels : T motion labels (``motion_labels``); None instants are never chosen.
    forces : (T, 3) measured tip force on the object, world frame, N.
    force_cov : (3, 3) or (T, 3, 3) force noise covariance, N^2.
    in_contact : (T,) bool, tip touching the object; default: all True.
    max_instants : largest number of instants returned (K).
    per_case : at most this many instants of each motion case (None: no cap).
    min_separation : minimum time between chosen instants, s (on top of the rule that their
        fit windows share no sample).

    Returns
    -------
    (k,) int indices, k <= max_instants, increasing.

    Raises
    ------
    ValueError
        On inconsistent lengths or invalid counts.
    """
    n = len(kin.times)
    if len(labels) != n:
        raise ValueError(f"select_instants: {len(labels)} labels for {n} instants")
    if max_instants < 0 or (per_case is not None and per_case < 0):
        raise ValueError("select_instants: max_instants and per_case must be >= 0")
    contact = np.ones(n, bool) if in_contact is None else np.asarray(in_contact, dtype=bool)
    if contact.shape != (n,):
        raise ValueError(f"select_instants: in_contact must have shape ({n},)")
    eligible = [i for i in range(n) if labels[i] is not None and contact[i] and kin.interior[i]]
    score = np.zeros(n)  # the eligible instants' (instant_scores, only where it is read)
    score[eligible] = _scores_at(kin, forces, force_cov, np.asarray(eligible, dtype=np.int64))
    eligible.sort(key=lambda i: (-score[i], i))
    used = np.zeros(n, dtype=bool)  # samples inside a chosen window
    chosen: list[int] = []
    counts: dict[str, int] = {}
    for i in eligible:
        if len(chosen) >= max_instants:
            break
        lo, hi = kin.window[i]
        lab = labels[i]
        if used[lo:hi].any() or (per_case is not None and counts.get(lab, 0) >= per_case):
            continue
        if chosen and np.min(np.abs(kin.times[chosen] - kin.times[i])) < min_separation:
            continue
        chosen.append(i)
        used[lo:hi] = True
        counts[lab] = counts.get(lab, 0) + 1
    return np.array(sorted(chosen), dtype=np.int64)


Footprint = ArrayLike | Callable[[int], ArrayLike]


def build_observations(
    kin: Kinematics,
    indices: ArrayLike,
    labels: Sequence[str | None],
    contact_points: ArrayLike,
    forces: ArrayLike,
    force_cov: ArrayLike,
    footprint: Footprint,
    contact_cov: ArrayLike | None = None,
    smooth_force: bool = False,
    matched_force: bool = False,
) -> list[Observation]:
    """Observation records at the chosen instants.

    Parameters
    ----------
    kin : estimated kinematics (fitted pose, twist, accelerations and covariance).
    indices : (k,) int instants to turn into observations (e.g. ``select_instants``).
    labels : T motion labels; each chosen instant must have one.
    contact_points : (T, 3) tip contact position, world frame, m.
    forces : (T, 3) measured tip force on the object, world frame, N.
    force_cov : (3, 3) or (T, 3, 3) force noise covariance, N^2.
    footprint : (m, 2) convex table-contact polygon, world x, y, m (a superset of the true
        region, e.g. ``GeometryBounds.footprint`` moved to the world), or a callable mapping
        an instant index to such an array (to follow the object as it moves).
    contact_cov : (3, 3) or (T, 3, 3) covariance of the contact point, m^2 (default 0).
    smooth_force : if True, the force is the window's polynomial fit at the instant (the
        same filter as the pose), with its covariance propagated; otherwise the raw sample.
    matched_force : if True (takes precedence over ``smooth_force``), the force is averaged
        with the weights through which the fitted acceleration averages the true one
        (:func:`matched_weights`), so force and acceleration describe the same interval of
        time; its covariance is propagated.

    Returns
    -------
    list of ``Observation``, one per index, in the given order.

    Raises
    ------
    ValueError
        If an index is out of range, its label is None, or an input has a wrong shape or
        non-finite values.
    """
    n = len(kin.times)
    idx = np.asarray(indices, dtype=np.int64).reshape(-1)
    if np.any((idx < 0) | (idx >= n)):
        raise ValueError(f"build_observations: indices must lie in [0, {n})")
    if len(labels) != n:
        raise ValueError(f"build_observations: {len(labels)} labels for {n} instants")
    cp = _per_instant("build_observations: contact_points", contact_points, n, (3,))
    f = _per_instant("build_observations: forces", forces, n, (3,))
    fc = _per_instant("build_observations: force_cov", force_cov, n, (3, 3))
    cc = _per_instant("build_observations: contact_cov",
                      np.zeros((3, 3)) if contact_cov is None else contact_cov, n, (3, 3))
    out: list[Observation] = []
    for i in idx:
        lab = labels[i]
        if lab not in MOTION_CASES:
            raise ValueError(f"build_observations: instant {i} has no usable label ({lab!r})")
        force, fcov = f[i], fc[i]
        if matched_force:
            force, fcov = _matched_force(kin, int(i), f, fc)
        elif smooth_force:
            force, fcov = _smoothed_force(kin, int(i), f, fc)
        fp = footprint(int(i)) if callable(footprint) else footprint
        out.append(Observation(
            position=kin.position[i], rotation=kin.rotation[i], velocity=kin.velocity[i],
            omega=kin.omega[i], acceleration=kin.acceleration[i], alpha=kin.alpha[i],
            kinematics_cov=kin.accel_cov[i], contact_point=cp[i], force=force,
            force_cov=fcov, footprint=np.asarray(fp, dtype=np.float64), motion=lab,
            contact_cov=cc[i], time=float(kin.times[i]), twist_cov=kin.twist_cov[i]))
    return out


def _smoothed_force(
    kin: Kinematics, i: int, f: NDArray[np.float64], fc: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Polynomial-fit value of the force at instant i over its window, and its covariance."""
    lo, hi = kin.window[i]
    h0 = window_filter(kin.times[lo:hi], i - lo, 2)[0]  # quadratic: the whole window
    force = h0 @ f[lo:hi]
    cov = np.einsum("w,wij->ij", h0**2, fc[lo:hi])
    return force, 0.5 * (cov + cov.T)


def matched_weights(times: ArrayLike, second: ArrayLike, centre: float) -> NDArray[np.float64]:
    """Weights w (sum 1, >= 0) with ``sum_i second_i x(t_i) = sum_j w_j x''(t_j)`` for smooth x.

    A linear second-derivative filter ``second`` (it annihilates constants and lines about
    ``centre`` and maps a parabola to its curvature) estimates the integral of the true
    second derivative against its Peano kernel ``K(s) = sum_i second_i (t_i - s)_+`` (for
    ``s >= centre``; mirrored below), a non-negative bell of unit integral for a local
    quadratic fit. The kernel is piecewise linear with kinks at the samples and zero at the
    window's ends, so the trapezoid rule on the samples integrates it exactly: the weights are
    the kernel at the samples times the rule's spacing (they sum to 1 up to rounding, and are
    renormalised). A filter whose kernel goes negative (a cubic fit's rows near a record's
    end, or on strongly jittered stamps) gives no convex combination: refused.

    Parameters
    ----------
    times : (W,) the window's strictly increasing sample times, s.
    second : (W,) the filter's second-derivative row, per s^2.
    centre : the instant's time, s.

    Returns
    -------
    (W,) weights.
    """
    t = np.asarray(times, dtype=np.float64)
    c = np.asarray(second, dtype=np.float64)
    d = t[None, :] - t[:, None]  # d[j, i] = t_i - t_j
    after = np.where(t[:, None] >= centre, np.clip(d, 0.0, None), np.clip(-d, 0.0, None))
    k = (after * c[None, :]).sum(axis=1)
    if k.min() < -1e-9 * max(float(k.max()), 0.0) or not k.max() > 0:
        raise ValueError("matched_weights: the filter's kernel is not non-negative (min "
                         f"{k.min():.3g}, max {k.max():.3g}): no matched average")
    k = np.clip(k, 0.0, None)  # rounding-level negatives
    gaps = np.diff(t)
    span = np.concatenate([[0.0], gaps]) + np.concatenate([gaps, [0.0]])
    w = k * 0.5 * span
    return w / w.sum()


def _matched_force(
    kin: Kinematics, i: int, f: NDArray[np.float64], fc: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The force averaged like the acceleration at instant i, and its covariance."""
    lo, hi = kin.window[i]
    times = kin.times[lo:hi]
    # the same local fit as the kinematics' (window [lo, hi), evaluated at instant i)
    weights = matched_weights(times, window_filter(times, i - lo, kin.degree)[2],
                              float(kin.times[i]))
    force = weights @ f[lo:hi]
    cov = np.einsum("w,wij->ij", weights ** 2, fc[lo:hi])
    return force, 0.5 * (cov + cov.T)
