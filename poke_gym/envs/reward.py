"""The belief's score whose decrease is the env's ``width`` reward term.

``reward="width"`` (default): the weighted sum of the parameters' width ratios (interval width
over the prior's width; 1 = nothing learned). ``reward="log_volume"``: the weighted sum of
their logarithms (the log-volume of the credal box over the prior's box, when every weight is
1): halving any one width gains the same, whatever the others, so a term that nothing learns
neither hides nor dilutes progress on the others. ``reward_parameters`` chooses the terms: all
eleven with weight 1 (None), a subset of the parameter names (weight 1 each), or a mapping of
names to non-negative weights.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from poke_gym.belief.particles import PARAMETER_NAMES

REWARDS: tuple[str, ...] = ("width", "log_volume")
"""The belief scores the env's ``reward`` setting names."""

RATIO_FLOOR: float = 1e-9
"""Width ratios are floored at this before the logarithm (a zero-width interval would give
an infinite reward)."""


def reward_weights(value: None | Sequence[str] | Mapping[str, float], name: str
                   ) -> tuple[tuple[str, float], ...]:
    """``reward_parameters`` as sorted-by-parameter ``(name, weight)`` pairs.

    Raises
    ------
    ValueError
        For an unknown parameter name, a negative or non-finite weight, or no positive weight;
        the message names the setting ``name``.
    """
    if value is None:
        pairs = {k: 1.0 for k in PARAMETER_NAMES}
    elif isinstance(value, Mapping):
        pairs = dict(value)
    elif isinstance(value, str | bytes) or not isinstance(value, Sequence):
        raise ValueError(f"UnknownObjectPoke: {name} must be None, parameter names or a "
                         f"mapping of names to weights, got {value!r}")
    else:
        pairs = {k: 1.0 for k in value}
    unknown = sorted(set(pairs) - set(PARAMETER_NAMES))
    if unknown:
        raise ValueError(f"UnknownObjectPoke: {name} has unknown parameters {unknown}; "
                         f"choose from {PARAMETER_NAMES}")
    out = []
    for k in PARAMETER_NAMES:
        if k in pairs:
            try:
                w = float(pairs[k])
            except (TypeError, ValueError):
                raise ValueError(f"UnknownObjectPoke: {name}[{k!r}] must be a number, got "
                                 f"{pairs[k]!r}") from None
            if not np.isfinite(w) or w < 0:
                raise ValueError(f"UnknownObjectPoke: {name}[{k!r}] must be a finite weight "
                                 f">= 0, got {pairs[k]!r}")
            out.append((k, w))
    if not any(w > 0 for _, w in out):
        raise ValueError(f"UnknownObjectPoke: {name} must give some parameter a positive "
                         f"weight, got {value!r}")
    return tuple(out)


def belief_score(ratios: Mapping[str, float], reward: str,
                 weights: tuple[tuple[str, float], ...]) -> float:
    """The weighted sum of the width ratios (``"width"``) or of their logarithms
    (``"log_volume"``) over ``weights`` (from :func:`reward_weights`)."""
    if reward == "log_volume":
        terms = [w * float(np.log(max(float(ratios[k]), RATIO_FLOOR))) for k, w in weights]
    elif reward == "width":
        terms = [w * float(ratios[k]) for k, w in weights]
    else:
        raise ValueError(f"UnknownObjectPoke: reward must be one of {REWARDS}, got {reward!r}")
    return float(sum(terms))  # in parameter order: the default is filter.total_width's sum


def check_reward(name: str, value: Any) -> str:
    """The ``reward`` setting's check."""
    if value not in REWARDS:
        raise ValueError(f"UnknownObjectPoke: {name} must be one of {REWARDS}, got {value!r}")
    return str(value)
