"""Particle parameterisation and priors over the 11 physical unknowns.

A particle is stored as an unconstrained-where-possible vector ``z`` of 11 numbers

====  ===================================================================================
z[0]  ``log m`` (m in kg)
z[1:4]  centre of mass ``c`` in the body (marker) frame, m
z[4]  ``log mu`` (friction coefficient)
z[5:8]  ``log L_00, log L_11, log L_22``
z[8:11]  ``L_10, L_20, L_21`` (m)
====  ===================================================================================

where ``L`` is the lower-triangular Cholesky factor of the mass-normalised second moment of
the mass distribution about its COM, ``S = Sigma_c / m = L L^T`` (m^2). This is the
log-Cholesky parameterisation of the pseudo-inertia (Rucker and Wensing 2022)

    J = [[Sigma, h], [h^T, m]] = U U^T,   U = sqrt(m) [[L, c], [0, 1]],

with the COM column divided by ``sqrt(m)`` so that mass and COM moves decouple. Any finite
``z`` gives ``J`` positive definite, i.e. a physically consistent rigid body: positive mass and
an inertia about the COM ``I = tr(Sigma_c) 1 - Sigma_c`` that is positive definite with strict
triangle inequalities. The priors are log-uniform in mass, uniform in COM, friction and the
inertia coordinates ``z[5:]`` over their support: the density in ``z`` is therefore constant
except for the Jacobian ``mu = exp(z[4])`` (:meth:`Prior.log_density`). Friction enters in log
form so that the ridge ``mu m ~ const`` that quasi-static pushes leave is a straight line in
``z`` (random-walk moves follow it).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from poke_gym import PARAMETER_NAMES

__all__ = [
    "N_PARAMS",
    "Prior",
    "from_physical",
    "inertia_matrix",
    "pseudo_inertia",
    "pseudo_inertia_factor",
    "second_moment",
    "to_physical",
]

N_PARAMS: int = len(PARAMETER_NAMES)

_TRIL = ((1, 0), (2, 0), (2, 1))


def _as_z(z: NDArray[np.float64]) -> NDArray[np.float64]:
    a = np.asarray(z, dtype=np.float64)
    if a.ndim != 2 or a.shape[1] != N_PARAMS:
        raise ValueError(f"particle array must have shape (n, {N_PARAMS}), got {a.shape}")
    return a


def cholesky_factor(z: NDArray[np.float64]) -> NDArray[np.float64]:
    """The factor ``L`` of ``S = L L^T``.

    Parameters
    ----------
    z : (n, 11) particle coordinates.

    Returns
    -------
    (n, 3, 3) lower-triangular, positive diagonal, m.
    """
    z = _as_z(z)
    n = z.shape[0]
    lo = np.zeros((n, 3, 3))
    idx = np.arange(3)
    lo[:, idx, idx] = np.exp(z[:, 5:8])
    for k, (i, j) in enumerate(_TRIL):
        lo[:, i, j] = z[:, 8 + k]
    return lo


def second_moment(z: NDArray[np.float64]) -> NDArray[np.float64]:
    """Mass-normalised second moment about the COM, ``S = Sigma_c / m``.

    Parameters
    ----------
    z : (n, 11) particle coordinates.

    Returns
    -------
    (n, 3, 3) symmetric positive definite, body frame, m^2.
    """
    lo = cholesky_factor(z)
    return lo @ np.swapaxes(lo, 1, 2)


def inertia_matrix(z: NDArray[np.float64]) -> NDArray[np.float64]:
    """Inertia tensor about the COM, body frame.

    Parameters
    ----------
    z : (n, 11) particle coordinates.

    Returns
    -------
    (n, 3, 3) kg m^2, ``I = m (tr(S) 1 - S)``.
    """
    z = _as_z(z)
    s = second_moment(z)
    m = np.exp(z[:, 0])
    tr = np.trace(s, axis1=1, axis2=2)
    return m[:, None, None] * (tr[:, None, None] * np.eye(3) - s)


def pseudo_inertia_factor(z: NDArray[np.float64]) -> NDArray[np.float64]:
    """Factor ``U`` with ``J = U U^T`` (see the module docstring).

    Parameters
    ----------
    z : (n, 11) particle coordinates.

    Returns
    -------
    (n, 4, 4), units sqrt(kg) m (top-left block, COM column) and sqrt(kg) (corner).
    """
    z = _as_z(z)
    n = z.shape[0]
    u = np.zeros((n, 4, 4))
    u[:, :3, :3] = cholesky_factor(z)
    u[:, :3, 3] = z[:, 1:4]
    u[:, 3, 3] = 1.0
    return np.exp(0.5 * z[:, 0])[:, None, None] * u


def pseudo_inertia(z: NDArray[np.float64]) -> NDArray[np.float64]:
    """Pseudo-inertia ``J = [[Sigma, m c], [m c^T, m]]`` about the body origin.

    Parameters
    ----------
    z : (n, 11) particle coordinates.

    Returns
    -------
    (n, 4, 4) symmetric positive definite; ``Sigma`` in kg m^2, ``m c`` in kg m, ``m`` in kg.
    """
    u = pseudo_inertia_factor(z)
    return u @ np.swapaxes(u, 1, 2)


def to_physical(z: NDArray[np.float64]) -> NDArray[np.float64]:
    """Physical parameters in ``PARAMETER_NAMES`` order.

    Parameters
    ----------
    z : (n, 11) particle coordinates.

    Returns
    -------
    (n, 11): mass (kg), com_x, com_y, com_z (m, body frame), mu (-), ixx, iyy, izz, ixy, ixz,
    iyz (kg m^2, about the COM, body frame; ``ixy`` is the tensor entry ``I[0, 1]``).
    """
    z = _as_z(z)
    inertia = inertia_matrix(z)
    out = np.empty_like(z)
    out[:, 0] = np.exp(z[:, 0])
    out[:, 1:4] = z[:, 1:4]
    out[:, 4] = np.exp(z[:, 4])
    out[:, 5] = inertia[:, 0, 0]
    out[:, 6] = inertia[:, 1, 1]
    out[:, 7] = inertia[:, 2, 2]
    out[:, 8] = inertia[:, 0, 1]
    out[:, 9] = inertia[:, 0, 2]
    out[:, 10] = inertia[:, 1, 2]
    return out


def from_physical(theta: NDArray[np.float64]) -> NDArray[np.float64]:
    """Inverse of :func:`to_physical`.

    Parameters
    ----------
    theta : (n, 11) physical parameters (``PARAMETER_NAMES`` order).

    Returns
    -------
    (n, 11) particle coordinates.

    Raises
    ------
    ValueError
        If a row is not physically consistent (mass <= 0, or the inertia is not positive
        definite with strict triangle inequalities), or contains NaN/inf.
    """
    theta = _as_z(theta)
    if not np.all(np.isfinite(theta)):
        raise ValueError("from_physical: parameters contain NaN or inf")
    m = theta[:, 0]
    if np.any(m <= 0):
        raise ValueError("from_physical: mass must be positive")
    if np.any(theta[:, 4] <= 0):
        raise ValueError("from_physical: friction coefficient must be positive")
    inertia = np.empty((theta.shape[0], 3, 3))
    for k, (i, j) in enumerate(((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))):
        inertia[:, i, j] = theta[:, 5 + k]
        inertia[:, j, i] = theta[:, 5 + k]
    tr = np.trace(inertia, axis1=1, axis2=2)
    sigma = 0.5 * tr[:, None, None] * np.eye(3) - inertia
    s = sigma / m[:, None, None]
    try:
        lo = np.linalg.cholesky(s)
    except np.linalg.LinAlgError as exc:
        raise ValueError(
            "from_physical: inertia violates the triangle inequalities (second moment not PD)"
        ) from exc
    z = np.empty_like(theta)
    z[:, 0] = np.log(m)
    z[:, 1:4] = theta[:, 1:4]
    z[:, 4] = np.log(theta[:, 4])
    z[:, 5:8] = np.log(np.diagonal(lo, axis1=1, axis2=2))
    for k, (i, j) in enumerate(_TRIL):
        z[:, 8 + k] = lo[:, i, j]
    return z


def _pair(name: str, v: tuple[float, float], positive: bool) -> tuple[float, float]:
    lo, hi = float(v[0]), float(v[1])
    if not (np.isfinite(lo) and np.isfinite(hi)) or not lo < hi:
        raise ValueError(f"Prior.{name}: need finite lo < hi, got {v}")
    if positive and lo <= 0:
        raise ValueError(f"Prior.{name}: lower bound must be positive, got {lo}")
    return lo, hi


@dataclass(frozen=True)
class Prior:
    """Support and sampling of the 11 parameters (uniform in the particle coordinates except
    mu, which is uniform in mu).

    Attributes
    ----------
    com_box : ``(lo, hi)``, each (3,): axis-aligned outer bound of the object in the body
        frame, m. The COM lies inside it, and so does all of the mass (which bounds the
        second moment, see ``second_moment_bound``).
    mass : ``(lo, hi)`` kg, log-uniform.
    mu : ``(lo, hi)``, uniform, ``lo > 0``.
    com_inside : optional membership test ``f(points (k, 3) body frame, m) -> (k,) bool`` for a
        tighter outer bound than the box (the COM must satisfy both).
    min_extent : a floor on the Cholesky diagonal ``L_ii``, as a fraction of the box's
        half-width on axis ``i``. ``L_ii`` is the standard deviation of the mass distribution
        along body axis ``i`` *given* the preceding axes (``L_00`` the plain one along x), at
        most the standard deviation along that axis, so the floor also excludes thin objects
        that are not aligned with the axes (a thin rod along the box's xy diagonal has a small
        ``L_11``). Such objects lie outside the prior's support: lower it for them.
    """

    com_box: tuple[NDArray[np.float64], NDArray[np.float64]] = field(
        default_factory=lambda: (np.full(3, -0.1), np.full(3, 0.1))
    )
    mass: tuple[float, float] = (0.05, 5.0)
    mu: tuple[float, float] = (0.05, 1.2)
    com_inside: Callable[[NDArray[np.float64]], NDArray[np.bool_]] | None = None
    min_extent: float = 0.02

    def __post_init__(self) -> None:
        lo = np.array(self.com_box[0], dtype=np.float64)
        hi = np.array(self.com_box[1], dtype=np.float64)
        if lo.shape != (3,) or hi.shape != (3,):
            raise ValueError("Prior.com_box: need two (3,) arrays (lo, hi)")
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))) or np.any(lo >= hi):
            raise ValueError("Prior.com_box: need finite lo < hi on every axis")
        object.__setattr__(self, "com_box", (lo, hi))
        object.__setattr__(self, "mass", _pair("mass", self.mass, True))
        object.__setattr__(self, "mu", _pair("mu", self.mu, True))
        if not 0 < self.min_extent < 1:
            raise ValueError("Prior.min_extent: must be in (0, 1)")
        if self.com_inside is not None and not callable(self.com_inside):
            raise ValueError("Prior.com_inside: must be callable or None")

    # ----------------------------------------------------------------- geometry of the box
    @property
    def half_width(self) -> NDArray[np.float64]:
        """(3,) half-widths of ``com_box``, m."""
        return 0.5 * (self.com_box[1] - self.com_box[0])

    def second_moment_bound(self, com: NDArray[np.float64]) -> NDArray[np.float64]:
        """Largest possible variance of the mass distribution along each body axis.

        Bhatia-Davis: a distribution on ``[lo, hi]`` with mean ``c`` has variance at most
        ``(hi - c)(c - lo)``.

        Parameters
        ----------
        com : (n, 3) COM, body frame, m.

        Returns
        -------
        (n, 3) m^2.
        """
        lo, hi = self.com_box
        return np.maximum((hi - com) * (com - lo), 0.0)

    # --------------------------------------------------------------------- support tests
    def contains(self, z: NDArray[np.float64]) -> NDArray[np.bool_]:
        """Whether each particle lies in the prior's support.

        Parameters
        ----------
        z : (n, 11) particle coordinates.

        Returns
        -------
        (n,) bool (False for any non-finite row).
        """
        z = _as_z(z)
        ok = np.all(np.isfinite(z), axis=1)
        zs = np.where(ok[:, None], z, 0.0)
        lm = np.log(self.mass)
        ok &= (zs[:, 0] >= lm[0]) & (zs[:, 0] <= lm[1])
        lmu = np.log(self.mu)
        ok &= (zs[:, 4] >= lmu[0]) & (zs[:, 4] <= lmu[1])
        com = zs[:, 1:4]
        ok &= np.all((com >= self.com_box[0]) & (com <= self.com_box[1]), axis=1)
        floor = np.log(self.min_extent * self.half_width)
        ok &= np.all(zs[:, 5:8] >= floor, axis=1)
        with np.errstate(over="ignore", invalid="ignore"):  # far points: inf, refused below
            low = cholesky_factor(zs)
            diag_s = np.einsum("nij,nij->ni", low, low)
        ok &= np.all(diag_s <= self.second_moment_bound(com), axis=1)
        if self.com_inside is not None and np.any(ok):
            inside = np.asarray(self.com_inside(com[ok]), dtype=bool)
            if inside.shape != (int(ok.sum()),):
                raise ValueError("Prior.com_inside: must return one bool per point")
            ok[np.flatnonzero(ok)] = inside
        return ok

    def log_density(self, z: NDArray[np.float64],
                    inside: NDArray[np.bool_] | None = None) -> NDArray[np.float64]:
        """Unnormalised log prior density in particle coordinates.

        Uniform in every coordinate but ``z[4] = log mu``, whose density carries the
        Jacobian of ``mu = exp(z[4])``: ``log p(z) = z[4] + const`` inside the support,
        ``-inf`` outside.

        Parameters
        ----------
        z : (n, 11) particle coordinates.
        inside : (n,) ``contains(z)`` if already known (it is not computed again).

        Returns
        -------
        (n,) float.
        """
        z = _as_z(z)
        inside = self.contains(z) if inside is None else np.asarray(inside, dtype=bool)
        if inside.shape != (z.shape[0],):
            raise ValueError(f"Prior.log_density: inside must be ({z.shape[0]},), got "
                             f"{inside.shape}")
        return np.where(inside, z[:, 4], -np.inf)

    # -------------------------------------------------------------------------- sampling
    def sample(self, n: int, rng: np.random.Generator) -> NDArray[np.float64]:
        """Draw ``n`` particles from the support, uniformly in the particle coordinates except
        mu (uniform in mu).

        Parameters
        ----------
        n : number of particles (>= 1).
        rng : the random generator.

        Returns
        -------
        (n, 11) particle coordinates.

        Raises
        ------
        ValueError
            If ``n < 1`` or the support is too small to sample by rejection.
        """
        if int(n) < 1:
            raise ValueError(f"Prior.sample: n must be >= 1, got {n}")
        n = int(n)
        out = np.empty((0, N_PARAMS))
        for _ in range(200):
            cand = self._sample_box(max(2 * (n - out.shape[0]), 64), rng)
            out = np.vstack([out, cand[self.contains(cand)]])
            if out.shape[0] >= n:
                return out[:n].copy()
        raise ValueError("Prior.sample: rejection sampling failed (is com_inside ever true?)")

    def _sample_box(self, k: int, rng: np.random.Generator) -> NDArray[np.float64]:
        """Draws covering the support: uniform in ``z`` except ``mu`` uniform (the prior)."""
        lo, hi = self.com_box
        bmax = self.half_width  # Bhatia-Davis at the box centre: std <= half width
        z = np.empty((k, N_PARAMS))
        z[:, 0] = rng.uniform(*np.log(self.mass), size=k)
        z[:, 1:4] = rng.uniform(lo, hi, size=(k, 3))
        z[:, 4] = np.log(rng.uniform(*self.mu, size=k))  # uniform in mu: the prior
        z[:, 5:8] = rng.uniform(np.log(self.min_extent * bmax), np.log(bmax), size=(k, 3))
        z[:, 8] = rng.uniform(-bmax[1], bmax[1], size=k)
        z[:, 9] = rng.uniform(-bmax[2], bmax[2], size=k)
        z[:, 10] = rng.uniform(-bmax[2], bmax[2], size=k)
        return z

    def coordinate_box(self) -> NDArray[np.float64]:
        """(11, 2) box in particle coordinates containing the support (for move scales)."""
        lo, hi = self.com_box
        bmax = self.half_width
        box = np.empty((N_PARAMS, 2))
        box[0] = np.log(self.mass)
        box[1:4, 0], box[1:4, 1] = lo, hi
        box[4] = np.log(self.mu)
        box[5:8, 0] = np.log(self.min_extent * bmax)
        box[5:8, 1] = np.log(bmax)
        box[8] = (-bmax[1], bmax[1])
        box[9] = (-bmax[2], bmax[2])
        box[10] = (-bmax[2], bmax[2])
        return box

    def support(self) -> NDArray[np.float64]:
        """Range of each physical parameter over the support (``PARAMETER_NAMES`` order).

        The inertia ranges are outer bounds: ``I_xx = m (S_yy + S_zz)`` with ``S_ii`` at most
        the squared half-width, and ``|I_xy| = m |S_xy| <= m sqrt(S_xx S_yy)``.

        Returns
        -------
        (11, 2) array of ``(lo, hi)``: kg, m, -, kg m^2.
        """
        lo, hi = self.com_box
        b = self.half_width**2
        mmax = self.mass[1]
        sup = np.empty((N_PARAMS, 2))
        sup[0] = self.mass
        sup[1:4, 0], sup[1:4, 1] = lo, hi
        sup[4] = self.mu
        sup[5] = (0.0, mmax * (b[1] + b[2]))
        sup[6] = (0.0, mmax * (b[0] + b[2]))
        sup[7] = (0.0, mmax * (b[0] + b[1]))
        for k, (i, j) in enumerate(((0, 1), (0, 2), (1, 2))):
            r = mmax * np.sqrt(b[i] * b[j])
            sup[8 + k] = (-r, r)
        return sup
