"""First-order uncertainty (study.geometry.uncertainty) against SciPy's quantiles, finite differences and seeded
Monte Carlo of the estimators themselves."""
import math

import numpy as np
import pytest
from scipy import stats

from study.geometry.calibration import calibrate, view_terms
from study.geometry.camera import C1, C2, Intrinsics, look_at, project_world, rectangle_corners
from study.geometry.pose import line_direction, rotation_from_rectangle
from study.geometry.sensitivity import direction_jacobian
from study.geometry.so3 import angle_between_deg, angle_deg, exp
from study.geometry.uncertainty import (angle_bound, chi2_quantile, closed_form_uncertainty, distinct_pose_groups,
                                        line_direction_uncertainty, normal_quantile, numeric_cov,
                                        relative_rotation_cov, rotation_uncertainty, t_quantile,
                                        translation_from_rectangle, vanishing_point_jacobian)
from study.world.sampling import ViewSampling, sample_rectangle_views

A, B = 300.0, 200.0
SQUARE = Intrinsics(2400.0, 2400.0, 367.4, 285.2)


def _views(n, K=C1, seed=1):
    rng = np.random.default_rng(seed)
    R, t = sample_rectangle_views(rng, n, K, (768, 576), A, B, ViewSampling(distance_mm=(2600.0, 4200.0),
                                                                          roll_deg=(-180.0, 180.0)))
    return R, t, project_world(rectangle_corners(A, B), R, t, K)


def test_quantiles_match_scipy():
    for p in (0.6, 0.9, 0.975, 0.999):
        assert normal_quantile(p) == pytest.approx(stats.norm.ppf(p), abs=1e-9)
        for nu in (1, 2, 3, 4, 7, 30, 200):
            assert t_quantile(p, nu) == pytest.approx(stats.t.ppf(p, nu), rel=1e-8)
        for k in (0.7, 1, 2, 2.5, 3, 10, 57.3):
            assert chi2_quantile(p, k) == pytest.approx(stats.chi2.ppf(p, k), rel=1e-8)
    assert t_quantile(0.975, 3.9) == pytest.approx(stats.t.ppf(0.975, 3))  # rounded down: conservative
    assert t_quantile(0.975, math.inf) == pytest.approx(1.959963984540054)


def test_angle_bound_holds_its_level():
    rng = np.random.default_rng(0)
    for lam in ([1.0, 1.0, 1.0], [4.0, 1.0, 0.01], [1.0, 0.0, 0.0], [2.0, 1.0]):
        cov = np.diag(lam)
        d = rng.multivariate_normal(np.zeros(len(lam)), cov, 200000)
        frac = np.mean(np.linalg.norm(d, axis=1) <= angle_bound(cov))
        assert abs(frac - 0.95) < 0.006, (lam, frac)


def test_vanishing_points_and_their_jacobian():
    _, _, uv = _views(6)
    vp, J = vanishing_point_jacobian(uv)
    t = view_terms(uv)
    assert np.allclose(vp, np.concatenate([t.vp_h, t.vp_v], -1), rtol=1e-9)
    h = 1e-4
    for k in range(8):
        d = np.zeros(8)
        d[k] = h
        d = d.reshape(4, 2)
        fd = (vanishing_point_jacobian(uv + d)[0] - vanishing_point_jacobian(uv - d)[0]) / (2 * h)
        assert np.allclose(J[:, :, k], fd, rtol=1e-5, atol=1e-6 * np.abs(J).max())


@pytest.mark.parametrize("model, K", [(4, C1), (3, SQUARE), (1, SQUARE)])
def test_closed_form_standard_errors_match_monte_carlo(model, K):
    """The first-order standard errors against the spread of 3000 seeded noisy closed forms (10 views, 0.1 px)."""
    _, _, uv = _views(10, K)
    pp = (K.u0, K.v0) if model == 1 else None
    sigma = 0.1
    u = closed_form_uncertainty(uv, calibrate(uv, model, principal_point=pp), noise_px=sigma)
    noisy = uv + np.random.default_rng(5).normal(0.0, sigma, (3000,) + uv.shape)
    b = calibrate(noisy, model, principal_point=pp)
    mc = b.array[b.valid].std(0)
    free = ~u.fixed
    assert np.all(np.abs(u.stderr[free] / mc[free] - 1) < 0.1), (u.stderr, mc)
    assert np.all(np.isnan(u.stderr[u.fixed]))
    # the recomputed estimate is calibrate's, and noise-free input has exact values
    assert np.allclose(u.values, K.array, rtol=1e-9)


def test_estimated_noise_is_unbiased():
    _, _, uv = _views(12)
    rng = np.random.default_rng(7)
    s2 = []
    for _ in range(300):
        c = uv + rng.normal(0.0, 0.2, uv.shape)
        u = closed_form_uncertainty(c, calibrate(c, 4))
        assert u.sigma_source == "estimated" and 1 <= u.dof <= 8
        s2.append(u.sigma_px ** 2)
    assert np.mean(s2) == pytest.approx(0.04, rel=0.1)


def test_no_redundancy_means_no_error_bar():
    _, _, uv = _views(4)
    u = closed_form_uncertainty(uv, calibrate(uv, 4))
    assert u.sigma_source == "unknown" and np.all(np.isnan(u.stderr))


def test_rotation_translation_and_r12_uncertainty_match_monte_carlo():
    R1, t1 = look_at([400.0, -2500.0, 1500.0], [0, 0, 0])
    R2, t2 = look_at([-600.0, -2600.0, 1200.0], [0, 0, 0])
    X = rectangle_corners(A, B)
    c1, c2 = project_world(X, R1, t1, C1), project_world(X, R2, t2, C2)
    sigma = 0.3
    u1 = rotation_uncertainty(c1, C1, sigma, half_sides=(A, B))
    u2 = rotation_uncertainty(c2, C2, sigma)
    assert np.allclose(u1.R, R1, atol=1e-9) and np.allclose(u1.t, t1, atol=1e-6)
    assert u1.aspect == pytest.approx(B / A, rel=1e-9)
    rng = np.random.default_rng(3)
    n1 = c1 + rng.normal(0, sigma, (4000, 4, 2))
    n2 = c2 + rng.normal(0, sigma, (4000, 4, 2))
    Re1 = rotation_from_rectangle(n1, C1)
    Re2 = rotation_from_rectangle(n2, C2)
    e1 = np.radians(angle_deg(Re1, R1))
    assert math.degrees(math.sqrt(np.mean(e1 ** 2))) == pytest.approx(u1.std_deg, rel=0.08)
    assert np.mean(np.degrees(e1) <= u1.bound95_deg) == pytest.approx(0.95, abs=0.015)
    te = translation_from_rectangle(n1, C1, Re1, A, B)
    assert np.allclose(np.cov((te - t1).T), u1.cov_t, rtol=0.15, atol=0.02 * np.abs(u1.cov_t).max())
    cov12 = relative_rotation_cov(u1.cov_rot, u2.cov_rot, R1 @ R2.T)
    e12 = np.radians(angle_deg(Re1 @ np.swapaxes(Re2, 1, 2), R1 @ R2.T))
    assert math.sqrt(np.mean(e12 ** 2)) == pytest.approx(math.sqrt(np.trace(cov12)), rel=0.08)


def test_intrinsics_covariance_is_propagated_to_the_rotation():
    R1, t1 = look_at([400.0, -2500.0, 1500.0], [0, 0, 0])
    c1 = project_world(rectangle_corners(A, B), R1, t1, C1)
    Kcov = np.diag([25.0, 25.0, 10.0, 10.0]) ** 2
    u = rotation_uncertainty(c1, C1, 0.0, K_cov=Kcov)
    rng = np.random.default_rng(4)
    ks = C1.array + rng.normal(0, 1, (3000, 4)) * np.sqrt(np.diag(Kcov))
    e = np.radians(angle_deg(np.stack([rotation_from_rectangle(c1, k) for k in ks]), R1))
    assert math.degrees(math.sqrt(np.mean(e ** 2))) == pytest.approx(u.std_deg, rel=0.08)


def _rig_lines(n=40, seed=2):
    R1, t1 = np.eye(3), np.zeros(3)
    R2, t2 = look_at([600.0, -100.0, 200.0], [0, 0, 2000.0], (0.0, -1.0, 0.0))
    rng = np.random.default_rng(seed)
    c = rng.uniform([-150, -100, 1800], [150, 100, 2200], (n, 3))
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    A_, B_ = c - 100 * d, c + 100 * d
    p1 = np.stack([project_world(np.stack([a, b]), R1, t1, C1) for a, b in zip(A_, B_)])
    p2 = np.stack([project_world(np.stack([a + 0.2 * (b - a), a + 0.9 * (b - a)]), R2, t2, C2) for a, b in zip(A_, B_)])
    return p1, p2, R1 @ R2.T, d


def test_line_direction_uncertainty_is_the_section_vi_model_and_matches_monte_carlo():
    p1, p2, R12, d = _rig_lines()
    sigma = 0.2
    u = line_direction_uncertainty(p1, p2, C1, C2, R12, sigma)
    Js = direction_jacobian(p1, p2, C1, C2, R12)
    assert np.allclose(np.einsum("mij,mkj->mik", u.jacobian, u.jacobian), np.einsum("mij,mkj->mik", Js, Js),
                       rtol=1e-6, atol=1e-12)
    rng = np.random.default_rng(9)
    T = 2000
    L = line_direction(p1 + rng.normal(0, sigma, (T,) + p1.shape), p2 + rng.normal(0, sigma, (T,) + p2.shape),
                       C1, C2, R12, 0.0)
    err = angle_between_deg(L, d)
    ok = np.degrees(np.arccos(np.clip(np.abs(np.einsum("tmi,mi->tm", L, d)), -1, 1)))
    good = u.bound95_deg < 5.0  # the linear regime
    rms = np.sqrt(np.mean(np.radians(ok[:, good]) ** 2, 0))
    assert np.allclose(np.degrees(rms), u.std_deg[good], rtol=0.12)
    assert np.mean(err[:, good] <= u.bound95_deg[good]) == pytest.approx(0.95, abs=0.01)


def test_numeric_cov_of_a_unit_vector():
    p1, p2, R12, d = _rig_lines(1)
    u = line_direction_uncertainty(p1, p2, C1, C2, R12, 0.3)
    x = np.concatenate([p1[0], p2[0]])
    cov = numeric_cov(lambda z: line_direction(z[:2], z[2:], C1, C2, R12, 0.0), x, 0.3, "unit")
    assert np.allclose(cov, u.cov[0], rtol=1e-4, atol=1e-12)


def test_near_identical_views_form_one_pose_group():
    R, t, uv = _views(5)
    rng = np.random.default_rng(1)
    idx = [0, 0, 1, 1, 1, 2]
    Rj = np.stack([exp(rng.normal(0, np.radians(0.05), 3)) @ R[i] for i in idx])
    cj = project_world(rectangle_corners(A, B), Rj, t[idx], C1) + rng.normal(0, 0.05, (6, 4, 2))
    g = distinct_pose_groups(cj, C1, 0.05)
    assert g.max() + 1 == 3 and g[0] == g[1] and g[2] == g[3] == g[4] and len(set(g[[0, 2, 5]])) == 3
    assert list(distinct_pose_groups(uv + rng.normal(0, 0.05, uv.shape), C1, 0.05)) == [0, 1, 2, 3, 4]
