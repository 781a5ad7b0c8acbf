"""Maximum-likelihood refinement, its batched form, the Cramer-Rao bound, view screening and error bars.

Every assertion is against an independent truth: the seeded ground truth of synthetic views, a dense
Cramer-Rao bound from central differences of study.geometry.camera.project_world (the analytic Jacobian's
check), scipy's least_squares on an independent residual, OpenCV's calibrateCamera (the same unknowns when the
aspect b/a is known), and the binomial coverage of the reported intervals. The lens-distortion parts are in
test_refine_distortion.py. No timing here (scripts/bench_calibration.py).
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from study.errors import DegenerateGeometryError, InputError, StudyError
from study.experiments.calibration import make_cell
from study.geometry.calibration import calibrate
from study.geometry.camera import C1, IMAGE_SIZE, Intrinsics, look_at, project_world, rectangle_corners
from study.geometry.refine import STATUS, cramer_rao_bound, refine, refine_batch
from study.world.sampling import ViewSampling, sample_rectangle_views
from study.world.specs import load_spec

A, B = 300.0, 200.0
K4 = ("kx", "ky", "u0", "v0")
SPEC = load_spec("calibration_c1")  # C1, 600 x 400 mm rectangle, 768 x 576 image, the study's view sampler


def _poses(seed: int, n: int = 12, K: Intrinsics = C1, sampling: ViewSampling | None = None, size=IMAGE_SIZE):
    rng = np.random.default_rng(seed)
    R, t = sample_rectangle_views(rng, n, K, size, A, B, sampling or SPEC.views)
    return rng, R, t


def _corners(R, t, K=C1):
    return project_world(rectangle_corners(A, B), R, t, K)


def _noisy(seed=11, n=12, sigma=0.2):
    rng, R, t = _poses(seed, n)
    return rng, R, t, _corners(R, t) + rng.normal(0, sigma, (n, 4, 2))


def _close(res, k=4.0):
    return all(abs(res.intrinsics.array[j] - C1.array[j]) < k * res.stderr[nm] for j, nm in enumerate(K4))


# -------------------------------------------------------------------------------------- the bound
def _dense_crb(K, R, t, a, b, sigma, model=4, aspect_known=False):
    """Independent bound: central differences of project_world over all unknowns (intrinsics of the model,
    b/a unless known, every view's rotation vector and t/a, rotations perturbed with scipy), dense inverse."""
    n = len(R)
    q = {4: 4, 3: 3, 1: 1}[model]
    g = q + (not aspect_known)

    def corners(p):
        if model == 4:
            k = p[:4]
        elif model == 3:
            k = np.array([p[0], p[0], p[1], p[2]])
        else:
            k = np.array([p[0], p[0], K.u0, K.v0])
        rho = b / a if aspect_known else p[q]
        pose = p[g:].reshape(n, 6)
        R_ = Rotation.from_rotvec(pose[:, :3]).as_matrix() @ R
        return project_world(rectangle_corners(1.0, rho), R_, pose[:, 3:], k).ravel()

    k0 = {4: K.array, 3: np.array([K.kx, K.u0, K.v0]), 1: np.array([K.kx])}[model]
    p0 = np.concatenate([k0, [] if aspect_known else [b / a], np.concatenate([np.zeros((n, 3)), t / a], 1).ravel()])
    J = np.empty((8 * n, p0.size))
    for j in range(p0.size):
        e = np.zeros_like(p0)
        e[j] = 1e-6 * max(1.0, abs(p0[j]))
        J[:, j] = (corners(p0 + e) - corners(p0 - e)) / (2 * e[j])
    return sigma ** 2 * np.linalg.inv(J.T @ J)[:g, :g]


@pytest.mark.parametrize("model", [4, 3, 1])
@pytest.mark.parametrize("aspect_known", [False, True])
def test_cramer_rao_bound_equals_a_dense_finite_difference_computation(model, aspect_known):
    """The analytic Jacobian of the refinement (the bound is built from it) against central differences."""
    _, R, t = _poses(22, 6)
    K = C1 if model == 4 else Intrinsics(2400.0, 2400.0, 367.4, 285.2)
    crb = cramer_rao_bound(K, R, t, A, B, 0.3, model=model, aspect_known=aspect_known)
    dense = _dense_crb(K, R, t, A, B, 0.3, model, aspect_known)
    sd = np.sqrt(np.diag(dense))
    assert np.allclose(np.sqrt(np.diag(crb["cov"])), sd, rtol=1e-4)
    assert np.allclose(crb["cov"] / np.outer(sd, sd), dense / np.outer(sd, sd), atol=1e-4)
    named = {4: K4, 3: ("kx", "u0", "v0"), 1: ("kx",)}[model]
    assert np.allclose([crb[k] for k in named], sd[:len(named)], rtol=1e-4)
    if model == 1:
        assert crb["u0"] == crb["v0"] == 0.0
    if aspect_known:
        assert crb["aspect"] == 0.0


def test_cramer_rao_bound_scales_with_sigma_batches_and_more_information_lowers_it():
    _, R, t = _poses(22, 6)
    crb = cramer_rao_bound(C1, R, t, A, B, 0.3)
    assert cramer_rao_bound(C1, R, t, A, B, 0.6)["kx"] == pytest.approx(2 * crb["kx"], rel=1e-12)
    _, R2, t2 = _poses(23, 6)
    both = cramer_rao_bound(C1, np.stack([R, R2]), np.stack([t, t2]), A, B, 0.3)
    assert both["kx"].shape == (2,) and both["kx"][0] == pytest.approx(crb["kx"], rel=1e-10)
    assert both["cov"].shape == (2, 5, 5)
    known = cramer_rao_bound(C1, R, t, A, B, 0.3, aspect_known=True)
    edges = cramer_rao_bound(C1, R, t, A, B, 0.3, edge_samples=20)
    assert all(known[k] <= crb[k] * (1 + 1e-12) and edges[k] < crb[k] for k in K4)


def test_cramer_rao_bound_of_fronto_parallel_views_is_singular():
    R, t = zip(*(look_at([x, y, 3000.0], [x, y, 0.0], (0.0, 1.0, 0.0))
                 for x, y in ((0, 0), (400, 100), (-300, 200), (100, -300), (250, 250))))
    with pytest.raises(DegenerateGeometryError, match="singular"):
        cramer_rao_bound(C1, np.array(R), np.array(t), A, B, 0.3)


# ------------------------------------------------------------------------------------ recovery
@pytest.mark.parametrize("model", [4, 3, 1])
def test_noise_free_recovery_from_a_perturbed_start(model):
    _, R, t = _poses(23 + model, 8)
    K = C1 if model == 4 else Intrinsics(2400.0, 2400.0, 367.4, 285.2)
    c = _corners(R, t, K)
    start = Intrinsics(K.kx * 1.03, K.ky * 0.98 if model == 4 else K.kx * 1.03,
                       K.u0 + (8.0 if model != 1 else 0.0), K.v0 - (15.0 if model != 1 else 0.0))
    res = refine(c, start, model=model)
    assert np.allclose(res.intrinsics.array, K.array, rtol=1e-8)
    assert res.aspect == pytest.approx(B / A, rel=1e-8)
    assert res.rms_reprojection_px < 1e-6 < res.initial_rms_px
    assert not res.rejected_views and res.views_used == list(range(8))
    assert np.allclose(res.R, R, atol=1e-8) and np.allclose(res.t * A, t, rtol=1e-8)
    assert all(v < 1e-3 for v in res.stderr.values())


def test_refinement_uses_views_the_closed_form_rejected():
    """The likelihood needs no vanishing point: a fronto-parallel view (rejected by (18)) still counts."""
    _, R, t = _poses(27, 5)
    Rf, tf = look_at([0.0, 0.0, 2800.0], [0.0, 0.0, 0.0], (0.0, 1.0, 0.0))
    allv = np.concatenate([_corners(R, t), _corners(Rf[None], tf[None])])
    assert [i for i, _ in calibrate(allv, 4).rejected_views] == [5]
    ml = refine(allv, Intrinsics(C1.kx * 1.02, C1.ky * 1.01, C1.u0 + 5, C1.v0 - 5))
    assert ml.views_used == [0, 1, 2, 3, 4, 5]
    assert np.allclose(ml.intrinsics.array, C1.array, rtol=1e-8)
    assert np.allclose(ml.R[5], Rf, atol=1e-8) and np.allclose(ml.t[5] * A, tf, rtol=1e-8)


def test_refine_is_the_least_squares_optimum_of_an_independent_residual():
    """scipy's least_squares (trust region, finite-difference Jacobian) on the corner reprojection error of
    project_world over all unknowns finds the same maximum to 1e-3 standard errors."""
    rng, R, t, c = _noisy(41, 8, 0.3)
    cf = calibrate(c, 4)
    ours = refine(c, cf)
    n = len(c)

    def resid(p):
        pose = p[5:].reshape(n, 6)
        R_ = Rotation.from_rotvec(pose[:, :3]).as_matrix() @ ours.R
        return (project_world(rectangle_corners(1.0, p[4]), R_, pose[:, 3:], p[:4]) - c).ravel()

    # from a start 1 % off in the intrinsics and the aspect, the poses at our solution
    p0 = np.concatenate([cf.array * [1.01, 0.99, 1, 1], [ours.aspect * 1.01],
                         np.concatenate([np.zeros((n, 3)), ours.t], 1).ravel()])
    ls = least_squares(resid, p0, x_scale="jac", xtol=1e-14, ftol=1e-14, gtol=1e-14)
    se = np.array([ours.stderr[k] for k in K4])
    assert np.all(np.abs(ours.intrinsics.array - ls.x[:4]) < 1e-3 * se), (ours.intrinsics.array - ls.x[:4]) / se
    assert abs(ours.aspect - ls.x[4]) < 1e-3 * ours.stderr["aspect"]
    assert ours.rms_reprojection_px == pytest.approx(np.sqrt(np.mean(ls.fun.reshape(-1, 2) ** 2 @ [1, 1])), rel=1e-6)


def test_refine_with_known_aspect_equals_opencv_calibrate_camera():
    """With b/a known the unknowns are exactly cv2.calibrateCamera's (metric corners, no distortion): the
    same maximum-likelihood estimate."""
    cv2 = pytest.importorskip("cv2")
    rng, R, t, c = _noisy(42, 12, 0.2)
    cf = calibrate(c, 4)
    ours = refine(c, cf, aspect=B / A)
    obj = rectangle_corners(A, B).astype(np.float32)
    flags = (cv2.CALIB_USE_INTRINSIC_GUESS | cv2.CALIB_FIX_K1 | cv2.CALIB_FIX_K2 | cv2.CALIB_FIX_K3
             | cv2.CALIB_ZERO_TANGENT_DIST)
    Km = np.array([[cf.kx, 0, cf.u0], [0, cf.ky, cf.v0], [0, 0, 1.0]])
    crit = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 200, 1e-15)
    out = cv2.calibrateCamera([obj] * 12, [x.reshape(4, 1, 2).astype(np.float64) for x in c], IMAGE_SIZE, Km,
                              np.zeros(5), flags=flags, criteria=crit)
    ref = np.array([out[1][0, 0], out[1][1, 1], out[1][0, 2], out[1][1, 2]])
    se = np.array([ours.stderr[k] for k in K4])
    assert np.all(np.abs(ours.intrinsics.array - ref) < 1e-3 * se), (ours.intrinsics.array - ref) / se
    assert ours.stderr["aspect"] == 0.0 and ours.aspect == B / A


def test_refine_batch_equals_refine_trial_by_trial():
    rng, R, t = _poses(41, 12)
    c0 = _corners(R, t)
    cs = c0 + rng.normal(0, 0.3, (20,) + c0.shape)
    cf = calibrate(cs, 4)
    batch = refine_batch(cs, cf)
    assert np.all(batch.ok) and batch.param_names == ("kx", "ky", "u0", "v0", "aspect")
    for i in range(5):
        one = refine(cs[i], cf.array[i], reject_outliers=False)
        se = np.array([one.stderr[k] for k in K4])
        assert np.all(np.abs(batch.intrinsics[i] - one.intrinsics.array) < 1e-6 * se)
        assert np.allclose(batch.stderr[i, :4], se, rtol=1e-6)
        assert batch.aspect[i] == pytest.approx(one.aspect, rel=1e-9)
        assert batch.rms_reprojection_px[i] == pytest.approx(one.rms_reprojection_px, rel=1e-6)


def test_refine_batch_flags_failures_per_trial_instead_of_raising():
    rng, R, t = _poses(17, 6)
    c0 = _corners(R, t)
    cs = np.stack([c0 + rng.normal(0, 0.2, c0.shape) for _ in range(4)])
    init = np.tile(C1.array, (4, 1))
    init[1] = [1.0, 1.0, 0.0, 0.0]  # 2500 times too short: runs off the kx bounds, the second start converges
    cs[2, :, :, :] = cs[2, :1]  # every view the same: singular information
    init[3, 0] = -5.0  # no valid start
    b = refine_batch(cs, init)
    for i in (0, 1):
        assert b.status[i] == 0 and np.all(np.abs(b.intrinsics[i] - C1.array) < 4 * b.stderr[i, :4])
    assert b.status[2] != 0 and b.status[3] == 3
    assert list(b.ok) == [True, True, False, False]
    assert all(int(s) in STATUS for s in b.status)
    assert np.all(np.isfinite(b.intrinsics)) and np.all(b.stderr[~b.ok] == 0)
    # a batched closed form whose trial failed: that trial is a bad start, the others are refined
    cf = calibrate(cs[[0, 2]], 4)  # the same view six times: no closed form
    assert list(cf.valid) == [True, False]
    b2 = refine_batch(np.stack([cs[0], cs[0]]), cf)
    assert list(b2.status) == [0, 3]


# ------------------------------------------------------------------------------ Monte-Carlo accuracy
def test_monte_carlo_rms_equals_the_bound_and_stderr_estimates_it():
    """12 views of C1 at 0.2 px, 200 noise draws: RMS error / CRB within Monte-Carlo error (sd of an RMS over
    200 draws ~ 5 %: the test allows 3 sd), reported standard errors likewise, refine and refine_batch."""
    rng, R, t = _poses(25, 12)
    sigma = 0.2
    crb = cramer_rao_bound(C1, R, t, A, B, sigma)
    bound = np.array([crb[k] for k in K4])
    c0 = _corners(R, t)
    cs = c0 + rng.normal(0, sigma, (200,) + c0.shape)
    cf = calibrate(cs, 4)
    err, sd = [], []
    for i in range(200):
        ml = refine(cs[i], cf.array[i])
        err.append(ml.intrinsics.array - C1.array)
        sd.append([ml.stderr[k] for k in K4])
    rms = np.sqrt(np.mean(np.square(err), 0))
    assert np.all(np.abs(rms / bound - 1) < 0.15), rms / bound
    assert np.all(np.abs(np.mean(sd, 0) / bound - 1) < 0.1), np.mean(sd, 0) / bound
    assert np.all(np.abs(np.mean(err, 0)) < 3 * bound / np.sqrt(200))
    b = refine_batch(cs, cf)
    rmsb = np.sqrt(np.mean((b.intrinsics[b.ok] - C1.array) ** 2, 0))
    assert b.ok.all() and np.allclose(rmsb, rms, rtol=1e-6)


def test_refinement_lowers_reprojection_error_and_beats_closed_form_at_half_pixel():
    rng = np.random.default_rng(24)
    s = ViewSampling(count=20, distance_mm=(2600.0, 4200.0))
    e_cf, e_ml = [], []
    while len(e_cf) < 40:
        R, t = sample_rectangle_views(rng, 12, C1, IMAGE_SIZE, A, B, s)
        uv = _corners(R, t) + rng.normal(0, 0.5, (12, 4, 2))
        try:
            cf = calibrate(uv, 4)
        except DegenerateGeometryError:  # the closed form can fail at this noise level (kx^2 < 0)
            continue
        ml = refine(uv, cf)
        assert ml.rms_reprojection_px < ml.initial_rms_px
        assert ml.rms_reprojection_px < 0.5  # 8n data, 6n+5 parameters: below sigma
        e_cf.append(cf.array / C1.array - 1)
        e_ml.append(ml.intrinsics.array / C1.array - 1)
    assert np.all(np.sqrt(np.mean(np.square(e_ml), 0)) < np.sqrt(np.mean(np.square(e_cf), 0)))


# --------------------------------------------------------------------------------------- robustness
@pytest.mark.parametrize("kind", ["corner off 5 px", "false detection", "bent sheet"])
def test_a_view_that_disagrees_is_rejected_with_a_reason(kind):
    rng, R, t, c = _noisy()
    bad = 3
    if kind == "corner off 5 px":
        c[bad, 1] += [4.0, -3.0]
    elif kind == "false detection":
        c[bad] = [[500, 300], [420, 290], [400, 380], [520, 390]]
    else:  # corner P1 40 mm out of the plane
        P = rectangle_corners(A, B)
        P[0, 2] = 40.0
        c[bad] = project_world(P, R[bad], t[bad], C1) + rng.normal(0, 0.2, (4, 2))
    res = refine(c, calibrate(c, 4))
    assert [i for i, _ in res.rejected_views] == [bad]
    assert "disagrees with the other views" in res.rejected_views[0][1]
    assert bad not in res.views_used and len(res.views_used) == 11 and len(res.R) == 11
    assert _close(res)
    assert any("1 of 12 views rejected" in w for w in res.warnings)
    # without the test the view is used and pulls the estimate
    kept = refine(c, calibrate(c, 4), reject_outliers=False)
    assert kept.views_used == list(range(12)) and not kept.rejected_views


def test_noise_free_views_are_not_rejected_for_rounding_but_a_wrong_one_is():
    """Noise-free corners leave residuals of 1e-13 px whose ratios between views are meaningless: trials 23
    and 70 of the 5-view noise-free cell and 139 of the 12-view one had a view rejected for them."""
    for n, trials in ((5, (23, 70)), (12, (139,))):
        cell = make_cell(SPEC, n, 0.0, 140)
        for i in trials:
            res = refine(cell.uv[i], calibrate(cell.uv[i], 4))
            assert not res.rejected_views and np.allclose(res.intrinsics.array, C1.array, rtol=1e-10)
    c = cell.uv[139].copy()
    c[2, 1] += [0.6, -0.8]
    bad = refine(c, calibrate(c, 4))
    assert [j for j, _ in bad.rejected_views] == [2] and np.allclose(bad.intrinsics.array, C1.array, rtol=1e-10)


def test_clean_views_are_rarely_rejected():
    rng, R, t = _poses(12, 12)
    c0 = _corners(R, t)
    cs = c0 + rng.normal(0, 0.3, (200,) + c0.shape)
    cf = calibrate(cs, 4)
    rej = sum(len(refine(cs[i], cf.array[i]).rejected_views) for i in range(200))
    assert rej <= 8  # level alpha = 0.01 per refinement (Bonferroni over views): ~2 expected


def test_issue_runaway_focal_length_is_rejected_or_reported_never_returned():
    """Issue 10: views whose corners are a little off (here: a wide 430 px camera with unmodelled barrel
    distortion) made the refinement run kx to ~0.02. Now the view that drives it is rejected with the reason,
    or the call raises with a stated reason; kx never leaves [start / max_change, start * max_change]."""
    K = Intrinsics(430.0, 430.0, 320.0, 240.0)
    s = ViewSampling(count=12, distance_mm=(900.0, 1600.0), tilt_deg=(20.0, 50.0), roll_deg=(-20.0, 20.0),
                     aim_jitter_px=40.0, margin_px=10.0)
    from study.geometry.distortion import distort

    seen = 0
    for seed in (13, 24):
        rng, R, t = _poses(seed, 8, K, s, (640, 480))
        c = distort(_corners(R, t, K), K, [-0.3, 0.08]) + rng.normal(0, 0.3, (8, 4, 2))
        cf = calibrate(c, 4)
        try:
            res = refine(c, cf)
        except DegenerateGeometryError as e:
            assert "likelihood" in str(e) or "converge" in str(e)
            continue
        seen += 1
        assert res.rejected_views and all(isinstance(i, int) and w for i, w in res.rejected_views)
        assert cf.kx / 10 < res.intrinsics.kx < cf.kx * 10 and cf.ky / 10 < res.intrinsics.ky < cf.ky * 10
        assert abs(res.intrinsics.kx - 430.0) < 4 * res.stderr["kx"]
        assert any("distortion" in w for w in res.warnings)
    assert seen >= 1


def test_four_views_whose_likelihood_runs_off_raise_and_no_view_is_dropped_to_a_saturated_fit():
    """A seeded trial (4 views at 0.5 px) whose likelihood grows toward kx -> 0. Dropping a view would leave 3
    views (1 residual dof) that fit almost exactly with meaningless error bars (v0 = 1896 +- 17 px for a truth
    of 285): refine raises with the reason instead, also without the kx bound."""
    c1 = dataclasses.replace(SPEC, views=dataclasses.replace(SPEC.views, roll_deg=(-20.0, 20.0)))
    cell = make_cell(c1, 4, 0.5, 200)  # trial 7 of the 4-view, 0.5 px cell
    start = calibrate(cell.uv[7], 4)
    with pytest.raises(DegenerateGeometryError, match="no maximum near the start"):
        refine(cell.uv[7], start)
    with pytest.raises(DegenerateGeometryError, match="did not converge|no maximum|singular"):
        refine(cell.uv[7], start, max_change=1e9)
    assert refine_batch(cell.uv[7:8], start.array).status[0] == 2  # ran off, in the batch a status


def test_a_poor_start_never_comes_back_converged_at_a_wrong_camera():
    """Trial 88 of the 5-view 1 px cell: the closed form is kx = 594, u0 = -1634 (truth 2500, 367). Every pose
    step from there crossed behind the camera, and the fit once came back 'converged' at the start with a
    73 px RMS. Now it converges near the truth or fails with a status / a reason."""
    cell = make_cell(SPEC, 5, 1.0, 200)
    c = cell.uv[88]
    cf = calibrate(c, 4)
    assert cf.kx < 700 and cf.u0 < -1000
    b = refine_batch(c[None], cf.array)
    if b.ok[0]:
        assert b.rms_reprojection_px[0] < 2.0 and np.all(np.abs(b.intrinsics[0] - C1.array) < 4 * b.stderr[0, :4])
    else:
        assert b.status[0] in (1, 2, 6)
    try:
        res = refine(c, cf, reject_outliers=False)
    except DegenerateGeometryError as e:
        assert "no maximum" in str(e) or "stalled" in str(e) or "converge" in str(e)
    else:
        assert res.rms_reprojection_px < 2.0 and _close(res)


# ------------------------------------------------------------------------------- honest error bars
def test_duplicated_views_do_not_shrink_the_error_bars():
    """Issue 11: the same view twice gave model 1 a standard error of 3.5e-11; 20 views repeated 50 times
    divided every standard error by 7."""
    rng, R, t, c = _noisy(13, 20)
    cf = calibrate(c, 4)
    ref = refine(c, cf)
    rep = refine(np.concatenate([c] * 50), cf)
    assert rep.views_used == list(range(20)) and len(rep.rejected_views) == 980
    assert all("exact duplicate" in w for _, w in rep.rejected_views)
    assert all(rep.stderr[k] == pytest.approx(ref.stderr[k], rel=1e-9) for k in K4)
    near = np.concatenate([c, c[:5] + rng.normal(0, 0.2, (5, 4, 2))])  # the same poses again, new noise
    rn = refine(near, cf)
    assert [i for i, _ in rn.rejected_views] == list(range(20, 25))
    assert all("near-duplicate" in w for _, w in rn.rejected_views)
    with pytest.raises(DegenerateGeometryError, match="no redundancy.*duplicate"):
        refine(np.concatenate([c[:1], c[:1]]), cf, model=1)


def test_a_view_shrunk_to_a_few_pixels_is_rejected():
    _, _, _, c = _noisy(14)
    cen = c[2].mean(0)
    c[2] = cen + (c[2] - cen) * 0.02
    res = refine(c, calibrate(np.delete(c, 2, 0), 4))
    assert res.rejected_views[0][0] == 2 and "too small" in res.rejected_views[0][1]
    assert 2 not in res.views_used


def test_nearly_fronto_parallel_views_warn_which_parameter_is_undetermined():
    s = dataclasses.replace(SPEC.views, tilt_deg=(2.0, 6.0))
    rng, R, t = _poses(15, 12, sampling=s)
    c = _corners(R, t) + rng.normal(0, 0.3, (12, 4, 2))
    res = refine(c, Intrinsics(2400.0, 2300.0, 384.0, 288.0))
    assert any("fronto-parallel" in w and "kx is determined only to +-" in w for w in res.warnings), res.warnings
    assert res.stderr["kx"] / res.intrinsics.kx > 0.05


def test_fronto_parallel_views_raise_singular_information():
    c = []
    for x, y in ((0, 0), (400, 100), (-300, 200), (100, -300), (250, 250)):
        Ri, ti = look_at([x, y, 3000.0], [x, y, 0.0], (0.0, 1.0, 0.0))
        c.append(project_world(rectangle_corners(A, B), Ri, ti, C1))
    with pytest.raises(DegenerateGeometryError, match="singular"):
        refine(np.array(c), C1)


def test_given_sigma_gives_normal_intervals_and_a_warning_when_the_residuals_disagree():
    _, _, _, c = _noisy(18, 12, 0.3)
    cf = calibrate(c, 4)
    est = refine(c, cf)
    given = refine(c, cf, sigma_px=0.3)
    assert given.sigma_given and given.sigma_px == 0.3 and not est.sigma_given
    assert given.stderr["kx"] == pytest.approx(est.stderr["kx"] * 0.3 / est.sigma_px, rel=1e-9)
    lo, hi = given.ci95["kx"]
    assert (hi - lo) / 2 == pytest.approx(1.959963984540054 * given.stderr["kx"], rel=1e-12)
    lo, hi = est.ci95["kx"]  # Student's t on the residual degrees of freedom: wider than normal
    assert (hi - lo) / 2 > 1.96 * est.stderr["kx"] and est.dof == 8 * 12 - 6 * 12 - 5
    loud = refine(c, cf, sigma_px=0.05)
    assert any("times sigma_px" in w for w in loud.warnings)


def test_coverage_of_the_95_percent_intervals_on_seeded_scenes():
    """200 seeded scenes (4-20 views, 0.1-0.5 px): the truth inside the reported 95 % interval in
    95 +- 3.1 % (2 sd of a binomial over 200) for each of kx, ky, u0, v0."""
    hits, cnt = np.zeros(4), 0
    for i in range(200):
        rng = np.random.default_rng([7, i])
        n = int(rng.integers(4, 21))
        sig = float(rng.uniform(0.1, 0.5))
        R, t = sample_rectangle_views(rng, n, C1, IMAGE_SIZE, A, B, SPEC.views)
        c = _corners(R, t) + rng.normal(0, sig, (n, 4, 2))
        try:
            res = refine(c, calibrate(c, 4))
        except StudyError:
            continue
        cnt += 1
        hits += [res.ci95[k][0] <= C1.array[j] <= res.ci95[k][1] for j, k in enumerate(K4)]
    assert cnt >= 190
    assert np.all(np.abs(hits / cnt - 0.95) < 0.031), hits / cnt


# --------------------------------------------------------------------------------------- bad input
def test_bad_input():
    _, _, _, c = _noisy(16, 4)
    with pytest.raises(InputError, match="initial"):
        refine(c, [1.0, 2.0])
    with pytest.raises(InputError, match="initial"):
        refine(c, calibrate(np.stack([c, c]), 4))  # a batched closed form
    with pytest.raises(InputError, match=r"corners: expected shape \(n, 4, 2\)"):
        refine(c[None], C1)
    with pytest.raises(InputError, match="corners: contains a non-finite"):
        refine(np.where(c > 400, np.nan, c), C1)
    with pytest.raises(InputError, match="model"):
        refine(c, C1, model=2)
    with pytest.raises(DegenerateGeometryError, match="no redundancy"):
        refine(c[:2], C1)
    with pytest.raises(InputError, match="distortion"):
        refine(c, C1, distortion="k3")
    with pytest.raises(InputError, match="aspect"):
        refine(c, C1, aspect=-1.0)
    with pytest.raises(InputError, match="sigma_px"):
        refine(c, C1, sigma_px=0.0)
    with pytest.raises(InputError, match="alpha"):
        refine(c, C1, alpha=1.5)
    with pytest.raises(InputError, match="sigma_px"):
        cramer_rao_bound(C1, np.eye(3)[None].repeat(4, 0), np.ones((4, 3)), A, B, -1.0)
    with pytest.raises(InputError, match=r"corners: expected shape \(trials, n, 4, 2\)"):
        refine_batch(c, C1.array)
    with pytest.raises(InputError, match="initial"):
        refine_batch(c[None], np.ones((3, 4)))
