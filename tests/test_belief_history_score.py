"""The moves' compiled history scoring against the observation-by-observation loop."""

from __future__ import annotations

import numpy as np
import pytest

from poke_gym.belief import history_score
from poke_gym.belief.evidence import compute_evidence, profile_log_lik_warm
from poke_gym.belief.history_score import HistoryStack, score_history
from poke_gym.belief.nearest import distance as _dist
from poke_gym.belief.particles import inertia_matrix
from poke_gym.belief.wrench_gaussian import (
    Gaussian,
    StackedInputs,
    gaussian_parts,
    gaussian_stack,
)
from tests.test_belief_filter import _run
from tests.test_belief_nearest import count_calls


def _loop(f, zv, thr, w, order, sets):
    """The reference: each observation in turn, the alive proposals solved by
    ``profile_log_lik_warm`` with the Gaussian parts of ``gaussian_parts``."""
    jitter, length = f._ev_args()
    gauss = gaussian_parts(f.history, zv, jitter, length, inertia=inertia_matrix(zv))
    per = np.column_stack([g.log_norm for g in gauss])
    bound = per @ w
    alive = bound > thr
    for t in order:
        rows = np.flatnonzero(alive)
        if rows.size == 0:
            break
        g = gauss[t]
        sub = Gaussian(wrench=g.wrench[rows], cov=g.cov[rows], com=g.com[rows],
                       log_norm=g.log_norm[rows])
        loglik, d2, act = profile_log_lik_warm(f.history[t], zv[rows], jitter, length,
                                               generators=f._gens[t], gaussian=sub,
                                               start=sets[rows, t])
        sets[rows, t] = act
        per[rows, t] = loglik
        bound[rows] -= 0.5 * w[t] * d2
        alive[rows] = bound[rows] > thr[rows]
    return per, alive


def _case(seed: int, n: int = 96, k: int = 5):
    _, obs, f = _run(seed, n, k)
    for o in obs:
        f.update(o)
    rng = np.random.default_rng(seed)
    z = f.coordinates
    zp = z + 0.05 * rng.normal(size=z.shape) * np.std(z, axis=0)
    zp = zp[f.prior.contains(zp)]
    w = rng.uniform(0.5, 1.0, len(obs))
    full = np.column_stack([compute_evidence(o, zp, t, *f._ev_args()).log_lik_max
                            for t, o in enumerate(f.history)]) @ w
    thr = np.quantile(full, 0.4) + rng.normal(size=zp.shape[0])
    order = rng.permutation(len(obs))
    sets = f._active[rng.integers(0, n, zp.shape[0])]
    return f, zp, thr, w, order, sets, full


def _both(f, zp, thr, w, order, sets):
    stack = HistoryStack.of(f.history, f._gens, *f._ev_args())
    a_sets, b_sets = sets.copy(), sets.copy()
    a = score_history(stack, f.history, f._gens, zp, thr, w, order, a_sets, *f._ev_args())
    b = _loop(f, zp, thr, w, order, b_sets)
    return a, b, a_sets, b_sets


@pytest.mark.parametrize("seed", [60, 61])
def test_score_history_gives_the_loops_bits(seed):
    f, zp, thr, w, order, sets, full = _case(seed)
    (pa, aa), (pb, ab), sa, sb = _both(f, zp, thr, w, order, sets)
    assert np.array_equal(aa, ab) and pa.tobytes() == pb.tobytes()
    assert np.array_equal(sa, sb)
    assert np.array_equal(aa, full > thr)  # early rejection is exact
    assert 0 < aa.sum() < aa.size


@pytest.mark.parametrize("path", ["uncertified", "general"])
def test_score_history_hands_back_the_cases_the_kernel_leaves(monkeypatch, path):
    """Cases the fused kernel does not certify (the iteration cap cut to 1) and whole
    observations for the general path (every warm index refused) are finished in Python,
    with the same bits as the loop."""
    f, zp, thr, w, order, sets, full = _case(62)
    seen = count_calls(monkeypatch, history_score, "_finish_uncertified")
    if path == "uncertified":
        monkeypatch.setattr(_dist, "_MAX_MAJOR", 1)
    else:
        monkeypatch.setattr(history_score, "_MAX_WARM_INDEX", 0)
    (pa, aa), (pb, ab), sa, sb = _both(f, zp, thr, w, order, sets)
    assert np.array_equal(aa, ab) and pa.tobytes() == pb.tobytes()
    assert np.array_equal(sa, sb)
    assert bool(seen) == (path == "uncertified")


def test_stack_follows_the_history():
    """A stack extends over the observations it lacks, is rebuilt for another history or
    other floors, and its Gaussian parts are gaussian_parts' bits."""
    _, obs, f = _run(63, 32, 4)
    for o in obs[:2]:
        f.update(o)
    jitter, length = f._ev_args()
    stack = HistoryStack.of(f.history, f._gens, jitter, length)
    for o in obs[2:]:
        f.update(o)
    grown = stack.updated(f.history, f._gens, jitter, length)
    assert stack.covers(f.history, (jitter, length)) == 2
    assert grown.covers(f.history, (jitter, length)) == 4 and grown.offsets[-1] == sum(
        g.features.shape[0] for g in f._gens)
    assert grown.updated(f.history, f._gens, jitter, length) is grown
    assert grown.covers(f.history[::-1], (jitter, length)) == -1
    assert grown.covers(f.history, (2 * jitter, length)) == -1
    fresh = HistoryStack.of(f.history, f._gens, jitter, length)
    for a, b in zip(grown.inputs.arrays, fresh.inputs.arrays, strict=True):
        assert np.array_equal(a, b)
    z = f.coordinates
    wrench, cov, com, log_norm = gaussian_stack(grown.inputs, z)
    for t, g in enumerate(gaussian_parts(f.history, z, jitter, length)):
        for x, y in ((wrench[t], g.wrench), (cov[t], g.cov), (com[t], g.com),
                     (log_norm[t], g.log_norm)):
            assert x.tobytes() == y.tobytes()
    assert len(StackedInputs.of(f.history, jitter, length)) == 4
