"""The support wrench hull: every wrench the table can exert on a resting or sliding object.

The table's pressure distribution under the object is indeterminate, so with unit normal force
its wrench on the object lies in the convex hull of the wrenches of pressure concentrated at
single footprint points (docs/wrench_hull.md). A footprint point ``x`` (table plane z = 0) whose
friction force per unit pressure is ``t`` (horizontal, ``|t| <= mu``) contributes::

    w(x, t) = [ z_hat + t ;  (x - c) x (z_hat + t) ]      (force; torque about the COM c)

and for normal force ``N`` the set of table wrenches is ``N * conv(rows)``.

How the hull is built (derivations, error bounds and figures in ``docs/wrench_hull.md``)
----------------------------------------------------------------------------------------
For every COM and every ``mu``, ``w`` is an affine function of the *feature*
``phi = (d_1, d_2, x_1, x_2, q)`` of a table point ``x`` and a friction direction ``d``
(``t = mu d``, ``q = x_1 d_2 - x_2 d_1``). The library therefore builds once per footprint and
motion a set of feature generators whose convex hull contains the feature of every admissible
(point, friction) pair, and maps them to wrenches per particle (``(n, m, 6)``, the same ``m``
for all). Every cover is an exact containment, so the hull is *sound* (never smaller than the
true set):

* products: ``phi`` is bilinear in ``(x, d)``, so ``conv(P x D)`` contains ``phi(x, d)`` for all
  ``x`` in ``conv(P)`` and ``d`` in ``conv(D)``;
* friction disk (points at rest): the circumscribed ``resolution``-gon of the unit disk;
* friction arc (directions between two angles): the arc's end points and the corners of its
  circumscribed tangent fan, pieces at most ``2 pi / resolution`` wide;
* sliding and rotating: along each ray from the instantaneous centre the friction direction is
  constant and ``phi`` affine in the radius, so the footprint boundary (plus the points at rest)
  spans the hull. Each edge is cut where the material velocity turns by ``2 pi / resolution``;
  on each piece the exact curve ``phi(x(s), d(s))`` is a rational Bezier curve of degree 4
  with positive weights, which lies in the hull of its 5 control points (used as generators);
* points whose velocity counts as zero (``|u(x)| <= eps``, see below) get the whole disk: their
  region is clipped from the footprint by a triangle circumscribing ``|u| <= eps``;
* ``direction_tolerance``: each curve is repeated with its directions mapped by the corners of
  the arc cover of ``[-tol, tol]`` (a rotation is linear in ``(cos, sin)``).

The only excess over the exact set is the polygon/fan factor ``1 / cos(pi / resolution)`` on
friction and the control polygons' second-order distance from their curves.

Motion
------
``velocity`` is the world velocity (m/s) of the body's material point at ``reference`` (default:
the COM) and ``omega`` its world angular velocity (rad/s); both None means stationary. Only
the horizontal velocity of material points on the table plane matters,
``u(x) = v + (omega x (x - reference))_xy``. A point's velocity counts as zero when
``|u(x)| <= eps = max(zero_speed_rtol * S, zero_speed_atol)`` with the speed scale
``S = |v| + |omega| * max_i |x_i - reference|`` (a bound on every footprint point's speed).
``direction_tolerance`` (rad) widens every sliding point's friction direction to a sector, which
keeps the hull sound under an error of at most that angle in the estimated motion direction.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poke_gym.mechanics.footprint import _Field, validate_footprint
from poke_gym.mechanics.friction_cover import (
    _disk_cover,
    _moving_generators,
    _product,
    _prune,
)
from poke_gym.mechanics.rigid import table_velocity_field

__all__ = [
    "DEFAULT_RESOLUTION",
    "friction_generators",
    "support_wrench_hull",
    "support_wrench_hull_batch",
    "validate_footprint",
    "wrenches_from_generators",
]

DEFAULT_RESOLUTION: int = 16
"""Sides of the circumscribed friction polygon; boundary angle step is ``2 pi / resolution``."""


# ----------------------------------------------------------------------------- validation


def _finite_vector(name: str, x: object, shape: tuple[int, ...]) -> NDArray[np.float64]:
    try:
        a = np.array(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: not a numeric array ({exc})") from None
    if a.shape != shape:
        raise ValueError(f"{name}: expected shape {shape}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name}: contains NaN or inf")
    return a


def _check_resolution(resolution: int) -> int:
    if isinstance(resolution, bool) or int(resolution) != resolution:
        raise ValueError(f"resolution: expected an integer, got {resolution!r}")
    if resolution < 3:
        raise ValueError(f"resolution: must be >= 3, got {resolution}")
    return int(resolution)


def _check_nonneg(name: str, x: float) -> float:
    v = float(x)
    if not math.isfinite(v) or v < 0.0:
        raise ValueError(f"{name}: must be finite and >= 0, got {x!r}")
    return v


def _check_motion(
    velocity: ArrayLike | None, omega: ArrayLike | None
) -> tuple[NDArray[np.float64], NDArray[np.float64]] | None:
    if velocity is None and omega is None:
        return None
    if velocity is None:
        raise ValueError("omega given without velocity: pass both (or neither, if stationary)")
    if omega is None:
        raise ValueError("velocity given without omega: pass both (omega=np.zeros(3) when "
                         "translating)")
    return _finite_vector("velocity", velocity, (3,)), _finite_vector("omega", omega, (3,))


# ---------------------------------------------------------------------------- public API


def friction_generators(
    footprint: ArrayLike,
    velocity: ArrayLike | None = None,
    omega: ArrayLike | None = None,
    *,
    reference: ArrayLike | None = None,
    resolution: int = DEFAULT_RESOLUTION,
    direction_tolerance: float = 0.0,
    zero_speed_rtol: float = 1e-3,
    zero_speed_atol: float = 1e-6,
    convexify: bool = False,
    prune: bool = False,
) -> NDArray[np.float64]:
    """Generators of the support wrench hull in feature space, independent of COM and ``mu``.

    A table point ``x`` with friction direction ``d`` (friction force per unit normal force
    ``mu d``) has the feature ``(d_1, d_2, x_1, x_2, x_1 d_2 - x_2 d_1)``; every wrench
    ``w(x, mu d)`` about any COM is affine in it (:func:`wrenches_from_generators`). The convex
    hull of the returned features contains the features of every admissible (point, friction)
    pair, so for every COM and ``mu >= 0`` the mapped rows contain the true set.

    Parameters
    ----------
    footprint : (k, 2) world x, y of the convex contact region on the table, m
        (see :func:`validate_footprint`).
    velocity : (3,) world velocity of the material point at ``reference``, m/s; None (with
        ``omega`` None) when stationary.
    omega : (3,) world angular velocity, rad/s.
    reference : (3,) world position whose material velocity ``velocity`` is, m. Required when
        ``velocity`` is given.
    resolution : sides of the circumscribed friction polygon; the boundary is cut where the
        velocity direction turns by ``2 pi / resolution``.
    direction_tolerance : rad, >= 0; sliding friction directions are widened by this much on
        each side (sound under that much error in the estimated motion direction).
    zero_speed_rtol, zero_speed_atol : a point's velocity counts as zero (friction anywhere in
        the disk) when ``|u(x)| <= max(rtol * S, atol)``, ``S = |velocity| + |omega| *
        max_i |x_i - reference|`` (dimensionless; m/s).
    convexify : use the footprint's convex hull instead of rejecting a non-convex order.
    prune : keep only the generators that are vertices of the hull (exact, for every COM and
        ``mu``; tolerance ``1e-9`` relative).

    Returns
    -------
    (m, 5) features ``(d_1, d_2, x_1, x_2, q)``: friction direction (horizontal world frame,
    dimensionless, norm up to ``1 / cos(pi / resolution)``), table point (world, m) and the
    torque coordinate ``q`` (m; equal to ``x_1 d_2 - x_2 d_1`` for a physical pair, free for
    the Bezier control points that bound a curved piece).

    Raises
    ------
    ValueError
        Bad footprint, NaN/inf, wrong shapes, velocity without omega (or the reverse),
        ``reference`` missing, negative tolerances or a resolution below 3.
    """
    fp = validate_footprint(footprint, convexify=convexify)
    resolution = _check_resolution(resolution)
    tolerance = _check_nonneg("direction_tolerance", direction_tolerance)
    rtol = _check_nonneg("zero_speed_rtol", zero_speed_rtol)
    atol = _check_nonneg("zero_speed_atol", zero_speed_atol)
    if atol == 0.0:
        raise ValueError("zero_speed_atol: must be > 0 (the speed below which a point is still)")
    motion = _check_motion(velocity, omega)
    if motion is None:
        phi = _product(fp, _disk_cover(resolution))
    else:
        if reference is None:
            raise ValueError("reference: required with velocity (the point it is measured at)")
        ref = _finite_vector("reference", reference, (3,))
        v, w = motion
        fp3 = np.column_stack([fp, np.zeros(len(fp))])
        speed_scale = float(np.linalg.norm(v)
                            + np.linalg.norm(w) * np.max(np.linalg.norm(fp3 - ref, axis=1)))
        a, omega_z = table_velocity_field(v, w, ref)
        field = _Field(a, omega_z, max(rtol * speed_scale, atol))
        phi = np.vstack(_moving_generators(fp, field, resolution, tolerance))
    phi = np.unique(phi, axis=0)
    if prune:
        phi = _prune(phi)
    if not np.all(np.isfinite(phi)):
        raise ValueError("friction_generators: non-finite generator (degenerate motion input)")
    return phi


def wrenches_from_generators(
    features: ArrayLike, coms: ArrayLike, mus: ArrayLike
) -> NDArray[np.float64]:
    """Map feature generators to unit-normal-force wrenches about each COM.

    With ``t = mu d`` and ``r = (x - c)`` (``r_z = -c_z``), the wrench
    ``[z_hat + t ; r x (z_hat + t)]`` is ``(mu d_1, mu d_2, 1, x_2 - c_2 + c_z mu d_2,
    c_1 - x_1 - c_z mu d_1, mu (q - c_1 d_2 + c_2 d_1))``, affine in the feature.

    Parameters
    ----------
    features : (m, 5) generators ``(d_1, d_2, x_1, x_2, q)`` from :func:`friction_generators`.
    coms : (n, 3) world centres of mass, m.
    mus : (n,) friction coefficients, >= 0.

    Returns
    -------
    (n, m, 6) wrenches on the object per unit normal force: force (dimensionless, z = 1), then
    torque about the COM (m).

    Raises
    ------
    ValueError
        Wrong shapes, NaN/inf or a negative ``mu``.
    """
    phi = np.asarray(features, dtype=np.float64)
    c = np.asarray(coms, dtype=np.float64)
    mu = np.asarray(mus, dtype=np.float64)
    if phi.ndim != 2 or phi.shape[1] != 5:
        raise ValueError(f"features: expected shape (m, 5), got {phi.shape}")
    if c.ndim != 2 or c.shape[1] != 3:
        raise ValueError(f"coms: expected shape (n, 3), got {c.shape}")
    if mu.shape != (len(c),):
        raise ValueError(f"mus: expected shape ({len(c)},), got {mu.shape}")
    for name, arr in (("features", phi), ("coms", c), ("mus", mu)):
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{name}: contains NaN or inf")
    if np.any(mu < 0.0):
        raise ValueError("mus: friction coefficients must be >= 0")
    mu = mu[:, None]
    d1, d2, x1, x2, q = (phi[None, :, i] for i in range(5))
    c1, c2, c3 = (c[:, None, i] for i in range(3))
    out = np.empty((len(c), len(phi), 6))
    out[..., 0] = mu * d1
    out[..., 1] = mu * d2
    out[..., 2] = 1.0
    out[..., 3] = x2 - c2 + c3 * mu * d2
    out[..., 4] = c1 - x1 - c3 * mu * d1
    out[..., 5] = mu * (q - c1 * d2 + c2 * d1)
    return out


def support_wrench_hull(
    footprint: ArrayLike,
    com: ArrayLike,
    mu: float,
    velocity: ArrayLike | None = None,
    omega: ArrayLike | None = None,
    *,
    resolution: int = DEFAULT_RESOLUTION,
    direction_tolerance: float = 0.0,
    reference: ArrayLike | None = None,
    zero_speed_rtol: float = 1e-3,
    zero_speed_atol: float = 1e-6,
    convexify: bool = False,
    prune: bool = False,
) -> NDArray[np.float64]:
    """Vertices of the support wrench hull for unit normal force (a sound outer bound).

    Parameters
    ----------
    footprint : (k, 2) world x, y of the convex contact region on the table z = 0, m
        (k = 1 point, 2 segment, >= 3 polygon; see :func:`validate_footprint`).
    com : (3,) world position of the centre of mass, m.
    mu : Coulomb friction coefficient with the table, >= 0.
    velocity : (3,) world velocity of the object at its COM (or at ``reference``), m/s;
        None together with ``omega`` when stationary.
    omega : (3,) world angular velocity, rad/s.
    resolution, direction_tolerance, zero_speed_rtol, zero_speed_atol, convexify, prune :
        see :func:`friction_generators`.
    reference : (3,) world point whose material velocity ``velocity`` is, m; default the COM.

    Returns
    -------
    (m, 6) float64 wrenches on the object (force, dimensionless with f_z = 1; torque about
    ``com``, m). For normal force ``N`` (N) every table wrench allowed by some non-negative
    pressure distribution and Coulomb friction with maximum power dissipation lies in
    ``N * conv(rows)`` (N, N m).

    Raises
    ------
    ValueError
        NaN/inf, wrong shapes, ``mu < 0``, a non-convex or self-intersecting footprint,
        velocity without omega (or the reverse), bad tolerances or resolution.
    """
    c = _finite_vector("com", com, (3,))
    m = _check_nonneg("mu", mu)
    phi = friction_generators(
        footprint, velocity, omega, reference=c if reference is None else reference,
        resolution=resolution, direction_tolerance=direction_tolerance,
        zero_speed_rtol=zero_speed_rtol, zero_speed_atol=zero_speed_atol,
        convexify=convexify, prune=prune,
    )
    return wrenches_from_generators(phi, c[None, :], np.array([m]))[0]


def support_wrench_hull_batch(
    footprint: ArrayLike,
    coms: ArrayLike,
    mus: ArrayLike,
    velocity: ArrayLike | None = None,
    omega: ArrayLike | None = None,
    *,
    reference: ArrayLike | None = None,
    resolution: int = DEFAULT_RESOLUTION,
    direction_tolerance: float = 0.0,
    zero_speed_rtol: float = 1e-3,
    zero_speed_atol: float = 1e-6,
    convexify: bool = False,
    prune: bool = False,
) -> NDArray[np.float64]:
    """Support wrench hulls of ``n`` particles at once, all with the same vertex count ``m``.

    Parameters
    ----------
    footprint : (k, 2) world x, y of the contact region, m (shared by all particles).
    coms : (n, 3) world centres of mass, m.
    mus : (n,) friction coefficients, >= 0.
    velocity : (3,) world velocity of the material point at ``reference``, m/s; None with
        ``omega`` when stationary.
    omega : (3,) world angular velocity, rad/s.
    reference : (3,) world point at which ``velocity`` is measured, m (e.g. the marker
        position with the marker's velocity). The motion of the rigid body is then the same
        for every particle and the hull is built once (fast path). If None, ``velocity`` is
        taken to be at each particle's own COM, as in :func:`support_wrench_hull` (one build
        per particle; rows are padded by repeating a vertex to a common ``m``).
    resolution, direction_tolerance, zero_speed_rtol, zero_speed_atol, convexify, prune :
        see :func:`friction_generators`.

    Returns
    -------
    (n, m, 6) float64: per particle, the unit-normal-force wrenches (force; torque about its
    COM, m) whose convex hull contains every possible table wrench divided by the normal
    force.

    Raises
    ------
    ValueError
        As :func:`support_wrench_hull`; also mismatched ``coms``/``mus`` lengths.
    """
    c = np.asarray(coms, dtype=np.float64)
    if c.ndim != 2 or c.shape[1] != 3:
        raise ValueError(f"coms: expected shape (n, 3), got {c.shape}")
    c = _finite_vector("coms", c, c.shape)
    mu = _finite_vector("mus", mus, (len(c),))
    if np.any(mu < 0.0):
        raise ValueError("mus: friction coefficients must be >= 0")
    kwargs = dict(resolution=resolution, direction_tolerance=direction_tolerance,
                  zero_speed_rtol=zero_speed_rtol, zero_speed_atol=zero_speed_atol,
                  convexify=convexify, prune=prune)
    if (velocity is None and omega is None) or reference is not None:
        phi = friction_generators(footprint, velocity, omega, reference=reference, **kwargs)
        return wrenches_from_generators(phi, c, mu)
    _check_motion(velocity, omega)
    gens = [friction_generators(footprint, velocity, omega, reference=ci, **kwargs) for ci in c]
    m = max(len(g) for g in gens)
    out = np.empty((len(c), m, 6))
    for i, g in enumerate(gens):
        g = np.vstack([g, np.repeat(g[-1:], m - len(g), axis=0)])
        out[i] = wrenches_from_generators(g, c[i : i + 1], mu[i : i + 1])[0]
    return out
