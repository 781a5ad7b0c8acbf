"""Self-calibration of Sec. III: view terms against the true projection, noise-free recovery of the three
closed forms, every degenerate case, the batched path against the single one."""
import numpy as np
import pytest

from study.geometry.calibration import FP_EPS, calibrate, view_terms
from study.geometry.camera import C1, Intrinsics, look_at, project_world, rectangle_corners
from study.geometry.so3 import angle_between_deg
from study.errors import DegenerateGeometryError, InputError
from study.world.sampling import ViewSampling, sample_rectangle_views

A, B = 300.0, 200.0
SIZE = (768, 576)
SAMPLING = ViewSampling(count=20, distance_mm=(2600.0, 4200.0))


def _views(rng, n, K=C1, sampling=SAMPLING):
    R, t = sample_rectangle_views(rng, n, K, SIZE, A, B, sampling)
    return R, t, project_world(rectangle_corners(A, B), R, t, K)


def _random_camera(rng, square):
    kx = rng.uniform(800.0, 3000.0)
    ky = kx if square else kx * rng.uniform(0.85, 1.15)
    return Intrinsics(kx, ky, rng.uniform(330.0, 430.0), rng.uniform(240.0, 330.0))


def _line_intersection(p, q, r, s):
    h = lambda x: np.append(x, 1.0)  # noqa: E731
    x = np.cross(np.cross(h(p), h(q)), np.cross(h(r), h(s)))
    return x[:2] / x[2]


def test_view_terms_match_projection_matrix_and_line_intersections():
    rng = np.random.default_rng(11)
    R, t, uv = _views(rng, 30)
    vt = view_terms(uv)
    M = np.einsum("ij,njk->nik", C1.matrix, np.concatenate([R, t[:, :, None]], -1))  # K [R | t], (3)
    m34 = M[:, 2, 3]
    for name, (i, j, s) in {"m31p": (2, 0, A), "m32p": (2, 1, B), "m11p": (0, 0, A), "m12p": (0, 1, B),
                            "m14p": (0, 3, 1.0), "m21p": (1, 0, A), "m22p": (1, 1, B), "m24p": (1, 3, 1.0)}.items():
        assert np.allclose(getattr(vt, name), M[:, i, j] * s / m34, rtol=1e-9, atol=1e-12), name
    for k in range(30):
        P = uv[k]
        assert np.allclose(vt.vp_h[k], _line_intersection(P[0], P[1], P[3], P[2]), rtol=1e-9)
        assert np.allclose(vt.vp_v[k], _line_intersection(P[1], P[2], P[0], P[3]), rtol=1e-9)
    # (18) is |cos| of the angle between the image lines
    ang = angle_between_deg(np.append(uv[:, 1] - uv[:, 0], np.zeros((30, 1)), 1),
                            np.append(uv[:, 2] - uv[:, 3], np.zeros((30, 1)), 1))
    assert np.allclose(vt.fp_h, np.abs(np.cos(np.radians(ang))), atol=1e-12)
    # the homography maps the normalized rectangle onto the corners
    H = vt.homography
    X = np.array([[1, 1, 1], [-1, 1, 1], [-1, -1, 1], [1, -1, 1.0]])
    img = np.einsum("nij,kj->nki", H, X)
    assert np.allclose(img[..., :2] / img[..., 2:], uv, rtol=1e-10)
    # batched leading dimensions
    assert view_terms(uv.reshape(5, 6, 4, 2)).vp_h.shape == (5, 6, 2)


@pytest.mark.parametrize("model", [1, 3, 4])
def test_noise_free_recovery_all_models(model):
    """Seeded sweep: 60 random cameras x random poses, single and batched paths, relative error < 1e-9."""
    rng = np.random.default_rng(100 + model)
    worst = 0.0
    for trial in range(60):
        K = _random_camera(rng, square=model != 4)
        n = int(rng.integers({1: 1, 3: 3, 4: 4}[model], 16))
        _, _, uv = _views(rng, n, K)
        res = calibrate(uv, model, principal_point=(K.u0, K.v0) if model == 1 else None)
        assert res.rejected_views == [] and res.views_used == list(range(n))
        rel = np.abs(res.array / K.array - 1.0)
        worst = max(worst, rel.max())
        assert rel.max() < 1e-9, (trial, n, res.array, K.array)
        if model != 4:
            assert res.kx == res.ky
    assert worst > 0.0  # the comparison ran on computed numbers, not copies


def test_batched_path_equals_single_path():
    rng = np.random.default_rng(5)
    K = Intrinsics(2400.0, 2400.0, 367.4, 285.2)
    _, _, uv = _views(rng, 10 * 12, K)
    uv = uv.reshape(10, 12, 4, 2) + rng.normal(0, 0.2, (10, 12, 4, 2))
    for model in (1, 3, 4):
        batch = calibrate(uv, model, principal_point=(K.u0, K.v0))
        assert batch.valid.all() and batch.kx.shape == (10,)
        for i in range(10):
            single = calibrate(uv[i], model, principal_point=(K.u0, K.v0))
            assert np.allclose(batch.array[i], single.array, rtol=1e-12)


def test_uses_all_views_least_squares():
    """With noise, more views give a smaller error (the estimate is not from the minimal subset)."""
    rng = np.random.default_rng(9)
    _, _, uv = _views(rng, 300 * 20)
    uv = uv.reshape(300, 20, 4, 2) + rng.normal(0, 0.3, (300, 20, 4, 2))
    e4 = calibrate(uv[:, :4], 4).kx / C1.kx - 1
    e20 = calibrate(uv, 4).kx / C1.kx - 1
    assert np.sqrt(np.mean(e20 ** 2)) < 0.5 * np.sqrt(np.mean(e4 ** 2))


def _view_from(eye, up=(0.0, 1.0, 0.0), K=C1):
    R, t = look_at(eye, [0.0, 0.0, 0.0], up)
    return R, t, project_world(rectangle_corners(A, B), R, t, K)


def test_optical_axis_perpendicular_to_a_group_is_rejected():
    rng = np.random.default_rng(3)
    _, _, good = _views(rng, 5)
    R, _, uv_nz = _view_from([0.0, -1500.0, 2500.0])  # camera in the y-z plane: n_z = 0
    assert abs(R[2, 0]) < 1e-12
    _, _, uv_oz = _view_from([1500.0, 0.0, 2500.0], up=(0.0, 1.0, 0.0))  # x-z plane: o_z = 0
    _, _, uv_fp = _view_from([0.0, 0.0, 3000.0])  # fronto-parallel: both
    uv = np.concatenate([good[:2], uv_nz[None], good[2:], uv_oz[None], uv_fp[None]])
    res = calibrate(uv, 4)
    reasons = dict(res.rejected_views)
    assert sorted(reasons) == [2, 6, 7]
    assert "P1P2 and P4P3" in reasons[2] and "n_z = 0" in reasons[2]
    assert "P2P3 and P1P4" in reasons[6] and "o_z = 0" in reasons[6]
    assert "both groups" in reasons[7]
    assert res.views_used == [0, 1, 3, 4, 5]
    assert np.allclose(res.array, C1.array, rtol=1e-9)
    with pytest.raises(DegenerateGeometryError, match=r"view 0: .*P1P2 and P4P3"):
        view_terms(uv_nz[None])


def test_near_parallel_within_eps_is_rejected_and_eps_is_respected():
    # a tiny tilt off the y-z plane: the horizontal sides are parallel to within |Fp - 1| ~ 1e-9
    _, _, uv = _view_from([0.15, -1500.0, 2500.0])
    fp = view_terms(uv[None], fp_eps=0.0).fp_h[0]
    assert 0.0 < 1.0 - fp < FP_EPS
    rng = np.random.default_rng(4)
    _, _, good = _views(rng, 4)
    res = calibrate(np.concatenate([good, uv[None]]), 4)
    assert [i for i, _ in res.rejected_views] == [4] and "|Fp-1|" in res.rejected_views[0][1]
    res0 = calibrate(np.concatenate([good, uv[None]]), 4, fp_eps=0.0)  # eps = 0 keeps it
    assert res0.rejected_views == [] and np.allclose(res0.array, C1.array, rtol=1e-6)


def test_too_few_usable_views_is_an_error_naming_the_rejections():
    rng = np.random.default_rng(6)
    _, _, good = _views(rng, 3)
    _, _, uv_fp = _view_from([0.0, 0.0, 3000.0])
    with pytest.raises(DegenerateGeometryError, match=r"only 3 of 4 views usable, model 4 needs at least 4 .*view 3"):
        calibrate(np.concatenate([good, uv_fp[None]]), 4)
    with pytest.raises(DegenerateGeometryError, match="only 2 of 2 views usable, model 3 needs at least 3"):
        calibrate(good[:2], 3)
    with pytest.raises(DegenerateGeometryError, match="only 0 of 1 views usable"):
        calibrate(uv_fp[None], 1, principal_point=(C1.u0, C1.v0))


def test_repeated_pose_is_ill_conditioned():
    rng = np.random.default_rng(8)
    _, _, good = _views(rng, 2)
    same = np.repeat(good[:1], 5, axis=0)
    with pytest.raises(DegenerateGeometryError, match=r"ill-conditioned \(condition number"):
        calibrate(same, 4)
    with pytest.raises(DegenerateGeometryError, match="ill-conditioned"):
        calibrate(np.concatenate([same, good[1:]]), 4)  # two distinct poses cannot fix four unknowns
    with pytest.raises(DegenerateGeometryError, match="ill-conditioned"):
        calibrate(same[:3], 3)


def test_degenerate_and_misordered_quadrilaterals_are_rejected():
    rng = np.random.default_rng(12)
    _, _, good = _views(rng, 5)
    collinear = good[0].copy()
    collinear[2] = 0.5 * (collinear[1] + collinear[3])  # P3 on the diagonal P2P4: diagonals meet at P3
    collinear[0] = collinear[2] + 2.0 * (collinear[3] - collinear[2])  # P1, P3, P4 collinear with P2
    swapped = good[1][[0, 2, 1, 3]]  # order P1 P3 P2 P4: a self-intersecting quadrilateral
    res = calibrate(np.concatenate([collinear[None], swapped[None], good]), 4)
    reasons = dict(res.rejected_views)
    assert "degenerate quadrilateral" in reasons[0]
    assert "not a convex quadrilateral in the order P1..P4" in reasons[1]
    assert np.allclose(res.array, C1.array, rtol=1e-9)
    with pytest.raises(DegenerateGeometryError, match="view 1: corners are not a convex"):
        view_terms(np.concatenate([good[:1], swapped[None]]))


def test_model1_rejects_views_inconsistent_with_the_principal_point():
    rng = np.random.default_rng(13)
    K = Intrinsics(2400.0, 2400.0, 367.4, 285.2)
    _, _, uv = _views(rng, 4, K)
    uv[0] += [20000.0, 0.0]  # view 0 as seen by a camera whose principal point is 20000 px away
    vt = view_terms(uv)
    radicand = -np.sum((vt.vp_h - [K.u0, K.v0]) * (vt.vp_v - [K.u0, K.v0]), -1)  # (19) squared
    assert radicand[0] < 0 and np.all(radicand[1:] > 0)
    res = calibrate(uv, 1, principal_point=(K.u0, K.v0))
    assert [i for i, _ in res.rejected_views] == [0] and "k^2 <= 0" in res.rejected_views[0][1]
    assert res.views_used == [1, 2, 3]
    assert res.kx == pytest.approx(2400.0, rel=1e-9)


def test_batched_flags_unsolvable_trials_without_nan():
    rng = np.random.default_rng(14)
    _, _, uv = _views(rng, 3 * 4)
    uv = uv.reshape(3, 4, 4, 2)
    _, _, uv_fp = _view_from([0.0, 0.0, 3000.0])
    uv[1, 2] = uv_fp  # trial 1 has only three usable views
    uv[2] = uv[2, :1]  # trial 2 repeats one pose
    res = calibrate(uv, 4)
    assert res.valid.tolist() == [True, False, False]
    assert res.view_mask[1].tolist() == [True, True, False, True]
    assert np.all(np.isfinite(res.array)) and np.all(res.array[~res.valid] == 0.0)
    assert np.allclose(res.array[0], C1.array, rtol=1e-9)
    with pytest.raises(InputError, match="batched result"):
        res.intrinsics


@pytest.mark.parametrize("corners, kwargs, msg", [
    (np.zeros((4, 2)), {}, r"expected shape \(n, 4, 2\)"),
    (np.zeros((2, 3, 2)), {}, r"expected shape \(\.\.\., 4, 2\)"),
    (np.full((4, 4, 2), np.nan), {}, "non-finite"),
    (np.zeros((0, 4, 2)), {}, "no views"),
    ([["a"]], {}, "expected numbers"),
    (np.ones((4, 4, 2)), {"model": 2}, "model: expected 1, 3 or 4"),
    (np.ones((4, 4, 2)), {"model": 1}, "model 1 needs the principal point"),
    (np.ones((4, 4, 2)), {"model": 1, "principal_point": (1.0, np.inf)}, "principal_point: expected two finite"),
    (np.ones((4, 4, 2)), {"fp_eps": 2.0}, r"fp_eps: expected a number in \[0, 1\)"),
])
def test_bad_input(corners, kwargs, msg):
    kwargs = {"model": 4, **kwargs}
    with pytest.raises(InputError, match=msg):
        calibrate(corners, **kwargs)


def test_model1_default_principal_point_is_image_centre():
    K = Intrinsics(2400.0, 2400.0, (SIZE[0] - 1) / 2, (SIZE[1] - 1) / 2)
    _, _, uv = _views(np.random.default_rng(15), 1, K)
    res = calibrate(uv, 1, image_size=SIZE)
    assert res.kx == pytest.approx(2400.0, rel=1e-9) and (res.u0, res.v0) == (383.5, 287.5)
