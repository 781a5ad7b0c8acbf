"""Degenerate inputs found, not used (screen_views) and the assessed answers (study.geometry.assessed): error bars
that duplicated views do not shrink, refusals of undetermined answers, corner-order checks, line-by-line answers."""
import math

import numpy as np
import pytest

from study.errors import DegenerateGeometryError, InputError
from study.geometry.assessed import DEFAULT_MINIMAL_NOISE_PX, assess_calibration, assess_camera_pose, assess_line_pose, signed_area
from study.geometry.calibration import screen_views
from study.geometry.camera import C1, C2, look_at, project_world, rectangle_corners
from study.geometry.so3 import angle_deg, exp
from study.experiments.coverage import calibration_case
from study.world.sampling import ViewSampling, sample_rectangle_views

A, B = 300.0, 200.0


def _views(n, sigma=0.0, seed=1, K=C1, a=A, b=B, **kw):
    rng = np.random.default_rng(seed)
    s = ViewSampling(distance_mm=kw.pop("distance_mm", (2600.0, 4200.0)), roll_deg=(-180.0, 180.0), **kw)
    R, t = sample_rectangle_views(rng, n, K, (768, 576), a, b, s)
    return R, t, project_world(rectangle_corners(a, b), R, t, K) + rng.normal(0, sigma, (n, 4, 2))


# ----------------------------------------------------------------------------------------------- screening
def test_screen_finds_copies_tiny_views_huge_coordinates_and_undetermined_vanishing_points():
    _, _, uv = _views(5)
    tiny = uv[0].mean(0) + 1e-9 * (uv[0] - uv[0].mean(0))
    R, t = look_at([90.0, -40.0, 3000.0], [0, 0, 0], (0.0, 1.0, 0.0))  # tilted 2 deg: nearly fronto-parallel
    near = project_world(rectangle_corners(A, B), R, t, C1)
    c = np.concatenate([uv, uv[1:2] + 1e-4, tiny[None], near[None], 1e300 * np.ones((1, 4, 2)) * [[1, 1], [-1, 1], [-1, -1], [1, -1]]])
    s = screen_views(c, noise_px=0.2)
    why = dict(s.reasons)
    assert list(s.duplicate_of) == [-1, -1, -1, -1, -1, 1, -1, -1, -1]
    assert "duplicate of view 1" in why[5] and "too small" in why[6]
    assert "vanishing point not determined at the noise" in why[7] and "beyond 1e+07 px" in why[8]
    assert list(np.flatnonzero(s.closed_form_ok)) == [0, 1, 2, 3, 4]
    # the noise-free test of (18) alone keeps the nearly fronto-parallel view
    assert screen_views(c[[7]]).closed_form_ok[0]
    assert not s.refine_ok[5] and not s.refine_ok[6] and s.refine_ok[7]


def test_duplicated_views_do_not_shrink_the_error_bars():
    _, _, uv = _views(20, 0.2)
    one = assess_calibration(uv, 4, image_size=(768, 576))
    many = assess_calibration(np.concatenate([uv] * 50), 4, image_size=(768, 576))
    assert np.allclose(many.stderr, one.stderr) and np.allclose(many.values, one.values)
    assert len(many.rejected_views) == 20 * 49 and "duplicate of view" in many.rejected_views[0][1]
    ref = assess_calibration(np.concatenate([uv[:8]] * 2), 4, refine=True)
    assert ref.views_refined == list(range(8)) and not set(ref.views_refined) & {i for i, _ in ref.rejected_views}
    assert np.all(ref.stderr > 1e-3)
    # model 1, the same view twice: no redundancy, so the error bars come from the assumed noise (not 3.5e-11)
    single = assess_calibration(np.concatenate([uv[:1]] * 2), 1, principal_point=(C1.u0, C1.v0))
    at = assess_calibration(uv[:1], 1, principal_point=(C1.u0, C1.v0), noise_px=DEFAULT_MINIMAL_NOISE_PX)
    assert single.noise_source == "assumed" and single.noise_px == DEFAULT_MINIMAL_NOISE_PX
    assert np.allclose(single.stderr[:2], at.stderr[:2]) and at.stderr[0] > 1e-3
    assert any("assumed" in w for w in single.warnings)


def test_near_identical_views_are_refused_not_answered_confidently():
    R, t, _ = _views(3)
    rng = np.random.default_rng(2)
    idx = rng.integers(0, 3, 12)
    Rj = np.stack([exp(rng.normal(0, math.radians(0.05), 3)) @ R[i] for i in idx])
    c = project_world(rectangle_corners(A, B), Rj, t[idx] + rng.normal(0, 1.0, (12, 3)), C1)
    with pytest.raises(DegenerateGeometryError, match="distinct poses"):
        assess_calibration(c + rng.normal(0, 0.05, c.shape), 4, noise_px=0.05)
    exact = assess_calibration(c, 4)  # noise-free: the closed form is exact, its error bar at the noise floor
    assert np.allclose(exact.values, C1.array, rtol=1e-6) or exact.warnings


def test_tiny_rectangles_are_refused():
    for case in range(5):  # 4-11 px rectangles, 0.05-0.5 px noise
        uv = calibration_case("tiny", case)["corners"]
        with pytest.raises(DegenerateGeometryError):
            assess_calibration(uv, 4, image_size=(768, 576))


def test_badly_determined_views_are_warned_with_the_cause():
    warned = 0
    for case in range(12):
        sc = calibration_case("small_tilt", case)
        try:
            a = assess_calibration(sc["corners"], 4, image_size=(768, 576), noise_px=sc["sigma"])
        except DegenerateGeometryError:
            continue
        hw = a.ci95[:2, 1] - a.values[:2]
        if np.any(hw / a.values[:2] > 0.1):
            assert any("fronto-parallel" in w and "determined only to" in w for w in a.warnings), a.warnings
            warned += 1
    assert warned >= 3


def test_calibration_outputs_poses_and_reprojection():
    R, t, uv = _views(8, 0.0)
    a = assess_calibration(uv, 4, image_size=(768, 576))
    assert a.warnings == [] and a.rejected_views == [] and a.aspect == pytest.approx(B / A, rel=1e-9)
    assert np.allclose(a.R, R, atol=1e-8) and np.allclose(a.t, t / A, rtol=1e-8)
    assert np.all(a.per_view_rms_px < 1e-6)
    r = assess_calibration(uv + np.random.default_rng(0).normal(0, 0.2, uv.shape), 4, refine=True)
    assert np.all(angle_deg(r.R, R) < 1.0) and np.all(r.per_view_rms_px < 1.0) and np.all(r.per_view_rms_px > 0)


# ----------------------------------------------------------------------------------------------- camera pose
R1, T1 = look_at([400.0, -2500.0, 1500.0], [0, 0, 0])
R2, T2 = look_at([-600.0, -2600.0, 1200.0], [0, 0, 0])
X = rectangle_corners(A, B)
K1C, K2C = project_world(X, R1, T1, C1), project_world(X, R2, T2, C2)


def test_camera_pose_refuses_a_reversed_or_shifted_list():
    ok = assess_camera_pose(K1C, C1, K2C, C2, noise_px=0.2)
    assert np.allclose(ok.R12, R1 @ R2.T, atol=1e-9) and ok.warnings == []
    assert signed_area(K1C) < 0 and signed_area(K1C[::-1]) > 0
    with pytest.raises(InputError, match="reversed"):
        assess_camera_pose(K1C, C1, K2C[::-1], C2, noise_px=0.2)
    with pytest.raises(InputError, match="shifted by one corner"):
        assess_camera_pose(K1C, C1, np.roll(K2C, -1, axis=0), C2, noise_px=0.2)
    with pytest.raises(InputError, match="shifted by one corner"):
        assess_camera_pose(np.roll(K1C, 1, axis=0), C1, noise_px=0.2, half_sides=(A, B))
    both = assess_camera_pose(K1C[::-1], C1, K2C[::-1], C2, noise_px=0.2)
    assert np.allclose(both.R12, R1 @ R2.T, atol=1e-9) and any("clockwise" in w for w in both.warnings)


def test_camera_pose_warns_that_a_square_hides_a_shift():
    S = rectangle_corners(A, A)
    a = assess_camera_pose(project_world(S, R1, T1, C1), C1, project_world(S, R2, T2, C2), C2, noise_px=0.2)
    assert any("nearly square" in w for w in a.warnings)


def test_one_camera_gives_t_with_the_size():
    rng = np.random.default_rng(1)
    a = assess_camera_pose(K1C + rng.normal(0, 0.1, (4, 2)), C1, noise_px=0.1, half_sides=(A, B))
    cam = a.cameras[0]
    d = cam.t - T1
    assert d @ np.linalg.solve(cam.t_cov, d) < 16.3  # chi2_3 at 0.999
    assert angle_deg(cam.R, R1) < cam.bound95_deg * 2


def test_undetermined_rotation_is_refused():
    S = rectangle_corners(2.0, 1.5)
    with pytest.raises(DegenerateGeometryError, match="not determined"):
        assess_camera_pose(project_world(S, R1, T1, C1), C1, noise_px=0.5)


# ----------------------------------------------------------------------------------------------- line pose
def test_line_pose_answers_line_by_line():
    LW = np.array([[[0, 0, 0], [100, 50, 30]], [[50, -20, 10], [50, 120, 200]], [[-100, 30, 0], [-40, 30, -90]]], float)
    p1 = np.stack([project_world(x, R1, T1, C1) for x in LW])
    p2 = np.stack([project_world(x + 0.7 * (x[1] - x[0]), R2, T2, C2) for x in LW])
    p1[1, 1] = p1[1, 0]  # a line whose two points coincide
    p2[2, 0] = [1e308, 1e308]
    ans = assess_line_pose(p1, p2, C1, C2, R1 @ R2.T, noise_px=0.1)
    assert ans.status[0] == "ok" and "coincide" in ans.status[1] and "beyond" in ans.status[2]
    true = R1 @ (LW[0, 1] - LW[0, 0])
    assert np.allclose(ans.directions[0], true / np.linalg.norm(true), atol=1e-9)
    assert np.all(np.isnan(ans.directions[1:])) and ans.bound95_deg[0] > 0


def test_line_pose_refuses_a_direction_the_noise_does_not_determine():
    # a line nearly in the epipolar plane: just above the 0.5 deg plane-angle limit
    C1w, C2w = -R1.T @ T1, -R2.T @ T2
    P = np.array([0.0, 0.0, 0.0])
    e = np.cross(P - C1w, C2w - C1w)
    e /= np.linalg.norm(e)
    din = np.cross(e, P - C1w)
    din /= np.linalg.norm(din)
    d = math.cos(math.radians(0.2)) * din + math.sin(math.radians(0.2)) * e
    x = np.stack([P - 150 * d, P + 150 * d])
    p1, p2 = project_world(x, R1, T1, C1)[None], project_world(x, R2, T2, C2)[None]
    ans = assess_line_pose(p1, p2, C1, C2, R1 @ R2.T, noise_px=0.5, min_plane_angle_deg=0.0)
    assert ans.status[0].startswith("direction not determined") and np.all(np.isnan(ans.directions[0]))
    exact = assess_line_pose(p1, p2, C1, C2, R1 @ R2.T, noise_px=0.0, min_plane_angle_deg=0.0)
    assert exact.status[0] == "ok" and np.allclose(np.abs(exact.directions[0] @ (R1 @ d)), 1.0, atol=1e-6)
