"""The lift's force covariance split (along / across the force) and the survey's line of
action, against independent computations on shipped files."""

from __future__ import annotations

import numpy as np
import pytest

from poke_gym.logs import LiftConfig, align_push, lift_push, push_kinematics, read_push
from poke_gym.logs.planar import polygon_area_centroid
from poke_gym.logs.survey import line_of_action
from tests.test_logs import HEX, dense_boundary, plate_for, push_file


def _obs(cfg: LiftConfig) -> list:
    return lift_push(push_kinematics(align_push(read_push(HEX))), plate_for(HEX), cfg)


def test_default_force_error_is_isotropic() -> None:
    """force_perp_rel_std=None means the across-force error equals the along-force one."""
    a = _obs(LiftConfig(force_rel_std=0.2))
    b = _obs(LiftConfig(force_rel_std=0.2, force_perp_rel_std=0.2))
    assert len(a) == len(b) > 0
    for x, y in zip(a, b, strict=True):
        np.testing.assert_allclose(x.force_cov, y.force_cov, rtol=1e-13, atol=0)
        np.testing.assert_allclose(x.force_model_cov, y.force_model_cov, rtol=1e-13, atol=0)


@pytest.mark.parametrize("perp", [0.0, 0.05, 0.35])
def test_force_error_split_along_and_across(perp: float) -> None:
    """Changing only the across-force term changes the variance across the force (and the
    vertical one) by exactly (perp^2 - 0.2^2) |f|^2 and leaves the along-force variance and
    the along/across covariance as they were. The friction terms are model error
    (``force_model_cov``), as is everything of the force's covariance (upper bounds)."""
    iso, split = _obs(LiftConfig()), _obs(LiftConfig(force_perp_rel_std=perp))
    for x, y in zip(iso, split, strict=True):
        f = x.force[:2]
        fn2 = float(f @ f)
        u = f / np.sqrt(fn2)
        w = np.array([-u[1], u[0]])
        np.testing.assert_array_equal(x.force_cov, y.force_cov)
        cx, cy = x.force_model_cov[:2, :2], y.force_model_cov[:2, :2]
        expected = (perp**2 - 0.2**2) * fn2
        assert u @ cy @ u == pytest.approx(u @ cx @ u, rel=1e-12)
        assert u @ cy @ w == pytest.approx(u @ cx @ w, abs=1e-12 * fn2)
        assert w @ cy @ w - w @ cx @ w == pytest.approx(expected, rel=1e-9, abs=1e-12)
        dz = y.force_model_cov[2, 2] - x.force_model_cov[2, 2]
        assert dz == pytest.approx(expected, rel=1e-9, abs=1e-12)
        assert np.all(np.linalg.eigvalsh(y.force_model_cov) > 0)


def test_perp_rel_std_validated() -> None:
    with pytest.raises(ValueError, match="perp_rel_std"):
        LiftConfig(force_perp_rel_std=-0.1)
    with pytest.raises(ValueError, match="perp_rel_std"):
        LiftConfig(force_perp_rel_std=float("nan"))


def test_line_of_action_against_world_frame() -> None:
    """The centroid's signed distance from the force's line, computed in the world frame
    with a brute-force nearest boundary point, matches the body-frame computation."""
    path = push_file("hex", 100, "0.600", "0.349")  # nearly translating
    kin = push_kinematics(align_push(read_push(path)))
    plate = plate_for(path)
    idx = np.linspace(kin.t.size // 3, 2 * kin.t.size // 3, 6).astype(np.int64)
    off, ang = line_of_action(kin, idx, plate.outline)
    _, cen = polygon_area_centroid(plate.outline)
    for k, i in enumerate(idx):
        x, y, yaw = kin.pose[i]
        c, s = np.cos(yaw), np.sin(yaw)
        rot = np.array([[c, -s], [s, c]])
        world = plate.outline @ rot.T + [x, y]
        bd = dense_boundary(world)
        p = bd[np.argmin(np.linalg.norm(bd - kin.tip[i], axis=1))]
        u = kin.force[i] / np.linalg.norm(kin.force[i])
        d = rot @ cen + [x, y] - p
        assert off[k] == pytest.approx(u[0] * d[1] - u[1] * d[0], abs=5e-5)
        da = np.angle(np.exp(1j * (ang[k] - (np.arctan2(u[1], u[0]) - yaw))))
        assert abs(da) < 1e-9


def test_width_budget_nests_and_pads_by_the_filter_margin() -> None:
    """Wilks range inside the marginal extent inside the marginal interval, the searched edge
    points inside the extent; the joint region's range inside the joint interval; the padding
    is the filter's own marginal margin (``BeliefState.margin``) where nothing clips."""
    from poke_gym import PARAMETER_NAMES
    from training.fit_log import build_prior, run_filter, summarise, width_budget

    plate = plate_for(HEX)
    obs = lift_push(push_kinematics(align_push(read_push(HEX))), plate, LiftConfig(n_instants=2))
    filt, skipped = run_filter(obs, build_prior(plate, 0.983), 48, seed=3)
    assert not skipped
    iv, _ = summarise(filt, True, 0.95)
    joint, _ = summarise(filt, True, 0.95, joint=True)
    budget = width_budget(filt, iv, 0.95)
    margin = filt.belief().margin(0.95)
    for key in ("com_x", "com_y"):
        b = budget[key]
        (w0, w1), (e0, e1), (i0, i1) = b["wilks_range"], b["extent"], iv[key]
        assert i0 <= e0 <= w0 <= w1 <= e1 <= i1
        s0, s1 = b["edge_range"]  # searched (a headline parameter)
        assert e0 <= s0 <= s1 <= e1 and (e0 == s0 or e0 == w0) and (e1 == s1 or e1 == w1)
        r0, r1 = b["region_range"]
        assert joint[key][0] <= r0 <= w0 and w1 <= r1 <= joint[key][1]
        assert 1 <= b["wilks_particles"] <= b["region_particles"] <= 48
        lo_box, hi_box = filt.prior.com_box[0], filt.prior.com_box[1]
        j = list(PARAMETER_NAMES).index(key)
        if e0 - margin[j, 0] > lo_box[j - 1]:  # not clipped by the prior's support
            assert b["padding"][0] == pytest.approx(margin[j, 0], rel=1e-9)
        if e1 + margin[j, 1] < hi_box[j - 1]:
            assert b["padding"][1] == pytest.approx(margin[j, 1], rel=1e-9)
