"""Sensitivity, Sec. VI: the worked example by an independent route, the rederived partials against finite
differences, the cases (58)-(59), the cross-ratio model (60)-(69), and a small Monte-Carlo check."""
import numpy as np
import pytest

from study.geometry import sensitivity as s
from study.geometry.camera import look_at, C1, C2, project
from study.errors import DegenerateGeometryError
from study.geometry.pose import line_direction
from study.geometry.cross_ratio import cross_ratio_distance, cross_ratio_solve, image_distances

U1 = np.array([[52.0, 247.0], [221.0, 194.0]])      # Sec. VI-A feature points, camera C_a1
U2 = np.array([[400.0, 242.0], [566.0, 186.0]])     # camera C_a2


def _independent_L(u11, v11, u12, v12, u21, v21, u22, v22, k=None):
    """(48) solved with numpy.linalg.solve from the pixels, written out from (30) and (50) alone.

    With ``k`` given, the normalized coordinates move by (pixel change)/k around the real ones: the
    equal-k approximation that leads to (55)."""
    def P(u, v, K, u_ref, v_ref):
        if k is None:
            return (u - K.u0) / K.kx, (v - K.v0) / K.ky
        return (u_ref - K.u0) / K.kx + (u - u_ref) / k, (v_ref - K.v0) / K.ky + (v - v_ref) / k
    x11, y11 = P(u11, v11, C1, *U1[0])
    x12, y12 = P(u12, v12, C1, *U1[1])
    x21, y21 = P(u21, v21, C2, *U2[0])
    x22, y22 = P(u22, v22, C2, *U2[1])
    A = np.array([[y11 - y12, x12 - x11], [y21 - y22, x22 - x21]])
    r = np.array([x12 * y11 - x11 * y12, x22 * y21 - x21 * y22])
    return np.linalg.solve(A, r)


def test_worked_example_against_an_independent_computation():
    ex = s.line_example()
    px = np.concatenate([U1.ravel(), U2.ravel()])
    L = _independent_L(*px)
    assert ex["Lx"] == pytest.approx(L[0], rel=1e-12) and ex["Ly"] == pytest.approx(L[1], rel=1e-12)
    # printed digits: a1..b3, Ly, 1L12 (56)
    printed = {"a": [0.0224, 0.0676, -0.0039], "b": [0.0238, 0.0670, -0.0003]}
    assert np.allclose(ex["a"], printed["a"], atol=5e-5) and np.allclose(ex["b"], printed["b"], atol=5e-5)
    assert ex["Ly"] == pytest.approx(-0.8048, abs=5e-5)
    n = np.sqrt(L[0] ** 2 + L[1] ** 2 + 1)
    assert np.allclose([L[0] / n, L[1] / n, 1 / n], [0.8688, -0.3105, 0.3858], atol=5e-5)
    assert np.allclose(ex["L"], [L[0] / n, L[1] / n, 1 / n])
    # the printed Lx = 2.2518 is not what (49) gives from the printed inputs (documented slip)
    assert ex["Lx"] == pytest.approx(2.2521, abs=5e-5) and abs(ex["Lx"] - 2.2518) > 2e-4
    # (59): finite differences of (48) under the equal-k approximation with k = kx1, case-2 pattern 0.1 px
    h = 1e-3
    pat = s.CASE2_PATTERN * 0.1
    dL = (_independent_L(*(px + h * pat), k=C1.kx) - _independent_L(*(px - h * pat), k=C1.kx)) / (2 * h)
    assert dL == pytest.approx([0.3064, -0.1053], abs=5e-5)
    assert (ex["dLx"], ex["dLy"]) == pytest.approx(tuple(dL), rel=1e-6)
    # (57): finite differences of (56) along (dLx, dLy)
    def unit(Lx, Ly):
        v = np.array([Lx, Ly, 1.0])
        return v / np.linalg.norm(v)
    e = 1e-6
    d57 = (unit(L[0] + e * dL[0], L[1] + e * dL[1]) - unit(L[0] - e * dL[0], L[1] - e * dL[1])) / (2 * e)
    assert np.allclose(d57, [0.0180, -0.0048, -0.0445], atol=5e-5)
    assert np.allclose(ex["dL"], d57, atol=1e-8)


def _random_pair(rng):
    R1, t1 = np.eye(3), np.zeros(3)
    R2, t2 = look_at(np.array([500.0, -150.0, 300.0]), np.array([0.0, 0.0, 2000.0]), up=(0.0, -1.0, 0.0))
    A = rng.uniform([-100, -80, 1900], [100, 80, 2100])
    d = rng.normal(size=3)
    d[2] = abs(d[2]) + 0.3                          # keep L_z away from 0 (the Lx, Ly parametrization)
    d /= np.linalg.norm(d)
    X1 = np.stack([A, A + 200 * d])
    X2 = np.stack([A + 40 * d, A + 170 * d])
    return project(X1 @ R1.T + t1, C1), project(X2 @ R2.T + t2, C2), R1 @ R2.T


def _L_from_pose(p1, p2, R12):
    L = line_direction(p1, p2, C1, C2, R12, 0.0)
    return L[..., :2] / L[..., 2:3]


def test_general_jacobian_matches_finite_differences_of_the_estimator():
    rng = np.random.default_rng(7)
    for _ in range(5):
        p1, p2, R12 = _random_pair(rng)
        J = s.line_pose_jacobian(p1, p2, C1, C2, R12)
        x = np.concatenate([p1.ravel(), p2.ravel()])
        h = 1e-4
        Jn = np.empty((2, 8))
        for i in range(8):
            e = np.zeros(8)
            e[i] = h
            f = lambda z: _L_from_pose(z[:4].reshape(2, 2), z[4:].reshape(2, 2), R12)
            Jn[:, i] = (f(x + e) - f(x - e)) / (2 * h)
        assert np.allclose(J, Jn, rtol=1e-5, atol=1e-9)
        a, b = s.line_coefficients(p1, p2, C1, C2, R12)
        assert np.allclose(s.line_ratios(a, b), _L_from_pose(p1, p2, R12), rtol=1e-10)


def test_approximation_55_cases_58_59():
    rng = np.random.default_rng(8)
    k = 2400.0
    K1 = [k, k, C1.u0, C1.v0]
    K2 = [k, k, C2.u0, C2.v0]
    for _ in range(5):
        p1, p2, _ = _random_pair(rng)
        A = s.approx_coefficients(p1, p2, K1, K2, k)
        # with equal k and 1R2 = I, (55) is the exact first order (54)
        assert np.allclose(A, s.line_pose_jacobian(p1, p2, K1, K2), rtol=1e-9)
        # Case 1 (58): equal errors e give dLx = dLy = e/k
        assert np.allclose(A @ np.full(8, 0.7), 0.7 / k, rtol=1e-9)
        # Case 2 (59) is (55) applied to the case-2 pattern
        assert np.allclose(s.case2_error(p1, p2, K1, K2, 0.3, 0.2, k),
                           A @ (s.CASE2_PATTERN * np.tile([0.3, 0.2], 4)), rtol=1e-9)
    assert s.case1_error(1.0, 1000.0) == (0.001, 0.001)


def test_degenerate_ratio_raises():
    a = np.array([0.02, 0.06, -0.004])
    with pytest.raises(DegenerateGeometryError, match="dependent"):
        s.line_ratios(a, 2 * a)


def test_first_order_model_matches_monte_carlo_at_small_noise():
    rng = np.random.default_rng(9)
    p1, p2, R12 = _random_pair(rng)
    sigma = 0.02
    noise = rng.normal(0, sigma, (20000, 8))
    L0 = _L_from_pose(p1, p2, R12)
    L = _L_from_pose(p1 + noise[:, :4].reshape(-1, 2, 2), p2 + noise[:, 4:].reshape(-1, 2, 2), R12)
    J = s.line_pose_jacobian(p1, p2, C1, C2, R12)
    cov_pred = sigma**2 * J @ J.T
    cov_mc = np.cov((L - L0).T)
    assert np.allclose(np.sqrt(np.diag(cov_mc)), np.sqrt(np.diag(cov_pred)), rtol=0.05)


# ------------------------------------------------------------------------------------------ cross ratio
def test_cross_ratio_distance_is_exact_under_perspective():
    rng = np.random.default_rng(10)
    for _ in range(20):
        T = rng.uniform([-100, -100, 1800], [100, 100, 2500])
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        D, step1, step2 = rng.uniform(40, 300), rng.uniform(10, 30), rng.uniform(10, 30)
        X = np.stack([T - (D + step1 + step2) * u, T - (D + step2) * u, T - D * u, T])
        uv = project(X, C1)
        r1, r, rd = image_distances(*uv)
        d = cross_ratio_distance(step1, step2, r1, r, rd)
        assert d == pytest.approx(D, rel=1e-9)
        assert s.cross_ratio_F(step1, step2, d, r1, r, rd) == pytest.approx(0.0, abs=1e-6 * D * r * rd * step2 * 50)


def test_cross_ratio_partials_and_eq67_68_69():
    x0 = dict(d_em_prev=22.0, d_em=27.0, d_ed=180.0, r_prev=6.0, r=7.5, r_de=61.0)
    p = s.cross_ratio_partials(**x0)
    for key in x0:
        h = 1e-5 * x0[key]
        up, dn = dict(x0), dict(x0)
        up[key] += h
        dn[key] -= h
        fd = (s.cross_ratio_F(**up) - s.cross_ratio_F(**dn)) / (2 * h)
        assert p[key] == pytest.approx(fd, rel=1e-7)
    # (67) against finite differences of the closed-form solution
    args = dict(d_em_prev=25.0, d_em=25.0, r_prev=5.0, r=5.0, r_de=50.0)
    g = s.cross_ratio_gradient(**args)
    for key in s.CR_INPUTS:
        h = 1e-6 * args[key]
        up, dn = dict(args), dict(args)
        up[key] += h
        dn[key] -= h
        fd = (cross_ratio_distance(**up) - cross_ratio_distance(**dn)) / (2 * h)
        assert g[key] == pytest.approx(fd, rel=1e-6)
    d = cross_ratio_distance(**args)
    assert d == pytest.approx(250.0)
    # (68) equals (67) when r' = r and dm' = dm
    deltas = {"d_em": 0.3, "d_em_prev": -0.2, "r": 0.1, "r_prev": -0.05, "r_de": 0.4}
    assert s.cross_ratio_error_eq68(25.0, d, 5.0, 5.0, 50.0, deltas) == pytest.approx(
        s.cross_ratio_distance_error(**args, deltas=deltas), rel=1e-10)
    # VI-B: gain 5 of (69); the exact first-order gains are 5.5 and -6.5 here
    assert s.cross_ratio_gain(5.0, 5.0, 50.0) == 5.0
    assert g["r_prev"] * 5.0 / d == pytest.approx(5.5) and g["r"] * 5.0 / d == pytest.approx(-6.5)
    # (69) becomes exact as r / r_de -> 0: its gains differ from (67)'s by O(r / r_de)
    for rd in (500.0, 5000.0):
        gg = s.cross_ratio_gradient(25.0, 25.0, 5.0, 5.0, rd)
        dd = cross_ratio_distance(25.0, 25.0, 5.0, 5.0, rd)
        g69_prev = s.cross_ratio_relative_error_eq69(5.0, 5.0, rd, 5.0, 0.0)    # Delta r'/r' = 1
        g69_cur = s.cross_ratio_relative_error_eq69(5.0, 5.0, rd, 0.0, 5.0)     # Delta r/r = 1
        assert gg["r_prev"] * 5.0 / dd == pytest.approx(g69_prev, rel=1.01 * 5.0 / rd)
        assert gg["r"] * 5.0 / dd == pytest.approx(g69_cur, rel=3.01 * 5.0 / rd)


def test_cross_ratio_degenerate():
    with pytest.raises(DegenerateGeometryError, match="image step"):
        cross_ratio_distance(25.0, 25.0, 0.0, 5.0, 50.0)
    with pytest.raises(DegenerateGeometryError, match="no positive solution"):
        cross_ratio_distance(25.0, 25.0, 10.0, 2.0, 50.0)     # image steps shrink too fast
    d, ok = cross_ratio_solve(25.0, 25.0, np.array([5.0, 10.0]), np.array([5.0, 2.0]), 50.0)
    assert ok.tolist() == [True, False] and d[0] == pytest.approx(250.0) and d[1] == 0.0
