"""Agent names -> factories, for the harness and the command lines.

Every planner (docs/planners.md, docs/ppo.md) has a name here. A planner whose module is not written
yet stays listed (so ``--agents`` can name it) but :func:`make_agent` raises
:class:`AgentNotAvailable` naming the missing module; :func:`available_agents` lists only the
names that can be built now. A new planner plugs in by providing the module and class named
in :data:`AGENT_PATHS` (a subclass of :class:`agents.base.Agent` whose constructor takes
keyword arguments only), or at run time with :func:`register_agent`.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any

from agents.base import Agent

AgentFactory = Callable[..., Agent]

AGENT_PATHS: dict[str, str] = {
    "random": "agents.random_agent:RandomAgent",
    "heuristic": "agents.heuristic:HeuristicAgent",
    "dominance": "agents.dominance:DominanceAgent",
    "info_gain": "agents.info_gain:InfoGainAgent",
    "ppo": "agents.ppo_agent:PPOAgent",
}
"""Where each planner lives, ``"module:Class"`` (the class is the factory)."""

DESCRIPTIONS: dict[str, str] = {
    "random": "uniform random behaviour (baseline)",
    "heuristic": "the source work's behaviour planner (simulated particles + heuristics)",
    "dominance": "bounds-dominance planner (interval dominance, then Gamma-maximin)",
    "info_gain": "information-gain planner (expected entropy reduction of the credal set)",
    "ppo": "stable-baselines3 PPO policy trained by training.train_ppo",
}

_EXTRA: dict[str, AgentFactory] = {}


class AgentNotAvailable(NotImplementedError):
    """A known planner whose implementation is not in the tree (yet)."""


def register_agent(name: str, factory: AgentFactory) -> None:
    """Add (or replace) a planner under ``name`` at run time.

    Parameters
    ----------
    name : the registry name (non-empty, no comma: ``--agents`` is comma separated).
    factory : callable with keyword arguments returning an :class:`Agent`.

    Raises
    ------
    ValueError
        For an empty name, a name with a comma, or a non-callable factory.
    """
    if not name or "," in name or name != name.strip():
        raise ValueError(f"register_agent: invalid agent name {name!r}")
    if not callable(factory):
        raise ValueError(f"register_agent: factory for {name!r} is not callable")
    _EXTRA[name] = factory


def known_agents() -> list[str]:
    """Every registered name, available or not, in registry order."""
    return list(AGENT_PATHS) + [n for n in _EXTRA if n not in AGENT_PATHS]


def _lookup(name: str) -> AgentFactory:
    """The factory of ``name``; AgentNotAvailable (without listing the others) if missing."""
    if name in _EXTRA:
        return _EXTRA[name]
    if name not in AGENT_PATHS:
        raise ValueError(f"unknown agent {name!r}; known agents: {', '.join(known_agents())}")
    module_name, attr = AGENT_PATHS[name].split(":")
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        if exc.name != module_name:
            raise
        path = module_name.replace(".", "/") + ".py"
        raise AgentNotAvailable(
            f"agent {name!r} ({DESCRIPTIONS.get(name, '')}) is not implemented yet: "
            f"{path} defining {attr} is missing") from None
    factory = getattr(module, attr, None)
    if factory is None:
        raise AgentNotAvailable(f"agent {name!r}: module {module_name} defines no {attr}")
    return factory


def _factory(name: str) -> AgentFactory:
    try:
        return _lookup(name)
    except AgentNotAvailable as exc:
        raise AgentNotAvailable(
            f"{exc}; available agents: {', '.join(available_agents())}") from None


def make_agent(name: str, **kwargs: Any) -> Agent:
    """Build the planner called ``name``.

    Parameters
    ----------
    name : one of :func:`known_agents`.
    **kwargs : passed to the planner's constructor.

    Raises
    ------
    ValueError
        For an unknown name, or a factory that does not return an :class:`Agent`.
    AgentNotAvailable
        For a known planner whose module is not written yet (names the missing file).
    """
    agent = _factory(name)(**kwargs)
    if not isinstance(agent, Agent):
        raise ValueError(f"agent factory for {name!r} returned {type(agent).__name__}, "
                         "not an agents.base.Agent")
    return agent


def available_agents() -> list[str]:
    """Names that :func:`make_agent` can build now (their modules import)."""
    out = []
    for name in known_agents():
        try:
            _lookup(name)
        except AgentNotAvailable:
            continue
        out.append(name)
    return out
