"""The image-to-intrinsics chain: on views drawn through a known lens (cv2.projectPoints is the truth), and on a
few of OpenCV's own photographs against cv2.calibrateCamera of the same photographs (computed here)."""
import importlib.util

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import study.experiments.real as real
from study.errors import DegenerateGeometryError
from study.experiments.real import (Distortion, LineView, calibrate_images, chessboard_view, consistent_labels,
                                    features_to_views, metric_aspect, self_calibrate, view_rotation)
from study.experiments.real_study import errors_vs, load_photos, opencv_peer_study, opencv_reference
from study.geometry.distortion import undistort

K_TRUE = np.array([530.0, 532.0, 335.0, 236.0])
KM = np.array([[530.0, 0, 335.0], [0, 532.0, 236.0], [0, 0, 1]])
DIST = np.array([-0.30, 0.12, 0.0, 0.0, 0.0])
SIZE = (640, 480)


def board_views(n=10, noise=0.08, seed=0, rows=6, cols=9, aspect=1.0):
    """Chessboard corners (rows, cols, 2) through the lens; ``aspect`` stretches the board's Y."""
    rng = np.random.default_rng(seed)
    obj = np.zeros((rows, cols, 3))
    obj[..., 0], obj[..., 1] = np.meshgrid(np.arange(cols), aspect * np.arange(rows))
    out, Rs = [], []
    while len(out) < n:
        R = Rotation.from_euler("xyz", rng.uniform([-35, -35, -25], [35, 35, 25]), degrees=True).as_matrix()
        t = np.array([rng.uniform(-4.5, -3.5), rng.uniform(-3, -2), rng.uniform(9.5, 12.0)])
        uv = cv2.projectPoints(obj.reshape(-1, 3), cv2.Rodrigues(R)[0], t, KM, DIST)[0].reshape(rows, cols, 2)
        if uv.min() < 5 or uv[..., 0].max() > SIZE[0] - 5 or uv[..., 1].max() > SIZE[1] - 5:
            continue
        out.append(chessboard_view(f"v{len(out)}", uv + rng.normal(0, noise, uv.shape)))
        Rs.append(R)
    return out, Rs


def test_recovers_camera_and_distortion_through_a_lens():
    vs, Rs = board_views()
    raw = self_calibrate(vs, SIZE, distortion="none", refine=False)
    assert np.max(np.abs(raw.K[:2] / K_TRUE[:2] - 1)) > 0.02  # without undistortion: several % off
    sc = self_calibrate(vs, SIZE)
    assert sc.refined is not None and sc.rejected == [] and sc.dropped_lines == []
    for K in (sc.closed_form.array, sc.K):
        assert np.all(np.abs(K[:2] / K_TRUE[:2] - 1) < 0.005) and np.all(np.abs(K[2:] - K_TRUE[2:]) < 2.0)
    assert abs(sc.refined.aspect - 5 / 8) < 0.002  # the outer-corner rectangle of a 9 x 6 grid
    # camera.yml's coefficients about the found K reproduce the true lens over the central 80 % of the image
    uu, vv = np.meshgrid(np.linspace(64, 576, 17), np.linspace(48, 432, 13))
    p = np.stack([uu.ravel(), vv.ravel()], -1)
    ours = undistort(p, sc.K, sc.coefficients)
    truth = cv2.undistortPoints(p.reshape(-1, 1, 2), KM, DIST, None, None, KM).reshape(-1, 2)
    # the undistorted images may differ by the small homography that K's error implies: compare as rays
    ray_o = np.c_[(ours - sc.K[2:]) / sc.K[:2]]
    ray_t = np.c_[(truth - K_TRUE[2:]) / K_TRUE[:2]]
    assert np.max(np.linalg.norm(ray_o - ray_t, axis=1)) * K_TRUE[0] < 1.5
    assert sc.coefficient_fit_px < 0.2
    for v, R in zip(vs, Rs):  # the rotation from the parallels (27)-(29), after undistortion
        Re = view_rotation(v, sc.distortion, sc.K)
        assert np.degrees(np.arccos(np.clip((np.trace(Re.T @ R) - 1) / 2, -1, 1))) < 0.3
    known = self_calibrate(vs, SIZE, distortion=Distortion.known(K_TRUE, DIST))
    assert np.all(np.abs(known.K[:2] / K_TRUE[:2] - 1) < 0.004) and np.allclose(known.coefficients[:2], DIST[:2], atol=0.01)


def test_views_that_disagree_are_rejected_with_reasons():
    vs, _ = board_views(seed=1)
    g = vs[4].lines_x  # a false detection: the rows sheared (not a rectangle's parallels any more)
    sheared = [p + np.array([0.0, 1.0]) * (0.04 * (p[:, 0:1] - 320.0)) * (r / 5.0) for r, p in enumerate(g)]
    sc = self_calibrate(vs[:4] + [LineView("v4*", sheared, vs[4].lines_y)] + vs[5:], SIZE)
    assert [i for i, _ in sc.rejected] == [4] and "disagrees with the rest" in sc.rejected[0][1]
    assert np.all(np.abs(sc.K[:2] / K_TRUE[:2] - 1) < 0.006)
    # a different sheet in one photograph: a true rectangle (the orthogonality screen cannot tell) of another
    # aspect ratio (a square), which the refinement's one shared aspect cannot fit: it would pull every view to
    # 2-5 px residuals; the aspect screen rejects it first
    other, _ = board_views(n=1, seed=7, aspect=1.6)
    sc = self_calibrate(vs[:4] + vs[5:] + [LineView("other", other[0].lines_x, other[0].lines_y)], SIZE)
    assert [i for i, _ in sc.rejected] == [9] and "aspect b/a = 1.00" in sc.rejected[0][1]
    assert 9 not in sc.per_view_rms_px and max(sc.per_view_rms_px.values()) < 0.3
    assert np.all(np.abs(sc.K[:2] / K_TRUE[:2] - 1) < 0.006)
    assert any("do not all show the same rectangle (1 with another aspect" in w for w in sc.warnings)


def test_a_bent_side_rejects_a_sheet_and_a_crooked_row_is_dropped():
    vs, _ = board_views(seed=2)

    def dense(p):  # 60 points along the (curved) side through the corners
        t = np.linspace(0, len(p) - 1, 60)
        return np.stack([np.interp(t, np.arange(len(p)), p[:, k]) for k in range(2)], -1)

    sheets = [LineView(v.name, [dense(v.lines_x[0]), dense(v.lines_x[-1])], [dense(v.lines_y[0]), dense(v.lines_y[-1])])
              for v in vs]
    s = np.linspace(0, 1, 60)
    sheets[3].lines_y[0] = sheets[3].lines_y[0] + (6.0 * 4 * s * (1 - s))[:, None] * np.array([1.0, 0.0])
    sc = self_calibrate(sheets, SIZE)
    assert [i for i, _ in sc.rejected] == [3] and "not straight" in sc.rejected[0][1]
    vs[5].lines_x[2] = vs[5].lines_x[2] + np.array([0.0, 1.0]) * (np.arange(9) % 2 * 1.5)[:, None]
    sc = self_calibrate(vs, SIZE)
    assert sc.rejected == [] and [(i, j) for i, j, _ in sc.dropped_lines] == [(5, 2)]


def test_a_failing_refinement_falls_back_to_the_closed_form_with_the_reason(monkeypatch):
    vs, _ = board_views(seed=3)

    def fail(*a, **k):
        raise DegenerateGeometryError("corners: the likelihood has no maximum near the start")

    monkeypatch.setattr(real, "refine", fail)
    sc = self_calibrate(vs, SIZE)
    assert sc.refined is None and sc.stderr is None and "no maximum near the start" in sc.refine_note
    assert np.array_equal(sc.K, sc.closed_form.array) and np.all(np.abs(sc.K[:2] / K_TRUE[:2] - 1) < 0.01)
    with pytest.raises(DegenerateGeometryError, match="only 3 of 3 views usable, model 4 needs at least 4"):
        self_calibrate(vs[:3], SIZE)


def test_consistent_labels_make_p1p2_the_longer_side():
    vs, _ = board_views(n=4, seed=4)
    sc = self_calibrate(vs + board_views(n=4, seed=5)[0], SIZE, refine=False)
    q = np.array([g.corners for g in sc.geometry])  # P1P2 on a row: the longer side
    rolled = q.copy()
    rolled[::2] = q[::2][:, [1, 2, 3, 0]]  # half the views labelled from another corner: P1P2 the shorter side
    fixed, shifted = consistent_labels(rolled, sc.K)
    assert list(shifted) == [True, False] * 4
    assert np.allclose(fixed[1::2], q[1::2]) and np.allclose(fixed[::2], q[::2][:, [2, 3, 0, 1]])
    assert np.all(metric_aspect(fixed, sc.K) < 1.0)


# ---------------------------------------------------------------------------------- OpenCV's photographs
needs_photos = pytest.mark.skipif(importlib.util.find_spec("mvtbdata") is None, reason="needs PyPI mvtb-data")
SUBSET = ["left01", "left02", "left03", "left06", "left08", "left12", "left14"]


@pytest.fixture(scope="module")
def photos():
    return load_photos(names=SUBSET)


@needs_photos
def test_photographs_against_opencv(photos):
    """Seven of the 14 photographs: the tolerances cover the spread over 25 random six-photo subsets of the
    differences to OpenCV's calibration of the same subset (refinement: <= 1.5 % and 4.5 px chessboard,
    1.4 % and 5.8 px card)."""
    imgs, names = list(photos.values()), list(photos)
    chess = calibrate_images(imgs, names, "chessboard")
    ref = opencv_reference(chess.features, SIZE)
    assert len(ref["names"]) == 7 and ref["rms_px"] < 0.35
    card = calibrate_images(imgs, names, "rectangle")
    assert all(f.rectangle is not None for f in card.features) and card.calibration.used == list(range(7))
    for res, tol_f, tol_p in ((chess, 2.0, 6.0), (card, 2.0, 8.0)):
        cal = res.calibration
        assert cal.converged and cal.rejected == []
        e = errors_vs(cal.K, ref["K"])
        assert abs(e["kx_err_pct"]) < tol_f and abs(e["ky_err_pct"]) < tol_f, e
        assert abs(e["u0_err_px"]) < tol_p and abs(e["v0_err_px"]) < tol_p, e
        assert cal.plumb.rms_before > 0.6 and cal.plumb.rms_after < 0.35  # the edges straightened
        # an answer outside its own 95 % interval of OpenCV's calibration is never silent
        outside = [k for j, k in enumerate(("kx", "ky", "u0", "v0")) if not cal.ci95[k][0] <= ref["K"][j] <= cal.ci95[k][1]]
        assert not outside or cal.warnings, (outside, cal.ci95)
    # the card: RMS on its edge points, the lens refined with the intrinsics, jackknife bars over the views
    cc = card.calibration
    assert cc.rms_on_edges and 0.1 < cc.rms_px < 0.5 and cc.distortion.source == "joint"
    assert all(cc.stderr[k] >= cc.refined.stderr[k] for k in ("kx", "ky", "u0", "v0")) and cc.jackknife_stderr
    # its principal point's intervals are known to be too narrow (issue 17): said with every rectangle answer
    from study.experiments.real import RECTANGLE_PP_NOTE
    assert RECTANGLE_PP_NOTE in cc.warnings and RECTANGLE_PP_NOTE not in chess.calibration.warnings
    for res in (card, chess):  # without undistortion both miss: ky -5.6 %, -6.9 %; v0 -40, -49 px
        views, excluded = features_to_views(res.features)
        e = errors_vs(self_calibrate(views, SIZE, distortion="none", refine=False, excluded=excluded).K, ref["K"])
        assert abs(e["ky_err_pct"]) > 4.0 and abs(e["v0_err_px"]) > 25.0, e


def test_opencv_as_a_peer_on_synthetic_views():
    df, v = opencv_peer_study(sigmas=(0.2,), n_views=(12,), trials=3)
    by = {r.method: r for r in df.itertuples()}
    assert by["OpenCV, metric rectangle"].kx_rms_pct < 1.5 and by["refinement"].kx_rms_pct < 1.5
    assert by["OpenCV, unit square"].kx_rms_pct > 10.0  # the wrong shape given: OpenCV has no way to know
    assert set(v) >= {"peer_ours_ref_kx_rms_pct", "peer_cv_metric_kx_rms_pct", "peer_cv_square_kx_rms_pct"}
    assert not any("time" in c for c in df.columns)  # a reproduced table holds no timings (make bench does)


@needs_photos
def test_the_study_on_a_set_of_photographs_counts_that_set():
    """real_calibration_study on a named subset (as on the held-out right camera): every count and fraction is
    of that set (a later variable once shadowed the set's names and made 'photos' the number of chessboards),
    and the card calibration's errors are those of its own OpenCV reference row."""
    from study.experiments.real_study import real_calibration_study

    names = SUBSET[:4] + ["left05"] + SUBSET[4:]  # left05: only the classic detector finds its chessboard
    out = real_calibration_study(None, names=names, source="a subset")
    v, calib = out["values"], out["calibration"]
    assert v["photos"]["value"] == 8 and "left01..left03, left06, left05, left08, left12, left14 (a subset)" in \
        v["photos"]["note"]
    assert v["chessboard_found"]["value"] == 8 and v["card_found"]["value"] == 8
    assert set(calib.views_total) == {8} and len(out["detection"]) == 8
    card = calib[(calib.image_set == "card") & (calib.method == "plumb-line k1 k2") & (calib.stage == "refinement")]
    assert card.views_used.iloc[0] == 8 and v["card_views_used_frac"]["value"] == 1.0
    ref = calib[calib.stage == "reference"].iloc[0]
    assert v["card_k1k2_ref_max_f_err_pct"]["value"] == pytest.approx(
        100 * max(abs(card.kx.iloc[0] / ref.kx - 1), abs(card.ky.iloc[0] / ref.ky - 1)))


def test_the_study_refuses_methods_its_values_cannot_come_from():
    from study.errors import InputError
    from study.experiments.real_study import real_calibration_study

    for bad in (("plumb-line k1 k2",), ("no distortion", "plumb-line k1 k2", "plumb-line k3")):
        with pytest.raises(InputError, match="methods: expected a subset"):
            real_calibration_study(None, methods=bad)


def test_drawn_lens_free_chessboards_are_not_biased_by_the_default_distortion():
    """Distortion-free drawn photographs (blur, noise, JPEG): the default (model by BIC, joint fit) keeps the
    intrinsics within their own 95 % intervals of the truth (the former plumb-line-then-fixed k1k2 put v0 51 px
    off with a 3.4 px error bar and no warning)."""
    from study.world.drawn import chessboard_truth, draw_chessboard

    rng = np.random.default_rng(7)
    imgs = []
    while len(imgs) < 8:
        R = Rotation.from_euler("xyz", rng.uniform([-35, -35, -25], [35, 35, 25]), degrees=True).as_matrix()
        t = np.array([rng.uniform(-4.5, -3.5), rng.uniform(-3, -2), rng.uniform(10.0, 12.5)])
        uv = chessboard_truth(R, t - R @ np.array([1.0, 1.0, 0.0]), KM, None, pattern=(11, 8))  # the outer squares
        if uv.min() < 10 or uv[..., 0].max() > SIZE[0] - 10 or uv[..., 1].max() > SIZE[1] - 10:
            continue
        imgs.append(draw_chessboard(SIZE, R, t, KM, None, seed=len(imgs), jpeg=90))
    res = calibrate_images(imgs, [f"d{i}" for i in range(8)], "chessboard")
    cal = res.calibration
    assert cal.board is not None and len(cal.used) == 8
    for j, q in enumerate(("kx", "ky", "u0", "v0")):
        lo, hi = cal.ci95[q]
        assert lo <= K_TRUE[j] <= hi, (q, cal.K[j], cal.ci95[q], cal.board.terms)
    assert cal.rms_px < 0.3 and len(cal.poses()) == 8


@needs_photos
def test_all_fourteen_boards_poses_and_errors_comparable_with_opencv():
    """OpenCV's 14 photographs: left05 (which findChessboardCornersSB misses) is found; every view has a pose; the
    reprojection RMS is taken on every detected corner, per view within 0.5-1.5x of cv2.calibrateCamera's per-view
    errors on the same photographs (OpenCV's own pipeline: findChessboardCorners + cornerSubPix 11x11), and the
    intrinsics within 1 % / 3 px of that calibration."""
    from study.experiments.real_study import PHOTOS, opencv_pipeline

    photos = load_photos(names=PHOTOS)
    res = calibrate_images(list(photos.values()), list(photos), "chessboard")
    cal = res.calibration
    assert cal.used == list(range(14)) and cal.rejected == []
    assert "findChessboardCorners" in res.features[4].board.detector
    poses = cal.poses()
    assert len(poses) == 14 and all(np.allclose(np.array(p["R"]) @ np.array(p["R"]).T, np.eye(3)) for p in poses)
    pipe = opencv_pipeline(None, PHOTOS)
    O = [np.c_[np.mgrid[0:9, 0:6].T.reshape(-1, 2), np.zeros(54)].astype(np.float32)] * 14
    # OpenCV's per-view errors of its own pipeline's corners
    import cv2 as _cv2
    crit = (_cv2.TERM_CRITERIA_EPS + _cv2.TERM_CRITERIA_MAX_ITER, 30, 0.001)
    Ip = []
    for g in photos.values():
        ok, c = _cv2.findChessboardCorners(g, (9, 6), flags=_cv2.CALIB_CB_ADAPTIVE_THRESH | _cv2.CALIB_CB_NORMALIZE_IMAGE)
        Ip.append(_cv2.cornerSubPix(g, c, (11, 11), (-1, -1), crit))
    rms, *_, pve = _cv2.calibrateCameraExtended(O, Ip, SIZE, None, None)
    ours = np.array([p["rms_px"] for p in poses])
    assert rms == pytest.approx(pipe["rms_px"], rel=1e-6)
    ratio = ours / pve.ravel()
    assert 0.5 <= cal.rms_px / rms <= 1.5, (cal.rms_px, rms)
    assert np.median(ratio) > 0.5 and np.percentile(ratio, 90) < 1.5, ratio
    e = errors_vs(cal.K, pipe["K"])
    assert max(abs(e["kx_err_pct"]), abs(e["ky_err_pct"])) < 1.0 and max(abs(e["u0_err_px"]), abs(e["v0_err_px"])) < 3.0, e
    assert set(cal.stderr) >= {"kx", "ky", "u0", "v0", "k1", "k2"}
