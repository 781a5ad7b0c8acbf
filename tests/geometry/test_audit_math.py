"""Audit of the estimators against the paper (Sec. III-VI): independent numerical checks and the
regressions found by the audit (functions that let NaN / inf out instead of raising)."""
import numpy as np
import pytest

from study import control as ctl
from study.geometry import sensitivity as s
from study.geometry.calibration import _raw_terms, calibrate
from study.geometry.camera import C1, C2, look_at, project_world, rectangle_corners
from study.errors import DegenerateGeometryError, InputError
from study.geometry.pose import line_direction, rotation_from_rectangle
from study.world.sampling import ViewSampling, sample_rectangle_views
from study.geometry.so3 import rot

A, B = 300.0, 200.0
SAMPLING = ViewSampling(count=20, distance_mm=(2600.0, 4200.0), roll_deg=(-180.0, 180.0))


# ------------------------------------------------------------------------ independent checks (Sec. III-IV)
def test_12_determinant_is_minus_twice_the_diagonals_cross_product():
    """The degeneracy test of (12) rests on det = -2 (P1 - P3) x (P2 - P4): check it on real views."""
    rng = np.random.default_rng(40)
    R, t = sample_rectangle_views(rng, 10, C1, (768, 576), A, B, SAMPLING)
    uv = project_world(rectangle_corners(A, B), R, t, C1)
    u, v = uv[..., 0], uv[..., 1]
    a11 = u[:, 0] - u[:, 2] - u[:, 3] + u[:, 1]
    a12 = u[:, 0] - u[:, 2] - u[:, 1] + u[:, 3]
    a21 = v[:, 0] - v[:, 2] - v[:, 3] + v[:, 1]
    a22 = v[:, 0] - v[:, 2] - v[:, 1] + v[:, 3]
    cross = (u[:, 0] - u[:, 2]) * (v[:, 1] - v[:, 3]) - (v[:, 0] - v[:, 2]) * (u[:, 1] - u[:, 3])
    assert np.allclose((a11 * a22 - a12 * a21) / cross, -2.0, rtol=1e-9)
    # and every corner's w_i = z_c / m34 of the derivation is the true depth ratio
    raw = _raw_terms(uv, 1e-6)
    z = (rectangle_corners(A, B) @ np.swapaxes(R, 1, 2) + t[:, None])[..., 2]
    m31, m32 = raw.m["m31p"], raw.m["m32p"]
    w = 1.0 + np.array([1, -1, -1, 1])[None] * m31[:, None] + np.array([1, 1, -1, -1])[None] * m32[:, None]
    assert np.allclose(w, z / t[:, 2:3], rtol=1e-9)


def test_closed_forms_at_all_rolls_and_pose_from_the_same_views():
    """Model 4 and the pose of Sec. IV-A recover the truth from views at any image roll."""
    rng = np.random.default_rng(41)
    R, t = sample_rectangle_views(rng, 9, C2, (768, 576), A, B, SAMPLING)
    uv = project_world(rectangle_corners(A, B), R, t, C2)
    assert np.allclose(calibrate(uv, 4).array, C2.array, rtol=1e-9)
    for method in ("svd", "paper"):
        assert np.allclose(rotation_from_rectangle(uv, C2, method), R, atol=1e-9)


def test_line_direction_against_ground_truth_with_general_cameras():
    """(30)-(35) with two arbitrary cameras (neither at the rig origin) and unmatched points."""
    rng = np.random.default_rng(42)
    R1, t1 = look_at([-800.0, -300.0, -3000.0], [0.0, 0.0, 0.0], (0.0, -1.0, 0.0))
    R2, t2 = look_at([900.0, -200.0, -2800.0], [0.0, 0.0, 0.0], (0.0, -1.0, 0.0))
    X0 = rng.normal(0.0, 200.0, (50, 3))
    d = rng.normal(size=(50, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    p1 = project_world(np.stack([X0, X0 + 300 * d], 1), R1[None], t1[None], C1)
    p2 = project_world(np.stack([X0 - 100 * d, X0 + 100 * d], 1), R2[None], t2[None], C2)
    L = line_direction(p1, p2, C1, C2, R1 @ R2.T, min_plane_angle_deg=0.0)
    assert np.allclose(L, d @ R1.T, atol=1e-9)


# -------------------------------------------------------------------------- regressions: no NaN out (VI)
def test_image_distance_jacobian_raises_on_a_zero_step_instead_of_nan():
    p = np.array([10.0, 20.0])
    J = s.image_distance_jacobian(p, p + [3.0, 4.0], p + [6.0, 8.0], p + [30.0, 40.0])
    assert np.all(np.isfinite(J)) and np.allclose(J[1], [0, 0, -0.6, -0.8, 0.6, 0.8, 0, 0])
    with pytest.raises(DegenerateGeometryError, match="coincide"):
        s.image_distance_jacobian(p, p, p + [3.0, 4.0], p + [30.0, 40.0])


def test_eq68_eq69_raise_on_zero_divisors_instead_of_inf():
    assert np.isfinite(s.cross_ratio_error_eq68(25.0, 250.0, 5.0, 5.0, 50.0, {"r": 1.0}))
    with pytest.raises(DegenerateGeometryError, match=r"\(68\)"):
        s.cross_ratio_error_eq68(0.0, 250.0, 5.0, 5.0, 50.0, {"r": 1.0})
    with pytest.raises(DegenerateGeometryError, match=r"\(68\)"):
        s.cross_ratio_error_eq68(25.0, 250.0, 0.0, 5.0, 50.0, {"r": 1.0})
    with pytest.raises(DegenerateGeometryError, match=r"\(69\)"):
        s.cross_ratio_gain(0.0, 0.0, 50.0)
    with pytest.raises(DegenerateGeometryError, match=r"\(69\)"):
        s.cross_ratio_relative_error_eq69(0.0, 5.0, 50.0, 1.0, 1.0)


def test_control_helpers_reject_non_finite_values_instead_of_passing_nan():
    with pytest.raises(InputError, match="low_pass"):
        ctl.low_pass(10.0, np.nan, 0.5)
    with pytest.raises(InputError, match="low_pass"):
        ctl.low_pass(np.inf, 10.0, 0.5)
    with pytest.raises(InputError, match="d_ed"):
        ctl.position_error(np.nan, np.eye(3), [1.0, 0.0, 0.0])
    with pytest.raises(InputError, match="theta"):
        rot([0.0, 0.0, 1.0], np.nan)
    assert ctl.position_error(2.0, np.eye(3), [0.0, 3.0, 4.0]) == pytest.approx([0.0, 1.2, 1.6])


# ------------------------------------------------- regression: unobservable intrinsics are not "exact"
def _fronto_parallel_views():
    """Six views with the optical axis perpendicular to the rectangle (Sec. III, Discussions: no vanishing
    point): the magnification trades off exactly against the distances, the intrinsics are unobservable."""
    from study.geometry.camera import look_at
    Rs, ts = [], []
    for i, (x, y) in enumerate([(0, 0), (200, 100), (-150, 80), (100, -120), (-60, -90), (30, 40)]):
        R, t = look_at([x, y, 3000.0 + 100 * i], [x, y, 0.0], (0.0, 1.0, 0.0))
        Rs.append(R)
        ts.append(t)
    return np.array(Rs), np.array(ts)


@pytest.mark.parametrize("model", [4, 3, 1])
def test_cramer_rao_bound_of_unobservable_intrinsics_raises_instead_of_zero(model):
    from study.geometry.refine import cramer_rao_bound
    R, t = _fronto_parallel_views()
    # before the fix: kx's standard deviation came out as 0.0 (a negative variance clipped)
    with pytest.raises(DegenerateGeometryError, match="Fisher information is singular"):
        cramer_rao_bound(C1, R, t, A, B, 0.3, model)
    # views with vanishing points added to them make the intrinsics observable again
    R2, t2 = sample_rectangle_views(np.random.default_rng(43), 4, C1, (768, 576), A, B, SAMPLING)
    crb = cramer_rao_bound(C1, np.concatenate([R, R2]), np.concatenate([t, t2]), A, B, 0.3, model)
    assert np.all(np.asarray(crb["kx"]) > 0) and np.all(np.isfinite(crb["cov"]))


@pytest.mark.parametrize("model", [4, 1])
def test_refine_on_unobservable_views_raises_instead_of_returning_a_camera(model):
    """Before the fix, model 1 returned kx = 10150 (truth 2499.9) with a standard error of 2.5e-5 px."""
    from study.geometry.refine import refine
    R, t = _fronto_parallel_views()
    uv = project_world(rectangle_corners(A, B), R, t, C1)
    with pytest.raises(DegenerateGeometryError, match="Fisher information is singular"):
        refine(uv, C1.array * [1.01, 1.01, 1.0, 1.0], model=model)


# ------------------------------------------------------ (17) and (21) pair by pair, written out independently
def _pairs_lstsq(vp_h, vp_v, model):
    """Least squares of (17) (model 4) or (21) (model 3) over every pair of views, in pixels, then v0 = h3/h2
    and kx from (15) (model 4) or k from (19) (model 3) averaged over the views."""
    n = len(vp_h)
    rows, rhs = [], []
    for i in range(n):
        for j in range(i + 1, n):
            (ui1, vi1), (ui2, vi2) = vp_h[i], vp_v[i]
            (uj1, vj1), (uj2, vj2) = vp_h[j], vp_v[j]
            if model == 4:   # (17): [u0, h3, h2]
                rows.append([ui1 + ui2 - uj1 - uj2, vi1 + vi2 - vj1 - vj2, -(vi1 * vi2 - vj1 * vj2)])
                rhs.append(ui1 * ui2 - uj1 * uj2)
            else:            # (21): [u0, v0]
                rows.append([ui1 + ui2 - uj1 - uj2, vi1 + vi2 - vj1 - vj2])
                rhs.append(ui1 * ui2 - uj1 * uj2 + vi1 * vi2 - vj1 * vj2)
    x = np.linalg.lstsq(np.array(rows), np.array(rhs), rcond=None)[0]
    uh, vh, uv_, vv = vp_h[:, 0], vp_h[:, 1], vp_v[:, 0], vp_v[:, 1]
    if model == 4:
        u0, h3, h2 = x
        v0 = h3 / h2
        h1 = np.mean(-(uh - u0) * (uv_ - u0) - h2 * (vh - v0) * (vv - v0))   # (15) times kx^2
        kx = np.sqrt(h1)
        return np.array([kx, kx / np.sqrt(h2), u0, v0])
    u0, v0 = x
    k = np.sqrt(np.mean(-(uh - u0) * (uv_ - u0) - (vh - v0) * (vv - v0)))       # (19) squared
    return np.array([k, k, u0, v0])


@pytest.mark.parametrize("model", [4, 3])
def test_closed_form_equals_pairwise_least_squares_of_17_21_with_noise(model):
    """calibrate's augmented form claims to be the all-pairs least squares of (17)/(21): check it on noisy
    corners against a direct pairwise solve written from the printed equations."""
    from study.geometry.calibration import view_terms
    from study.geometry.camera import Intrinsics
    rng = np.random.default_rng(44)
    K = C1 if model == 4 else Intrinsics(2400.0, 2400.0, 367.4, 285.2)
    R, t = sample_rectangle_views(rng, 10, K, (768, 576), A, B, SAMPLING)
    uv = project_world(rectangle_corners(A, B), R, t, K) + rng.normal(0.0, 0.3, (10, 4, 2))
    res = calibrate(uv, model)
    vt = view_terms(uv)
    assert res.views_used == list(range(10))
    assert np.allclose(res.array, _pairs_lstsq(vt.vp_h, vt.vp_v, model), rtol=1e-8)
    assert np.abs(res.array / K.array - 1).max() > 1e-6   # the noise moved the estimate: not a copy of K
