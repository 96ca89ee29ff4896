"""Estimation: from raw sensor streams to the observations the filter consumes.

Pure numpy: twist and acceleration of the marker frame from noisy poses by local polynomial
fitting with propagated covariance (``estimate_kinematics``), motion-case labels that refuse
ambiguous instants (``motion_labels``), the choice of a few informative instants
(``select_instants``) and the ``Observation`` records built from them (``build_observations``);
``experiment_observations`` chains them.
"""

from poke_gym.estimation.kinematics import (
    Kinematics,
    TooFastError,
    estimate_kinematics,
    fit_filters,
)
from poke_gym.estimation.labels import label_motion, motion_labels
from poke_gym.estimation.observations import build_observations, instant_scores, select_instants
from poke_gym.estimation.pipeline import (
    EstimationSettings,
    ExperimentEstimate,
    experiment_observations,
)

__all__ = [
    "TooFastError",
    "EstimationSettings",
    "ExperimentEstimate",
    "Kinematics",
    "build_observations",
    "estimate_kinematics",
    "experiment_observations",
    "fit_filters",
    "instant_scores",
    "label_motion",
    "motion_labels",
    "select_instants",
]
