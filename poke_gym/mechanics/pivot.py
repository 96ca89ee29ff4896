"""The pivoting case of the support wrench hull: the table touches an edge or a vertex.

A tilted object rests on one edge (a segment) or one vertex (a point) of its geometry, held
there by the tip or rocking about it. The table's pressure then lies on that segment or
point, with Coulomb friction, and the hull of :mod:`poke_gym.mechanics.wrench` applies with
that contact as the footprint (its construction does not assume a polygon: a segment's
generators are its two end points' and the boundary curve along it, a point's its own).

What this module adds is the contact as it is known: an edge or vertex of the geometry
placed with a measured pose, within ``position_error`` of the truth in 3-D. The true contact
is then in the ``position_error`` neighbourhood of the nominal one; projected on the table it
lies in the planar neighbourhood (a stadium about a segment, a disk about a point), which
:func:`contact_footprint` covers by a circumscribed polygon (sound; its excess is the factor
``1 / cos(pi / footprint_resolution)`` on the dilation only). :func:`pivot_generators`
returns the feature generators of ``friction_generators`` for that footprint, so every
consumer of the features (``wrenches_from_generators``, the filter's ``HullGenerators``)
takes a pivot like any other contact.

The motion needs no case of its own. A rotation about a horizontal axis in the table plane
gives every table point zero horizontal velocity (``omega x r`` is vertical for horizontal
``omega`` and ``r``), so a clean pivot about an edge is the stationary hull (every contact
point carries any friction in its disk), a slipping pivot translates or turns the edge
(``u(x) = a + omega_z J x`` on the table plane, the sliding cases), and a pivot about a
vertex with any ``omega`` leaves the vertex at rest. :func:`contact_slip` gives the contact's
largest table-plane speed, which a motion label can test against its noise ("pivoting"
only when the data show the contact at rest).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from poke_gym.mechanics.friction_cover import _arc_cover, _disk_cover
from poke_gym.mechanics.rigid import table_velocity_field
from poke_gym.mechanics.wrench import DEFAULT_RESOLUTION, friction_generators

__all__ = ["contact_footprint", "contact_slip", "pivot_generators"]

_MERGE_RTOL = 1e-10  # end points closer than this (relative to their size) are one vertex


def _contact_points(contact: ArrayLike) -> NDArray[np.float64]:
    try:
        p = np.array(contact, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"contact: not a numeric array ({exc})") from None
    if p.ndim == 1:
        p = p[None, :]
    if p.ndim != 2 or p.shape[0] not in (1, 2) or p.shape[1] not in (2, 3):
        raise ValueError("contact: expected a vertex (1, 2|3) or an edge's end points "
                         f"(2, 2|3), got shape {np.shape(contact)}")
    if not np.all(np.isfinite(p)):
        raise ValueError("contact: contains NaN or inf")
    xy = p[:, :2]
    if len(xy) == 2:
        scale = max(1.0, float(np.abs(xy).max()))
        if np.linalg.norm(xy[1] - xy[0]) <= _MERGE_RTOL * scale:
            xy = xy[:1]
    return xy


def contact_footprint(contact: ArrayLike, position_error: float = 0.0,
                      footprint_resolution: int = 4) -> NDArray[np.float64]:
    """Table-plane polygon containing every contact point within ``position_error``.

    Parameters
    ----------
    contact : (1, 3) a vertex or (2, 3) an edge's end points, world, m (a (k, 2) table-plane
        form is accepted); the z coordinate is ignored (the table is z = 0: a point within
        ``position_error`` of the nominal one in 3-D is within it in the plane).
    position_error : m, >= 0: bound on the distance of the true contact from the nominal.
    footprint_resolution : sides of the polygon circumscribing the disk of the dilation (>= 3;
        4 gives the rectangle ``a, b +- r n +- r t`` about an edge, the square about a
        vertex): the polygon contains the neighbourhood, with excess factor
        ``1 / cos(pi / footprint_resolution)`` on ``position_error``.

    Returns
    -------
    (k, 2) world x, y, m: the point or segment itself when ``position_error`` is 0, otherwise
    a counter-clockwise convex polygon.

    Raises
    ------
    ValueError
        Wrong shapes, NaN/inf, a negative error or a resolution below 3.
    """
    xy = _contact_points(contact)
    r = float(position_error)
    if not math.isfinite(r) or r < 0.0:
        raise ValueError(f"position_error: must be finite and >= 0, got {position_error!r}")
    if isinstance(footprint_resolution, bool) or int(footprint_resolution) != footprint_resolution \
            or footprint_resolution < 3:
        raise ValueError(f"footprint_resolution: expected an integer >= 3, got "
                         f"{footprint_resolution!r}")
    k = int(footprint_resolution)
    if r == 0.0:
        return xy.copy()
    if len(xy) == 1:
        return xy[0] + r * _disk_cover(k)
    a, b = xy
    t = (b - a) / np.linalg.norm(b - a)
    psi = math.atan2(t[1], t[0])
    # the end caps: half-disks about b (directions psi - pi/2 .. psi + pi/2) and about a
    # (psi + pi/2 .. psi + 3 pi/2), each covered by the corners of its tangent fan. The arc
    # cover's end points a, b +- r n are dropped: they lie on the segment between the first
    # corner of one cap and the last of the other (both on the tangent line at distance r),
    # so the hull of the corners alone contains the stadium.
    cap_b = b + r * _arc_cover(psi - 0.5 * math.pi, psi + 0.5 * math.pi, k)[1:-1]
    cap_a = a + r * _arc_cover(psi + 0.5 * math.pi, psi + 1.5 * math.pi, k)[1:-1]
    return np.vstack([cap_b, cap_a])


def pivot_generators(
    contact: ArrayLike,
    velocity: ArrayLike | None = None,
    omega: ArrayLike | None = None,
    *,
    reference: ArrayLike | None = None,
    position_error: float = 0.0,
    footprint_resolution: int = 4,
    resolution: int = DEFAULT_RESOLUTION,
    direction_tolerance: float = 0.0,
    zero_speed_rtol: float = 1e-3,
    zero_speed_atol: float = 1e-6,
    prune: bool = False,
) -> NDArray[np.float64]:
    """Support-hull feature generators of a contact on an edge or a vertex.

    ``friction_generators`` of :func:`contact_footprint`: the features
    ``(d_1, d_2, x_1, x_2, q)`` whose hull contains every (contact point, friction) pair of the
    pivot, for every COM and ``mu`` (map them with ``wrenches_from_generators``).

    Parameters
    ----------
    contact, position_error, footprint_resolution : see :func:`contact_footprint`.
    velocity, omega, reference : the body's twist (the material velocity at ``reference``,
        m/s, and the angular velocity, rad/s, world); both None when held still.
    resolution, direction_tolerance, zero_speed_rtol, zero_speed_atol, prune : see
        ``friction_generators``.

    Returns
    -------
    (m, 5) features.

    Raises
    ------
    ValueError
        As :func:`contact_footprint` and ``friction_generators``.
    """
    fp = contact_footprint(contact, position_error, footprint_resolution)
    return friction_generators(fp, velocity, omega, reference=reference, resolution=resolution,
                               direction_tolerance=direction_tolerance,
                               zero_speed_rtol=zero_speed_rtol, zero_speed_atol=zero_speed_atol,
                               convexify=True, prune=prune)


def contact_slip(contact: ArrayLike, velocity: ArrayLike, omega: ArrayLike,
                 reference: ArrayLike) -> float:
    """Largest horizontal material speed over the contact (vertex or edge), m/s.

    The table-plane velocity ``u(x) = a + omega_z J x`` is affine in ``x``, so its largest
    norm over a segment is at an end point. Zero for a clean pivot about the contact.

    Parameters
    ----------
    contact : (1, 2|3) or (2, 2|3) world points, m (z ignored).
    velocity : (3,) world velocity of the material point at ``reference``, m/s.
    omega : (3,) world angular velocity, rad/s.
    reference : (3,) world point, m.

    Returns
    -------
    The speed, m/s.
    """
    xy = _contact_points(contact)
    a, omega_z = table_velocity_field(np.asarray(velocity, dtype=np.float64),
                                      np.asarray(omega, dtype=np.float64),
                                      np.asarray(reference, dtype=np.float64))
    u = a + omega_z * np.column_stack([-xy[:, 1], xy[:, 0]])
    return float(np.max(np.linalg.norm(u, axis=1)))
