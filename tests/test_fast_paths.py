"""The env step's faster paths (issue #5) against independent references.

Each rewrite for speed must give the numbers of the code it replaced: here the references are
the dense formulas, one-at-a-time loops or per-case calls written out in the test.
"""

from __future__ import annotations

import numpy as np
import pytest

from poke_gym.belief import evidence as evidence_module
from poke_gym.belief import wrench_gaussian
from poke_gym.belief.filter import BoundedParticleFilter
from poke_gym.belief.hull_generators import hull_generators
from poke_gym.belief.observation import Observation
from poke_gym.belief.particles import Prior, inertia_matrix
from poke_gym.estimation.kinematics import fit_filters
from poke_gym.sim.behaviours import Motion, Ray, _approach, _move, _push, push_steps
from poke_gym.sim.recorder import Recorder


def _spd(rng: np.random.Generator, n: int, scale: float) -> np.ndarray:
    a = rng.standard_normal((n, n))
    return a @ a.T * scale


def _prior() -> Prior:
    return Prior(com_box=(np.array([-0.03, -0.02, 0.01]), np.array([0.03, 0.02, 0.06])),
                 mass=(0.2, 2.0), mu=(0.1, 1.0))


def _observation(rng: np.random.Generator, motion: str = "translating",
                 model: bool = True) -> Observation:
    q, _ = np.linalg.qr(rng.standard_normal((3, 3)))
    q *= np.sign(np.linalg.det(q))
    extra = {}
    if model:
        extra = {"force_model_cov": _spd(rng, 3, 1e-3),
                 "kinematics_model_cov": _spd(rng, 6, 1e-2)}
    return Observation(
        position=rng.normal(0, 0.05, 3), rotation=q, velocity=rng.normal(0, 0.02, 3),
        omega=rng.normal(0, 0.5, 3), acceleration=rng.normal(0, 0.5, 3),
        alpha=rng.normal(0, 3.0, 3), kinematics_cov=_spd(rng, 6, 1e-3),
        contact_point=rng.normal(0, 0.05, 3), force=rng.normal(0, 2.0, 3),
        force_cov=_spd(rng, 3, 1e-3),
        footprint=np.array([[-0.03, -0.02], [0.03, -0.02], [0.03, 0.02], [-0.03, 0.02]]),
        motion=motion, contact_cov=_spd(rng, 3, 1e-6), twist_cov=_spd(rng, 6, 1e-6), **extra)


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _dense_cov(obs: Observation, m: float, cb: np.ndarray, ib: np.ndarray,
               floor: np.ndarray, model: bool) -> np.ndarray:
    """The wrench covariance written densely: J_f F J_f^T + J_k K J_k^T (+ the contact-point
    term and the floor), plus the model-error covariances mapped the same way."""
    rot = obs.rotation
    r = rot @ cb
    d = obs.contact_point - (obs.position + r)
    iw = rot @ ib @ rot.T
    jf = np.vstack([-np.eye(3), -_skew(d)])
    jk = np.block([[m * np.eye(3), -m * _skew(r)], [np.zeros((3, 3)), iw]])
    sf = _skew(obs.force)
    cov = jf @ obs.force_cov @ jf.T + jk @ obs.kinematics_cov @ jk.T
    cov[3:, 3:] += sf @ obs.contact_cov @ sf.T
    cov = 0.5 * (cov + cov.T) + np.diag(floor)
    if model:
        cov += jf @ obs.force_model_cov @ jf.T + jk @ obs.kinematics_model_cov @ jk.T
    return cov


@pytest.mark.parametrize("model", [False, True])
def test_structured_covariance_kernel_matches_the_dense_products(model):
    """The compiled covariance (sums over the Jacobians' structural non-zeros) equals the
    dense matrix products, with every covariance of the observation dense."""
    rng = np.random.default_rng(5)
    obs = _observation(rng, model=model)
    z = _prior().sample(64, rng)
    g = wrench_gaussian.gaussian_part(obs, z, 1e-2, 0.1)
    inertia = inertia_matrix(z)
    floor = wrench_gaussian.jitter_floor(obs, 1e-2, 0.1)
    for k in range(z.shape[0]):
        want = _dense_cov(obs, float(np.exp(z[k, 0])), z[k, 1:4], inertia[k], floor, model)
        np.testing.assert_allclose(g.cov[k], want, rtol=1e-10, atol=1e-14 * np.abs(want).max())
    noise = _dense_cov(obs, float(np.exp(z[0, 0])), z[0, 1:4], inertia[0], floor, False)
    want_norm = -0.5 * np.linalg.slogdet(2 * np.pi * noise)[1]
    assert g.log_norm[0] == pytest.approx(want_norm, rel=1e-12)


def test_batched_gaussian_parts_are_the_single_calls_bit_for_bit():
    rng = np.random.default_rng(6)
    history = [_observation(rng, "stationary", False), _observation(rng),
               _observation(rng, "rotating")]
    z = _prior().sample(50, rng)
    many = wrench_gaussian.gaussian_parts(history, z, 1e-2, 0.1)
    assert len(many) == len(history)
    for obs, got in zip(history, many, strict=True):
        want = wrench_gaussian.gaussian_part(obs, z, 1e-2, 0.1)
        for name in ("wrench", "cov", "com", "log_norm"):
            assert getattr(got, name).tobytes() == getattr(want, name).tobytes(), name


def test_the_whitener_refuses_every_non_finite_covariance():
    """_fused_cone_d2 relies on it instead of a finiteness pass over the covariances: a NaN
    or inf at any entry gives a non-zero status, and the fused path then declines."""
    from poke_gym.belief.nearest import active_set
    from poke_gym.belief.nearest import distance as lik

    rng = np.random.default_rng(7)
    base = _spd(rng, 6, 1.0) + np.eye(6)
    cases = []
    for bad in (np.nan, np.inf, -np.inf):
        for i in range(6):
            for j in range(6):
                c = base.copy()
                c[i, j] = bad
                cases.append(c)
    _, status = active_set.whitener_batch(np.array(cases), lik._SYMMETRY_RTOL,
                                          lik._SINGULAR_RTOL)
    assert np.all(status != 0)
    obs = _observation(rng)
    z = _prior().sample(4, rng)
    g = wrench_gaussian.gaussian_part(obs, z, 1e-2, 0.1)
    gen = hull_generators(obs)
    cov = g.cov.copy()
    cov[2, 1, 4] = np.nan
    mus = np.exp(z[:, 4])
    assert evidence_module._fused_cone_d2(gen.features, g.com, mus, g.wrench, cov) is None
    assert evidence_module._fused_cone_d2(gen.features, g.com, mus, g.wrench, g.cov) is not None


def test_features_whitened_in_one_pass_are_the_two_pass_bits():
    """The cone kernel forms and whitens each generator's wrench in registers; the two passes
    it replaced (the unit-normal wrenches into an array, ``tests.oracles.kernels_jit``, then
    ``whiten_cone``) give the same bits, overflow flag and scale."""
    from poke_gym.belief.nearest import cone_jit, linalg_jit
    from tests.oracles.kernels_jit import unit_wrenches_t

    rng = np.random.default_rng(13)
    m = 96
    pt = np.ascontiguousarray(rng.normal(0, 0.05, (5, m)))
    for limit in (1e12, 1e-3):  # no overflow, then overflow
        for _ in range(20):
            c, u = rng.normal(0, 0.05, 3), float(rng.uniform(0.1, 1.0))
            w = np.triu(rng.standard_normal((6, 6)))
            p = rng.normal(0, 1.0, 6)
            vt = np.empty((6, m))
            unit_wrenches_t(pt, c[0], c[1], c[2], u, vt)
            at1, t1, an1 = np.empty((6, m)), np.empty(6), np.empty(m)
            at2, t2, an2 = np.empty((6, m)), np.empty(6), np.empty(m)
            want = linalg_jit.whiten_cone(vt, p, w, at1, t1, an1, limit)
            got = cone_jit._whiten_features(pt, c[0], c[1], c[2], u, p, w, at2, t2, an2, limit)
            assert got == want
            assert t2.tobytes() == t1.tobytes()
            if not want[1]:
                assert at2.tobytes() == at1.tobytes() and an2.tobytes() == an1.tobytes()


def test_log_density_with_a_known_membership():
    prior = _prior()
    rng = np.random.default_rng(8)
    z = np.vstack([prior.sample(20, rng), prior.sample(5, rng) + 5.0])  # 5 outside
    inside = prior.contains(z)
    assert inside.sum() == 20
    assert np.array_equal(prior.log_density(z, inside=inside), prior.log_density(z))
    with pytest.raises(ValueError, match="inside must be"):
        prior.log_density(z, inside=inside[:3])


def test_the_filters_kept_log_prior_follows_the_particles():
    """The log prior the filter keeps with its particles equals a fresh computation after
    updates (resampling, moves), a recovery and a failed update."""
    rng = np.random.default_rng(9)
    f = BoundedParticleFilter(_prior(), 64, rng=np.random.default_rng(10))

    def fresh() -> np.ndarray:
        return f.prior.log_density(f.coordinates)

    for obs in (_observation(rng, "stationary", False), _observation(rng)):
        f.update(obs)
        assert f._log_prior().tobytes() == fresh().tobytes()
    f.rejuvenate()
    assert f._log_prior().tobytes() == fresh().tobytes()
    broken = _observation(rng)
    object.__setattr__(broken, "force", np.array([np.nan, 0.0, 0.0]))
    with pytest.raises(ValueError):
        f.update(broken)
    assert f._log_prior().tobytes() == fresh().tobytes()


def _fit_filters_one_by_one(t: np.ndarray, h: int, degree: int) -> np.ndarray:
    """The local fit's filters, each instant's pseudo-inverse computed on its own."""
    n, w = len(t), 2 * h + 1
    out = np.empty((n, 3, w))
    for i in range(n):
        s = int(np.clip(i - h, 0, n - w))
        dt = t[s:s + w] - t[i]
        scale = np.abs(dt).max()
        x = dt / scale
        p = np.linalg.pinv(x[:, None] ** np.arange(degree + 1)[None, :])
        out[i] = np.stack([p[0], p[1] / scale, 2.0 * p[2] / scale ** 2])
    return out


@pytest.mark.parametrize("regular", [True, False])
def test_fit_filters_shared_between_equal_windows_are_the_per_instant_ones(regular):
    rng = np.random.default_rng(11)
    t = 0.01 * np.arange(200) if regular else np.cumsum(rng.uniform(0.005, 0.015, 200))
    idx, filt = fit_filters(t, 5, 2)
    want = _fit_filters_one_by_one(t, 5, 2)
    assert filt.tobytes() == want.tobytes()
    assert idx.shape == (200, 11)


class _FakeRecorder:
    """Logs the commanded targets; the tip follows the target with a lag (deterministic).
    The commanding methods are the real Recorder's, over a fake step (``_advance``) and an
    unbounded actuator range."""

    step, step_to, run, run_until_force, clip, hold = (
        Recorder.step, Recorder.step_to, Recorder.run, Recorder.run_until_force,
        Recorder.clip, Recorder.hold)

    def __init__(self, start: np.ndarray, contact_after: int | None = None) -> None:
        self.data = type("D", (), {})()
        self.data.ctrl = self._ctrl = start.copy()
        self._lo, self._hi = np.full(3, -np.inf), np.full(3, np.inf)
        self._lo_f, self._hi_f = self._lo.tolist(), self._hi.tolist()
        self._tip = start.copy()
        self.targets: list[np.ndarray] = []
        self.contact_after = contact_after

    @property
    def tip_view(self) -> np.ndarray:
        return self._tip

    def tip(self) -> np.ndarray:
        return self._tip.copy()

    def _advance(self) -> tuple[np.ndarray, bool]:
        target = self._ctrl.copy()
        self.targets.append(target)
        self._tip += 0.7 * (target - self._tip)
        hit = self.contact_after is not None and len(self.targets) > self.contact_after
        return (np.array([0.0, 0.0, 5.0]) if hit else np.zeros(3)), hit


def _reference_loops(rec: _FakeRecorder, ray: Ray, goal: np.ndarray, speed: float,
                     dt: float, steps: np.ndarray) -> None:
    """The loops as they were, one target at a time."""
    start = rec.data.ctrl.copy()
    n = max(1, int(np.ceil(float(np.linalg.norm(goal - start)) / (speed * dt))))
    for k in range(1, n + 1):
        rec.step(start + (goal - start) * k / n)
    for _ in range(int(1.0 / dt)):
        if np.linalg.norm(rec.tip() - goal) < 0.002:
            break
        rec.step(goal)
    n = int(np.ceil(ray.reach / (speed * dt)))
    for k in range(1, n + 1):
        force, contact = rec.step(ray.start + ray.direction * speed * dt * k)
        if contact and np.linalg.norm(force) > 1.0:
            break
    target = rec.tip()
    for step in steps:
        target = target + ray.direction * step
        ahead = float((target - rec.tip()) @ ray.direction)
        if ahead > 1e-5:
            target = target - ray.direction * (ahead - 1e-5)
        rec.step(target)


@pytest.mark.parametrize("seed", [12, 13, 14])
@pytest.mark.parametrize("contact", [False, True])
def test_behaviour_loops_command_the_targets_of_one_at_a_time_loops(seed, contact):
    """_move, _approach and _push (targets formed at once, the push step hoisted) command
    the same bits as the loops they replaced; a speed and time step whose products round
    differently in another order, and a lead small enough for the push to be held back."""
    rng = np.random.default_rng(seed)
    speed, dt = 0.037, 0.0021
    start = rng.normal(0, 0.1, 3)
    goal = start + rng.normal(0, 0.05, 3)
    direction = rng.normal(0, 1, 3)
    ray = Ray(start=goal + 0.01, direction=direction / np.linalg.norm(direction), reach=0.05,
              safe_z=0.2)
    n_move = max(1, int(np.ceil(float(np.linalg.norm(goal - start)) / (speed * dt))))
    after = n_move + 40 if contact else None
    steps = push_steps("slide", Motion(push_speed=speed), dt)  # steady, then speeding up
    want = _FakeRecorder(start, contact_after=after)
    _reference_loops(want, ray, goal, speed, dt, steps)
    got = _FakeRecorder(start, contact_after=after)
    _move(got, goal, speed, dt)
    _approach(got, ray, speed, dt, 1.0)
    _push(got, ray, steps, 1e-5)
    assert len(got.targets) == len(want.targets) > n_move + 300
    assert np.array(got.targets).tobytes() == np.array(want.targets).tobytes()


def test_observation_equality_is_field_by_field() -> None:
    """Two observations built from the same numbers are equal (arrays compared element-wise,
    as gymnasium's determinism check compares the env's info); one changed bit is not."""
    a = _observation(np.random.default_rng(3))
    b = _observation(np.random.default_rng(3))
    assert a == b and not (a != b)
    force = a.force.copy()
    force[0] = np.nextafter(force[0], np.inf)
    c = Observation(**{**{f: getattr(a, f) for f in a.__dataclass_fields__}, "force": force})
    assert a != c
    assert a != "not an observation"
