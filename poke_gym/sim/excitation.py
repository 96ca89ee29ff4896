"""Behaviours that excite the COM height, the inertia and the friction of heavy objects.

The pushes of :mod:`poke_gym.sim.behaviours` slide and topple; these kinds add what the
moment balance and the free motion about an edge need (docs/identifiability.md):

- ``topple_hold``: push high and stop at each tilt of :data:`HOLD_TILTS` for
  :data:`HOLD_TIME` (the tip command frozen: the position actuator's stiffness, some
  80 N/rad at a 0.1 m lever, holds the leaning object against its gravity moment); quasi-static
  holds at two or three tilts give ``F h = m g (d0 cos theta - z sin theta)`` at each.
- ``release``: push high until the object is near its tipping angle (the push force along the
  ray has fallen to :data:`RELEASE_FORCE_FRACTION` of its peak since contact, or the tilt
  reaches :data:`RELEASE_TILT`), then snap the tip back clear of the returning face and wait
  :data:`RELEASE_WAIT` while the object rocks back with the tip off (applied force zero).
- ``spin``: an off-centre push (offset :data:`SPIN_OFFSET`) that speeds up at
  :data:`SPIN_ACCEL`: a yaw spin with a large angular acceleration (``izz``).
- ``turn``: a low push (height :data:`TURN_HEIGHT`) near the end of the silhouette
  (offset :data:`TURN_OFFSET`) along a world diagonal (:data:`TURN_DIRECTIONS`): turning an
  object about a far point needs less force than translating it, and the tip's per-axis force
  limit allows ``sqrt(2) f_max`` along a diagonal.
- ``slide_aimed``: a slide whose ray passes through a given world point (the belief's COM
  estimate; :func:`aimed_offset`), so that the object translates instead of spinning.

The tilt these behaviours watch is the object's true tilt from the simulation (a robot would
read the tracker's, whose noise of 2 mrad is far below the tolerances used here).
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
from numpy.typing import NDArray

from poke_gym.sim.recorder import Recorder
from poke_gym.sim.shapes import quat_to_mat

HOLD_TILTS: tuple[float, ...] = (0.08, 0.16, 0.24)
"""Tilts at which ``topple_hold`` stops, rad (those the object reaches before tipping)."""
HOLD_TIME = 0.4
"""How long ``topple_hold`` holds each tilt, s."""
HOLD_FORCE_FRACTION = 0.25
"""``topple_hold`` stops advancing (and holds where it is) when the push force along the ray
falls below this fraction of its peak: the object is close to tipping over."""
RELEASE_FORCE_FRACTION = 0.3
"""``release`` lets go when the push force along the ray falls to this fraction of its peak."""
RELEASE_TILT = 0.6
"""``release`` lets go at this tilt at the latest, rad."""
RELEASE_WAIT = 0.8
"""How long ``release`` waits with the tip off while the object rocks back, s."""
SPIN_OFFSET = 0.8
"""Lateral offset of ``spin`` pushes, fraction of the silhouette half-width."""
SPIN_ACCEL = 4.0
"""Acceleration of the ``spin`` push after its steady part, m/s^2."""
SPIN_STEADY_TIME = 0.3
"""Constant-speed part of the ``spin`` push, s."""
TURN_OFFSET = 0.9
"""Lateral offset of ``turn`` pushes, fraction of the silhouette half-width."""
TURN_HEIGHT = 0.1
"""Contact height of ``turn`` pushes, fraction of the object's height (clipped to the floor)."""
TURN_DIRECTIONS: tuple[float, ...] = tuple(np.pi / 4 + 0.5 * np.pi * k for k in range(4))
"""World push directions of ``turn``: the diagonals, where the per-axis force limits add."""
AIM_MARGIN = 0.8
"""An aimed slide's ray stays within this fraction of the silhouette half-width."""


def tilt_from(rec: Recorder, start_quat: NDArray[np.float64]) -> float:
    """Angle between the object's current and starting body z axes, rad (true pose)."""
    a = rec.ix.obj_qpos
    z_now = quat_to_mat(rec.data.qpos[a + 3:a + 7])[:, 2]
    z_start = quat_to_mat(start_quat)[:, 2]
    return float(np.arccos(np.clip(z_now @ z_start, -1.0, 1.0)))


def object_quat(rec: Recorder) -> NDArray[np.float64]:
    """(4,) the object's current orientation (w, x, y, z), a copy."""
    a = rec.ix.obj_qpos
    return rec.data.qpos[a + 3:a + 7].copy()


def arc_direction(direction: NDArray[np.float64], depth: float, height: float,
                  tilt: float) -> NDArray[np.float64]:
    """(3,) unit world direction in which the contact point moves as the object tips.

    A face point at ``height`` above the far bottom edge and ``depth`` behind it (along the
    push) turns about that edge: at tilt ``theta`` it moves along
    ``(depth sin theta + height cos theta) u + (depth cos theta - height sin theta) z``.
    A tip moving so does not drag friction along the face (which would load it with a
    vertical force that multiplies every error of the contact point in the moment balance).

    Parameters
    ----------
    direction : (3,) unit horizontal push direction ``u``.
    depth : the object's extent along the push, m (from the silhouette).
    height : contact height above the table, m.
    tilt : current tilt, rad.
    """
    along = depth * np.sin(tilt) + height * np.cos(tilt)
    up = depth * np.cos(tilt) - height * np.sin(tilt)
    d = along * direction + np.array([0.0, 0.0, up])
    return d / np.linalg.norm(d)


def _advance(rec: Recorder, direction: NDArray[np.float64], target: NDArray[np.float64],
             step: float, lead: float) -> tuple[NDArray[np.float64], float]:
    """One leashed step of the push (as ``behaviours._push``) along ``direction`` (3,); the
    new target and the push force along it, N."""
    target = target + direction * step
    ahead = float((target - rec.tip_view) @ direction)
    if ahead > lead:
        target = target - direction * (ahead - lead)
    force, _ = rec.step(target)
    return target, float(force @ direction)


def _arc_push(rec: Recorder, direction: NDArray[np.float64], depth: float, step: float,
              distance: float, lead: float
              ) -> Iterator[tuple[NDArray[np.float64], float, float]]:
    """Leashed steps along the contact point's arc (:func:`arc_direction`) for ``distance``;
    after each, yield the target (3,), the push force along the step (N) and the tilt (rad).
    A consumer may step the recorder between yields (a hold at the yielded target)."""
    start = object_quat(rec)
    target = rec.tip()
    height = float(target[2])
    travelled, tilt = 0.0, 0.0
    while travelled < distance:
        target, push = _advance(rec, arc_direction(direction, depth, height, tilt), target,
                                step, lead)
        travelled += step
        tilt = tilt_from(rec, start)
        yield target, push, tilt


def hold_topple(rec: Recorder, direction: NDArray[np.float64], depth: float, speed: float,
                distance: float, dt: float, lead: float,
                tilts: tuple[float, ...] = HOLD_TILTS, hold_time: float = HOLD_TIME
                ) -> list[float]:
    """Push along the contact point's arc (:func:`arc_direction`) and hold at each reachable
    tilt of ``tilts``.

    The push stops (after one last hold, if the tilt has grown since the previous one) when
    the force along the push falls below :data:`HOLD_FORCE_FRACTION` of its peak.

    Parameters
    ----------
    rec : recorder (the tip is in contact with the object).
    direction : (3,) unit horizontal world push direction.
    depth : the object's extent along the push, m.
    speed : push speed, m/s.
    distance : largest push distance, m.
    dt : timestep, s.
    lead : largest command lead over the tip, m.
    tilts : increasing target tilts, rad.
    hold_time : s per hold.

    Returns
    -------
    The tilts (rad) at which the push held, in order (the true tilt when each hold began).
    """
    held: list[float] = []
    peak, k = 0.0, 0
    for target, push, tilt in _arc_push(rec, direction, depth, speed * dt, distance, lead):
        peak = max(peak, push)
        near_tip = peak > 0.0 and push < HOLD_FORCE_FRACTION * peak and tilt > 0.5 * tilts[0]
        if near_tip and held and tilt < held[-1] + 0.25 * tilts[0]:
            break
        if tilt >= tilts[k] or near_tip:
            held.append(tilt)
            for _ in range(int(round(hold_time / dt))):
                rec.step(target)
            k = len(tilts) if near_tip else k + 1
        if k == len(tilts):
            break
    return held


def release(rec: Recorder, direction: NDArray[np.float64], depth: float, speed: float,
            distance: float, back: float, dt: float, lead: float) -> float:
    """Tilt the object toward its tipping angle (along the contact point's arc), snap the tip
    back and let it rock.

    Parameters
    ----------
    rec, direction, depth, speed, distance, dt, lead : as :func:`hold_topple`.
    back : how far the tip command jumps back along ``-direction`` beyond the face's return
        (``height * tilt``), m.

    Returns
    -------
    The tilt at the release, rad.
    """
    height = float(rec.tip()[2])
    peak, tilt = 0.0, 0.0
    for _, push, tilt in _arc_push(rec, direction, depth, speed * dt, distance, lead):
        peak = max(peak, push)
        if tilt >= RELEASE_TILT or (tilt > 0.02 and push < RELEASE_FORCE_FRACTION * peak):
            break
    # the pushed face comes back by about height * tilt as the object falls: clear it
    away = rec.tip() - direction * (back + height * tilt)
    for _ in range(int(round(RELEASE_WAIT / dt))):
        rec.step(away)
    return tilt


def spin_steps(push_speed: float, top_speed: float, dt: float) -> NDArray[np.float64]:
    """(n,) the spin push's commanded advance per timestep, m: ``push_speed`` for
    :data:`SPIN_STEADY_TIME`, then :data:`SPIN_ACCEL` up to ``top_speed``."""
    steady = int(np.ceil(SPIN_STEADY_TIME / dt))
    ramp = int(np.ceil((top_speed - push_speed) / (SPIN_ACCEL * dt)))
    speed = np.concatenate([np.full(steady, push_speed),
                            push_speed + SPIN_ACCEL * dt * np.arange(1, ramp + 1)])
    return speed * dt


def aimed_offset(target: NDArray[np.float64], centroid: NDArray[np.float64],
                 direction: float, half_width: float) -> float:
    """Lateral offset (fraction of ``half_width``) of the ray through ``target``.

    Parameters
    ----------
    target : (2,) or (3,) world point the push should pass through (x, y used), m.
    centroid : (2,) silhouette centroid, world, m.
    direction : push direction, world angle from +x, rad.
    half_width : silhouette half-width across the direction, m (> 0).

    Returns
    -------
    The offset, clipped to ``+-AIM_MARGIN`` so that the ray still meets the object.

    Raises
    ------
    ValueError
        For a target that is not finite or has the wrong shape.
    """
    t = np.asarray(target, dtype=np.float64).reshape(-1)
    if t.shape not in ((2,), (3,)) or not np.all(np.isfinite(t)):
        raise ValueError(f"slide_aimed: target must be a finite (2,) or (3,) world point, got "
                         f"{target!r}")
    perp = np.array([-np.sin(direction), np.cos(direction)])
    s = float((t[:2] - centroid) @ perp) / max(half_width, 1e-9)
    return float(np.clip(s, -AIM_MARGIN, AIM_MARGIN))
