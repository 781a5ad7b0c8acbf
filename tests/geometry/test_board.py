"""The joint fit on every point of a known planar pattern (study.geometry.board): against the truth of seeded
synthetic views, against cv2.calibrateCamera on the same points (the peer maximizes the same likelihood), the
model choice on a lens-free camera, and bad input."""
import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from study.errors import DegenerateGeometryError, InputError
from study.geometry.board import board_poses, refine_board, select_distortion

KM = np.array([[530.0, 0, 335.0], [0, 532.0, 236.0], [0, 0, 1]])
K4 = np.array([530.0, 532.0, 335.0, 236.0])
SIZE = (640, 480)
OBJ = np.mgrid[0:9, 0:6].T.reshape(-1, 2).astype(float)


def views(dist, n=12, noise=0.2, seed=0):
    rng = np.random.default_rng(seed)
    pts, Rs, ts = [], [], []
    O3 = np.c_[OBJ, np.zeros(len(OBJ))]
    while len(pts) < n:
        R = Rotation.from_euler("xyz", rng.uniform([-35, -35, -25], [35, 35, 25]), degrees=True).as_matrix()
        t = np.array([rng.uniform(-4.5, -3.5), rng.uniform(-3, -2), rng.uniform(9.5, 12.0)])
        uv = cv2.projectPoints(O3, cv2.Rodrigues(R)[0], t, KM, np.asarray(dist, float))[0].reshape(-1, 2)
        if uv.min() < 5 or uv[:, 0].max() > SIZE[0] - 5 or uv[:, 1].max() > SIZE[1] - 5:
            continue
        pts.append(uv + rng.normal(0, noise, uv.shape))
        Rs.append(R)
        ts.append(t)
    return np.array(pts), np.array(Rs), np.array(ts)


def test_same_answer_as_opencv_on_the_same_points():
    x, _, _ = views([-0.3, 0.12, 0.001, -0.0005, 0.0], seed=1)
    fit = refine_board(x, OBJ, [500, 500, 320, 240], terms="k1k2p1p2k3")
    O = [np.c_[OBJ, np.zeros(len(OBJ))].astype(np.float32)] * len(x)
    rms, K, d, _, _, sd, _, pve = cv2.calibrateCameraExtended(O, [p.astype(np.float32) for p in x], SIZE, None, None)
    k = fit.intrinsics.array
    assert np.allclose(k, [K[0, 0], K[1, 1], K[0, 2], K[1, 2]], rtol=0, atol=1e-3 * np.array([1, 1, 1, 1]) + 1e-4 * k)
    assert np.allclose(fit.distortion, d.ravel()[:5], atol=1e-4)
    assert fit.rms_px == pytest.approx(rms, rel=1e-4)
    assert np.allclose(fit.per_view_rms_px, pve.ravel(), rtol=1e-3)
    se = [fit.stderr[q] for q in ("kx", "ky", "u0", "v0")]
    assert np.allclose(se, sd.ravel()[:4], rtol=0.02)  # the same first-order error bars


def test_poses_and_intervals_against_the_truth():
    x, Rs, ts = views([-0.3, 0.12, 0, 0, 0], seed=2, noise=0.3)
    fit = refine_board(x, OBJ, [560, 560, 320, 240], terms="k1k2")
    k = fit.intrinsics.array
    for j, q in enumerate(("kx", "ky", "u0", "v0")):
        lo, hi = fit.ci95[q]
        assert lo <= K4[j] <= hi, (q, k[j], fit.ci95[q])
    assert fit.sigma_px == pytest.approx(0.3, rel=0.1)
    ang = np.degrees(np.arccos(np.clip((np.trace(np.swapaxes(fit.R, 1, 2) @ Rs, axis1=1, axis2=2) - 1) / 2, -1, 1)))
    assert ang.max() < 0.5 and np.abs(fit.t - ts).max() < 0.1


def test_a_lens_free_camera_gets_no_distortion_bias():
    """Distortion-free views: the model chosen and the intrinsics within their own 95 % intervals of the truth
    (the plumb-line-then-fixed chain of v0 put v0 51 px off)."""
    hits = 0
    for seed in range(8):
        x, _, _ = views([0, 0, 0, 0, 0], seed=10 + seed, noise=0.3)
        ch = select_distortion(x, OBJ, [560, 560, 320, 240])
        fit = ch.chosen
        hits += fit.terms == "none"
        for j, q in enumerate(("kx", "ky", "u0", "v0")):
            lo, hi = fit.ci95[q]
            assert lo - 0.5 * (hi - lo) <= K4[j] <= hi + 0.5 * (hi - lo), (seed, q, fit.terms, fit.ci95[q])
        assert "Bayesian information criterion" in ch.reason
    assert hits >= 6


def test_a_strong_lens_chooses_the_radial_terms():
    x, _, _ = views([-0.3, 0.12, 0, 0, 0], seed=3)
    ch = select_distortion(x, OBJ, [560, 560, 320, 240])
    assert ch.chosen.terms in ("k1k2", "k1k2p1p2")
    assert ch.fits["none"].bic > ch.chosen.bic + 100


def test_start_poses_from_homographies():
    x, Rs, ts = views([0, 0, 0, 0, 0], seed=4, noise=0.0)
    R, t = board_poses(x, OBJ, K4)
    assert np.abs(R - Rs).max() < 1e-6 and np.abs(t - ts).max() < 1e-5


def test_bad_input():
    x, _, _ = views([0, 0, 0, 0, 0], n=3, seed=5)
    with pytest.raises(InputError, match="terms"):
        refine_board(x, OBJ, K4, terms="k9")
    with pytest.raises(InputError, match="object_points"):
        refine_board(x, OBJ[:10], K4)
    with pytest.raises(InputError, match="initial"):
        refine_board(x, OBJ, [0, 1, 2, 3])
    with pytest.raises(DegenerateGeometryError, match="residuals"):
        refine_board(x[:1, :5], OBJ[:5], K4, terms="k1k2p1p2k3")
    flat = np.repeat(x[:1], 3, axis=0)  # one pose three times: the intrinsics are not observable
    with pytest.raises(DegenerateGeometryError):
        refine_board(flat, OBJ, K4, terms="none")
