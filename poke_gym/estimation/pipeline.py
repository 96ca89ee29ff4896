"""One call from an experiment's sensor streams to the filter's observations.

``experiment_observations`` chains ``estimate_kinematics``, ``motion_labels``,
``select_instants`` and ``build_observations`` with the same settings for simulated episodes
and recorded logs.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poke_gym.belief.observation import Observation
from poke_gym.estimation.kinematics import Kinematics, estimate_kinematics
from poke_gym.estimation.labels import motion_labels
from poke_gym.estimation.observations import Footprint, build_observations, select_instants


@dataclass(frozen=True)
class EstimationSettings:
    """Settings of the estimation chain.

    Attributes
    ----------
    half_window : samples on each side of an instant in the polynomial fit.
    degree : polynomial degree (2 or 3).
    rotation_noise_frame : "world" or "body", the frame of the rotation noise's axes.
    speed_threshold : m/s, at rest vs sliding.
    spin_threshold : rad/s, not turning vs turning.
    margin : ambiguity margin, standard deviations.
    max_instants : observations per experiment (K).
    per_case : cap per motion case (None: no cap).
    min_separation : s, between chosen instants.
    smooth_force : fit the force over the window as well.
    matched_force : average the force with the acceleration fit's own weights (see
        :func:`poke_gym.estimation.observations.matched_weights`); takes precedence over
        ``smooth_force``.
    """

    half_window: int = 5
    degree: int = 2
    rotation_noise_frame: str = "world"
    speed_threshold: float = 5e-3
    spin_threshold: float = 5e-2
    margin: float = 3.0
    max_instants: int = 8
    per_case: int | None = None
    min_separation: float = 0.0
    smooth_force: bool = False
    matched_force: bool = False


@dataclass(frozen=True)
class ExperimentEstimate:
    """What the chain found: kinematics, labels, the chosen instants and their observations."""

    kinematics: Kinematics
    labels: list[str | None]
    indices: NDArray[np.int64]
    observations: list[Observation]


def experiment_observations(
    times: ArrayLike,
    positions: ArrayLike,
    rotations: ArrayLike,
    position_std: ArrayLike,
    rotation_std: ArrayLike,
    contact_points: ArrayLike,
    forces: ArrayLike,
    force_cov: ArrayLike,
    footprint: Footprint,
    in_contact: ArrayLike | None = None,
    contact_cov: ArrayLike | None = None,
    settings: EstimationSettings | None = None,
    label_filter: Callable[[list[str | None]], list[str | None]] | None = None,
) -> ExperimentEstimate:
    """Observations of one experiment from its synchronised sensor streams.

    Parameters
    ----------
    times : (T,) strictly increasing time stamps, s.
    positions : (T, 3) measured marker positions, world, m.
    rotations : (T, 4) quaternions (w, x, y, z) or (T, 3, 3) matrices, world-from-body.
    position_std : scalar or (3,) tracker position noise, m.
    rotation_std : scalar or (3,) tracker rotation noise, rad.
    contact_points : (T, 3) tip contact position, world, m.
    forces : (T, 3) measured tip force on the object, world, N.
    force_cov : (3, 3) or (T, 3, 3) force noise covariance, N^2.
    footprint : (m, 2) table-contact polygon (a superset), world x, y, m, or a callable
        from instant index to such an array.
    in_contact : (T,) bool, tip touching (default all).
    contact_cov : (3, 3) or (T, 3, 3) contact-point covariance, m^2.
    settings : the chain's settings (defaults if None).
    label_filter : applied to the motion labels before the instants are selected (a caller's
        own refusals, e.g. the env's tilt and start/stop drops); it returns T labels, None
        for a refused instant. The estimate holds the filtered labels.

    Returns
    -------
    ExperimentEstimate
    """
    s = settings or EstimationSettings()
    kin = estimate_kinematics(times, positions, rotations, position_std, rotation_std,
                              half_window=s.half_window, degree=s.degree,
                              rotation_noise_frame=s.rotation_noise_frame)
    labels = motion_labels(kin, s.speed_threshold, s.spin_threshold, s.margin)
    if label_filter is not None:
        labels = list(label_filter(labels))
        if len(labels) != len(kin.times):
            raise ValueError(f"experiment_observations: label_filter returned {len(labels)} "
                             f"labels for {len(kin.times)} instants")
    idx = select_instants(kin, labels, forces, force_cov, in_contact, s.max_instants,
                          s.per_case, s.min_separation)
    obs = build_observations(kin, idx, labels, contact_points, forces, force_cov, footprint,
                             contact_cov, s.smooth_force, s.matched_force)
    return ExperimentEstimate(kinematics=kin, labels=labels, indices=idx, observations=obs)
