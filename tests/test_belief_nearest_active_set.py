"""Warm-started Lawson-Hanson solves (``active_set.cone_nearest(start=...)``, the filter's
moves): the same answers as cold solves, with scipy.optimize.nnls as the independent oracle."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import nnls

from poke_gym.belief.nearest import active_set


def _problems(rng: np.random.Generator, n: int, m: int, inside: bool
              ) -> tuple[np.ndarray, np.ndarray]:
    """n cone problems (generators (n, m, 6), targets (n, 6)): the target a positive
    combination of the generators (inside, d2 = 0) or pushed out along a direction every
    generator points away from (outside, a unique nearest point)."""
    pts = rng.normal(size=(n, m, 6))
    pts[:, :, 2] = np.abs(pts[:, :, 2]) + 0.2  # a pointed cone around +z
    target = np.einsum("nm,nmd->nd", rng.uniform(0.0, 1.0, (n, m)), pts) / m
    if not inside:
        target[:, 2] = -np.abs(target[:, 2]) - rng.uniform(0.1, 1.0, n)
        target[:, :2] += rng.normal(scale=2.0, size=(n, 2))
    return pts, target


def _oracle(pts: np.ndarray, target: np.ndarray) -> np.ndarray:
    return np.array([nnls(pts[i].T, target[i])[1] ** 2 for i in range(len(target))])


def _scale(pts: np.ndarray, target: np.ndarray) -> np.ndarray:
    return np.maximum(np.sum(target**2, axis=1), np.max(np.sum(pts**2, axis=2), axis=1))


def _wrong_sets(rng: np.random.Generator, n: int, m: int) -> np.ndarray:
    """Guesses of every kind: random sets, partial sets, repeated and out-of-range indices."""
    out = np.full((n, 6), -1, dtype=np.int64)
    for i in range(n):
        kind = i % 4
        if kind == 0:
            out[i] = rng.choice(m, 6, replace=False)
        elif kind == 1:
            out[i, :3] = rng.choice(m, 3, replace=False)
        elif kind == 2:
            out[i, :4] = [1, 1, 2, 3]  # repeated: invalid, a cold start
        else:
            out[i, :2] = [0, m + 5]  # out of range: invalid, a cold start
    return out


@pytest.mark.parametrize("inside", [False, True])
@pytest.mark.parametrize("m", [20, 128])
def test_warm_start_equals_cold_solve_and_scipy_nnls(inside, m):
    rng = np.random.default_rng(7 + m + inside)
    pts, target = _problems(rng, 60, m, inside)
    want = _oracle(pts, target)
    scale = _scale(pts, target)
    cold = active_set.cone_nearest(pts, target)
    assert cold.ok.all()
    np.testing.assert_allclose(cold.d2, want, rtol=1e-9, atol=1e-12 * scale.max())
    assert inside == bool(np.all(want < 1e-18 * scale))
    # from its own final set: the same set, the same bits
    again = active_set.cone_nearest(pts, target, start=cold.active)
    assert again.ok.all()
    assert np.array_equal(again.d2, cold.d2) and np.array_equal(again.weights, cold.weights)
    assert np.array_equal(again.active, cold.active)
    # from wrong, partial and invalid guesses: still the certified optimum
    wrong = active_set.cone_nearest(pts, target, start=_wrong_sets(rng, 60, m))
    assert wrong.ok.all()
    np.testing.assert_allclose(wrong.d2, want, rtol=1e-9, atol=1e-12 * scale.max())
    assert np.all(wrong.weights >= 0.0)
    same = np.all(wrong.active == cold.active, axis=1)
    assert np.array_equal(wrong.d2[same], cold.d2[same])  # same final set: same bits
    assert np.array_equal(wrong.weights[same], cold.weights[same])
    if not inside:  # a unique optimum: every guess ends on the cold solve's set
        assert same.all()
    # the reported sets are sorted, valid and carry all the weight
    for i in range(60):
        s = wrong.active[i][wrong.active[i] >= 0]
        assert np.all(np.diff(s) > 0) and np.all(s < m)
        assert np.count_nonzero(wrong.weights[i]) == s.size
        assert np.all(wrong.weights[i, s] > 0.0)


def test_warm_start_shape_is_checked():
    rng = np.random.default_rng(3)
    pts, target = _problems(rng, 4, 10, False)
    with pytest.raises(ValueError, match="start must be"):
        active_set.cone_nearest(pts, target, start=np.zeros((4, 5), dtype=np.int64))


def test_filter_moves_give_the_same_bits_with_and_without_warm_starts(monkeypatch):
    """The filter's warm starts are a hint only: a seeded run with every move solve started
    cold ends with the same particles, log-likelihoods and intervals, bit for bit (the
    interior cases end on different active sets, but at d2 ~ 1e-25 that does not reach the
    log-likelihood; the others have a unique optimum)."""
    import poke_gym.belief.maintenance as maintenance_module
    from tests.test_belief_filter import _run

    real = maintenance_module.score_history
    calls = {"warm": 0}

    def counted(*args, **kwargs):
        calls["warm"] += bool(np.any(args[7] >= 0))  # the sets the moves pass
        return real(*args, **kwargs)

    def cold(*args, **kwargs):
        args = list(args)
        args[7] = np.full_like(args[7], -1)  # an empty set is no guess: cold starts
        return real(*args, **kwargs)

    runs = []
    for fn in (counted, cold):
        monkeypatch.setattr(maintenance_module, "score_history", fn)
        _, obs, f = _run(41, 256, 6)
        for o in obs:
            f.update(o)
        runs.append((f.coordinates, f.log_lik, f.interval_array()))
    assert calls["warm"] > 0  # the warm starts were used
    (za, la, ia), (zb, lb, ib) = runs
    assert np.array_equal(za, zb) and np.array_equal(la, lb) and np.array_equal(ia, ib)
