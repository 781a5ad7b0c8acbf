"""Lens distortion: OpenCV's model (study.geometry.distortion) and its joint estimation in the refinement,
from the corners and from points along straight edges (plumb-line information).

Independent truths: OpenCV 5 (cv2.projectPoints, cv2.undistortPoints), the seeded ground truth, scipy's
least_squares on an independent residual, and a dense finite-difference information matrix whose edge rows are
the exact point-to-curve distances computed here (the analytic Jacobian's check). No timing here.
"""
from __future__ import annotations

import numpy as np
import pytest
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from study.errors import DegenerateGeometryError, InputError
from study.geometry.calibration import calibrate
from study.geometry.camera import C1, IMAGE_SIZE, Intrinsics, rectangle_corners
from study.geometry.distortion import (as_coefficients, distort, distort_normalized, distortion_jacobian, undistort,
                                       undistort_normalized)
from study.geometry.refine import ViewEdges, cramer_rao_bound, refine
from study.world.sampling import sample_rectangle_views
from study.world.specs import load_spec

cv2 = pytest.importorskip("cv2")
A, B = 300.0, 200.0
K4 = ("kx", "ky", "u0", "v0")
SPEC = load_spec("calibration_c1")


def _poses(seed: int, n: int):
    rng = np.random.default_rng(seed)
    R, t = sample_rectangle_views(rng, n, C1, IMAGE_SIZE, A, B, SPEC.views)
    return rng, R, t


def _pixels(Xw, R, t, k4, dist):
    """Pixels of world points ``Xw (n, m, 3)`` in views ``R (n, 3, 3)``, ``t (n, 3)``, through the distortion."""
    Xc = np.einsum("nij,nmj->nmi", R, Xw) + t[:, None, :]
    xd = distort_normalized(Xc[..., :2] / Xc[..., 2:3], dist)
    return np.stack([k4[0] * xd[..., 0] + k4[2], k4[1] * xd[..., 1] + k4[3]], -1)


def _corners(R, t, dist, K=C1):
    return _pixels(np.broadcast_to(rectangle_corners(A, B), (len(R), 4, 3)), R, t, K.array, dist)


def _edges(R, t, dist, m=40, sigma=0.0, rng=None, x_lines_mm=(), y_lines_mm=(), m_line=40):
    """Per view: ``m`` edge points equally spaced inside each side (ends excluded) and ``m_line`` on each
    extra line y_w = c (``x_lines_mm``) and x_w = c (``y_lines_mm``), with noise ``sigma``."""
    f = (np.arange(m) + 1.0) / (m + 1.0)
    fl = (np.arange(m_line) + 1.0) / (m_line + 1.0)
    P = rectangle_corners(A, B)
    sides = [P[k] + f[:, None] * (P[(k + 1) % 4] - P[k]) for k in range(4)]
    lines = [np.stack([-A + 2 * A * fl, np.full(m_line, c), 0 * fl], -1) for c in x_lines_mm]
    lines += [np.stack([np.full(m_line, c), -B + 2 * B * fl, 0 * fl], -1) for c in y_lines_mm]
    out = []
    for i in range(len(R)):
        pts = [_pixels(X[None], R[i:i + 1], t[i:i + 1], C1.array, dist)[0] for X in sides + lines]
        if sigma > 0:
            pts = [p + rng.normal(0.0, sigma, p.shape) for p in pts]
        nx = len(x_lines_mm)
        out.append(ViewEdges(sides=pts[:4], x_lines=dict(enumerate(pts[4:4 + nx])),
                             y_lines=dict(enumerate(pts[4 + nx:]))))
    return out


# ---------------------------------------------------------------------------------- the model itself
def test_distort_matches_cv2_project_points_and_undistort_inverts_it():
    rng = np.random.default_rng(1)
    K = np.array([530.0, 525.0, 320.0, 240.0])
    Km = np.array([[530.0, 0, 320.0], [0, 525.0, 240.0], [0, 0, 1.0]])
    d = np.array([-0.29, 0.08, 0.001, -0.0015, 0.02])
    X = np.c_[rng.uniform(-0.6, 0.6, (400, 2)), np.ones(400)]
    ideal = np.c_[K[0] * X[:, 0] + K[2], K[1] * X[:, 1] + K[3]]
    ref = cv2.projectPoints(X, np.zeros(3), np.zeros(3), Km, d)[0][:, 0]
    ours = distort(ideal, K, d)
    assert np.max(np.abs(ours - ref)) < 1e-9
    assert np.max(np.abs(distort(ideal, Intrinsics(*K), d) - ref)) < 1e-9
    und = undistort(ours, K, d)
    assert np.max(np.abs(und - ideal)) < 1e-9
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-15)
    cvu = cv2.undistortPoints(ours.reshape(-1, 1, 2), Km, d, None, None, Km, crit)[:, 0]
    assert np.max(np.abs(cvu - und)) < 1e-8
    # OpenCV's default (5 fixed-point steps) is visibly short of convergence for this lens; ours is not
    cv5 = cv2.undistortPoints(ours.reshape(-1, 1, 2), Km, d, None, None, Km)[:, 0]
    assert np.max(np.abs(cv5 - ideal)) > 1e-3


def test_distortion_jacobian_matches_finite_differences():
    rng = np.random.default_rng(2)
    xy = rng.uniform(-0.5, 0.5, (50, 2))
    d = [-0.29, 0.08, 0.001, -0.0015, 0.02]
    J = distortion_jacobian(xy, d)
    h = 1e-7
    for j in range(2):
        e = np.zeros(2)
        e[j] = h
        fd = (distort_normalized(xy + e, d) - distort_normalized(xy - e, d)) / (2 * h)
        assert np.allclose(J[..., :, j], fd, atol=1e-8)


def test_distortion_coefficients_and_fold():
    assert np.array_equal(as_coefficients(None), np.zeros(5))
    assert np.array_equal(as_coefficients([-0.3]), [-0.3, 0, 0, 0, 0])
    assert np.array_equal(as_coefficients([-0.3, 0.1]), [-0.3, 0.1, 0, 0, 0])
    assert np.array_equal(as_coefficients([[-0.3, 0.1, 0.01, 0.02]]), [-0.3, 0.1, 0.01, 0.02, 0])
    for bad in ([1, 2, 3], [0.0] * 6, [], [np.nan], "k1"):
        with pytest.raises(InputError, match="distortion"):
            as_coefficients(bad)
    # strong barrel x_d = x (1 - 0.6 x^2): the map folds at x = 1 / sqrt(1.8), x_d = 0.497; a distorted point
    # beyond that has no preimage
    xy, ok = undistort_normalized(np.array([[0.3, 0.0], [0.6, 0.0]]), [-0.6])
    assert ok[0] and not ok[1] and np.all(np.isfinite(xy))
    assert distort_normalized(xy[:1], [-0.6]) == pytest.approx(np.array([[0.3, 0.0]]), abs=1e-14)
    with pytest.raises(DegenerateGeometryError, match="fold"):
        undistort(np.array([[2000.0, 240.0]]), [500.0, 500.0, 320.0, 240.0], [-0.6])
    with pytest.raises(InputError, match="K"):
        distort(np.zeros((3, 2)), [500.0, -1.0, 320.0, 240.0], [-0.1])


# ------------------------------------------------------------------ the analytic Jacobian, edge rows
def _curve_distance(e, yfix, fv, R, t, k4, dist, s0):
    """Signed distances of observed points ``e (n, M, 2)`` to the imaged, distorted world lines through them
    (``y_w = fv`` where ``yfix``, else ``x_w = fv``; ``fv (M,)`` in units of a) in n views, by Gauss-Newton on
    each point's position along its line from ``s0 (M,)`` with central-difference tangents: the exact
    orthogonal distance, computed independently of the module."""
    def pix(s):
        f = np.broadcast_to(fv, s.shape)
        X = np.where(yfix[:, None], np.stack([s, f, 0 * s], -1), np.stack([f, s, 0 * s], -1))
        return _pixels(X, R, t, k4, dist)

    s = np.broadcast_to(s0, e.shape[:2]).copy()
    for _ in range(12):
        tau = (pix(s + 1e-5) - pix(s - 1e-5)) / 2e-5
        s = s - np.sum((pix(s) - e) * tau, -1) / np.sum(tau * tau, -1)
    tau = (pix(s + 1e-5) - pix(s - 1e-5)) / 2e-5
    d = pix(s) - e
    return (tau[..., 0] * d[..., 1] - tau[..., 1] * d[..., 0]) / np.linalg.norm(tau, axis=-1)


def _dense_information(R, t, k4, dist, dfree, side_s, line_obs=(), sigma=1.0):
    """Dense ``J^T J / sigma^2`` from central differences over [kx, ky, u0, v0, rho, free distortion
    coefficients, line offsets, per view (rotation vector, t/a)] of the corner pixels and of the distances of
    edge points to their curves. ``side_s``: free coordinate of the edge points on each side at the truth
    (P1P2 and P3P4: x / a; P2P3 and P4P1: y / b); ``line_obs``: ``[(axis "x" | "y", offset c / a, free
    coordinates / a)]`` of extra lines (``y_w = c`` for "x", ``x_w = c`` for "y"), one shared offset each,
    seen in every view."""
    n = len(R)
    rho = B / A
    nl = len(line_obs)
    g0 = 5 + len(dfree)
    yfix = np.concatenate([np.full(len(side_s[0]), True), np.full(len(side_s[1]), False),
                           np.full(len(side_s[2]), True), np.full(len(side_s[3]), False)]
                          + [np.full(len(s0), ax == "x") for ax, _, s0 in line_obs])
    s0 = np.concatenate([side_s[0], side_s[1] * rho, side_s[2], side_s[3] * rho] + [s for _, _, s in line_obs])

    def unpack(p):
        d = np.array(dist, float)
        d[list(dfree)] = p[5:5 + len(dfree)]
        pose = p[g0 + nl:].reshape(n, 6)
        return p[:4], p[4], d, p[g0:g0 + nl], Rotation.from_rotvec(pose[:, :3]).as_matrix() @ R, pose[:, 3:]

    def fixed(r, offs):  # the fixed coordinate of each point's line
        vals = [r, -1.0, -r, 1.0] + list(offs)
        sizes = [len(x) for x in side_s] + [len(s) for _, _, s in line_obs]
        return np.concatenate([np.full(m, v) for v, m in zip(vals, sizes)])

    p0 = np.concatenate([k4, [rho], np.asarray(dist, float)[list(dfree)], [c for _, c, _ in line_obs],
                         np.concatenate([np.zeros((n, 3)), t], 1).ravel()])
    k0, _, d0, o0, R0, t0 = unpack(p0)
    fv0 = fixed(rho, o0)
    X0 = np.where(yfix[:, None], np.stack([s0, fv0, 0 * s0], -1), np.stack([fv0, s0, 0 * s0], -1))
    obs = _pixels(np.broadcast_to(X0, (n,) + X0.shape), R0, t0, k0, d0)

    def resid(p):
        k, r, d, offs, Rp, tp = unpack(p)
        corners = _pixels(np.broadcast_to(rectangle_corners(1.0, r), (n, 4, 3)), Rp, tp, k, d)
        return np.concatenate([corners.ravel(), _curve_distance(obs, yfix, fixed(r, offs), Rp, tp, k, d, s0).ravel()])

    J = np.empty((len(resid(p0)), p0.size))
    for j in range(p0.size):
        h = 1e-6 * max(1.0, abs(p0[j]))
        e = np.zeros_like(p0)
        e[j] = h
        J[:, j] = (resid(p0 + e) - resid(p0 - e)) / (2 * h)
    return J.T @ J / sigma ** 2


def _compare_cov(cov, info, g):
    dense = np.linalg.inv(info)[:g, :g]
    sd = np.sqrt(np.diag(dense))
    assert np.allclose(np.sqrt(np.diag(cov)), sd, rtol=1e-4), np.sqrt(np.diag(cov)) / sd - 1
    assert np.allclose(cov / np.outer(sd, sd), dense / np.outer(sd, sd), atol=1e-4)


@pytest.mark.parametrize("dfree", [(), (0,), (0, 1)])
def test_cramer_rao_bound_with_distortion_and_edges_equals_a_dense_computation(dfree):
    """The bound's corner and edge rows (documented sample positions -1 + 2 (j + 1) / (m + 1) along each side)
    against central differences of the exact point-to-curve distance; the other coefficients fixed non-zero."""
    _, R, t = _poses(22, 5)
    dist = [-0.3, 0.1, 0.001, -0.002, 0.05]
    m = 6
    sv = -1.0 + 2.0 * (np.arange(m) + 1) / (m + 1)
    est = {(): "none", (0,): "k1", (0, 1): "k1k2"}[dfree]
    crb = cramer_rao_bound(C1, R, t, A, B, 0.3, distortion=dist, estimate_distortion=est, edge_samples=m)
    info = _dense_information(R, t / A, C1.array, dist, dfree, [sv] * 4, sigma=0.3)
    _compare_cov(crb["cov"], info, 5 + len(dfree))
    if dfree:
        assert crb["k1"] == pytest.approx(np.sqrt(np.linalg.inv(info)[5, 5]), rel=1e-4)


def test_refine_covariance_with_edges_and_chessboard_lines_equals_a_dense_computation():
    """Noise-free views, a perturbed start, sigma given: the refinement's covariance of all global unknowns
    (intrinsics, aspect, k1, k2 and three line offsets) is that of the dense information at the truth."""
    _, R, t = _poses(33, 5)
    dist = [-0.3, 0.08]
    m = 7
    xl, yl = (-100.0, 50.0), (120.0,)
    c = _corners(R, t, dist)
    ed = _edges(R, t, dist, m=m, x_lines_mm=xl, y_lines_mm=yl, m_line=m)
    res = refine(c, Intrinsics(C1.kx * 1.02, C1.ky * 0.99, C1.u0 + 6, C1.v0 - 8), distortion="k1k2",
                 edge_points=ed, sigma_px=0.3)
    assert res.param_names == ("kx", "ky", "u0", "v0", "aspect", "k1", "k2", "line_x_0", "line_x_1", "line_y_0")
    f = (np.arange(m) + 1.0) / (m + 1.0)
    # the points' free coordinates: P1 -> P2 runs from x = a to -a, P2 -> P3 from y = b to -b (the dense
    # function takes the Y sides' coordinates in units of b), P3 -> P4 from x = -a to a, P4 -> P1 from y = -b to b
    side_s = [1 - 2 * f, 1 - 2 * f, -1 + 2 * f, -1 + 2 * f]
    lines = [("x", y / A, -1 + 2 * f) for y in xl] + [("y", x / A, (-B + 2 * B * f) / A) for x in yl]
    info = _dense_information(R, t / A, C1.array, dist + [0, 0, 0], (0, 1), side_s, lines, sigma=0.3)
    _compare_cov(res.cov, info, 10)


# ------------------------------------------------------------------------------------ recovery
def test_noise_free_recovery_with_distortion_edges_and_chessboard_lines():
    _, R, t = _poses(31, 8)
    dist = [-0.3, 0.08]
    c = _corners(R, t, dist)
    ed = _edges(R, t, dist, m=15, x_lines_mm=(-100.0, 50.0), y_lines_mm=(120.0,), m_line=12)
    start = Intrinsics(C1.kx * 1.02, C1.ky * 0.99, C1.u0 + 6, C1.v0 - 8)
    res = refine(c, start, distortion="k1k2", edge_points=ed)
    assert np.allclose(res.intrinsics.array, C1.array, rtol=1e-7)
    assert np.allclose(res.distortion, [-0.3, 0.08, 0, 0, 0], atol=1e-7)
    assert res.aspect == pytest.approx(B / A, rel=1e-8)
    assert res.line_offsets[("x", 0)] == pytest.approx(-100.0 / A, abs=1e-8)
    assert res.line_offsets[("x", 1)] == pytest.approx(50.0 / A, abs=1e-8)
    assert res.line_offsets[("y", 0)] == pytest.approx(120.0 / A, abs=1e-8)
    assert res.edge_rms_px < 1e-6 and res.rms_reprojection_px < 1e-6 < res.initial_rms_px
    # the same with fixed known coefficients (not estimated); the mapping form of the edge input
    fixed = refine(c, start, distortion=[-0.3, 0.08],
                   edge_points=[{"sides": e.sides} for e in ed])
    assert np.allclose(fixed.intrinsics.array, C1.array, rtol=1e-8) and "k1" not in fixed.stderr
    assert np.array_equal(fixed.distortion, [-0.3, 0.08, 0, 0, 0])


def test_refine_with_k1_is_the_least_squares_optimum_of_an_independent_residual():
    """Corners only, k1 estimated: scipy's least_squares on the corner error through distort_normalized."""
    rng, R, t = _poses(44, 10)
    c = _corners(R, t, [-0.3]) + rng.normal(0, 0.2, (10, 4, 2))
    ours = refine(c, calibrate(c, 4), distortion="k1")
    n = len(c)

    def resid(p):
        pose = p[6:].reshape(n, 6)
        R_ = Rotation.from_rotvec(pose[:, :3]).as_matrix() @ ours.R
        X = np.broadcast_to(rectangle_corners(1.0, p[4]), (n, 4, 3))
        return (_pixels(X, R_, pose[:, 3:], p[:4], [p[5]]) - c).ravel()

    p0 = np.concatenate([ours.intrinsics.array * [1.005, 0.995, 1, 1], [ours.aspect], [ours.distortion[0] * 0.9],
                         np.concatenate([np.zeros((n, 3)), ours.t], 1).ravel()])
    ls = least_squares(resid, p0, x_scale="jac", xtol=1e-15, ftol=1e-15, gtol=1e-15)
    se = np.array([ours.stderr[k] for k in (*K4, "aspect", "k1")])
    mine = np.r_[ours.intrinsics.array, ours.aspect, ours.distortion[0]]
    assert np.all(np.abs(mine - ls.x[:6]) < 2e-3 * se), (mine - ls.x[:6]) / se


# ------------------------------------------------------------------------------ Monte-Carlo accuracy
def test_distortion_with_edge_points_is_unbiased_at_the_bound_and_corners_only_is_honest():
    """C1 with k1 = -0.3 (normalized): 40 edge points per side (0.2 px) plus the corners. 100 draws."""
    rng, R, t = _poses(51, 12)
    sigma, dist = 0.2, [-0.3]
    c0 = _corners(R, t, dist)
    crb = cramer_rao_bound(C1, R, t, A, B, sigma, distortion=dist, estimate_distortion="k1", edge_samples=40)
    crb_c = cramer_rao_bound(C1, R, t, A, B, sigma, distortion=dist, estimate_distortion="k1")
    names = (*K4, "k1")
    truth = np.r_[C1.array, -0.3]
    bound = np.array([crb[k] for k in names])
    bound_c = np.array([crb_c[k] for k in names])
    e_e, e_c, z_c = [], [], []
    warned = 0
    for _ in range(100):
        c = c0 + rng.normal(0, sigma, c0.shape)
        ed = _edges(R, t, dist, 40, sigma, rng)
        cf = calibrate(c, 4)
        r = refine(c, cf, distortion="k1", edge_points=ed)
        e_e.append(np.r_[r.intrinsics.array, r.distortion[0]] - truth)
        rc = refine(c, cf, distortion="k1")
        d = np.r_[rc.intrinsics.array, rc.distortion[0]] - truth
        e_c.append(d)
        z_c.append(d / np.array([rc.stderr[k] for k in names]))
        warned += any("k1 is weakly determined" in w for w in rc.warnings)
    e_e, e_c, z_c = np.array(e_e), np.array(e_c), np.array(z_c)
    rms = np.sqrt(np.mean(e_e ** 2, 0))
    assert np.all(np.abs(rms / bound - 1) < 0.22), rms / bound  # 100 draws: sd of the RMS ~ 7 %
    assert np.all(np.abs(e_e.mean(0)) < 3 * bound / 10)  # unbiased within 3 standard errors of the mean
    # corners alone: k1 and the principal point are weakly determined (a bound 2x larger and more); the
    # estimate is then no longer efficient (u0 RMS ~1.4 x the linearized bound over 300 draws), but every fit
    # converges, the error bars grow with the bound and k1 is warned about
    rms_c = np.sqrt(np.mean(e_c ** 2, 0))
    assert np.all(bound_c > 2 * bound)
    assert np.all((rms_c / bound_c > 0.8) & (rms_c / bound_c < 1.7)), rms_c / bound_c
    zr = np.sqrt(np.mean(z_c ** 2, 0))
    assert np.all(zr[:4] > 0.8) and np.all(zr[:4] < 1.3) and zr[4] < 2.0, zr
    assert warned >= 50


def test_unmodelled_distortion_is_estimated_when_asked():
    """The issue's wide lens (430 px, k1 = -0.3, k2 = 0.08, 8 views, 0.3 px): with distortion='k1k2' every
    view is used and the coefficients come back within their error bars."""
    from study.world.sampling import ViewSampling

    K = Intrinsics(430.0, 430.0, 320.0, 240.0)
    s = ViewSampling(count=12, distance_mm=(900.0, 1600.0), tilt_deg=(20.0, 50.0), roll_deg=(-20.0, 20.0),
                     aim_jitter_px=40.0, margin_px=10.0)
    rng = np.random.default_rng(13)
    R, t = sample_rectangle_views(rng, 8, K, (640, 480), A, B, s)
    c = _corners(R, t, [-0.3, 0.08], K) + rng.normal(0, 0.3, (8, 4, 2))
    res = refine(c, calibrate(c, 4), distortion="k1k2")
    assert not res.rejected_views and res.views_used == list(range(8))
    assert abs(res.intrinsics.kx - 430.0) < 4 * res.stderr["kx"]
    assert abs(res.distortion[0] + 0.3) < 4 * res.stderr["k1"] and abs(res.distortion[1] - 0.08) < 4 * res.stderr["k2"]


# --------------------------------------------------------------------------------------- bad input
def test_bad_edge_input():
    _, R, t = _poses(16, 4)
    c = _corners(R, t, None)
    with pytest.raises(InputError, match="edge_points"):
        refine(c, C1, edge_points=[None] * 3)
    with pytest.raises(InputError, match=r"edge_points\[0\].sides\[1\]"):
        refine(c, C1, edge_points=[{"sides": [None, np.zeros((3, 3)), None, None]}] + [None] * 3)
    with pytest.raises(InputError, match="unknown keys"):
        refine(c, C1, edge_points=[{"side": []}] + [None] * 3)
    with pytest.raises(InputError, match="non-finite"):
        refine(c, C1, edge_points=[[np.full((3, 2), np.nan), None, None, None]] + [None] * 3)
    with pytest.raises(InputError, match="edge_sigma_ratio"):
        refine(c, C1, edge_sigma_ratio=0.0)
    with pytest.raises(InputError, match="distortion"):
        cramer_rao_bound(C1, R, t, A, B, 0.3, distortion=[1, 2, 3])


def test_cli_calibrate_refine_estimates_distortion(tmp_path, capsys):
    """``study calibrate --refine --distortion k1`` (kept here: the CLI tests' file is reworked elsewhere)."""
    import json

    from study.cli import main

    rng, R, t = _poses(61, 12)
    c = _corners(R, t, [-0.3]) + rng.normal(0, 0.1, (12, 4, 2))
    path = tmp_path / "views.json"
    path.write_text(json.dumps({"image_size": list(IMAGE_SIZE), "views": [{"corners": v.tolist()} for v in c]}))
    assert main(["calibrate", str(path), "--model", "4", "--refine", "--distortion", "k1"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out["stderr"]) == {"kx", "ky", "u0", "v0", "k1"} and len(out["distortion"]) == 5
    assert abs(out["distortion"][0] + 0.3) < 4 * out["stderr"]["k1"] and abs(out["kx"] - C1.kx) < 4 * out["stderr"]["kx"]
    assert isinstance(out["warnings"], list) and out["refinement_rejected_views"] == []
    assert main(["calibrate", str(path), "--model", "4", "--distortion", "k1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--distortion" in err and "--refine" in err
