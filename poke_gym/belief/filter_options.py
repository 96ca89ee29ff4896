"""Options of the bounded particle filter and their validation.

Maintenance options (:data:`DEFAULT_OPTIONS`, :func:`check_options`) and the whole keyword set
``BoundedParticleFilter`` takes besides the prior, the particle count and the generator
(:func:`check_filter_options`: the maintenance options plus ``rule`` and ``rule_options``, what
the env's ``filter_options`` may hold). See :class:`poke_gym.belief.filter.BoundedParticleFilter`
for what each option controls.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from poke_gym import PARAMETER_NAMES
from poke_gym.belief.rules import make_rule

__all__ = ["DEFAULT_OPTIONS", "RULE_KEYS", "check_filter_options", "check_options"]

DEFAULT_OPTIONS: dict[str, float | int | bool] = {
    "ess_threshold": 0.5,  # resample when ESS < this fraction of n
    "n_moves": 2,  # minimum Metropolis sweeps after each resampling
    "max_moves": 8,  # ... and at most this many, until
    "min_accepted": 1.0,  # ... the particles have moved this often on average
    "always_move": True,  # n_moves sweeps even in an update that needed no resampling
    # (False: moves only after a resampling, when the ESS fell below ess_threshold; a
    # sweep rescores the whole history, so with True a step's cost grows with it)
    "diffusion_horizon": float("inf"),  # with more stored observations than this, the
    # always_move sweeps move ceil(n h / T) random particles, not all n: their cost stops
    # growing with the history T (inf: all particles, always)
    "max_stages": 60,  # tempering stages per update before flagging degeneracy
    "jitter": 1e-2,  # wrench covariance floor, relative to the force variance
    "pad_factor": 1.0,  # interval padding, in units of the rule's margin (UpdateRule.margin)
    "temperature": 1.0,  # particles placed on prior * L^(1/temperature) (>= 1: wider)
    "min_unique": 0.02,  # degenerate below this fraction of distinct particles
    "min_acceptance": 0.002,  # degenerate below this move acceptance rate
    "auto_recover": True,  # rejuvenate automatically when degenerate
    "hull_resolution": 16,  # sides of the circumscribed friction polygons (>= 3)
    "profile_levels": (0.95,),  # levels whose marginal-interval edges are searched for
    "profile_iterations": 3,  # edge-search iterations per update (0: particles only)
    "profile_batch": 6,  # edge-search proposals per edge and iteration (>= 1)
    "profile_parameters": ("mass", "com_x", "com_y", "com_z", "mu"),  # whose edges are searched
}
"""Maintenance options of :class:`BoundedParticleFilter` and their defaults."""


def check_options(options: dict[str, Any]) -> dict[str, Any]:
    """Merge maintenance options over :data:`DEFAULT_OPTIONS` and validate them.

    Parameters
    ----------
    options : option name -> value (a subset of ``DEFAULT_OPTIONS``).

    Returns
    -------
    A new dict with every option.

    Raises
    ------
    ValueError
        For an unknown option or a value out of its range (the message names it).
    """
    unknown = sorted(set(options) - set(DEFAULT_OPTIONS))
    if unknown:
        raise ValueError(f"BoundedParticleFilter: unknown options {unknown}")
    out = {**DEFAULT_OPTIONS, **options}
    if not (np.isfinite(float(out["temperature"])) and float(out["temperature"]) >= 1.0):
        raise ValueError(f"temperature must be finite and >= 1, got {out['temperature']!r}")
    if not 0.0 < float(out["ess_threshold"]) < 1.0:
        raise ValueError("ess_threshold must be in (0, 1)")
    for key, least in (("n_moves", 0), ("max_moves", 0), ("max_stages", 1),
                       ("hull_resolution", 3)):
        val = out[key]
        if isinstance(val, bool) or int(val) != val or int(val) < least:
            raise ValueError(f"{key} must be an integer >= {least}, got {val!r}")
    h = out["diffusion_horizon"]
    if isinstance(h, bool) or not (float(h) > 0.0):
        raise ValueError(f"diffusion_horizon must be > 0 (inf: no limit), got {h!r}")
    for key in ("jitter", "pad_factor", "min_unique", "min_acceptance", "min_accepted"):
        if not (np.isfinite(float(out[key])) and float(out[key]) >= 0.0):
            raise ValueError(f"{key} must be finite and >= 0")
    for key, least in (("profile_iterations", 0), ("profile_batch", 1)):
        val = out[key]
        if isinstance(val, bool) or int(val) != val or int(val) < least:
            raise ValueError(f"{key} must be an integer >= {least}, got {val!r}")
    out["profile_levels"] = _levels(out["profile_levels"])
    names = out["profile_parameters"]
    if isinstance(names, str) or not all(n in PARAMETER_NAMES for n in names) or not names:
        raise ValueError(f"profile_parameters must be names from {PARAMETER_NAMES}, got "
                         f"{names!r}")
    out["profile_parameters"] = tuple(n for n in PARAMETER_NAMES if n in set(names))
    return out


def _levels(value: Any) -> tuple[float, ...]:
    """``profile_levels`` as a sorted tuple of distinct floats in (0, 1)."""
    try:
        levels = tuple(sorted({float(x) for x in value}))
    except (TypeError, ValueError):
        raise ValueError(f"profile_levels must be a sequence of levels, got {value!r}") from None
    if any(not (0.0 < x < 1.0) for x in levels):
        raise ValueError(f"profile_levels must lie in (0, 1), got {value!r}")
    return levels


RULE_KEYS: tuple[str, ...] = ("rule", "rule_options")
"""The filter's keyword arguments that choose its update rule."""


def check_filter_options(options: dict[str, Any]) -> dict[str, Any]:
    """Validate ``BoundedParticleFilter`` keyword options: maintenance options and the rule.

    Parameters
    ----------
    options : a subset of ``DEFAULT_OPTIONS`` plus optionally ``rule`` (a registered rule
        name, :func:`poke_gym.belief.rules.register_rule`) and ``rule_options`` (a dict of
        that rule's keyword options, JSON-serialisable).

    Returns
    -------
    A new dict: every maintenance option, ``rule`` (default ``"likelihood"``) and
    ``rule_options`` (default ``{}``); ``BoundedParticleFilter(prior, n, rng=rng, **out)``
    builds the filter.

    Raises
    ------
    ValueError
        For an unknown option, a value out of its range, an unknown rule or options the
        rule rejects (the message names it).
    """
    maintenance = {k: v for k, v in options.items() if k not in RULE_KEYS}
    out = check_options(maintenance)
    rule = options.get("rule", "likelihood")
    rule_options = options.get("rule_options") or {}
    if not isinstance(rule, str):
        raise ValueError(f"filter option rule must be a registered rule name, got {rule!r}")
    if not isinstance(rule_options, dict):
        raise ValueError(f"filter option rule_options must be a dict, got {rule_options!r}")
    make_rule(rule, **rule_options)  # an unknown rule or a bad option fails here, by name
    return {**out, "rule": rule, "rule_options": dict(rule_options)}
