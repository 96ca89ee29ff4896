"""The update-rule protocol of the bounded particle filter.

The filter (:class:`poke_gym.belief.filter.BoundedParticleFilter`) owns the particles, the
observation history, each particle's profile log-likelihood of every stored observation and
the particle maintenance (resample-move SMC). A rule turns that into per-particle lower and
upper probabilities and per-parameter credal intervals. It declares what it needs through
:attr:`UpdateRule.needs_evidence`:

- ``False`` (:class:`LogLikRule`, the default rule ``"likelihood"``): the belief is a function
  of the particles' cumulative profile log-likelihoods, which the filter keeps through
  resampling and moves; the rule keeps no per-particle state and answers from a
  :class:`~poke_gym.belief.state.BeliefState` alone. The filter's what-if
  (:meth:`BoundedParticleFilter.what_if`, what the planners predict with) works for it on any
  subset of the particles.
- ``True`` (:class:`EvidenceRule`, the source work's interval rules): the rule keeps
  per-particle state built from each observation's :class:`~poke_gym.belief.evidence.Evidence`
  record. The filter calls :meth:`~UpdateRule.observe` for every observation; if the rule
  also allows maintenance it calls :meth:`~UpdateRule.select` after a resampling (particle
  ``i`` becomes a copy of old particle ``indices[i]``) and :meth:`~UpdateRule.refresh` after an
  MCMC move (the moved particles' evidence for the whole history, recomputed).

Whatever the rule, the filter computes the intervals in one place
(:meth:`BeliefState.interval_array`): the rule's :meth:`~UpdateRule.extent` of its credal set,
padded outward by ``pad_factor`` times its :meth:`~UpdateRule.margin` and clipped to the prior's
support. If ``maintain`` is False the particle set never changes (the source work's fixed set
drawn from the prior).

A rule is made available by name with :func:`poke_gym.belief.rules.register_rule` and chosen
by that name: ``BoundedParticleFilter(prior, rule=...)``, the env's
``filter_options={"rule": ..., "rule_options": {...}}``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from poke_gym.belief.evidence import Evidence
    from poke_gym.belief.state import BeliefState

__all__ = ["EvidenceRule", "HistoryFn", "LogLikRule", "UpdateRule"]

HistoryFn = Callable[[], "Sequence[Evidence]"]
"""Lazily computes the whole history's evidence for the particles a move changed."""


class UpdateRule(ABC):
    """One way of turning the particles' evidence into lower and upper probabilities.

    Subclasses must be deterministic (they draw no random numbers) and never mutate arrays
    they were given.

    Attributes
    ----------
    name : the registry name.
    maintain : whether the filter may resample and move particles under this rule.
    needs_evidence : whether the rule keeps per-particle state from each observation's
        evidence (see the module docstring); False: it answers from the cumulative
        log-likelihoods the filter keeps.
    margin_sd : the default :meth:`margin`, in population standard deviations.
    """

    name: ClassVar[str] = "base"
    maintain: ClassVar[bool] = True
    needs_evidence: ClassVar[bool] = False
    margin_sd: ClassVar[float] = 3.0

    # ------------------------------------------------------- what every rule answers
    @abstractmethod
    def bounds(self, belief: BeliefState) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Per-particle probability bounds.

        Parameters
        ----------
        belief : the belief (its ``candidate_log_lik`` are the particles' cumulative
            profile log-likelihoods).

        Returns
        -------
        lower, upper : (k,) each for the belief's k candidate particles,
            ``0 <= lower <= upper <= 1``.
        """

    @abstractmethod
    def extent(self, belief: BeliefState, level: float, joint: bool = False
               ) -> NDArray[np.float64]:
        """The credal set's extent per column, before the margin.

        Parameters
        ----------
        belief : the belief; ``belief.candidates`` (k, p) are the values the set is taken
            from (physical units), ``belief.candidate_log_lik`` (k,) their log-likelihoods;
            ``belief.edges`` the marginal intervals' searched edge points, if any.
        level : credibility level in (0, 1), e.g. 0.95.
        joint : False: each column's marginal interval at ``level``; True: the projection
            of the joint credal set at ``level`` (a rule whose set is defined per column
            answers the same for both).

        Returns
        -------
        (p, 2) array of ``(lo, hi)`` per column, ``lo <= hi``.
        """

    def margin(self, belief: BeliefState, level: float, joint: bool = False
               ) -> NDArray[np.float64]:
        """Outward margin the extent is padded by (before the filter's ``pad_factor``).

        Default: ``margin_sd`` weighted population standard deviations per column (rules that
        know their set override this).

        Parameters
        ----------
        belief : the belief (``belief.spread``: (p,) population standard deviations;
            ``belief.weak``: (p,) the columns the data identify weakly).
        level : credibility level of the intervals.
        joint : as in :meth:`extent`.

        Returns
        -------
        (p, 2) margins below and above (or (p,) for both sides), >= 0, physical units.
        """
        return np.repeat((float(self.margin_sd) * belief.spread)[:, None], 2, axis=1)

    def scoring_room(self, level: float) -> float | None:
        """Log-likelihood room below the best particle beyond which a particle cannot enter
        the credal set after a few more observations, or None (every particle may): a what-if
        needs to score only the particles within it (the planners' predictions,
        :func:`poke_gym.belief.state.scored_subset`). Default None."""
        return None

    def diagnostics(self, belief: BeliefState) -> dict[str, float]:
        """Scalar diagnostics for logs."""
        return {}

    # ------------------------------------------------ per-particle state (evidence rules)
    def reset(self, n: int) -> None:
        """Start from the prior: ``n`` particles, no observation yet.

        Called only when :attr:`needs_evidence` is True.
        """
        raise NotImplementedError(f"rule {self.name!r} needs evidence but has no reset()")

    def observe(self, evidence: Evidence) -> None:
        """Fold one new observation's evidence (for the current particles) into the state.

        Called only when :attr:`needs_evidence` is True.
        """
        raise NotImplementedError(f"rule {self.name!r} needs evidence but has no observe()")

    def select(self, indices: NDArray[np.intp]) -> None:
        """Particles were resampled: new particle ``i`` is a copy of old ``indices[i]``.

        Called only when :attr:`needs_evidence` and :attr:`maintain` are True.

        Parameters
        ----------
        indices : (n,) int indices into the previous particle set.
        """
        raise NotImplementedError(f"rule {self.name!r} does not support resampling")

    def refresh(self, mask: NDArray[np.bool_], history: HistoryFn) -> None:
        """Particles in ``mask`` were moved: rebuild their state from the whole history.

        Called only when :attr:`needs_evidence` and :attr:`maintain` are True.

        Parameters
        ----------
        mask : (n,) bool, True for the particles whose parameters changed.
        history : callable returning one :class:`~poke_gym.belief.evidence.Evidence` per
            stored observation (oldest first), each for the ``mask.sum()`` moved particles.
        """
        raise NotImplementedError(f"rule {self.name!r} does not support particle moves")

    def state_dict(self) -> dict[str, NDArray[Any]]:
        """The rule's per-particle state as named arrays (for ``BoundedParticleFilter.save``;
        its settings are the factory's options, saved apart)."""
        return {}

    def load_state_dict(self, state: dict[str, NDArray[Any]]) -> None:
        """Restore what :meth:`state_dict` returned (exactly)."""
        if state:
            raise ValueError(f"rule {self.name!r} keeps no state but was given {sorted(state)}")


class LogLikRule(UpdateRule):
    """A rule whose belief is a function of the cumulative profile log-likelihoods.

    It keeps no per-particle state: :meth:`bounds`, :meth:`extent` and :meth:`margin` read
    the :class:`~poke_gym.belief.state.BeliefState` the filter (or a what-if) hands them.
    """

    needs_evidence: ClassVar[bool] = False


class EvidenceRule(UpdateRule):
    """A rule that keeps per-particle state built from every observation's evidence."""

    needs_evidence: ClassVar[bool] = True

    @abstractmethod
    def reset(self, n: int) -> None:
        """Start from the prior: ``n`` particles, no observation yet."""

    @abstractmethod
    def observe(self, evidence: Evidence) -> None:
        """Fold one new observation's evidence (for the current particles) into the state."""
