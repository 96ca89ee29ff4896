"""``BudgetCheck``: the registration's guard that the env's budget is the episode length.

``UnknownObjectPoke-v0`` ends each episode itself after ``budget`` experiments (the
progress ``experiments / budget`` is part of its observation), so it is registered without
``max_episode_steps``. A caller may still pass ``gymnasium.make(..., max_episode_steps=K)``,
which makes gymnasium add a ``TimeLimit`` of K steps; the registration adds this wrapper
outside it, and a K other than the budget is refused when the env is made, naming both
(a shorter limit would silently cut the budget, a longer one would never be reached).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym


class BudgetCheck(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Pass everything through; refuse a TimeLimit that differs from the env's ``budget``.

    Parameters
    ----------
    env : the env as ``gymnasium.make`` wrapped it (possibly in a ``TimeLimit``).

    Raises
    ------
    ValueError
        If the wrapped stack's ``max_episode_steps`` is set and differs from ``budget``.
    """

    def __init__(self, env: gym.Env[Any, Any]) -> None:
        gym.utils.RecordConstructorArgs.__init__(self)
        gym.Wrapper.__init__(self, env)
        budget = int(env.unwrapped.config.budget)  # type: ignore[attr-defined]
        limit = None if env.spec is None else env.spec.max_episode_steps
        if limit is not None and int(limit) != budget:
            raise ValueError(
                f"UnknownObjectPoke: max_episode_steps={limit} differs from budget={budget} "
                "(the env ends each episode after `budget` experiments itself: give the "
                "episode length as budget and leave max_episode_steps out)")
