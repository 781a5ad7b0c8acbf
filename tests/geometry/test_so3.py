"""The SO(3) helpers against scipy's Rotation (an independent implementation) and finite differences."""
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from study.errors import DegenerateGeometryError, InputError
from study.geometry import so3


@pytest.fixture
def w():
    rng = np.random.default_rng(7)
    v = rng.normal(size=(200, 3))
    return v * rng.uniform(0.0, 3.1, (200, 1)) / np.linalg.norm(v, axis=1, keepdims=True)


def test_exp_matches_scipy_and_small_angles(w):
    assert np.allclose(so3.exp(w), Rotation.from_rotvec(w).as_matrix(), atol=1e-13)
    tiny = np.array([1e-9, -2e-9, 3e-9])
    assert np.allclose(so3.exp(tiny), Rotation.from_rotvec(tiny).as_matrix(), atol=1e-16)
    assert np.array_equal(so3.exp(np.zeros(3)), np.eye(3))


def test_rot_normalises_its_axis_and_axis_angle_inverts_it(w):
    th = np.linalg.norm(w, axis=1)
    f = w / th[:, None]
    assert np.allclose(so3.rot(3.0 * f, th), so3.exp(w), atol=1e-13)
    f2, th2 = so3.axis_angle(so3.rot(f, th))
    assert np.allclose(th2, th, atol=1e-9) and np.allclose(f2, f, atol=1e-7)
    with pytest.raises(DegenerateGeometryError, match="zero-length"):
        so3.rot([0.0, 0.0, 0.0], 1.0)
    with pytest.raises(InputError, match="non-finite"):
        so3.rot([0.0, 0.0, 1.0], np.nan)


def test_left_jacobian_by_finite_differences(w):
    h = 1e-6
    for wi in w[:20]:
        E, J = so3.exp_and_left_jacobian(wi)
        for k in range(3):
            d = np.zeros(3)
            d[k] = h
            dE = (so3.exp(wi + d) - so3.exp(wi - d)) / (2 * h) @ E.T  # = [J_l e_k]x
            vee = np.array([dE[2, 1], dE[0, 2], dE[1, 0]])
            assert np.allclose(vee, J[:, k], atol=1e-7)


def test_project_is_the_nearest_rotation():
    rng = np.random.default_rng(3)
    R = Rotation.random(50, random_state=rng).as_matrix()
    M = R + 0.05 * rng.normal(size=R.shape)
    P = so3.project(M)
    assert np.allclose(np.einsum("nji,njk->nik", P, P), np.eye(3), atol=1e-12) and np.all(np.linalg.det(P) > 0)
    # nearest: no other rotation close to P is nearer to M (Frobenius)
    for i in range(10):
        d0 = np.linalg.norm(M[i] - P[i])
        for dw in rng.normal(scale=1e-3, size=(20, 3)):
            assert np.linalg.norm(M[i] - so3.exp(dw) @ P[i]) >= d0 - 1e-12


def test_angles():
    R = so3.rot([0.0, 0.0, 1.0], np.radians(40.0))
    assert so3.angle_deg(np.eye(3), R) == pytest.approx(40.0, abs=1e-9)
    assert so3.magnitude_deg(R) == pytest.approx(40.0, abs=1e-12)
    assert so3.magnitude_deg(so3.rot([1.0, 0.0, 0.0], 1e-10)) == pytest.approx(np.degrees(1e-10), rel=1e-6)
    assert so3.angle_between_deg([1.0, 0.0, 0.0], [0.0, 2.0, 0.0]) == pytest.approx(90.0)
    with pytest.raises(InputError, match="not a rotation"):
        so3.check_rotation(np.diag([1.0, 1.0, -1.0]))


def test_cross_gives_numpy_cross_bit_for_bit():
    """so3.cross (the hot loops' cross product) against numpy.cross: the same bits for single vectors and broadcast
    batches over 12 orders of magnitude; anything but 3-vectors is bad input."""
    rng = np.random.default_rng(7)
    shapes = [((3,), (3,))] * 300 + [((5, 3), (3,)), ((3,), (4, 3)), ((4, 1, 3), (6, 3)), ((2000, 3), (2000, 3))]
    for sa, sb in shapes:
        a = rng.normal(size=sa) * 10.0 ** rng.uniform(-6, 6)
        b = rng.normal(size=sb) * 10.0 ** rng.uniform(-6, 6)
        assert np.array_equal(so3.cross(a, b), np.cross(a, b))
    assert np.array_equal(so3.cross([1, 0, 0], [0, 1, 0]), [0.0, 0.0, 1.0])
    with pytest.raises(InputError, match="cross product"):
        so3.cross([1.0, 2.0], [3.0, 4.0])


def test_exp_is_the_rotation_part_of_exp_and_left_jacobian_bit_for_bit():
    rng = np.random.default_rng(8)
    w = np.concatenate([rng.normal(size=(500, 3)) * 10.0 ** rng.uniform(-9, 0.5, (500, 1)), np.zeros((1, 3))])
    assert np.array_equal(so3.exp(w), so3.exp_and_left_jacobian(w)[0])
    assert np.array_equal(so3.exp(w[3]), so3.exp_and_left_jacobian(w[3])[0])
