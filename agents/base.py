"""The common interface of every planner (docs/architecture.md, "Extending").

An :class:`Agent` chooses the next experiment (a behaviour index of the env's ``Discrete``
action space) from the env's observation and ``info``. The harness (``training.evaluate``)
and any user loop drive it the same way::

    obs, info = env.reset(seed=123)
    agent.reset(env, seed=7)             # after env.reset: the belief is the new prior
    while True:
        agent.observe(info)              # only needed for predict(), which gets no info
        action = agent.act(obs, info)
        obs, reward, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break

:meth:`Agent.predict` has stable-baselines3's signature, so an agent can be dropped into code
written for SB3 policies (``evaluate_policy``, a ``VecEnv`` loop); it answers from the last
``info`` the agent was shown (see :meth:`Agent.observe`).

Model-based agents (``model_based = True``) read the env's belief and simulator through
:attr:`Agent.belief` and :attr:`Agent.world`, taken from ``env.unwrapped`` at reset. They must
not change the env's state: a planner that simulates does so on copies.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray


def discrete_size(env: gym.Env) -> int:
    """Number of actions of an env with a ``gymnasium.spaces.Discrete`` action space.

    Raises
    ------
    ValueError
        If the action space is not ``Discrete`` or has no actions.
    """
    space = env.action_space
    if not isinstance(space, gym.spaces.Discrete):
        raise ValueError(f"agents need a Discrete action space (behaviour index), got {space!r}")
    if int(space.n) < 1:
        raise ValueError("agents need a Discrete action space with at least one action")
    return int(space.n)


class Agent(ABC):
    """Base class of the planners.

    Subclasses implement :meth:`act`; they override :meth:`reset` to set up per-episode
    state (calling ``super().reset(env, seed)`` first).

    Attributes
    ----------
    name : registry name of the agent (e.g. ``"random"``).
    model_based : True if the agent reads the env's belief and world.
    env : the *unwrapped* env of the current episode (None before :meth:`reset`).
    n_actions : size of the env's Discrete action space (0 before :meth:`reset`).
    seed : the seed given to :meth:`reset` (None if none was given).
    """

    name: str = "agent"
    model_based: bool = False

    def __init__(self) -> None:
        self.env: gym.Env | None = None
        self.n_actions: int = 0
        self.seed: int | None = None
        self._info: Mapping[str, Any] = {}

    # --- episode ---------------------------------------------------------------------------
    def reset(self, env: gym.Env, seed: int | None = None) -> None:
        """Prepare for a new episode on ``env``.

        Parameters
        ----------
        env : the env (wrapped or not); the agent keeps ``env.unwrapped``.
        seed : seed of the agent's own random generator (if it has one); the same seed
            gives the same choices on the same observations.

        Raises
        ------
        ValueError
            If the env's action space is not ``Discrete`` or the seed is negative.
        """
        if seed is not None and (not isinstance(seed, int | np.integer) or seed < 0):
            raise ValueError(f"{type(self).__name__}.reset: seed must be a non-negative int, "
                             f"got {seed!r}")
        self.n_actions = discrete_size(env)
        self.env = env.unwrapped
        self.seed = None if seed is None else int(seed)
        self._info = {}

    def observe(self, info: Mapping[str, Any]) -> None:
        """Remember the latest ``info`` (used by :meth:`predict`, which receives none)."""
        self._info = info

    @abstractmethod
    def act(self, obs: NDArray[np.float32], info: Mapping[str, Any]) -> int:
        """Choose the next experiment.

        Parameters
        ----------
        obs : (obs_dim,) float32 observation of the env (belief summary).
        info : the env's latest ``info`` (from ``reset`` or the last ``step``).

        Returns
        -------
        int
            A behaviour index in ``[0, n_actions)``.
        """

    # --- SB3 compatibility -----------------------------------------------------------------
    def predict(self, observation: NDArray[np.float32], state: Any = None,
                episode_start: NDArray[np.bool_] | None = None, deterministic: bool = True,
                ) -> tuple[NDArray[np.int64], Any]:
        """Stable-baselines3-style prediction.

        Parameters
        ----------
        observation : (obs_dim,) observation, or (n_envs, obs_dim) for a vectorised env
            (every row is answered with the same remembered ``info``).
        state : recurrent state; returned unchanged (planners keep their own state).
        episode_start : ignored (SB3 signature).
        deterministic : ignored (an agent's randomness comes from its seeded generator).

        Returns
        -------
        (action, state)
            ``action`` a 0-d int64 array for one observation, (n_envs,) for a batch.

        Raises
        ------
        ValueError
            Before :meth:`reset`, or for an observation of the wrong shape.
        """
        if self.env is None:
            raise ValueError(f"{type(self).__name__}.predict: call reset(env, seed) first")
        obs = np.asarray(observation)
        shape = getattr(self.env.observation_space, "shape", None) or obs.shape
        if obs.shape == tuple(shape):
            return np.asarray(self.act(obs, self._info), dtype=np.int64), state
        if obs.shape[1:] == tuple(shape):
            acts = [self.act(row, self._info) for row in obs]
            return np.asarray(acts, dtype=np.int64), state
        raise ValueError(f"{type(self).__name__}.predict: observation shape {obs.shape} does not "
                         f"match the env's {tuple(shape)}")

    # --- access for model-based agents ------------------------------------------------------
    def _unwrapped_attr(self, attr: str) -> Any:
        if self.env is None:
            raise ValueError(f"{type(self).__name__}: call reset(env, seed) before using {attr}")
        value = getattr(self.env, attr, None)
        if value is None:
            raise ValueError(f"{type(self).__name__}: the env {type(self.env).__name__} exposes "
                             f"no {attr!r} (model-based agents need UnknownObjectPoke-v0)")
        return value

    @property
    def belief(self) -> Any:
        """The env's belief (a ``poke_gym.belief.filter.BoundedParticleFilter``); read only.

        Taken from the unwrapped env's ``belief`` attribute, else its ``filter``.
        """
        if self.env is not None and getattr(self.env, "belief", None) is None \
                and getattr(self.env, "filter", None) is not None:
            return self.env.filter
        return self._unwrapped_attr("belief")

    @property
    def world(self) -> Any:
        """The env's simulator (a ``poke_gym.sim.PokeWorld``); read only."""
        return self._unwrapped_attr("world")
