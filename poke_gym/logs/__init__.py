"""Recorded pushes -> the filter's observation stream.

Every recording is a :class:`RecordedPush` (the recorded-push format, ``recording``): read from
NPZ, CSV or HDF5 files (``read_recording``), from ROS 2 bags (``poke_gym.logs.bag.read_bag``)
or from the MIT pushing dataset's HDF5 files (``read_push``, converted by
``RawPush.to_recording``). Its streams are checked and put on one time base (``align_push``),
force and pose are smoothed with one zero-phase filter (``push_kinematics``) and a few
informative instants are lifted to ``poke_gym.belief.observation.Observation`` records
(``lift_push``, or all at once for an MIT file ``observations_from_file``).
"""

from poke_gym.logs.align import AlignedPush, align_push, common_span
from poke_gym.logs.kinematics import PushKinematics, push_kinematics
from poke_gym.logs.lift import (
    PLATE_THICKNESS,
    TIP_RADIUS,
    LiftConfig,
    PlateSpec,
    eligible_instants,
    lift_push,
    motion_labels,
    observations_from_file,
)
from poke_gym.logs.mit_push import PushMeta, RawPush, load_outline, parse_push_name, read_push
from poke_gym.logs.quality import QualityLimits, checked_stream
from poke_gym.logs.recording import PlanarStreams, RecordedPush, planar_streams
from poke_gym.logs.recording_io import read_recording, write_recording
from poke_gym.logs.smoothing import Smoother

__all__ = [
    "PLATE_THICKNESS",
    "TIP_RADIUS",
    "AlignedPush",
    "LiftConfig",
    "PlateSpec",
    "PushKinematics",
    "PlanarStreams",
    "PushMeta",
    "QualityLimits",
    "RawPush",
    "RecordedPush",
    "Smoother",
    "align_push",
    "checked_stream",
    "common_span",
    "eligible_instants",
    "lift_push",
    "load_outline",
    "motion_labels",
    "observations_from_file",
    "parse_push_name",
    "planar_streams",
    "push_kinematics",
    "read_push",
    "read_recording",
    "write_recording",
]
