"""OpenCV's lens model against OpenCV itself, and the plumb-line estimate against lines drawn through a known lens."""
import cv2
import numpy as np
import pytest

from study.errors import DegenerateGeometryError, InputError
from study.geometry.distortion import (distort, estimate_plumbline, fit_coefficients, line_residuals,
                                       rescale_radial, undistort, undistortion_stretch)

K4 = np.array([530.0, 528.0, 335.0, 236.0])
KM = np.array([[K4[0], 0, K4[2]], [0, K4[1], K4[3]], [0, 0, 1.0]])
FULL = np.array([-0.30, 0.12, 0.0012, -0.0008, -0.02])  # k1 k2 p1 p2 k3
CRIT = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-14)


def test_distort_is_projectpoints_and_undistort_is_undistortpoints():
    rng = np.random.default_rng(0)
    ideal = rng.uniform([20, 20], [620, 460], (400, 2))
    xn = np.c_[(ideal - K4[2:]) / K4[:2], np.ones(len(ideal))]
    ref, _ = cv2.projectPoints(xn, np.zeros(3), np.zeros(3), KM, FULL)
    ours = distort(ideal, K4, FULL)
    assert np.max(np.abs(ours - ref.reshape(-1, 2))) < 1e-9
    back = undistort(ours, K4, FULL)
    assert np.max(np.abs(back - ideal)) < 1e-8
    cvu = cv2.undistortPoints(ours.reshape(-1, 1, 2), KM, FULL, None, None, KM, CRIT).reshape(-1, 2)
    assert np.max(np.abs(back - cvu)) < 1e-5  # OpenCV's fixed-point iteration, 200 rounds
    assert np.array_equal(undistort(ours, K4, [0, 0, 0, 0, 0]), ours)


def test_beyond_the_invertible_radius_is_refused():
    # k1 = -0.5 alone folds over at r = 1/sqrt(3 * 0.5) = 0.82 (normalized): the image corner is beyond
    corner = np.array([[0.0, 0.0]])
    with pytest.raises(DegenerateGeometryError, match="invertible"):
        undistort(corner, K4, [-0.5])
    assert np.all(np.isfinite(undistort(corner, K4, [-0.5], check=False)))
    with pytest.raises(InputError, match="rational"):
        undistort(corner, K4, [0.1, 0, 0, 0, 0, 0.3])
    with pytest.raises(InputError):
        distort(corner, [0.0, 1, 1, 1], FULL)


def test_stretch_is_the_first_order_distance_ratio():
    """A point moved by d along n in the undistorted image moves by d / stretch in the measured image."""
    p = np.array([[600.0, 60.0], [340.0, 240.0]])
    n = np.array([[0.6, 0.8], [1.0, 0.0]])
    s = undistortion_stretch(p, K4, FULL, n)
    q = undistort(p, K4, FULL)
    # the measured displacement that moves q by 1e-3 along n, to first order, has length 1e-3 / s along J_u^T n
    eps = 1e-4
    J = np.stack([(undistort(p + [eps, 0], K4, FULL) - q) / eps, (undistort(p + [0, eps], K4, FULL) - q) / eps], -1)
    assert np.allclose(s, np.linalg.norm(np.einsum("nij,ni->nj", J, n), axis=1), rtol=1e-4)


def _lines(rng, k, centre, f, n=40, noise=0.1):
    """Random straight lines of the ideal image, drawn through the radial lens (k, centre, f) with
    cv2.projectPoints, cut to the 640 x 480 image, plus noise."""
    Kc = np.array([[f, 0, centre[0]], [0, f, centre[1]], [0, 0, 1.0]])
    out = []
    while len(out) < n:
        p0, th = rng.uniform([0, 0], [640, 480]), rng.uniform(0, np.pi)
        ideal = p0 + np.linspace(-260, 260, 220)[:, None] * [np.cos(th), np.sin(th)]
        xn = np.c_[(ideal - centre) / f, np.ones(len(ideal))]
        d, _ = cv2.projectPoints(xn, np.zeros(3), np.zeros(3), Kc, np.array([*k, 0, 0, 0]))
        d = d.reshape(-1, 2)
        ok = (d[:, 0] > 0) & (d[:, 0] < 640) & (d[:, 1] > 0) & (d[:, 1] < 480)
        if ok.sum() > 30:
            out.append(d[ok] + rng.normal(0, noise, (ok.sum(), 2)))
    return out


def test_plumbline_recovers_k1_k2_and_the_centre():
    L = _lines(np.random.default_rng(1), (-0.3, 0.13), (340.0, 233.0), 530.0)
    r = estimate_plumbline(L, (340.0, 233.0), 530.0, fit_centre=False)
    assert abs(r.k[0] + 0.3) < 0.003 and abs(r.k[1] - 0.13) < 0.006  # measured 0.0007, 0.0008
    assert r.rms_before > 1.0 and r.rms_after < 0.11
    rc = estimate_plumbline(L, (319.5, 239.5), 530.0)  # centre started 21 px away
    assert np.max(np.abs(rc.centre - [340.0, 233.0])) < 1.0
    assert abs(rc.k[0] + 0.3) < 0.003
    assert set(rc.stderr) == {"k1", "k2", "cx", "cy"} and rc.stderr["cx"] < 1.0


def test_plumbline_k1_only_and_the_focal_length_only_scales_the_coefficients():
    L = _lines(np.random.default_rng(2), (-0.25, 0.0), (340.0, 233.0), 530.0)
    a = estimate_plumbline(L, (340.0, 233.0), 530.0, n_coeffs=1, fit_centre=False)
    assert abs(a.k[0] + 0.25) < 0.002 and a.k[1] == 0.0
    b = estimate_plumbline(L, (340.0, 233.0), 400.0, n_coeffs=1, fit_centre=False)
    assert np.allclose(rescale_radial(b.k, 400.0, 530.0), a.k, rtol=1e-3, atol=1e-6)
    p = np.array([[12.0, 30.0], [600.0, 420.0]])
    assert np.allclose(undistort(p, a.camera, a.coefficients), undistort(p, b.camera, b.coefficients),
                       atol=1e-3)


def test_a_bent_line_is_rejected():
    L = _lines(np.random.default_rng(4), (-0.3, 0.13), (340.0, 233.0), 530.0)
    s = np.linspace(0, 1, len(L[0]))
    L[0] = L[0] + (8.0 * 4 * s * (1 - s))[:, None] * np.array([0.6, 0.8])  # an 8 px bow
    r = estimate_plumbline(L, (340.0, 233.0), 530.0, fit_centre=False)
    assert [i for i, _ in r.rejected_lines] == [0] and "not straight" in r.rejected_lines[0][1]
    assert abs(r.k[0] + 0.3) < 0.003 and r.n_lines == len(L) - 1


def test_residuals_are_zero_for_exactly_straight_lines_and_bad_input_is_refused():
    L = _lines(np.random.default_rng(5), (-0.3, 0.13), (340.0, 233.0), 530.0, n=5, noise=0.0)
    r = line_residuals(L, [530.0, 530.0, 340.0, 233.0], [-0.3, 0.13])
    assert max(np.max(np.abs(x)) for x in r) < 1e-6
    with pytest.raises(InputError, match="at least two lines"):
        estimate_plumbline(L[:1], (340.0, 233.0), 530.0)
    with pytest.raises(InputError, match="3 points"):
        estimate_plumbline([L[0], L[1][:2]], (340.0, 233.0), 530.0)


def test_fit_coefficients_reexpresses_a_map_about_another_centre():
    """The plumb-line's radial map about its own centre (k1 = -0.31 at f = 531), re-expressed about a principal
    point 4 px away, over the central 80 % of the image: p1, p2 absorb the offset to first order (measured
    0.18 px at most), radial terms alone cannot (1.6 px)."""
    rng = np.random.default_rng(6)
    pts = rng.uniform([64, 48], [576, 432], (2000, 2))
    Kd = np.array([640.0, 640.0, 343.0, 236.0])
    kd = [-0.45, 0.22, 0, 0, 0]
    same, err0 = fit_coefficients(pts, Kd, kd, Kd, "k1k2")
    assert np.allclose(same, kd, atol=1e-9) and err0 < 1e-6
    Kt = np.array([531.0, 532.0, 340.0, 233.0])
    c, err = fit_coefficients(pts, Kd, kd, Kt, "k1k2p1p2")
    _, err_radial = fit_coefficients(pts, Kd, kd, Kt, "k1k2")
    assert err < 0.25 and err_radial > 1.0
    q = undistort(pts, Kd, kd)
    assert np.max(np.linalg.norm(distort(q, Kt, c) - pts, axis=1)) < 0.25
