"""Motion-case labels per instant, refusing the instants the noise leaves unclear.

Each quantity (the horizontal and vertical parts of omega, the velocity) is compared with a
physical threshold. It counts as *zero* when its magnitude plus ``margin`` standard
deviations is below the threshold and as *non-zero* when its magnitude minus ``margin``
standard deviations is above it; in between it is undecided and the instant is refused
(label ``None``). For a k-vector, "margin standard deviations" means the confidence ellipsoid
with the same coverage as a +-margin interval of a scalar (radius sqrt(chi2_k quantile)), and
that ellipsoid is enclosed in a ball using the largest eigenvalue of the covariance, so
refusals err on the cautious side: the ellipsoid lies wholly inside (zero) or wholly outside
(non-zero) the threshold ball.

The one rule is :func:`label_motion`; :func:`motion_labels` applies it to estimated
kinematics. A refusal ``band`` >= 1 widens the undecided zone to [threshold / band,
threshold * band] (the planners label their noise-free predicted instants with it, no
covariance; the env's labels use band 1).

Decision table (``omega_h`` = (omega_x, omega_y), rotation about a horizontal axis):

- omega_h non-zero -> "pivoting" (toppling or tilting: the object is partly lifted);
- omega_h zero, omega_z non-zero, v_z zero -> "rotating" (planar sliding with spin);
- omega zero, v non-zero horizontally, v_z zero -> "translating";
- omega zero, v zero -> "stationary";
- anything else (undecided, or v_z non-zero with omega_h zero: lifted or falling) -> None.

Instants whose fit window is not centred on them (the first and last ``half_window`` samples
of a record) are always refused: their estimates are the noisiest and, under large rotation
noise, the least well calibrated (measured: 12 % instead of 5 % outside the 95 % ellipsoid at
0.05 rad noise, against 4.5 % at interior instants).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.special import erf, gammaincinv

from poke_gym.estimation.kinematics import Kinematics

_ZERO, _NONZERO, _UNSURE = 0, 1, 2


def _decide(
    vec: NDArray[np.float64], cov: NDArray[np.float64] | None, threshold: float, margin: float,
    band: float,
) -> NDArray[np.int64]:
    """Zero / non-zero / unsure per instant for vectors (T, k) with covariances (T, k, k)
    (None: noise-free, no spread)."""
    mag = np.linalg.norm(vec, axis=-1)
    spread: NDArray[np.float64] | float = 0.0
    if cov is not None:
        sd = np.sqrt(np.maximum(np.linalg.eigvalsh(cov)[..., -1], 0.0))
        k = vec.shape[-1]
        # chi2_k quantile at the coverage of +-margin sd: 2 * gammaincinv(k / 2, p)
        p = float(erf(margin / np.sqrt(2.0)))
        radius = margin if k == 1 else float(np.sqrt(2.0 * gammaincinv(k / 2.0, p)))
        spread = np.where(sd > 0, radius * sd, 0.0)  # no inf * 0 for noise-free data
    out = np.full(mag.shape, _UNSURE, dtype=np.int64)
    out[mag + spread < threshold / band] = _ZERO
    out[mag - spread > threshold * band] = _NONZERO
    return out


def _check_settings(speed_threshold: float, spin_threshold: float, margin: float,
                    band: float) -> None:
    """Raise ValueError naming the first bad setting of :func:`label_motion`."""
    for name, val in (("speed_threshold", speed_threshold), ("spin_threshold", spin_threshold)):
        if not np.isfinite(val) or val <= 0:
            raise ValueError(f"label_motion: {name} must be finite and > 0, got {val}")
    if not np.isfinite(margin) or margin < 0:
        raise ValueError(f"label_motion: margin must be finite and >= 0, got {margin}")
    if not np.isfinite(band) or band < 1:
        raise ValueError(f"label_motion: band must be finite and >= 1, got {band}")


def label_motion(
    velocity: NDArray[np.float64],
    omega: NDArray[np.float64],
    speed_threshold: float,
    spin_threshold: float,
    *,
    cov: NDArray[np.float64] | None = None,
    margin: float = 3.0,
    band: float = 1.0,
    interior: NDArray[np.bool_] | None = None,
) -> list[str | None]:
    """The decision table (module docstring) on velocities and angular velocities.

    A quantity counts as zero when its magnitude plus ``margin`` standard deviations (from
    ``cov``) is below ``threshold / band``, as non-zero when its magnitude minus them is above
    ``threshold * band``, and is undecided in between. :func:`motion_labels` is this rule on
    estimated kinematics (``band = 1``); the planners' noise-free predicted instants use it
    with ``cov=None`` and a refusal band around the thresholds.

    Parameters
    ----------
    velocity : (T, 3) marker velocity, world, m/s.
    omega : (T, 3) angular velocity, world, rad/s.
    speed_threshold : m/s, separating "at rest" from "sliding".
    spin_threshold : rad/s, separating "not turning" from "turning" (horizontal part of
        omega: pivoting; omega_z: rotating).
    cov : (T, 12, 12) covariance of (velocity, omega, ...) per instant (only the (0:6, 0:6)
        block is read), or None for noise-free values.
    margin : ambiguity margin in standard deviations (unused without ``cov``).
    band : refusal band around the thresholds, >= 1 (1: none).
    interior : (T,) bool, False where an instant's fit window is not centred on it (always
        refused); None: every instant counts.

    Returns
    -------
    list of T labels, each "stationary", "translating", "rotating", "pivoting" or None.

    Raises
    ------
    ValueError
        If a threshold is not positive, the margin negative, the band below 1 (or any of them
        not finite), or the shapes of velocity, omega, cov and interior disagree.
    """
    _check_settings(speed_threshold, spin_threshold, margin, band)
    v, w = np.asarray(velocity, dtype=np.float64), np.asarray(omega, dtype=np.float64)
    n = len(v)
    if v.shape != (n, 3) or w.shape != (n, 3):
        raise ValueError(f"label_motion: velocity and omega must be (T, 3), got {v.shape} and "
                         f"{w.shape}")
    c = None if cov is None else np.asarray(cov, dtype=np.float64)
    if c is not None and (c.ndim != 3 or c.shape[0] != n or c.shape[1] < 6):
        raise ValueError(f"label_motion: cov must be (T, >= 6, >= 6), got {c.shape}")
    inside = np.ones(n, dtype=bool) if interior is None else np.asarray(interior, dtype=bool)
    if inside.shape != (n,):
        raise ValueError(f"label_motion: interior must be (T,) = ({n},), got {inside.shape}")

    def block(a: int, b: int) -> NDArray[np.float64] | None:
        return None if c is None else c[:, a:b, a:b]

    w_h = _decide(w[:, :2], block(3, 5), spin_threshold, margin, band)
    w_z = _decide(w[:, 2:], block(5, 6), spin_threshold, margin, band)
    s = _decide(v, block(0, 3), speed_threshold, margin, band)
    s_z = _decide(v[:, 2:], block(2, 3), speed_threshold, margin, band)
    labels: list[str | None] = []
    for i in range(n):
        label: str | None = None
        if not inside[i]:
            pass
        elif w_h[i] == _NONZERO:
            label = "pivoting"
        elif w_h[i] == _ZERO and s_z[i] == _ZERO:
            if w_z[i] == _NONZERO:
                label = "rotating"
            elif w_z[i] == _ZERO and s[i] == _NONZERO:
                label = "translating"
            elif w_z[i] == _ZERO and s[i] == _ZERO:
                label = "stationary"
        labels.append(label)
    return labels


def motion_labels(
    kin: Kinematics,
    speed_threshold: float = 5e-3,
    spin_threshold: float = 5e-2,
    margin: float = 3.0,
) -> list[str | None]:
    """Label every instant with a motion case of ``poke_gym.belief.observation.MOTION_CASES``.

    Parameters
    ----------
    kin : estimated kinematics (velocity, omega and their covariance are used).
    speed_threshold : speed of the marker, m/s, separating "at rest" from "sliding".
    spin_threshold : angular speed, rad/s, separating "not turning" from "turning"; used for
        the horizontal part of omega (pivoting) and for omega_z (rotating).
    margin : ambiguity margin in standard deviations; larger refuses more instants.

    Returns
    -------
    list of T labels, each one of "stationary", "translating", "rotating", "pivoting", or None
    where the instant is ambiguous or its fit window is not centred on it.

    Raises
    ------
    ValueError
        If a threshold is not positive or the margin is negative or not finite.
    """
    return label_motion(kin.velocity, kin.omega, speed_threshold, spin_threshold,
                        cov=kin.cov, margin=margin, interior=kin.interior)
