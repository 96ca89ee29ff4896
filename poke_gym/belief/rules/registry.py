"""The rule registry: names -> rule factories (the built-in rules in an explicit table).

``BoundedParticleFilter(prior, rule=name, rule_options={...})`` builds its rule with
:func:`make_rule`; the env passes ``filter_options={"rule": name, "rule_options": {...}}``
through. A new rule is a subclass of :class:`~poke_gym.belief.rules.base.LogLikRule` (or
:class:`~poke_gym.belief.rules.base.EvidenceRule`) and one :func:`register_rule` call.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from poke_gym.belief.rules.base import UpdateRule
from poke_gym.belief.rules.interval import (
    CoupledIntervalRule,
    DecoupledIntervalRule,
    KappaIntervalRule,
)
from poke_gym.belief.rules.likelihood import LikelihoodRule

__all__ = ["BUILTIN_RULES", "RuleFactory", "available_rules", "make_rule", "register_rule"]

RuleFactory = Callable[..., UpdateRule]

BUILTIN_RULES: dict[str, RuleFactory] = {
    "likelihood": LikelihoodRule,
    "interval": CoupledIntervalRule,
    "interval_decoupled": DecoupledIntervalRule,
    "interval_kappa": KappaIntervalRule,
}
"""The rules that come with the filter: ``"likelihood"`` (the default,
:mod:`~poke_gym.belief.rules.likelihood`) and the source work's interval rules
(:mod:`~poke_gym.belief.rules.interval`)."""

_REGISTRY: dict[str, RuleFactory] = dict(BUILTIN_RULES)


def register_rule(name: str, factory: RuleFactory) -> None:
    """Make ``factory(**options)`` available as ``BoundedParticleFilter(rule=name)``.

    Parameters
    ----------
    name : registry key (non-empty string). Re-registering a name replaces it.
    factory : callable taking the rule's keyword options and returning an
        :class:`~poke_gym.belief.rules.base.UpdateRule` (typically the rule class).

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
    return tuple(sorted(_REGISTRY))


def make_rule(name: str, **options: Any) -> UpdateRule:
    """Build the rule registered under ``name`` with ``options``.

    Raises
    ------
    ValueError
        If no rule of that name is registered, its factory rejects the options (the message
        names the rule) or does not return an UpdateRule.
    """
    if not isinstance(name, str) or name not in _REGISTRY:
        raise ValueError(f"unknown rule {name!r}; registered: {sorted(_REGISTRY)}")
    try:
        rule = _REGISTRY[name](**options)
    except TypeError as exc:
        raise ValueError(f"rule {name!r}: bad rule_options {sorted(options)} ({exc})") from None
    if not isinstance(rule, UpdateRule):
        raise ValueError(f"rule factory {name!r} did not return an UpdateRule")
    return rule
