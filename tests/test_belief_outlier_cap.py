"""The outlier cap (``Observation.d2_cap``): every path that scores a particle counts an
observation's squared distance at most the cap.

The oracle is the uncapped evidence (``compute_evidence`` on the same observation without a
cap, itself checked against other solvers in ``test_belief_nearest.py``) with the cap applied
by hand: ``log_norm - min(d2, cap) / 2``.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from poke_gym.belief import history_score
from poke_gym.belief.evidence import compute_evidence, profile_log_lik
from poke_gym.belief.history_score import HistoryStack, score_history
from poke_gym.belief.hull_generators import hull_generators
from poke_gym.belief.nearest import distance as _dist
from poke_gym.belief.particles import to_physical
from poke_gym.belief.rules.interval import _cell_log_likelihoods
from poke_gym.envs.experiment import ExperimentConfig, model_error_split
from tests.test_belief_filter import _run
from tests.test_belief_history_score import _case
from tests.test_belief_nearest import count_calls


def _by_hand(obs, z, t, args, cap):
    """(n,) the capped log-likelihood from the uncapped evidence."""
    raw = compute_evidence(replace(obs, d2_cap=float("inf")), z, t, *args)
    return raw.log_norm - 0.5 * np.minimum(raw.d2_min, cap), raw.d2_min


def test_an_observation_counts_its_distance_at_most_the_cap():
    _, obs, f = _run(60, 64, 5)
    z, args = f.coordinates, f._ev_args()
    bound = 0
    for t, o in enumerate(obs):
        d2 = compute_evidence(o, z, t, *args).d2_min
        cap = max(float(np.median(d2)), 0.5)  # binds for about half of the particles
        oc = replace(o, d2_cap=cap)
        want, raw = _by_hand(o, z, t, args, cap)
        bound += int(np.sum(raw > cap))
        ev = compute_evidence(oc, z, t, *args)
        assert np.array_equal(ev.d2_min, raw) and ev.d2_cap == cap  # the distance itself
        np.testing.assert_allclose(ev.log_lik_max, want, rtol=0, atol=1e-12)
        ll, d2_fast = profile_log_lik(oc, z, *args, generators=hull_generators(oc))
        np.testing.assert_allclose(ll, want, rtol=0, atol=1e-9)
        assert np.all(ll >= ev.log_norm - 0.5 * cap - 1e-12)
    assert bound > 0  # the cap did bind


@pytest.mark.parametrize("seed, path", [(60, "fused"), (61, "fused"), (62, "uncertified"),
                                        (62, "general")])
def test_history_scoring_counts_the_cap_and_its_early_rejection_stays_exact(
        seed, path, monkeypatch):
    """The compiled loop, and the cases it hands back (the iteration cap cut to 1: finished
    by ``_finish_uncertified``; every warm index refused: the general path)."""
    f, zp, thr, w, order, sets, _ = _case(seed)
    seen = count_calls(monkeypatch, history_score, "_finish_uncertified")
    if path == "uncertified":
        monkeypatch.setattr(_dist, "_MAX_MAJOR", 1)
    elif path == "general":
        monkeypatch.setattr(history_score, "_MAX_WARM_INDEX", 0)
    args = f._ev_args()
    raw = np.column_stack([compute_evidence(o, zp, t, *args).d2_min
                           for t, o in enumerate(f.history)])
    cap = float(np.quantile(raw, 0.7))
    hist = [replace(o, d2_cap=cap) for o in f.history]
    per_hand = np.column_stack([_by_hand(o, zp, t, args, cap)[0] for t, o in enumerate(hist)])
    full = per_hand @ w
    thr = np.quantile(full, 0.4) + np.random.default_rng(seed).normal(size=zp.shape[0])
    stack = HistoryStack.of(hist, f._gens, *args)
    per, alive = score_history(stack, hist, f._gens, zp, thr, w, order, sets.copy(), *args)
    assert np.array_equal(alive, full > thr)  # exact early rejection under the cap
    assert 0 < alive.sum() < alive.size
    np.testing.assert_allclose(per[alive], per_hand[alive], rtol=0, atol=1e-9)
    assert np.any(raw[alive] > cap)  # some alive proposal had a capped distance
    assert bool(seen) == (path == "uncertified")


def test_the_interval_rules_bounds_count_the_cap():
    """``_cell_log_likelihoods`` (the interval rule's bounds over a normal-force cell): with a
    cap, each bound is the uncapped one raised to ``log_norm - cap / 2`` where it is lower."""
    _, obs, f = _run(64, 48, 3)
    z, args = f.coordinates, f._ev_args()
    ev = compute_evidence(replace(obs[1], d2_cap=float("inf")), z, 1, *args)
    n_hat = float(np.median(ev.wrench[:, 2]))
    lmin_u, lmax_u = _cell_log_likelihoods(ev, 0.8 * n_hat, 1.2 * n_hat, n_hat, 1.0, False)
    cap = float(np.median(2 * (ev.log_norm - lmin_u)))  # binds for the far vertices of half
    lmin_c, lmax_c = _cell_log_likelihoods(replace(ev, d2_cap=cap), 0.8 * n_hat, 1.2 * n_hat,
                                           n_hat, 1.0, False)
    floor = ev.log_norm - 0.5 * cap
    np.testing.assert_allclose(lmax_c, np.maximum(lmax_u, floor), rtol=0, atol=1e-12)
    np.testing.assert_allclose(lmin_c, np.minimum(np.maximum(lmin_u, floor), lmax_c), rtol=0,
                               atol=1e-12)
    assert np.any(lmin_c > lmin_u)


def test_the_filter_scores_points_with_the_capped_likelihood():
    _, obs, f = _run(61, 64, 5)
    cap = 2.0
    for o in obs:
        f.update(replace(o, d2_cap=cap))
    z = f.coordinates[:20]
    want = sum(_by_hand(o, z, t, f._ev_args(), cap)[0] for t, o in enumerate(f.history))
    np.testing.assert_allclose(f.log_lik_at(to_physical(z)), want, rtol=0, atol=1e-8)


def test_the_cap_travels_from_the_experiment_config_and_is_checked():
    _, obs, _ = _run(62, 16, 2)
    for o in obs:
        assert model_error_split(o, ExperimentConfig(d2_cap=6.0)).d2_cap == 6.0
        assert model_error_split(o, ExperimentConfig()).d2_cap == ExperimentConfig().d2_cap
        assert model_error_split(o, ExperimentConfig(d2_cap=np.inf)).d2_cap == np.inf
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ValueError, match="d2_cap"):
            ExperimentConfig(d2_cap=bad)
        with pytest.raises(ValueError, match="d2_cap"):
            replace(obs[0], d2_cap=bad)


def test_a_saved_filter_keeps_its_observations_caps(tmp_path):
    from poke_gym.belief.filter import BoundedParticleFilter

    _, obs, f = _run(63, 32, 3)
    for t, o in enumerate(obs):
        f.update(replace(o, d2_cap=3.0 + t))
    f.save(tmp_path / "f.npz")
    g = BoundedParticleFilter.load(tmp_path / "f.npz", prior=f.prior)
    assert [o.d2_cap for o in g.history] == [3.0, 4.0, 5.0]
    assert all(o.d2_cap == np.inf for o in BoundedParticleFilter.load(
        _without_caps(tmp_path / "f.npz"), prior=f.prior).history)
    z = f.coordinates
    assert np.array_equal(g.log_lik_at(to_physical(z)), f.log_lik_at(to_physical(z)))


def _without_caps(path):
    """A copy of a saved filter without the caps in its meta (an older file format)."""
    import json

    data = dict(np.load(path, allow_pickle=False))
    meta = json.loads(str(data["meta"]))
    del meta["d2_caps"]
    data["meta"] = np.array(json.dumps(meta))
    out = path.with_name("old.npz")
    np.savez(out, **data)
    return out
