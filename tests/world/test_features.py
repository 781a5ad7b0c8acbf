"""study.world.features (the OpenCV-based detector) against the analytic projection of rendered scenes, the
accuracy of the previous scipy/Hough detector (commit e602345, measured on these very images), and the
closed forms / scipy equivalents of its building blocks. No timings (make bench: results/bench/detection.csv)."""
import os
import re

import numpy as np
import pytest

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

from study.errors import FeatureError, InputError  # noqa: E402
from study.experiments.render import calibration_views, square_pixel  # noqa: E402
from study.geometry.camera import C1, project_world, rectangle_corners  # noqa: E402
from study.world import features as ff  # noqa: E402
from study.world.primitives import MARKER_INSET, MARKER_SIZE, Box, Quad, marker_color_for  # noqa: E402
from study.world.render import Renderer, degrade  # noqa: E402
from study.world.specs import load_spec  # noqa: E402

pytestmark = pytest.mark.render
SPEC = load_spec("scenes/calibration_c1.toml")

#: corner RMS (px) of the previous detector (scipy labelling + sequential Hough, commit e602345) on the sets
#: of :func:`clean_set`, measured on the same renders (the new one: 0.0236, 0.0174, 0.0189, 0.0216, 0.0216, 0.0372)
PREVIOUS_RMS = {"calib_C1": 0.0237, "calib_C1_square": 0.0175, "calib_C2": 0.0205, "calib_C2_square": 0.0221,
                "rig_C1": 0.0226, "rig_C2": 0.0381}
#: the same on C1's 20 calibration views degraded as in test_blur_and_noise (blur px, noise grey levels); the
#: new one: 0.0372, 0.1105, 0.0434 (and at 2 px blur without noise 0.0257 against 0.0445: its quad colour is
#: sampled as far inside the edge as the background outside, so that the blur biases both alike)
PREVIOUS_RMS_DEGRADED = {(1.0, 10.0): 0.0375, (2.0, 20.0): 0.1193, (0.0, 40.0): 0.0441}


@pytest.fixture(scope="module")
def renderer():
    with Renderer() as r:
        yield r


def _quad(color=(1.0, 1.0, 1.0), marker=True):
    return Quad(rectangle_corners(SPEC.a, SPEC.b), color=color, marker=marker)


def _rms(e):
    return float(np.sqrt(np.mean(np.sum(e ** 2, axis=-1))))


@pytest.fixture(scope="module")
def clean_set(renderer):
    """The image set of scripts/render_corners.py: 20 calibration views x (C1, C2, square-pixel variants)
    and the 24 rig placements in both cameras: images, analytic corners, set labels."""
    imgs, truths, labels = [], [], []
    for cam in ("C1", "C2"):
        seq, R, t = calibration_views(cam)
        for label, K in ((f"calib_{cam}", seq.camera), (f"calib_{cam}_square", square_pixel(seq.camera))):
            for i in range(len(R)):
                imgs.append(renderer.render([_quad()], K, R[i], t[i]).rgb)
                truths.append(project_world(rectangle_corners(seq.a, seq.b), R[i], t[i], K))
                labels.append(label)
    rig = load_spec("scenes/render_rig.toml")
    for rc in rig.sample_placements():
        for cam in rig.cameras:
            imgs.append(renderer.render([Quad(rc.corners_w, color=(1.0, 1.0, 1.0))], cam.intrinsics, cam.R, cam.t).rgb)
            truths.append(project_world(rc.corners_w, cam.R, cam.t, cam.intrinsics))
            labels.append(f"rig_{cam.name}")
    return imgs, np.array(truths), np.array(labels)


# ---------------------------------------------------------------------------------------- ground truth
def test_corners_match_the_analytic_projection(clean_set):
    """128 clean 768x576 views: P1..P4 in Fig. 1's order within 0.03 px RMS of the projection (model (1)),
    and per set no worse than the previous detector (+ 0.002 px: where the profiles fall, measured)."""
    imgs, truth, labels = clean_set
    out = [ff.detect_quad_edges(im) for im in imgs]
    e = np.array([d["corners"] for d in out]) - truth  # in the detector's own order: checks P1..P4 too
    assert len(e) == 128
    assert _rms(e) <= 0.03
    assert np.abs(e).max() < 0.25
    assert np.all(np.abs(e.reshape(-1, 2).mean(axis=0)) < 0.005)  # no half-pixel (or any) offset
    for lab, prev in PREVIOUS_RMS.items():
        assert _rms(e[labels == lab]) <= prev + 0.002, lab
    for d in out:  # the output contract: side P_i P_i+1 is lines[i], through both corners
        assert d["lines"].shape == (4, 3) and d["line_rms"].shape == (4,) and len(d["edge_points"]) == 4
        assert np.all(d["line_rms"] < 0.25) and d["area_px"] > 0 and d["marker_uv"].shape == (2,)
        for i in range(4):
            for p in (d["corners"][i], d["corners"][(i + 1) % 4]):
                assert abs(d["lines"][i, :2] @ p - d["lines"][i, 2]) < 1e-6
            assert np.abs(d["edge_points"][i] @ d["lines"][i, :2] - d["lines"][i, 2]).max() < 0.5


@pytest.mark.parametrize("blur, noise", sorted(PREVIOUS_RMS_DEGRADED))
def test_blur_and_noise(clean_set, blur, noise):
    """C1's 20 calibration views blurred and noisy (study.world.render.degrade): all detected, corner RMS
    within 10 % (+ 0.003 px) of the previous detector's on the same images."""
    imgs, truth, labels = clean_set
    sel = np.nonzero(labels == "calib_C1")[0]
    deg = [degrade(imgs[i], noise, blur, 4242 + 7919 * j) for j, i in enumerate(sel)]
    e = np.array([ff.detect_rectangle(im) for im in deg]) - truth[sel]
    assert _rms(e) <= 1.1 * PREVIOUS_RMS_DEGRADED[(blur, noise)] + 0.003


def test_a_cut_corner_is_extrapolated(renderer):
    """A background-coloured triangle over one corner (a pentagon): the four long sides are fitted and the
    cut corner is their intersection."""
    R, t = SPEC.sample(8)
    cut = Quad(np.array([[300, 200, 1.0], [200, 200, 1.0], [300, 100, 1.0], [300.001, 100.001, 1.0]]),
               color=(0.18, 0.18, 0.2), marker=False)
    for i in range(3):
        img = renderer.render([_quad(marker=False), cut], C1, R[i], t[i]).rgb
        c = ff.detect_quad_edges(img, marker=False)["corners"]
        truth = project_world(rectangle_corners(SPEC.a, SPEC.b), R[i], t[i], C1)
        assert np.linalg.norm(c[:, None] - truth[None], axis=-1).min(axis=1).max() < 0.2


# -------------------------------------------------------------------------------------------- refusals
def test_missing_wrong_colour_tiny_are_reported(renderer):
    with pytest.raises(FeatureError, match="blank.png: no bright quadrilateral"):
        ff.detect_quad_edges(np.full((100, 120, 3), 30, np.uint8), name="blank.png")
    R, t = SPEC.sample(1)
    img = renderer.render([_quad()], C1, R[0], t[0]).rgb
    with pytest.raises(FeatureError, match="colour"):
        ff.detect_quad_edges(img, color=(0.0, 1.0, 0.0))
    with pytest.raises(FeatureError, match="no P1 marker"):
        ff.detect_quad_edges(renderer.render([_quad(marker=False)], C1, R[0], t[0]).rgb)
    tiny = renderer.render([Quad(rectangle_corners(12, 8), color=(1.0, 1.0, 1.0))], C1, R[0], t[0]).rgb
    with pytest.raises(FeatureError, match=r"no bright quadrilateral found \(largest region"):
        ff.detect_quad_edges(tiny)


def test_occluded_and_ambiguous_are_reported(renderer):
    R, t = SPEC.sample(8)
    P = _quad().corners_w
    lo, hi = MARKER_INSET, MARKER_INSET + MARKER_SIZE
    f1, f2 = P[3] - P[2], P[1] - P[2]
    patch = np.array([P[2] + a * f1 + b * f2 for a, b in ((lo, lo), (hi, lo), (hi, hi), (lo, hi))]) + [0, 0, 0.5]
    second = Quad(patch, color=marker_color_for((1.0, 1.0, 1.0)), marker=False)  # a second marker at P3
    for i in range(3):
        with pytest.raises(FeatureError, match="ambiguous"):
            ff.detect_quad_edges(renderer.render([_quad(), second], C1, R[i], t[i]).rgb)
    from study.geometry.camera import look_at

    R, t = look_at([400.0, -500.0, 3000.0], [0.0, 0.0, 0.0])
    blocker = Box(np.eye(3), [0.0, 150.0, 100.0], [500.0, 200.0, 50.0], color=(0.2, 0.7, 0.2))
    img = renderer.render([_quad(), blocker], C1, R, t).rgb
    for kw in ({}, {"color": (1.0, 1.0, 1.0)}):
        with pytest.raises(FeatureError, match="occluded|not a quadrilateral|marker"):
            ff.detect_quad_edges(img, **kw)


def test_non_quadrilaterals_are_reported(renderer):
    R, t = SPEC.sample(8)
    tri = np.array([[300, 200, 0], [-300, 200, 0], [-300, -200, 0], [-299.999, -199.999, 0]], float)
    img = renderer.render([Quad(tri, color=(1.0, 1.0, 1.0), marker=False)], C1, R[0], t[0]).rgb
    with pytest.raises(FeatureError, match=r"not a quadrilateral \(found 3 sides\)"):
        ff.detect_quad_edges(img, marker=False)
    extra = Quad(rectangle_corners(100, 100) + [SPEC.a + 90, SPEC.b - 100, 0], color=(1.0, 1.0, 1.0), marker=False)
    for i in (0, 2):  # an L-shaped white region
        with pytest.raises(FeatureError, match="not a quadrilateral"):
            ff.detect_quad_edges(renderer.render([_quad(), extra], C1, R[i], t[i]).rgb)


def test_bad_input_is_an_input_error():
    with pytest.raises(InputError, match="RGB image"):
        ff.detect_quad_edges(np.zeros((10, 10), np.uint8))
    with pytest.raises(InputError, match="uint8"):
        ff.detect_quad_edges(np.zeros((10, 10, 3), np.float32))
    with pytest.raises(InputError, match="colour"):
        ff.detect_quad_edges(np.zeros((10, 10, 3), np.uint8), color=(2.0, 0.0, 0.0))


# ------------------------------------------------------------------------------------- building blocks
def test_filled_region_is_scipy_fill_holes(clean_set):
    """The region mask (drawContours of the outer contour) is scipy's binary_fill_holes of the 8-connected
    component of the same threshold."""
    import cv2
    from scipy import ndimage

    imgs, _, _ = clean_set
    for im in imgs[::16] + [degrade(imgs[0], 40.0, 2.0, 3)]:
        contour, comp, (v0, u0) = ff._region(im, None, 60.0, 13, "x")
        roi = im[v0:v0 + comp.shape[0], u0:u0 + comp.shape[1]]
        level = ff._otsu_level(ff._grey(cv2.resize(im, (im.shape[1] // 4, im.shape[0] // 4),
                                                   interpolation=cv2.INTER_NEAREST)))
        lab, _ = ndimage.label(ff._segment(roi, None, 60.0, level) > 0, structure=np.ones((3, 3), bool))
        p = contour[0] - [u0, v0]
        assert np.array_equal(ndimage.binary_fill_holes(lab == lab[p[1], p[0]]), comp > 0)


def test_coverage_fast_path_decides_like_the_full_check(clean_set, renderer, monkeypatch):
    """Every call of the coverage check: the bounds-based fast path and the exact sets agree."""
    imgs, _, _ = clean_set
    R, t = SPEC.sample(8)
    cut = Quad(np.array([[300, 200, 1.0], [150, 200, 1.0], [300, 50, 1.0], [300.001, 50.001, 1.0]]),
               color=(0.18, 0.18, 0.2), marker=False)
    notched = [renderer.render([_quad(), cut], C1, R[i], t[i]).rgb for i in range(3)]
    outcomes = []
    orig = ff.coverage_check

    def both(*a, **k):
        res = []
        for fast_path in (True, False):
            try:
                orig(*a, fast_path=fast_path)
                res.append("ok")
            except FeatureError as exc:
                res.append(str(exc))
        outcomes.append(res)
        if res[1] != "ok":
            raise FeatureError(res[1])

    monkeypatch.setattr(ff, "coverage_check", both)
    for im in imgs[::8] + notched + [degrade(imgs[3], 40.0, 2.0, 5)]:
        try:
            ff.detect_quad_edges(im, marker=False)
        except FeatureError:
            pass
    assert len(outcomes) >= 20
    assert all(a == b for a, b in outcomes)
    assert any(b != "ok" for _, b in outcomes)  # the big cut corner is refused (not a quadrilateral)


def _bilinear(img, u, v):
    """Reference bilinear interpolation, pixel centres at integers."""
    u0, v0 = np.floor(u).astype(int), np.floor(v).astype(int)
    fu, fv = (u - u0)[:, None], (v - v0)[:, None]
    f = img.astype(float)
    return ((1 - fu) * (1 - fv) * f[v0, u0] + fu * (1 - fv) * f[v0, u0 + 1]
            + (1 - fu) * fv * f[v0 + 1, u0] + fu * fv * f[v0 + 1, u0 + 1])


def test_sampling_and_fits_against_closed_forms():
    rng = np.random.default_rng(7)
    # cv2.remap is bilinear interpolation with pixel centres at integers: exact on float32 images, rounded
    # to integer grey levels on uint8 ones (what the detector samples), at an offset ROI too
    img = rng.uniform(0, 255, (40, 50, 3)).astype(np.float32)
    u, v = rng.uniform(0, 48.9, 200), rng.uniform(0, 38.9, 200)
    assert np.allclose(ff._sample(img, (0, 0), u, v), _bilinear(img, u, v), atol=1e-3)
    img8 = np.rint(img).astype(np.uint8)
    assert np.abs(ff._sample(img8, (0, 0), u, v).astype(float) - _bilinear(img8, u, v)).max() <= 0.5 + 1e-6
    assert np.allclose(ff._sample(img[5:, 7:], (5, 7), u[u > 8], v[u > 8] * 0 + 20.25),
                       _bilinear(img, u[u > 8], v[u > 8] * 0 + 20.25), atol=1e-3)
    assert np.allclose(ff._sample(img, (0, 0), np.array([7.0]), np.array([3.0])), img[3, 7])
    # TLS line: the smallest principal axis, as by SVD
    p = rng.normal(size=(300, 2)) * [40.0, 0.3] @ np.array([[0.8, 0.6], [-0.6, 0.8]]) + [300.0, 200.0]
    ln = ff._tls(p)
    _, _, vt = np.linalg.svd(p - p.mean(axis=0))
    assert abs(abs(ln[:2] @ vt[1]) - 1) < 1e-9 and abs(ln[:2] @ p.mean(axis=0) - ln[2]) < 1e-9
    # the 4-point homography maps the unit square's corners to the quad's
    quad = np.array([[10.0, 10.0], [60.0, 14.0], [55.0, 50.0], [8.0, 45.0]])
    Hm = ff.homography_unit_square(quad)
    q = np.c_[[[0, 0], [1, 0], [1, 1], [0, 1]], np.ones(4)] @ Hm.T
    assert np.allclose(q[:, :2] / q[:, 2:], quad, atol=1e-4)
    # the exact range of the distance to a quad along a polyline, against dense sampling
    lines = []
    for i in range(4):
        a, b = quad[i - 1], quad[i]
        tt = (b - a) / np.linalg.norm(b - a)
        n = np.array([tt[1], -tt[0]])
        n = n if n @ (quad.mean(axis=0) - a) < 0 else -n
        lines.append(np.array([n[0], n[1], n @ a]))
    ang = np.linspace(0, 2 * np.pi, 90, endpoint=False)
    poly = np.rint(np.c_[34 + 27 * np.cos(ang), 30 + 21 * np.sin(ang)])
    lo, hi = ff._polyline_dist_range(lines, poly)
    dense = np.concatenate([poly[i] + np.linspace(0, 1, 200)[:, None] * (poly[(i + 1) % 90] - poly[i])
                            for i in range(90)])
    d = ff._dist(lines, dense[:, 0], dense[:, 1])
    assert lo <= d.min() + 1e-9 and lo >= d.min() - 0.02 and hi == pytest.approx(d.max(), abs=1e-9)


def test_colour_mask_and_components_are_the_numpy_and_scipy_ones():
    """color_mask (a LUT per channel) is the float32 RGB distance test; _largest_component (cv2) is scipy's
    8-connected labelling's largest component; _dilate is scipy's binary_dilation (3x3 cross)."""
    from scipy import ndimage

    rng = np.random.default_rng(3)
    img = rng.integers(0, 256, (60, 80, 3), dtype=np.uint8)
    for c in ((242.25, 127.5, 25.5), (0.0, 0.0, 255.0), (100.3, 100.3, 100.3)):
        d = img.astype(np.float32) - np.asarray(c, np.float32)
        for tol in (40.0, 60.0, 150.0):
            assert np.array_equal(ff.color_mask(img, np.array(c), tol), np.einsum("...i,...i->...", d, d) < tol * tol)
    for k in range(20):
        mask = ndimage.binary_opening(rng.random((70, 90)) < 0.55)
        mask[[0, -1]] = False
        mask[:, [0, -1]] = False
        lab, n = ndimage.label(mask, structure=np.ones((3, 3), bool))
        sizes = np.bincount(lab.ravel())
        sizes[0] = 0
        big = int(np.argmax(sizes))
        try:
            comp, (v0, u0) = ff._largest_component(mask, "m", "blob", 1)
        except FeatureError as exc:  # the largest touches the border: scipy's too
            sv, su = ndimage.find_objects(lab)[big - 1]
            assert "border" in str(exc) and (sv.start == 0 or su.start == 0 or sv.stop == 70 or su.stop == 90)
            continue
        full = np.zeros_like(mask)
        full[v0:v0 + comp.shape[0], u0:u0 + comp.shape[1]] = comp
        assert np.array_equal(full, lab == big)
        for it in (1, 2, 3):
            assert np.array_equal(ff._dilate(mask, it), ndimage.binary_dilation(mask, iterations=it))


def test_two_equal_rectangles_are_warned(renderer):
    """Issue 18, item 5: two equal rectangles side by side in one render: the detector takes one and says so, naming
    both; one rectangle alone gives no such warning."""
    R, t = SPEC.sample(8)
    a, b = 0.45 * SPEC.a, 0.45 * SPEC.b
    left = Quad(rectangle_corners(a, b) - [1.15 * a, 0, 0], color=(1.0, 1.0, 1.0), marker=False)
    right = Quad(rectangle_corners(a, b) + [1.15 * a, 0, 0], color=(1.0, 1.0, 1.0), marker=False)
    for i in range(3):
        det = ff.detect_quad_edges(renderer.render([left, right], C1, R[i], t[i]).rgb, marker=False)
        truths = [project_world(q.corners_w, R[i], t[i], C1) for q in (left, right)]
        taken = min(range(2), key=lambda j: np.abs(np.sort(det["corners"], 0) - np.sort(truths[j], 0)).max())
        assert np.abs(np.sort(det["corners"], 0) - np.sort(truths[taken], 0)).max() < 0.5
        assert len(det["warnings"]) == 1 and "2 regions of nearly the same size" in det["warnings"][0]
        other = truths[1 - taken].mean(0)
        # the warning names the other rectangle's centre (within the coarse grid)
        named = [tuple(map(float, m)) for m in re.findall(r"\((\d+), (\d+)\) px", det["warnings"][0])]
        assert np.linalg.norm(np.array(named[1]) - other) < 20 and np.linalg.norm(np.array(named[0]) - truths[taken].mean(0)) < 20
        alone = ff.detect_quad_edges(renderer.render([left], C1, R[i], t[i]).rgb, marker=False)
        assert alone["warnings"] == []
