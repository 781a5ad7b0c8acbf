"""Maximum-likelihood refinement and Cramer-Rao bound: analytic Jacobian against finite differences,
the bound against an independent dense computation, noise-free recovery, and Monte-Carlo accuracy."""
import os

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from study.geometry.calibration import calibrate
from study.geometry.camera import C1, Intrinsics, project_world, rectangle_corners
from study.errors import DegenerateGeometryError, InputError
from study.geometry.refine import _residual_parts, cramer_rao_bound, refine
from study.world.sampling import ViewSampling, sample_rectangle_views

A, B = 300.0, 200.0
SIZE = (768, 576)
SAMPLING = ViewSampling(count=20, distance_mm=(2600.0, 4200.0))


def _views(rng, n, K=C1):
    R, t = sample_rectangle_views(rng, n, K, SIZE, A, B, SAMPLING)
    return R, t, project_world(rectangle_corners(A, B), R, t, K)


def test_analytic_jacobian_matches_finite_differences():
    rng = np.random.default_rng(21)
    R, t, _ = _views(rng, 5)
    k4, rho, w, tt = C1.array, np.array(B / A), rng.normal(0, 0.2, (5, 3)), t / A
    for model in (4, 3, 1):
        kk = k4 if model == 4 else np.array([2400.0, 2400.0, k4[2], k4[3]])
        uv, Jg, Jp = _residual_parts(kk, rho, w, tt, R, model)
        h = 1e-6
        for i in range(3):
            for blk, j in ((w, i), (tt, i)):
                d = np.zeros_like(blk)
                d[:, j] = h
                up = _residual_parts(kk, rho, *((w + d, tt) if blk is w else (w, tt + d)), R, model, jac=False)
                dn = _residual_parts(kk, rho, *((w - d, tt) if blk is w else (w, tt - d)), R, model, jac=False)
                col = j if blk is w else 3 + j
                assert np.allclose((up - dn) / (2 * h), Jp[..., col], rtol=1e-5, atol=1e-4)
        up = _residual_parts(kk, rho + h, w, tt, R, model, jac=False)
        dn = _residual_parts(kk, rho - h, w, tt, R, model, jac=False)
        assert np.allclose((up - dn) / (2 * h), Jg[..., -1], rtol=1e-5, atol=1e-4)


def _dense_crb(K, R, t, a, b, sigma):
    """Independent bound: central-difference Jacobian of study.geometry.camera.project_world over
    [kx, ky, u0, v0, rho, (rotvec_i, t_i/a)], rotations perturbed with scipy, full dense inverse."""
    n = len(R)

    def corners(p):
        R_ = Rotation.from_rotvec(p[5:].reshape(n, 6)[:, :3]).as_matrix() @ R
        t_ = p[5:].reshape(n, 6)[:, 3:]
        return project_world(rectangle_corners(1.0, p[4]), R_, t_, p[:4]).ravel()

    p0 = np.concatenate([K.array, [b / a], np.concatenate([np.zeros((n, 3)), t / a], 1).ravel()])
    J = np.empty((8 * n, p0.size))
    for j in range(p0.size):
        h = 1e-6 * max(1.0, abs(p0[j]))
        e = np.zeros_like(p0)
        e[j] = h
        J[:, j] = (corners(p0 + e) - corners(p0 - e)) / (2 * h)
    return sigma * np.sqrt(np.diag(np.linalg.inv(J.T @ J))[:4])


def test_cramer_rao_bound_matches_dense_computation_and_scales_with_sigma():
    rng = np.random.default_rng(22)
    R, t, _ = _views(rng, 6)
    crb = cramer_rao_bound(C1, R, t, A, B, 0.3)
    dense = _dense_crb(C1, R, t, A, B, 0.3)
    assert np.allclose([crb[k] for k in ("kx", "ky", "u0", "v0")], dense, rtol=1e-4)
    crb2 = cramer_rao_bound(C1, R, t, A, B, 0.6)
    assert crb2["kx"] == pytest.approx(2 * crb["kx"], rel=1e-12)
    # batched over trials
    R2, t2, _ = _views(rng, 6)
    both = cramer_rao_bound(C1, np.stack([R, R2]), np.stack([t, t2]), A, B, 0.3)
    assert both["kx"].shape == (2,) and both["kx"][0] == pytest.approx(crb["kx"], rel=1e-10)


@pytest.mark.parametrize("model", [4, 3, 1])
def test_noise_free_refinement_recovers_truth_from_a_perturbed_start(model):
    rng = np.random.default_rng(23 + model)
    K = C1 if model == 4 else Intrinsics(2400.0, 2400.0, 367.4, 285.2)
    _, _, uv = _views(rng, 8, K)
    start = Intrinsics(K.kx * 1.03, K.ky * 0.98 if model == 4 else K.kx * 1.03,
                       K.u0 + (8.0 if model != 1 else 0.0), K.v0 - (15.0 if model != 1 else 0.0))
    res = refine(uv, start, model=model)
    assert np.allclose(res.intrinsics.array, K.array, rtol=1e-8)
    assert res.aspect == pytest.approx(B / A, rel=1e-8)
    assert res.rms_reprojection_px < 1e-6 < res.initial_rms_px
    assert all(v < 1e-3 for v in res.stderr.values())


def test_refinement_lowers_reprojection_error_and_beats_closed_form_at_half_pixel():
    rng = np.random.default_rng(24)
    e_cf, e_ml = [], []
    while len(e_cf) < 40:
        _, _, uv = _views(rng, 12)
        uv = uv + rng.normal(0, 0.5, uv.shape)
        try:
            cf = calibrate(uv, 4)
        except DegenerateGeometryError:  # the closed form can fail at this noise level (kx^2 < 0)
            continue
        ml = refine(uv, cf)
        assert ml.rms_reprojection_px < ml.initial_rms_px
        assert ml.rms_reprojection_px < 0.5  # 8n data, 6n+5 parameters: below sigma
        e_cf.append(cf.array / C1.array - 1)
        e_ml.append(ml.intrinsics.array / C1.array - 1)
    rms_cf = np.sqrt(np.mean(np.square(e_cf), 0))
    rms_ml = np.sqrt(np.mean(np.square(e_ml), 0))
    assert np.all(rms_ml < rms_cf), (rms_ml, rms_cf)


def test_monte_carlo_rms_of_refinement_is_within_20_percent_of_the_bound():
    """Fixed geometry (12 views of C1), 200 noise draws at sigma = 0.2 px."""
    rng = np.random.default_rng(25)
    R, t, uv = _views(rng, 12)
    sigma = 0.2
    crb = cramer_rao_bound(C1, R, t, A, B, sigma)
    err, sd = [], []
    for _ in range(200):
        noisy = uv + rng.normal(0, sigma, uv.shape)
        ml = refine(noisy, calibrate(noisy, 4))
        err.append(ml.intrinsics.array - C1.array)
        sd.append([ml.stderr[k] for k in ("kx", "ky", "u0", "v0")])
    rms = np.sqrt(np.mean(np.square(err), 0))
    bound = np.array([crb[k] for k in ("kx", "ky", "u0", "v0")])
    assert np.all(np.abs(rms / bound - 1) < 0.2), rms / bound
    # the reported standard errors estimate the same spread
    assert np.all(np.abs(np.mean(sd, 0) / bound - 1) < 0.2), np.mean(sd, 0) / bound


def test_refine_bad_input():
    rng = np.random.default_rng(26)
    _, _, uv = _views(rng, 4)
    with pytest.raises(InputError, match="initial"):
        refine(uv, [1.0, 2.0])
    with pytest.raises(InputError, match=r"corners: expected shape \(n, 4, 2\)"):
        refine(uv[None], C1)
    with pytest.raises(DegenerateGeometryError, match="no redundancy"):
        refine(uv[:2], C1)
    with pytest.raises(InputError, match="sigma_px"):
        cramer_rao_bound(C1, np.eye(3)[None].repeat(4, 0), np.ones((4, 3)), A, B, -1.0)


def test_refinement_uses_views_the_closed_form_rejected():
    """The likelihood needs no vanishing point: a fronto-parallel view (rejected by (18)) still counts."""
    from study.geometry.camera import look_at

    rng = np.random.default_rng(27)
    _, _, uv = _views(rng, 5)
    R, t = look_at([0.0, 0.0, 2800.0], [0.0, 0.0, 0.0], (0.0, 1.0, 0.0))
    fronto = project_world(rectangle_corners(A, B), R, t, C1)
    allv = np.concatenate([uv, fronto[None]])
    cf = calibrate(allv, 4)
    assert [i for i, _ in cf.rejected_views] == [5]
    ml = refine(allv, Intrinsics(C1.kx * 1.02, C1.ky * 1.01, C1.u0 + 5, C1.v0 - 5))
    assert ml.views_used == [0, 1, 2, 3, 4, 5]
    assert np.allclose(ml.intrinsics.array, C1.array, rtol=1e-8)
    assert np.allclose(ml.R[5], R, atol=1e-8) and np.allclose(ml.t[5] * A, t, rtol=1e-8)


def test_likelihood_running_to_a_degenerate_camera_is_an_error():
    """4 views at 0.5 px: for this seeded trial the likelihood grows toward kx, ky -> 0 (no maximum near
    the closed form); refine must say so instead of returning a 0.07 px 'camera'."""
    from study.experiments.calibration import make_cell
    from study.world.specs import load_spec

    import dataclasses

    c1 = load_spec(os.path.join(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))), "scenes",
                                "calibration_c1.toml"))
    # the geometry this trial was found in: rolls within +-20 deg (the spec now draws all rolls, which
    # redraws every trial), pinned here so the test does not depend on the spec's later edits
    c1 = dataclasses.replace(c1, views=dataclasses.replace(c1.views, roll_deg=(-20.0, 20.0)))
    cell = make_cell(c1, 4, 0.5, 200)  # trial 7 of the 4-view, 0.5 px cell
    start = calibrate(cell.uv[7], 4)
    with pytest.raises(DegenerateGeometryError, match="no maximum near the start"):
        refine(cell.uv[7], start)
    # without the guard the likelihood runs to a near-zero magnification, where the information on the
    # intrinsics is singular: that test refuses the 'camera' too
    with pytest.raises(DegenerateGeometryError, match="Fisher information is singular"):
        refine(cell.uv[7], start, max_change=1e9)
