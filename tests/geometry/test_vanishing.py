"""Least-squares vanishing points of many lines, the rectangle they imply, and the leave-one-out screen, checked
against the projection (the truth) and the closed forms of study.geometry.calibration."""
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from study.errors import DegenerateGeometryError, InputError
from study.geometry.calibration import calibrate, view_terms
from study.geometry.vanishing import (fit_line_robust, intersect_lines, orthogonality_deg, quad_from_groups,
                                      screen_views, vanishing_point)

K = np.array([[800.0, 0, 330], [0, 780, 250], [0, 0, 1]])
K4 = [800.0, 780.0, 330.0, 250.0]


def rot(ax, ay, az):
    return Rotation.from_euler("xyz", [ax, ay, az], degrees=True).as_matrix()


def grid(R, t, rows=6, cols=9, noise=0.0, rng=None):
    """Projected chessboard corners (rows, cols, 2) of a board with unit squares, X along a row."""
    X = np.zeros((rows, cols, 3))
    X[..., 0], X[..., 1] = np.meshgrid(np.arange(cols) - (cols - 1) / 2, np.arange(rows) - (rows - 1) / 2)
    uv = (X @ R.T + t) @ K.T
    uv = uv[..., :2] / uv[..., 2:]
    return uv + (rng.normal(0, noise, uv.shape) if noise else 0.0)


def true_vps(R):
    v = (K @ R).T  # rows: images of the X, Y directions
    return v[0, :2] / v[0, 2], v[1, :2] / v[1, 2]


POSES = [rot(25, -30, 10), rot(-20, 25, -5), rot(30, 20, 30), rot(-25, -20, 15), rot(15, 35, -20), rot(-30, 10, 5)]


def test_noise_free_points_and_lines_through_them():
    R = POSES[0]
    g = grid(R, np.array([0.5, -0.3, 14.0]))
    vx, vy = true_vps(R)
    a = vanishing_point(list(g))
    b = vanishing_point([g[:, c] for c in range(g.shape[1])])
    for est, tru in ((a, vx), (b, vy)):
        assert np.allclose(est.point, tru, rtol=1e-7)
        assert est.rms < 1e-8
        assert np.max(np.abs(est.lines[:, :2] @ est.point - est.lines[:, 2])) < 1e-6 * np.linalg.norm(est.point)


def test_noisy_point_beats_two_lines_and_the_use_mask():
    rng = np.random.default_rng(0)
    R = POSES[0]
    vx, _ = true_vps(R)
    errs_all, errs_two = [], []
    for _ in range(30):
        g = grid(R, np.array([0.5, -0.3, 14.0]), noise=0.2, rng=rng)
        a = vanishing_point(list(g))
        assert a.rms >= a.rms_free
        errs_all.append(np.linalg.norm(a.point - vx))
        errs_two.append(np.linalg.norm(intersect_lines(*(fit_line_robust(g[r])[0] for r in (0, -1))) - vx))
    assert np.sqrt(np.mean(np.square(errs_all))) < 0.8 * np.sqrt(np.mean(np.square(errs_two)))  # 6 lines vs the outer 2
    bad = [p.copy() for p in g]
    bad[2] = bad[2] + np.array([0.0, 5.0]) * np.linspace(-1, 1, len(bad[2]))[:, None]  # a rotated row
    m = vanishing_point(bad, use=[True, True, False, True, True, True])
    assert np.linalg.norm(m.point - a.point) < 0.05 * np.linalg.norm(a.point - K[:2, 2])
    assert len(m.lines) == 6  # the left-out row is still fitted through the point
    with pytest.raises(InputError, match="at least two lines"):
        vanishing_point([g[0]])
    with pytest.raises(DegenerateGeometryError, match="same image line"):
        vanishing_point([g[0], g[0] + 1e-13])


def test_quad_from_groups_has_the_least_squares_points_and_feeds_the_closed_form_exactly():
    quads = []
    for i, R in enumerate(POSES):
        g = grid(R, np.array([0.3 * i - 0.8, 0.2, 13.0 + i]))
        q, vx, vy = quad_from_groups(list(g), [g[:, c] for c in range(g.shape[1])])
        vt = view_terms(q[None])
        assert np.allclose(vt.vp_h[0], vx.point, rtol=1e-9) and np.allclose(vt.vp_v[0], vy.point, rtol=1e-9)
        assert np.allclose(q, [g[0, -1], g[0, 0], g[-1, 0], g[-1, -1]], atol=1e-6) or \
            np.allclose(q, [g[0, 0], g[0, -1], g[-1, -1], g[-1, 0]], atol=1e-6)
        quads.append(q)
    assert np.allclose(calibrate(np.array(quads), 4).array, K4, rtol=1e-7, atol=1e-5)


def test_orthogonality_and_the_screen_reject_the_view_that_disagrees():
    rng = np.random.default_rng(3)
    corners, vxs, vys = [], [], []
    for i, R in enumerate(POSES * 2):
        g = grid(R, np.array([0.2 * i - 1.0, 0.1, 12.0 + 0.5 * i]), noise=0.05, rng=rng)
        if i == 4:  # a false detection: the rows sheared (not a rectangle's parallels)
            g = g + np.array([0.0, 1.0]) * 0.04 * (g[..., :1] - 330.0) * (np.arange(6)[:, None, None] / 5.0)
        q, vx, vy = quad_from_groups(list(g), [g[:, c] for c in range(g.shape[1])])
        corners.append(q)
        vxs.append(vx.v)
        vys.append(vy.v)
    vxs, vys = np.array(vxs), np.array(vys)
    good = [i for i in range(12) if i != 4]
    assert np.max(np.abs(orthogonality_deg(vxs[good], vys[good], K4))) < 0.2
    scr = screen_views(np.array(corners), vxs, vys, 4)
    assert [i for i, _ in scr.rejected] == [4] and "disagrees with the rest" in scr.rejected[0][1]
    assert scr.used == good and abs(scr.residual_deg[4]) > 1.0
    scr2 = screen_views(np.array(corners)[good], vxs[good], vys[good], 4, excluded=[(0, "no feature")])
    assert scr2.rejected == [(0, "no feature")] and np.isnan(scr2.residual_deg[0])
