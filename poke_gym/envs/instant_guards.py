"""Which moving instants of an experiment become observations: the env's refusals.

Each guard returns a (T,) keep mask over the block-averaged instants of one behaviour, from
what the robot measures (the tracker's rotations, the motion labels, the tip's contact and
its own commands). :func:`poke_gym.envs.experiment.result_observations` combines them as the
``label_filter`` of :func:`poke_gym.estimation.experiment_observations`. Each docstring gives
the failure it prevents, with the misfit measured before the guard existed.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

__all__ = ["clear_of", "command_changes", "moving_instants", "near", "steady", "unrocked",
           "untilted"]


def untilted(rot: NDArray[np.float64], labels: list[str | None], tilt: float,
              guard: int) -> NDArray[np.bool_]:
    """(T,) True where an instant is flat and no tilted or pivoting instant is near it.

    Parameters
    ----------
    rot : (T, 3, 3) measured world-from-marker rotations.
    labels : T motion labels.
    tilt : largest angle, rad, between an instant's body z axis (world) and the first one's.
    guard : half-width, samples, of the neighbourhood that must be free of bad instants.
    """
    z = rot[:, :, 2]
    cos = np.clip(z @ z[0], -1.0, 1.0)
    bad = (np.arccos(cos) > tilt) | np.array([lab == "pivoting" for lab in labels], dtype=bool)
    return ~near(bad, guard)


def near(mask: NDArray[np.bool_], guard: int) -> NDArray[np.bool_]:
    """(T,) True where ``mask`` is True within ``guard`` samples (``mask`` itself at 0)."""
    mask = np.asarray(mask, dtype=bool)
    if guard <= 0 or not np.any(mask):
        return mask.copy()
    c = np.concatenate([[0], np.cumsum(mask)])
    k = np.arange(len(mask))
    return c[np.minimum(k + guard + 1, len(mask))] - c[np.maximum(k - guard, 0)] > 0


def moving_instants(labels: list[str | None]) -> NDArray[np.bool_]:
    """(T,) True at translating and rotating instants."""
    return np.array([lab in ("translating", "rotating") for lab in labels], dtype=bool)


def unrocked(rot: NDArray[np.float64], labels: list[str | None], half_window: int,
              tol: float) -> NDArray[np.bool_]:
    """(T,) False for a moving instant whose fit window holds a tilt change above ``tol``.

    The world's vertical seen in the body frame (``rot[:, 2, :]``, unchanged by a turn about
    the vertical) is compared between the instant and every sample of its fit window. A
    rocking object (stick-slip at the force limit, an edge lifting and landing) moves its
    contact points back and forth faster than the fit resolves: the smoothed twist then
    says "sliding" while the friction at the table does not follow it (measured: a heavy
    box at the 15 N limit rocked by 1.6 degrees within one window; that instant excluded
    the true mass and mu by 2 delta-l = 61).

    Parameters
    ----------
    rot : (T, 3, 3) measured world-from-marker rotations.
    labels : T motion labels (None: refused).
    half_window : the fit's half-width, samples.
    tol : largest tilt change, rad.
    """
    n = len(labels)
    moving = moving_instants(labels)
    if half_window <= 0 or not np.any(moving):
        return np.ones(n, dtype=bool)
    up = rot[:, 2, :]
    keep = np.ones(n, dtype=bool)
    for i in np.flatnonzero(moving):
        lo, hi = max(i - half_window, 0), min(i + half_window + 1, n)
        cos = np.clip(up[lo:hi] @ up[i], -1.0, 1.0)
        keep[i] = float(np.arccos(cos.min())) <= tol
    return keep


def steady(labels: list[str | None], guard: int) -> NDArray[np.bool_]:
    """(T,) False for a moving instant with a start or stop of the motion within ``guard``
    samples: a resting instant, or a refused one in a run of refusals that touches a resting
    instant (the speed passing through the labeller's undecided band). The fit window
    smooths that acceleration step (measured: a slide's last instant underestimated a
    2.7 m/s^2 deceleration and excluded the true mass by 2 delta-l = 39, docs/env.md). True
    elsewhere (refusals between translating and rotating instants are no start or stop).

    Parameters
    ----------
    labels : T motion labels (None: refused).
    guard : half-width, samples (0: keep every instant).
    """
    n = len(labels)
    moving = moving_instants(labels)
    if guard <= 0 or not np.any(moving):
        return np.ones(n, dtype=bool)
    rest = np.array([lab == "stationary" for lab in labels], dtype=bool)
    i = 0
    while i < n:  # refusal runs next to rest are part of the start / stop
        if labels[i] is None:
            j = i
            while j < n and labels[j] is None:
                j += 1
            if (i > 0 and rest[i - 1]) or (j < n and rest[j]):
                rest[i:j] = True
            i = j
        else:
            i += 1
    return ~(moving & near(rest, guard))


def command_changes(controls: NDArray[np.float64], n_blocks: int, block: int, dt: float,
                    jump: float) -> NDArray[np.bool_]:
    """(n_blocks,) True for a block in which the tip's commanded acceleration jumps.

    The robot knows its own commands: the second difference of the commanded tip position
    over ``dt^2`` is the commanded acceleration, and a change of it by more than ``jump``
    (m/s^2) between consecutive steps marks a phase change. At the default 100 m/s^2 that
    is a jump of the commanded speed by more than 0.2 m/s in one 2 ms step: the target
    stopping at the end of an accelerating push, some leash corrections at the force limit;
    not the start of the 2 m/s^2 ramp, which the matched force averages consistently.
    Moving instants with such a change
    inside their fit window are dropped (the end of an accelerating push: the tip
    decelerates, the object slides on against it with a force the fit window blurs; one
    such instant excluded the true mass and mu by 2 delta-l = 56).

    Parameters
    ----------
    controls : (T, 3) commanded tip positions, one per simulation step, m.
    n_blocks : blocks of the averaged streams.
    block : samples per block.
    dt : simulation step, s.
    jump : smallest change of the commanded acceleration that counts, m/s^2.
    """
    c = np.asarray(controls, dtype=np.float64)
    out = np.zeros(n_blocks, dtype=bool)
    if len(c) < 4:
        return out
    acc = np.diff(c, n=2, axis=0) / dt ** 2  # acc[k]: the command's acceleration at step k + 1
    step = np.flatnonzero(np.linalg.norm(np.diff(acc, axis=0), axis=1) > jump) + 2
    blocks = step // max(int(block), 1)
    out[blocks[blocks < n_blocks]] = True
    return out


def clear_of(labels: list[str | None], bad: NDArray[np.bool_], guard: int
              ) -> NDArray[np.bool_]:
    """(T,) False for a moving instant with a ``bad`` sample within ``guard`` samples.

    The env's ``bad`` samples: those out of tip contact (a push's end, where the object
    slides on alone: the instant's single contact point and the sliding hull's twist do not
    hold across it; measured before the matched force, such instants excluded the truth by 2
    delta-l up to 69), and the blocks of a jump of the commanded tip speed
    (:func:`command_changes`).

    Parameters
    ----------
    labels : T motion labels (None: refused).
    bad : (T,) the samples to keep clear of.
    guard : half-width, samples (0: keep every instant).
    """
    if guard <= 0:
        return np.ones(len(labels), dtype=bool)
    return ~(moving_instants(labels) & near(bad, guard))
