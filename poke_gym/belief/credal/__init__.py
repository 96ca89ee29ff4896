"""Credal algebra for probability intervals (:mod:`~poke_gym.belief.credal.intervals`) and the
generalised Bayes rule (:mod:`~poke_gym.belief.credal.bayes`).

A *credal set given by probability intervals* over ``n`` particles is

    P(l, u) = { p in R^n : l <= p <= u elementwise, sum(p) = 1 },

with ``l`` the lower and ``u`` the upper probabilities of the particles (de Campos, Huete and
Moral 1994). Everything here is exact for that set (no sampling, no iteration), costs
O(n log n), and is pure numpy / scipy.

- :func:`validate_intervals` checks (and, within a tolerance, repairs outward) the intervals.
- :func:`make_reachable` tightens intervals to the reachable (coherent) ones.
- :func:`expectation_bounds` gives lower and upper expectations (greedy mass assignment).
- :func:`posterior_bounds` / :func:`posterior_bounds_log` apply the generalised Bayes rule
  with likelihoods known only within ``[L_min, L_max]`` per particle.
- :func:`credal_interval` gives the shortest interval with lower probability >= level.
- :func:`lower_probability` gives the lower probability of an event.
- :func:`possibility_expectation_bounds` gives lower and upper expectations (Choquet
  integrals) under a possibility distribution (the consonant belief of the default filter).

Definitions and references are in ``docs/credal.md``.

Tolerance: sums and elementwise comparisons of probabilities are checked to
:data:`PROB_TOL` (absolute). Violations within it are repaired by *enlarging* the credal
set (lowering a lower bound, raising an upper bound), never by shrinking it.
"""

from poke_gym.belief.credal.bayes import LOGLIK_TOL, posterior_bounds, posterior_bounds_log
from poke_gym.belief.credal.intervals import (
    PROB_TOL,
    credal_interval,
    expectation_bounds,
    lower_probability,
    make_reachable,
    possibility_expectation_bounds,
    validate_intervals,
)

__all__ = [
    "LOGLIK_TOL",
    "PROB_TOL",
    "credal_interval",
    "expectation_bounds",
    "lower_probability",
    "make_reachable",
    "possibility_expectation_bounds",
    "posterior_bounds",
    "posterior_bounds_log",
    "validate_intervals",
]
