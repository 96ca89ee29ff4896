"""The public path of the nearest-point likelihood bounds (:mod:`poke_gym.belief.nearest`).

:func:`hull_mahalanobis` and :func:`cone_mahalanobis` live in
:mod:`poke_gym.belief.nearest.distance`; this module names them where the documentation and
outside code call them.
"""

from poke_gym.belief.nearest import cone_mahalanobis, hull_mahalanobis

__all__ = ["cone_mahalanobis", "hull_mahalanobis"]
