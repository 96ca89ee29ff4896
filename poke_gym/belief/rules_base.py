"""The update-rule protocol of the bounded particle filter, and the rule registry.

The filter (:class:`poke_gym.belief.filter.BoundedParticleFilter`) owns the particles, the
observation history and the particle maintenance (resample-move SMC). For every observation it
computes, per particle, an :class:`Evidence` record (the implied table wrench, its covariance,
the unit-normal support wrench hull and the profile likelihood) and hands it to an
:class:`UpdateRule`, which keeps whatever per-particle state it needs and reports per-particle
lower and upper probabilities and per-parameter credal intervals.

A rule is registered under a name with :func:`register_rule` and chosen by that name:
``BoundedParticleFilter(prior, rule="likelihood")`` (the default, DESIGN section 5) or
``rule="interval"`` (the source work's rules, :mod:`poke_gym.belief.interval_rule`).

Maintenance contract
--------------------
If ``rule.maintain`` is True the filter may resample and move particles. It then tells the
rule: :meth:`UpdateRule.select` after a resampling (particle ``i`` becomes a copy of old particle
``indices[i]``) and :meth:`UpdateRule.refresh` after an MCMC move (the particles in ``mask``
have new parameters; the rule must rebuild their state from the whole history, which it can
get from the ``history`` callable: one :class:`Evidence` per stored observation, for the moved
particles only, oldest first). If ``rule.maintain`` is False the particle set never changes
(the source work's fixed set drawn from the prior).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "Evidence",
    "UpdateRule",
    "as_margin",
    "available_rules",
    "make_rule",
    "register_rule",
    "weighted_std",
]


@dataclass(frozen=True)
class Evidence:
    """What one observation says about each of ``n`` particles.

    All wrenches are on the object, in the world frame, torque about the particle's own centre
    of mass (the world point ``p + R c_k``); force in N, torque in N m.

    Attributes
    ----------
    wrench : (n, 6) table wrench implied by Newton-Euler for each particle (force, torque).
    cov : (n, 6, 6) covariance of ``wrench`` (force, contact-point and kinematic noise and
        the observation's model error, linearised per particle, plus the filter's jitter
        floor); N^2, N^2 m, N^2 m^2.
    vertices : (n, m, 6) vertices of each particle's support wrench hull for unit normal
        force (``support_wrench_hull_batch``); the table wrench must lie in ``N * conv(vertices)``
        for some normal force ``N >= 0`` (N).
    d2_min : (n,) squared Mahalanobis distance from ``wrench`` to the nearest point of the
        cone ``{N h : N >= 0, h in conv(vertices)}`` (the profile over the pressure
        distribution and the normal force; dimensionless).
    normal_force : (n,) the normal force N (N) at that nearest point.
    log_norm : (n,) ``-0.5 * log det(2 pi S)``, the Gaussian normaliser of the noise
        covariance ``S`` (``cov`` without the observation's model error).
    log_lik_max : (n,) profile log-likelihood ``log_norm - d2_min / 2``.
    motion : the observation's motion case (``Observation.motion``).
    index : position of the observation in the filter's history (0 = first).
    """

    wrench: NDArray[np.float64]
    cov: NDArray[np.float64]
    vertices: NDArray[np.float64]
    d2_min: NDArray[np.float64]
    normal_force: NDArray[np.float64]
    log_norm: NDArray[np.float64]
    log_lik_max: NDArray[np.float64]
    motion: str
    index: int

    @property
    def n(self) -> int:
        """Number of particles the record describes."""
        return int(self.d2_min.shape[0])


HistoryFn = Callable[[], Sequence[Evidence]]
"""Lazily computes the whole history's evidence for the particles a move changed."""


class UpdateRule(ABC):
    """One way of turning per-particle evidence into lower and upper probabilities.

    Subclasses keep per-particle state as arrays of length ``n`` (never mutating arrays they
    were given) and must be deterministic: they draw no random numbers.

    Attributes
    ----------
    name : the registry name.
    maintain : whether the filter may resample and move particles under this rule.
    """

    name: str = "base"
    maintain: bool = True

    @abstractmethod
    def reset(self, n: int) -> None:
        """Start from the prior: ``n`` particles, no observation yet."""

    @abstractmethod
    def observe(self, evidence: Evidence) -> None:
        """Fold one new observation's evidence (for the current particles) into the state."""

    def select(self, indices: NDArray[np.intp]) -> None:
        """Particles were resampled: new particle ``i`` is a copy of old ``indices[i]``.

        Parameters
        ----------
        indices : (n,) int indices into the previous particle set.
        """
        raise NotImplementedError(f"rule {self.name!r} does not support resampling")

    def refresh(self, mask: NDArray[np.bool_], history: HistoryFn) -> None:
        """Particles in ``mask`` were moved: rebuild their state from the whole history.

        Parameters
        ----------
        mask : (n,) bool, True for the particles whose parameters changed.
        history : callable returning one :class:`Evidence` per stored observation (oldest
            first), each for the ``mask.sum()`` moved particles only.
        """
        raise NotImplementedError(f"rule {self.name!r} does not support particle moves")

    margin_sd: float = 3.0
    """Default outward margin of :meth:`margin`, in population standard deviations."""

    def margin(self, values: NDArray[np.float64], level: float,
               weights: NDArray[np.float64],
               weak: NDArray[np.bool_] | None = None) -> NDArray[np.float64]:
        """Outward margin the intervals are padded by: ``margin_sd`` weighted population
        standard deviations per parameter (rules that know their set override this).

        Parameters
        ----------
        values : (n, p) physical parameter values of the particles.
        level : credibility level of the intervals.
        weights : (n,) normalised SMC weights of the particles.
        weak : (p,) True for coordinates the data identify only weakly (the filter marks
            the inertia terms); a rule may pad them more. Ignored here.

        Returns
        -------
        (p, 2) margins below and above (>= 0, physical units).
        """
        std = weighted_std(values, weights)
        return np.repeat((float(self.margin_sd) * std)[:, None], 2, axis=1)

    @abstractmethod
    def bounds(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Per-particle probability bounds.

        Returns
        -------
        lower, upper : (n,) each, ``0 <= lower <= upper <= 1``.
        """

    @abstractmethod
    def intervals(
        self,
        values: NDArray[np.float64],
        level: float,
        support: NDArray[np.float64],
        pad: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """Per-parameter credal intervals.

        Parameters
        ----------
        values : (n, p) physical parameter values of the particles (``PARAMETER_NAMES`` order,
            SI units, body frame).
        level : credibility level in (0, 1), e.g. 0.95.
        support : (p, 2) the prior's range of each parameter; results are clipped to it.
        pad : (p, 2) outward margins below and above per parameter (physical units), or
            (p,) for the same on both sides: the filter passes ``pad_factor`` times
            :meth:`margin`.

        Returns
        -------
        (p, 2) array of ``(lo, hi)`` per parameter, ``lo <= hi``.
        """

    def state_dict(self) -> dict[str, NDArray[Any]]:
        """The rule's state as named arrays (for :meth:`BoundedParticleFilter.save`)."""
        return {}

    def load_state_dict(self, state: dict[str, NDArray[Any]]) -> None:
        """Restore what :meth:`state_dict` returned (exactly)."""
        if state:
            raise ValueError(f"rule {self.name!r} keeps no state but was given {sorted(state)}")

    def diagnostics(self) -> dict[str, float]:
        """Scalar diagnostics for logs."""
        return {}


RuleFactory = Callable[..., UpdateRule]

_REGISTRY: dict[str, RuleFactory] = {}


def register_rule(name: str, factory: RuleFactory) -> None:
    """Make ``factory(**options)`` available as ``BoundedParticleFilter(rule=name)``.

    Parameters
    ----------
    name : registry key (non-empty string). Re-registering a name replaces it.
    factory : callable taking the rule's keyword options and returning an
        :class:`UpdateRule`.

    Raises
    ------
    ValueError
        If ``name`` is empty or ``factory`` is not callable.
    """
    if not isinstance(name, str) or not name:
        raise ValueError("register_rule: name must be a non-empty string")
    if not callable(factory):
        raise ValueError(f"register_rule: factory for {name!r} is not callable")
    _REGISTRY[name] = factory


def available_rules() -> tuple[str, ...]:
    """Names of the registered rules, sorted."""
    _load_builtin_rules()
    return tuple(sorted(_REGISTRY))


def make_rule(name: str, **options: Any) -> UpdateRule:
    """Build the rule registered under ``name`` with ``options``.

    Raises
    ------
    ValueError
        If no rule of that name is registered.
    """
    _load_builtin_rules()
    if name not in _REGISTRY:
        raise ValueError(f"unknown rule {name!r}; registered: {sorted(_REGISTRY)}")
    rule = _REGISTRY[name](**options)
    if not isinstance(rule, UpdateRule):
        raise ValueError(f"rule factory {name!r} did not return an UpdateRule")
    return rule


def _load_builtin_rules() -> None:
    """Import the modules that register the built-in rules (idempotent)."""
    from poke_gym.belief import (
        interval_rule,  # noqa: F401  (registers the interval rules)
        likelihood_rule,  # noqa: F401  (registers "likelihood")
    )


def as_margin(pad: NDArray[np.float64], p: int) -> NDArray[np.float64]:
    """``pad`` as a (p, 2) array of non-negative margins (below, above).

    Raises
    ------
    ValueError
        If ``pad`` is neither (p,) nor (p, 2), or holds a negative or non-finite margin.
    """
    arr = np.asarray(pad, dtype=np.float64)
    if arr.shape == (p,):
        arr = np.repeat(arr[:, None], 2, axis=1)
    if arr.shape != (p, 2):
        raise ValueError(f"pad: expected ({p},) or ({p}, 2), got {arr.shape}")
    if not (np.all(np.isfinite(arr)) and np.all(arr >= 0.0)):
        raise ValueError("pad: margins must be finite and >= 0")
    return arr


def weighted_std(values: NDArray[np.float64], weights: NDArray[np.float64]) -> NDArray[np.float64]:
    """(p,) standard deviation of each column of ``values`` (n, p) under normalised
    ``weights`` (n,) (the population's spread the interval margins are measured in)."""
    vals = np.asarray(values, dtype=np.float64)
    w = np.asarray(weights, dtype=np.float64)
    mean = w @ vals
    return np.sqrt(np.maximum(w @ (vals - mean) ** 2, 0.0))
