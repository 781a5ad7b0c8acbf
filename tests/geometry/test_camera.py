"""Camera model (1)-(2): projection against a hand computation, round trips, error paths."""
import numpy as np
import pytest

from study.geometry.camera import (C1, Intrinsics, back_project, look_at, project, project_world,
                          rectangle_corners)
from study.geometry.so3 import angle_between_deg, angle_deg
from study.errors import InputError


def test_project_matches_hand_computation():
    p = np.array([100.0, -50.0, 2000.0])
    uv = project(p, C1)
    assert uv == pytest.approx([2499.9 * 0.05 + 367.4, 2364.1 * -0.025 + 285.2], abs=1e-12)


def test_back_project_inverts_project_batched():
    rng = np.random.default_rng(1)
    pts = rng.uniform([-500, -500, 500], [500, 500, 5000], (7, 11, 3))
    rays = back_project(project(pts, C1), C1)
    assert np.allclose(rays * pts[..., 2:3], pts, rtol=1e-12, atol=1e-9)


def test_batched_intrinsics_broadcast():
    K = np.array([[1000.0, 1100.0, 300.0, 200.0], [2000.0, 2100.0, 310.0, 210.0]])
    pts = np.array([[[1.0, 2.0, 10.0]], [[1.0, 2.0, 10.0]]])
    uv = project(pts, K[:, None, :])
    assert uv[0, 0] == pytest.approx([400.0, 420.0])
    assert uv[1, 0] == pytest.approx([510.0, 630.0])


def test_look_at_points_optical_axis_at_target():
    R, t = look_at([1000.0, -2000.0, 3000.0], [10.0, 20.0, 0.0])
    assert np.allclose(R @ R.T, np.eye(3), atol=1e-12) and np.linalg.det(R) == pytest.approx(1.0)
    pc = R @ np.array([10.0, 20.0, 0.0]) + t
    assert pc[:2] == pytest.approx([0.0, 0.0], abs=1e-9) and pc[2] > 0
    uv = project_world(rectangle_corners(100, 50), R, t, C1)
    assert uv.shape == (4, 2)


def test_look_at_image_down_is_minus_up():
    # a camera on the -y side looking along +y with z up: image right = world +x, image down = world -z
    R, t = look_at([0.0, -2000.0, 0.0], [0.0, 0.0, 0.0], up=(0.0, 0.0, 1.0))
    assert np.allclose(R, [[1, 0, 0], [0, 0, -1], [0, 1, 0]], atol=1e-12)
    above = project_world([[0.0, 0.0, 100.0], [100.0, 0.0, 0.0]], R, t, C1)
    assert above[0, 1] < C1.v0 and above[1, 0] > C1.u0  # a point above the target is imaged higher (smaller v)


def test_angles():
    Rz = np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]])
    assert angle_deg(np.eye(3), Rz) == pytest.approx(90.0)
    assert angle_between_deg([1.0, 0, 0], [1.0, 1e-9, 0]) == pytest.approx(np.degrees(1e-9), rel=1e-6)


@pytest.mark.parametrize("bad, msg", [([0.0, 0.0, 0.0], "in front"), ([0.0, 0.0, -1.0], "in front"),
                                      ([np.nan, 0.0, 1.0], "non-finite")])
def test_project_rejects_bad_points(bad, msg):
    with pytest.raises(InputError, match=msg):
        project(bad, C1)


def test_intrinsics_validation():
    with pytest.raises(InputError, match="positive"):
        Intrinsics(-1.0, 1.0, 0.0, 0.0)
    with pytest.raises(InputError, match="cam.ky: expected a number"):
        Intrinsics.from_mapping({"kx": 1, "ky": "x", "u0": 0, "v0": 0}, "cam")
    with pytest.raises(InputError, match="missing u0"):
        Intrinsics.from_mapping({"kx": 1, "ky": 1, "v0": 0}, "cam")
