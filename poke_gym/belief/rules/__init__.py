"""Update rules of the bounded particle filter: the protocol, the built-in rules, the registry.

- :mod:`~poke_gym.belief.rules.base`: the protocol (:class:`UpdateRule`; :class:`LogLikRule`
  for rules that are a function of the cumulative log-likelihoods, :class:`EvidenceRule` for
  rules that keep per-observation state);
- :mod:`~poke_gym.belief.rules.likelihood`: the default rule, the likelihood-based belief
  function;
- :mod:`~poke_gym.belief.rules.interval`: the source work's probability-interval rules;
- :mod:`~poke_gym.belief.rules.registry`: names -> factories (:func:`register_rule`,
  :func:`make_rule`, :func:`available_rules`).
"""

from poke_gym.belief.rules.base import EvidenceRule, LogLikRule, UpdateRule
from poke_gym.belief.rules.interval import (
    CoupledIntervalRule,
    DecoupledIntervalRule,
    KappaIntervalRule,
)
from poke_gym.belief.rules.likelihood import LikelihoodRule
from poke_gym.belief.rules.registry import available_rules, make_rule, register_rule

__all__ = [
    "CoupledIntervalRule",
    "DecoupledIntervalRule",
    "EvidenceRule",
    "KappaIntervalRule",
    "LikelihoodRule",
    "LogLikRule",
    "UpdateRule",
    "available_rules",
    "make_rule",
    "register_rule",
]
