"""The env's observation vector: a fixed-size float32 summary of the belief.

Its layout is :data:`LAYOUT`: named blocks of floats in order (every entry clipped to
``[-OBS_BOUND, OBS_BOUND]``); :func:`belief_vector` assembles the blocks by name and the env
card's observation table is rendered from the same tuple
(:func:`poke_gym.envs.card.observation_table`). ``OBS_SLICES[name]`` indexes a block.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from poke_gym import PARAMETER_NAMES
from poke_gym.geometry import GeometrySummary


@dataclass(frozen=True)
class Block:
    """One named run of the observation vector.

    Attributes
    ----------
    name : key of the block (``OBS_SLICES``).
    size : number of floats.
    meaning : what the floats are (one line of the env card).
    units : their units (``-`` dimensionless, ``dm`` decimetres, ``rad``, ``0 / 1`` a flag).
    """

    name: str
    size: int
    meaning: str
    units: str


_N = len(PARAMETER_NAMES)
LAYOUT: tuple[Block, ...] = (
    Block("width_ratios", _N, "interval width over the prior's, per parameter (1: nothing "
          "learned)", "-"),
    Block("lower", _N, "interval lower ends, normalised: (lo - prior lo) / prior width", "-"),
    Block("upper", _N, "interval upper ends, normalised the same way", "-"),
    Block("outer_offsets", 6, "outer bound's support along +x, -x, +y, -y, +z, -z (marker "
          "frame)", "dm"),
    Block("inner_offsets", 6, "inner hull's support along the same axes (0 while unknown)", "dm"),
    Block("inner_over_outer", 1, "inner volume over outer volume", "-"),
    Block("outer_over_reset", 1, "outer volume over the outer volume at reset", "-"),
    Block("observations", 1, "observations of the last experiment over the per-experiment "
          "maximum", "-"),
    Block("motions", 3, "fractions of those that were stationary, translating, rotating", "-"),
    Block("contact", 1, "the last experiment detected contact", "0 / 1"),
    Block("displacement", 1, "marker displacement during the last experiment", "dm"),
    Block("rotation", 1, "marker rotation during the last experiment", "rad"),
    Block("last_action", 1, "(last action + 1) over the number of actions (0 before the "
          "first)", "-"),
    Block("progress", 1, "experiments done over the budget", "-"),
    Block("ess", 1, "effective sample size over the particle count", "-"),
    Block("degenerate", 1, "the filter's degeneracy flag", "0 / 1"),
    Block("recentred", 1, "the last experiment was recentred first", "0 / 1"),
    Block("particles", 1, "log10 of the particle count over 4", "-"),
)
"""The observation's blocks, in order (parameters in ``PARAMETER_NAMES`` order)."""


def _slices(layout: tuple[Block, ...]) -> dict[str, slice]:
    ends = np.cumsum([b.size for b in layout])
    return {b.name: slice(int(e) - b.size, int(e)) for b, e in zip(layout, ends, strict=True)}


OBS_SLICES: dict[str, slice] = _slices(LAYOUT)
"""Index range of each block of :data:`LAYOUT`."""
OBS_SIZE: int = sum(b.size for b in LAYOUT)
"""Length of the observation vector."""
OBS_BOUND: float = 10.0
"""Every entry is clipped to [-OBS_BOUND, OBS_BOUND]."""
_AXES = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
_CASES = ("stationary", "translating", "rotating")


@dataclass(frozen=True)
class Outcome:
    """What the last experiment gave, for the observation vector.

    Attributes
    ----------
    n_observations : observations produced.
    max_observations : the per-experiment maximum.
    motions : motion case of each observation.
    contact : the approach detected contact.
    displacement : measured marker displacement, m.
    rotation : measured marker rotation angle, rad.
    action : the behaviour index, or -1 before the first experiment.
    recentred : the object was moved back to the workspace centre first.
    """

    n_observations: int = 0
    max_observations: int = 1
    motions: tuple[str, ...] = ()
    contact: bool = False
    displacement: float = 0.0
    rotation: float = 0.0
    action: int = -1
    recentred: bool = False


def axis_offsets(directions: NDArray[np.float64], offsets: NDArray[np.float64]
                 ) -> NDArray[np.float64]:
    """Support offsets along the six marker-frame axes, from the bounds' direction set.

    Parameters
    ----------
    directions : (d, 3) unit directions, marker frame (they include the six axes).
    offsets : (d,) support offsets, m (``-inf`` entries become 0).

    Returns
    -------
    (6,) offsets along +x, -x, +y, -y, +z, -z, m.
    """
    idx = np.argmax(directions @ _AXES.T, axis=0)
    out = np.asarray(offsets, dtype=np.float64)[idx]
    return np.where(np.isfinite(out), out, 0.0)


def belief_vector(
    intervals: NDArray[np.float64],
    support: NDArray[np.float64],
    geometry: GeometrySummary,
    directions: NDArray[np.float64],
    outer_volume0: float,
    outcome: Outcome,
    n_actions: int,
    step_fraction: float,
    ess_fraction: float,
    degenerate: bool,
    n_particles: int,
) -> NDArray[np.float32]:
    """Assemble the observation vector (blocks of :data:`LAYOUT`).

    Parameters
    ----------
    intervals : (11, 2) credal intervals, ``PARAMETER_NAMES`` order, physical units.
    support : (11, 2) the prior's range of each parameter, same units.
    geometry : the bounds' summary (``GeometryBounds.summary()``; volumes m^3, offsets m).
    directions : (d, 3) the bounds' unit directions, marker frame.
    outer_volume0 : outer volume at reset, m^3 (> 0).
    outcome : the last experiment's outcome.
    n_actions : number of behaviours.
    step_fraction : experiments done over the budget.
    ess_fraction : effective sample size over the particle count.
    degenerate : the filter's degeneracy flag.
    n_particles : particle count.

    Returns
    -------
    (OBS_SIZE,) float32, finite.

    Raises
    ------
    ValueError
        If an input that should be finite is not (never passed on as NaN).
    """
    iv = np.asarray(intervals, dtype=np.float64)
    sup = np.asarray(support, dtype=np.float64)
    if iv.shape != (_N, 2) or sup.shape != (_N, 2):
        raise ValueError(f"belief_vector: intervals and support must be ({_N}, 2)")
    if not (np.all(np.isfinite(iv)) and np.all(np.isfinite(sup))):
        raise ValueError("belief_vector: intervals or support contain NaN or inf")
    width = np.maximum(sup[:, 1] - sup[:, 0], 1e-300)
    outer_v, inner_v = float(geometry.outer_volume), float(geometry.inner_volume)
    blocks = {
        "width_ratios": (iv[:, 1] - iv[:, 0]) / width,
        "lower": (iv[:, 0] - sup[:, 0]) / width,
        "upper": (iv[:, 1] - sup[:, 0]) / width,
        "outer_offsets": 10.0 * axis_offsets(directions, np.asarray(geometry.outer_offsets)),
        "inner_offsets": 10.0 * axis_offsets(directions, np.asarray(geometry.inner_offsets)),
        "inner_over_outer": inner_v / outer_v if outer_v > 0 else 0.0,
        "outer_over_reset": outer_v / max(outer_volume0, 1e-300),
        "observations": outcome.n_observations / max(outcome.max_observations, 1),
        "motions": [outcome.motions.count(c) / max(outcome.n_observations, 1) for c in _CASES],
        "contact": float(outcome.contact),
        "displacement": 10.0 * outcome.displacement,
        "rotation": outcome.rotation,
        "last_action": (outcome.action + 1) / max(n_actions, 1),
        "progress": step_fraction,
        "ess": ess_fraction,
        "degenerate": float(degenerate),
        "recentred": float(outcome.recentred),
        "particles": np.log10(max(n_particles, 1)) / 4.0,
    }
    parts = [np.asarray(blocks[b.name], dtype=np.float64).ravel() for b in LAYOUT]
    if [len(p) for p in parts] != [b.size for b in LAYOUT]:
        raise ValueError("belief_vector: a block does not have its layout's size")
    vec = np.concatenate(parts)
    if vec.shape != (OBS_SIZE,) or not np.all(np.isfinite(vec)):
        raise ValueError("belief_vector: the summary is not finite")
    return np.clip(vec, -OBS_BOUND, OBS_BOUND).astype(np.float32)
