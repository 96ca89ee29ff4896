"""The parameterised behaviours (docs/architecture.md, "Extending") and their execution.

A behaviour is a ray chosen from the overhead silhouette: a world direction, an offset of the
ray from the silhouette centroid (a fraction of the silhouette's half-width across the
direction) and a contact height (a fraction of the object's seen height). Kinds:

- ``slide``: push low (the object should slide), ``topple``: push high (it may tip over);
  slides at 0.25 and topples at 0.85 of the seen height, clipped so the tip sphere keeps
  ``TABLE_CLEARANCE`` above the table and the contact stays ``TOP_MARGIN`` below the top.
  (Pushing at 0.05 / 0.95 with offsets +-0.7 raised the geometry study's inner hull from 0.47
  to 0.63 of the true volume, but its low slides made the env's belief exclude the true mass
  and mu (one slide instant by 2 delta-l = 169), cause not yet found; so the values that the
  env's coverage was measured with stay the default.)
- ``probe``: approach from the side until contact, hold lightly, retreat (no push),
- ``probe_top``: descend from above onto the object until contact, retreat.

Each execution moves above the start point, descends, approaches along the ray until the tip
force exceeds ``detect_force`` (contact detected), pushes on with the target leashed so the
actuator force stays within ``f_max`` (:func:`push_steps`), retreats and lets the object
settle. A probe that never touches simply retreats.

A slide pushes at ``push_speed`` for ``slide_steady_time``, then speeds up at
``slide_accel`` until ``slide_top_speed`` and stops: the steady part measures the friction
force (``mu m g``), the accelerating part adds ``m a`` to it, which separates the mass from
mu. Measured (``benchmarks.env_coverage``, 30 random episodes of 20 random experiments, 128
particles, seeds 0-29): median final width ratio of mass / mu 0.54 / 0.75 with constant-speed
slides (only ``m mu`` identified), 0.24 / 0.51 at 1 m/s^2 to 0.4 m/s after 0.3 s, 0.26 / 0.37
at 2 m/s^2 to 0.6 m/s after 0.3 s, 0.22 / 0.28 with the default 0.6 s steady part (seeds
30-59: 0.085 / 0.275); the truth inside the final intervals in at least 29 of 30 episodes for
every parameter; docs/env.md. A steady part long enough for the start of the slide to leave
the fit window gives an instant with ``a = 0`` beside the accelerating one; with 0.3 s a
64-particle belief on a box let the mass interval slide past the truth along the ``m mu``
ridge, with 0.6 s the same episode pins both. ``slide_accel = 0``
gives the constant-speed slide of ``push_distance``. Topples push ``topple_distance`` at
``push_speed``.

Two libraries (:data:`LIBRARIES`): ``"v0"`` (the default, 47 behaviours, the one the env's
measured figures use) and ``"v0.2"`` (48), which trades the off-centre topples and four top
probes for the kinds of :mod:`poke_gym.sim.excitation` (held topples, releases, spins,
turning pushes) and makes the centred slides aimed slides; docs/sim.md lists both.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from poke_gym.sim import excitation as ex
from poke_gym.sim.camera import DepthImage
from poke_gym.sim.recorder import Recorder

KINDS: tuple[str, ...] = ("slide", "topple", "probe", "probe_top")
"""The kinds of the ``"v0"`` library."""
KINDS_V02: tuple[str, ...] = ("slide", "slide_aimed", "topple", "topple_hold", "release",
                              "spin", "turn", "probe", "probe_top")
"""The kinds of the ``"v0.2"`` library."""
LIBRARIES: tuple[str, ...] = ("v0", "v0.2")
"""Names of the behaviour libraries."""
DEFAULT_LIBRARY = "v0"
"""The library a world uses unless told otherwise."""
PUSH_KINDS: frozenset[str] = frozenset({"slide", "slide_aimed", "topple", "topple_hold",
                                        "release", "spin", "turn"})
"""Kinds that push after contact (the others hold lightly and retreat)."""

SLIDE_HEIGHT = 0.25
"""Contact height of slides, fraction of the object's height (clipped to the tip's floor)."""
TOPPLE_HEIGHT = 0.85
"""Contact height of topples, fraction of the object's height (clipped below the top)."""
TOP_PROBE_OFFSET = 0.5
"""Offsets of the off-centre top probes, fraction of the half-length along their direction."""
TABLE_CLEARANCE = 0.003
"""Gap kept between the tip sphere's lowest point and the table, m."""
TOP_MARGIN = 0.004
"""Lowest a side contact sits below the object's seen top, m."""


@dataclass(frozen=True)
class Behaviour:
    """One experiment's parameters.

    Attributes
    ----------
    index : position in the library.
    kind : one of :data:`KINDS`.
    direction : push direction in the table plane, world angle from +x, rad.
    offset : lateral offset of the ray from the silhouette centroid, fraction of the
        silhouette half-width across ``direction`` (for ``probe_top``: along ``direction``).
    height : contact height as a fraction of the object's height (unused by ``probe_top``).
    """

    index: int
    kind: str
    direction: float
    offset: float
    height: float

    @property
    def name(self) -> str:
        """A readable label, e.g. ``slide_d090_o-0.4``."""
        deg = int(round(np.rad2deg(self.direction))) % 360
        return f"{self.kind}_d{deg:03d}_o{self.offset:+.1f}"


def behaviour_library(n_directions: int = 6, offsets: tuple[float, ...] = (-0.4, 0.0, 0.4),
                      library: str = DEFAULT_LIBRARY) -> list[Behaviour]:
    """A behaviour library.

    Parameters
    ----------
    n_directions : push directions, evenly spaced in angle (``"v0"`` only).
    offsets : lateral offsets, fractions of the half-width (``"v0"`` only).
    library : one of :data:`LIBRARIES`.

    Returns
    -------
    list of Behaviour
        ``"v0"``: ``2 * n_directions * len(offsets)`` slides and topples, ``n_directions`` side
        probes and ``1 + 2 * 2`` top probes (47 with the defaults). ``"v0.2"``: see
        :func:`library_v02` (48). Both fewer than 50.

    Raises
    ------
    ValueError
        For an unknown library name.
    """
    if library not in LIBRARIES:
        raise ValueError(f"behaviour_library: library {library!r} is not one of {LIBRARIES}")
    if library == "v0.2":
        return library_v02()
    out: list[Behaviour] = []
    angles = 2 * np.pi * np.arange(n_directions) / n_directions
    for kind, h in (("slide", SLIDE_HEIGHT), ("topple", TOPPLE_HEIGHT)):
        for a in angles:
            for o in offsets:
                out.append(Behaviour(len(out), kind, float(a), float(o), h))
    for a in angles:
        out.append(Behaviour(len(out), "probe", float(a), 0.0, 0.5))
    out.append(Behaviour(len(out), "probe_top", 0.0, 0.0, 1.0))
    for a in (0.0, np.pi / 2):
        for o in (-TOP_PROBE_OFFSET, TOP_PROBE_OFFSET):
            out.append(Behaviour(len(out), "probe_top", float(a), o, 1.0))
    return out


def library_v02() -> list[Behaviour]:
    """The ``"v0.2"`` library (48 behaviours).

    12 off-centre slides (6 directions x offsets +-0.4), 6 aimed slides (6 directions; the
    ray through a target point, the silhouette centroid without one), 6 topples (offset 0),
    6 held topples, 3 releases (every other direction), 4 spins (2 directions x offsets
    +-:data:`~poke_gym.sim.excitation.SPIN_OFFSET`), 4 turning pushes (the diagonals), 6 side
    probes and 1 top probe (centroid).
    """
    angles = [float(a) for a in 2 * np.pi * np.arange(6) / 6]
    rows: list[tuple[str, float, float, float]] = []
    rows += [("slide", a, o, SLIDE_HEIGHT) for a in angles for o in (-0.4, 0.4)]
    rows += [("slide_aimed", a, 0.0, SLIDE_HEIGHT) for a in angles]
    rows += [("topple", a, 0.0, TOPPLE_HEIGHT) for a in angles]
    rows += [("topple_hold", a, 0.0, TOPPLE_HEIGHT) for a in angles]
    rows += [("release", a, 0.0, TOPPLE_HEIGHT) for a in angles[::2]]
    rows += [("spin", a, o, SLIDE_HEIGHT) for a in (0.0, 0.5 * np.pi)
             for o in (-ex.SPIN_OFFSET, ex.SPIN_OFFSET)]
    rows += [("turn", float(a), ex.TURN_OFFSET, ex.TURN_HEIGHT) for a in ex.TURN_DIRECTIONS]
    rows += [("probe", a, 0.0, 0.5) for a in angles]
    rows += [("probe_top", 0.0, 0.0, 1.0)]
    return [Behaviour(i, *r) for i, r in enumerate(rows)]


@dataclass(frozen=True)
class Motion:
    """Speeds, distances and thresholds of the behaviours (SI units)."""

    travel_speed: float = 0.3
    approach_speed: float = 0.05
    push_speed: float = 0.05
    retreat_speed: float = 0.15
    clearance: float = 0.03
    push_distance: float = 0.04
    topple_distance: float = 0.08
    detect_force: float = 0.3
    hold_time: float = 0.2
    settle_time: float = 0.4
    lift: float = 0.06
    slide_accel: float = 2.0
    slide_steady_time: float = 0.6
    slide_top_speed: float = 0.6

    def __post_init__(self) -> None:
        for name in ("travel_speed", "approach_speed", "push_speed", "retreat_speed",
                     "push_distance", "topple_distance", "detect_force"):
            val = getattr(self, name)
            if not (np.isfinite(val) and val > 0):
                raise ValueError(f"Motion.{name}: must be positive and finite, got {val}")
        for name in ("clearance", "hold_time", "settle_time", "lift", "slide_accel",
                     "slide_steady_time"):
            val = getattr(self, name)
            if not (np.isfinite(val) and val >= 0):
                raise ValueError(f"Motion.{name}: must be non-negative and finite, got {val}")
        if not np.isfinite(self.slide_top_speed):
            raise ValueError(f"Motion.slide_top_speed: must be finite, got "
                             f"{self.slide_top_speed}")
        if self.slide_accel > 0 and not self.slide_top_speed > self.push_speed:
            raise ValueError(f"Motion.slide_top_speed: must exceed push_speed "
                             f"({self.push_speed}), got {self.slide_top_speed}")


def push_steps(kind: str, motion: Motion, dt: float) -> NDArray[np.float64]:
    """(n,) the push's commanded advance along the ray per timestep, m.

    Topples (and slides with ``slide_accel = 0``): constant ``push_speed`` over
    ``topple_distance`` (``push_distance``). Slides: ``push_speed`` for ``slide_steady_time``,
    then ``slide_accel`` up to ``slide_top_speed``.

    Parameters
    ----------
    kind : "slide" or "topple".
    motion : speeds and distances.
    dt : timestep, s.
    """
    if kind == "slide" and motion.slide_accel > 0:
        steady = int(np.ceil(motion.slide_steady_time / dt))
        ramp = int(np.ceil((motion.slide_top_speed - motion.push_speed)
                           / (motion.slide_accel * dt)))
        speed = np.concatenate([np.full(steady, motion.push_speed),
                                motion.push_speed + motion.slide_accel * dt
                                * np.arange(1, ramp + 1)])
        return speed * dt
    dist = motion.push_distance if kind == "slide" else motion.topple_distance
    return np.full(int(np.ceil(dist / (motion.push_speed * dt))), motion.push_speed * dt)


@dataclass(frozen=True)
class Ray:
    """Where a behaviour starts and which way it moves.

    Attributes
    ----------
    start : (3,) world start point of the approach, m.
    direction : (3,) unit world direction of the approach.
    reach : how far along ``direction`` the approach may go before it counts as a miss, m.
    safe_z : height at which the tip travels above the object, m.
    depth : the silhouette's extent along ``direction``, m (0 for ``probe_top``).
    """

    start: NDArray[np.float64]
    direction: NDArray[np.float64]
    reach: float
    safe_z: float
    depth: float = 0.0


def plan_ray(b: Behaviour, view: DepthImage, tip_radius: float, motion: Motion,
             target: NDArray[np.float64] | None = None) -> Ray:
    """The behaviour's approach ray from an overhead silhouette.

    Parameters
    ----------
    b : the behaviour.
    view : overhead depth image containing the object.
    tip_radius : m.
    motion : speeds and distances.
    target : (2,) or (3,) world point an ``slide_aimed`` ray passes through (its lateral
        offset is :func:`poke_gym.sim.excitation.aimed_offset`); None: the behaviour's own
        offset. Refused for the other kinds.

    Returns
    -------
    Ray
    """
    pts = view.points
    c = view.centroid
    top = view.top
    safe_z = top + motion.lift
    u = np.array([np.cos(b.direction), np.sin(b.direction)])
    perp = np.array([-u[1], u[0]])
    rel = pts[:, :2] - c
    if b.kind == "probe_top":
        along = rel @ u
        half = 0.5 * float(along.max() - along.min())
        xy = c + b.offset * half * u
        start = np.array([xy[0], xy[1], safe_z])
        return Ray(start, np.array([0.0, 0.0, -1.0]), safe_z, safe_z)
    across = rel @ perp
    half = 0.5 * float(across.max() - across.min())
    back = float(-(rel @ u).min()) + motion.clearance + tip_radius
    offset = b.offset
    if target is not None:
        if b.kind != "slide_aimed":
            raise ValueError(f"plan_ray: a target is for slide_aimed behaviours, not {b.kind}")
        offset = ex.aimed_offset(target, c, b.direction, half)
    xy = c + offset * half * perp - back * u
    floor = tip_radius + TABLE_CLEARANCE
    z = float(np.clip(b.height * top, floor, max(top - TOP_MARGIN, floor)))
    span = float((rel @ u).max() - (rel @ u).min())
    return Ray(np.array([xy[0], xy[1], z]), np.array([u[0], u[1], 0.0]),
               back + span + motion.clearance, safe_z, span)


def _move(rec: Recorder, goal: NDArray[np.float64], speed: float, dt: float,
          settle_tol: float = 0.002, max_extra: float = 1.0) -> None:
    """Move the target in a straight line to ``goal`` at ``speed``, then wait until reached.

    The line's targets ``start + (goal - start) * k / n`` are formed at once (the same
    operations per element as one at a time); the wait tests ``|tip - goal|`` as
    ``np.linalg.norm`` computes it for a vector (the square root of its dot product)."""
    start = rec.data.ctrl.copy()
    dist = float(np.linalg.norm(goal - start))
    n = max(1, int(np.ceil(dist / (speed * dt))))
    ks = np.arange(1, n + 1, dtype=np.float64)[:, None]
    rec.run(rec.clip(start + (goal - start) * ks / n))
    from math import sqrt  # (here: the module's imports are not this loop's to change)

    for _ in range(int(max_extra / dt)):
        gap = rec.tip_view - goal
        if sqrt(gap.dot(gap)) < settle_tol:
            break
        rec.step(goal)


def _approach(rec: Recorder, ray: Ray, speed: float, dt: float, detect: float
              ) -> NDArray[np.float64] | None:
    """Advance along the ray until the force exceeds ``detect``; the contact tip or None.

    The targets ``start + direction * speed * dt * k`` are formed at once (the same operations
    per element)."""
    n = int(np.ceil(ray.reach / (speed * dt)))
    ks = np.arange(1, n + 1, dtype=np.float64)[:, None]
    hit = rec.run_until_force(rec.clip(ray.start + (ray.direction * speed * dt) * ks), detect)
    return rec.tip() if hit else None


def _push(rec: Recorder, ray: Ray, steps: NDArray[np.float64], lead: float) -> None:
    """Push on along the ray by ``steps`` (m per timestep), never commanding more than
    ``lead`` ahead.

    The advances ``direction * step`` are formed at once (the same products as one at a
    time); the loop runs in Python floats with the operations of the vector form (the lead
    ``(target - tip) . direction`` summed in index order, as numpy's dot of 3-vectors does),
    the tip read through the recorder's live view."""
    direction = ray.direction
    advances = direction[None, :] * np.asarray(steps, dtype=np.float64)[:, None]
    d0, d1, d2 = direction.tolist()
    t0, t1, t2 = rec.tip().tolist()
    tip = rec.tip_view
    for a0, a1, a2 in advances.tolist():
        t0, t1, t2 = t0 + a0, t1 + a1, t2 + a2
        p0, p1, p2 = tip.tolist()
        ahead = ((t0 - p0) * d0 + (t1 - p1) * d1) + (t2 - p2) * d2
        if ahead > lead:
            back = ahead - lead
            t0, t1, t2 = t0 - d0 * back, t1 - d1 * back, t2 - d2 * back
        rec.step_to(t0, t1, t2)


def _excite(rec: Recorder, b: Behaviour, ray: Ray, motion: Motion, dt: float, lead: float
            ) -> None:
    """The push of a ``"v0.2"`` kind (:mod:`poke_gym.sim.excitation`)."""
    if b.kind == "slide_aimed":
        _push(rec, ray, push_steps("slide", motion, dt), lead)
    elif b.kind == "spin":
        _push(rec, ray, ex.spin_steps(motion.push_speed, motion.slide_top_speed, dt), lead)
    elif b.kind == "turn":  # the per-axis force limits allow f_max / max(|u_x|, |u_y|)
        _push(rec, ray, push_steps("slide", motion, dt),
              lead / float(np.max(np.abs(ray.direction[:2]))))
    elif b.kind == "topple_hold":
        ex.hold_topple(rec, ray.direction, ray.depth, motion.push_speed,
                       motion.topple_distance, dt, lead)
    else:  # release
        ex.release(rec, ray.direction, ray.depth, motion.push_speed, motion.topple_distance,
                   motion.clearance, dt, lead)


def execute(rec: Recorder, b: Behaviour, ray: Ray, motion: Motion, dt: float, lead: float
            ) -> bool:
    """Run one behaviour on the recorder's simulation.

    Parameters
    ----------
    rec : recorder wrapping the simulation (tip parked above the object).
    b : the behaviour.
    ray : its planned ray (:func:`plan_ray`).
    motion : speeds and distances.
    dt : timestep, s.
    lead : largest command lead of the target over the tip along the push, m
        (about ``f_max / kp``: the force limit).

    Returns
    -------
    bool
        Whether contact was detected.
    """
    above = np.array([ray.start[0], ray.start[1], ray.safe_z])
    _move(rec, above, motion.travel_speed, dt)
    if b.kind != "probe_top":
        _move(rec, ray.start, motion.travel_speed, dt)
    hit = _approach(rec, ray, motion.approach_speed, dt, motion.detect_force)
    if hit is not None:
        if b.kind in ("slide", "topple"):
            _push(rec, ray, push_steps(b.kind, motion, dt), lead)
        elif b.kind in PUSH_KINDS:
            _excite(rec, b, ray, motion, dt, lead)
        else:
            hold = int(motion.hold_time / dt)
            if hold > 0:  # the first step commands the contact point, the rest keep it
                rec.run(rec.clip(hit[None, :]))
                rec.hold(hold - 1)
    back = rec.tip() - ray.direction * motion.clearance
    _move(rec, back, motion.retreat_speed, dt, max_extra=0.3)
    _move(rec, np.array([back[0], back[1], ray.safe_z]), motion.retreat_speed, dt,
          max_extra=0.3)
    rec.hold(int(motion.settle_time / dt))
    return hit is not None
