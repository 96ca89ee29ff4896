"""The planners' template: predictions -> utilities -> possibility expectation bounds -> a pick.

:class:`PredictivePlanner` is the shared base of the model-based planners (heuristic,
dominance, info_gain); see docs/planners.md.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from agents.base import Agent
from agents.prediction import GainTable, PredictionConfig, predict_ratios
from poke_gym.belief.credal import possibility_expectation_bounds

__all__ = ["PredictivePlanner"]

_FLAT = 1e-9  # gains below this (in summed width ratio) count as "nothing to learn"


class PredictivePlanner(Agent):
    """Shared machinery of the model-based planners (heuristic, dominance, info_gain).

    Each decision predicts the belief after every behaviour for representative particles
    (:func:`predict_ratios`), turns the predictions into utilities (:meth:`utilities`: one
    per behaviour and representative), bounds their expectation over the representatives'
    possibility distribution (Choquet integrals,
    :func:`poke_gym.belief.credal.possibility_expectation_bounds`) and lets the subclass pick
    (:meth:`pick`). Behaviours that ran and taught nothing (no width decrease) are remembered
    per episode. When no behaviour is predicted to teach anything, the planner falls back to
    a push drawn from its own seeded generator among those not yet found uninformative.

    Parameters
    ----------
    config : prediction settings (default ``PredictionConfig()``).

    Attributes
    ----------
    last_table : the :class:`GainTable` of the last decision (None before the first).
    last_utilities : (n_behaviours, k) utilities of the last decision.
    last_bounds : (lower (n_behaviours,), upper (n_behaviours,)) expected-utility bounds.
    """

    model_based = True

    def __init__(self, *, config: PredictionConfig | None = None) -> None:
        super().__init__()
        if config is not None and not isinstance(config, PredictionConfig):
            raise ValueError(f"{type(self).__name__}: config must be a PredictionConfig")
        self.config = config or PredictionConfig()
        self.rng: np.random.Generator | None = None
        self._reset_episode()

    def _reset_episode(self) -> None:
        self.last_table: GainTable | None = None
        self.last_utilities: NDArray[np.float64] | None = None
        self.last_bounds: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None
        self.last_action: int | None = None
        self.uninformative: dict[int, int] = {}

    def reset(self, env: gym.Env, seed: int | None = None) -> None:
        """New episode; (re)seed the fallback generator. See :meth:`Agent.reset`."""
        super().reset(env, seed)
        self.rng = np.random.default_rng(seed)
        self._reset_episode()

    # --- to override -------------------------------------------------------------------
    def utilities(self, table: GainTable) -> NDArray[np.float64]:
        """(n_behaviours, k) utility of each behaviour if representative j were the truth.

        Default: the predicted decrease of the summed width ratios (the env's width reward).
        """
        return table.current.sum() - table.ratios.sum(axis=2)

    def pick(self, utilities: NDArray[np.float64], lower: NDArray[np.float64],
             upper: NDArray[np.float64], table: GainTable) -> int:
        """The behaviour to run, from the utilities and their expectation bounds."""
        raise NotImplementedError

    # --- the decision ------------------------------------------------------------------
    def _learn_from(self, info: Mapping[str, Any]) -> None:
        if self.last_action is None:
            return
        terms = info.get("reward_terms", {}) if isinstance(info, Mapping) else {}
        gain = float(terms.get("width", 0.0))
        if not gain > _FLAT:
            self.uninformative[self.last_action] = self.uninformative.get(self.last_action,
                                                                          0) + 1

    def _fallback(self) -> int:
        assert self.rng is not None
        world = self.world
        pushes = [b.index for b in world.behaviours if b.kind in ("slide", "topple")]
        fresh = [i for i in pushes if i not in self.uninformative] or pushes
        return int(fresh[int(self.rng.integers(len(fresh)))])

    def act(self, obs: NDArray[np.float32], info: Mapping[str, Any]) -> int:
        """Choose the next behaviour (see the class docstring).

        Raises
        ------
        ValueError
            Before :meth:`reset`, or if the env is not ``UnknownObjectPoke-v0``.
        """
        if self.rng is None or self.env is None:
            raise ValueError(f"{type(self).__name__}.act: call reset(env, seed) first")
        self._learn_from(info)
        self.world  # noqa: B018  (raises a clear ValueError for an env without a world)
        table = predict_ratios(self.env, self.config)
        u = self.utilities(table)
        if not np.all(np.isfinite(u)):
            raise ValueError(f"{type(self).__name__}.act: non-finite predicted utilities")
        lo, hi = possibility_expectation_bounds(u.T, table.contour)
        lo, hi = np.atleast_1d(np.asarray(lo, float)), np.atleast_1d(np.asarray(hi, float))
        self.last_table, self.last_utilities, self.last_bounds = table, u, (lo, hi)
        if float(np.max(hi)) <= _FLAT:
            action = self._fallback()
        else:
            action = int(self.pick(u, lo, hi, table))
        if not 0 <= action < self.n_actions:
            raise ValueError(f"{type(self).__name__}.act: chose {action} outside the actions")
        self.last_action = action
        return action
