"""A simulated push as a recording (:mod:`poke_gym.logs.recording`): what a robot would log.

Only the noisy streams of a :class:`~poke_gym.sim.BehaviourResult` are written (tip centre,
tip force on the object, tracker pose of the marker frame), cut to the push: from ``lead`` s
before the measured force first exceeds ``min_force`` to ``tail`` s after it last does (a
recording of one push, as the MIT files are; the travel and retreat moves are left out). The
object's known shape goes with it: its surface samples in the marker frame as the mesh (the
outline is their convex hull in x, y), the table at z = 0, the scene's tip radius.
"""

from __future__ import annotations

import numpy as np

from poke_gym.logs.recording import RecordedPush
from poke_gym.sim.parts import ObjectSpec
from poke_gym.sim.result import BehaviourResult
from poke_gym.sim.scene import object_points


def recording_from_result(result: BehaviourResult, obj: ObjectSpec, source: str = "sim",
                          min_force: float = 0.5, lead: float = 0.3,
                          tail: float = 0.05) -> RecordedPush:
    """The push of one behaviour in the recorded-push format.

    Parameters
    ----------
    result : the behaviour's streams (the noisy ones are read).
    obj : the object (its parts in the marker frame give the mesh).
    source : the recording's name.
    min_force : force that marks the push, N.
    lead, tail : time kept before the first and after the last such force sample, s.

    Returns
    -------
    The recording: tip (N, 4), force (N, 4), pose (N, 8) with ``object_frame = "marker"``,
    ``world_frame = "world"``, ``table_z = 0``.

    Raises
    ------
    ValueError
        If the force never exceeds ``min_force`` (the tip did not push).
    """
    f = np.linalg.norm(result.tip_force, axis=1)
    on = np.flatnonzero(f > min_force)
    if on.size == 0:
        raise ValueError(f"{source}: the tip force never exceeds {min_force} N: no push")
    t = result.times
    keep = (t >= t[on[0]] - lead) & (t <= t[on[-1]] + tail)
    tt = t[keep][:, None]
    return RecordedPush(
        source=source,
        tip=np.hstack([tt, result.tip_pos[keep]]),
        force=np.hstack([tt, result.tip_force[keep]]),
        pose=np.hstack([tt, result.marker_pos[keep], result.marker_quat[keep]]),
        mesh=object_points(obj),
        world_frame="world",
        object_frame="marker",
        table_z=0.0,
        tip_radius=float(result.tip_radius),
    )
