"""The Gymnasium environment ``UnknownObjectPoke-v0`` (see docs/env.md).

The env class is in :mod:`poke_gym.envs.poke_v0`, its settings in :mod:`poke_gym.envs.config`;
it is registered with gymnasium when ``poke_gym`` is imported. This package imports mujoco
and gymnasium.
"""

from poke_gym.envs.config import EnvConfig
from poke_gym.envs.poke_v0 import UnknownObjectPokeEnv

__all__ = ["EnvConfig", "UnknownObjectPokeEnv"]
