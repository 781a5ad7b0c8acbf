"""The photograph detectors on drawn images with exactly known edges (study.world.drawn: exact pixel coverage, the
lens by OpenCV's own undistortPoints): the rectangle detector (grey and colour, clutter, uneven light, JPEG,
occlusion, cut by the image border, radial distortion) and the chessboard corners and printed border."""
import json

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from study.errors import FeatureError, InputError
from study.world.chessboard import find_chessboard, grid_lines, outer_border
from study.world.drawn import chessboard_truth, draw_chessboard, draw_quad
from study.world.images import write_png
from study.world.photo import detect_photo_rectangle, order_corners, read_photo, refit, signed_area

# TL, BL, BR, TR: the detector's P1..P4 (P1 smallest u+v, negative signed area)
C = np.array([[100.3, 80.7], [110.9, 300.2], [420.6, 330.4], [400.1, 60.8]])
SIZE = (480, 400)
CRIT = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)


def corner_err(d, truth):
    return float(np.max(np.linalg.norm(d.corners - truth, axis=1)))


def cv_undistorter(K, dist):
    return lambda p: cv2.undistortPoints(np.asarray(p, float).reshape(-1, 1, 2), K, dist, None, None, K, CRIT).reshape(-1, 2)


def test_order_convention():
    hull = C[[0, 1, 2, 3]]
    for start in range(4):
        for rev in (False, True):
            c = np.roll(hull, start, axis=0)
            c = c[::-1] if rev else c
            o = c[order_corners(c)]
            assert np.allclose(o, C) and signed_area(o) < 0


def test_grey_sheet_with_clutter_uneven_light_and_jpeg():
    img = draw_quad(SIZE, C, inside=200, outside=70, clutter=25, illum=0.3, jpeg=90, seed=1)
    d = detect_photo_rectangle(img)
    assert corner_err(d, C) < 0.1  # measured 0.054 px
    assert np.all(d.line_rms < 0.15) and np.all(d.visible_fraction > 0.7) and list(d.in_image) == [True] * 4
    for k, s in enumerate(d.sides):  # every edge point lies on the true side
        a, b = C[k], C[(k + 1) % 4]
        n = np.array([-(b - a)[1], (b - a)[0]]) / np.linalg.norm(b - a)
        assert len(s.points) > 150 and np.sqrt(np.mean(((s.points - a) @ n) ** 2)) < 0.15


def test_occluded_corner_cut_by_the_border_and_dark():
    img = draw_quad(SIZE, C, clutter=10, inside=200, outside=70, occluder=(420, 330, 40, 120), jpeg=90, seed=3)
    d = detect_photo_rectangle(img)
    assert corner_err(d, C) < 0.1  # the covered corner P3 from its sides' lines
    assert d.visible_fraction[1] < 0.95 and d.visible_fraction[2] < 0.9
    C2 = C + [0, 80]  # P3 at v = 410 > H - 1
    d = detect_photo_rectangle(draw_quad(SIZE, C2, clutter=10, inside=200, outside=70, jpeg=90, seed=4))
    assert list(d.in_image) == [True, True, False, True] and corner_err(d, C2) < 0.15
    d = detect_photo_rectangle(draw_quad(SIZE, C, inside=40, outside=200, clutter=10, jpeg=90, seed=5), polarity="dark")
    assert corner_err(d, C) < 0.1


def test_saturated_highlight_biases_the_edge():
    """Clipping at 255 (a white card in bright light) moves the gradient peak: a known limitation."""
    d = detect_photo_rectangle(draw_quad(SIZE, C, inside=235, outside=90, illum=0.5, seed=1))
    assert 0.15 < corner_err(d, C) < 0.8


def test_colour_face_of_equal_grey_level():
    """A red face on green: found from the colour, with the colour given or not; JPEG's chroma subsampling
    costs accuracy."""
    img = draw_quad(SIZE, C, inside=(180, 40, 40), outside=(60, 140, 60), clutter=25, illum=0.3, seed=2)
    assert corner_err(detect_photo_rectangle(img, color=(180, 40, 40)), C) < 0.1
    jpg = draw_quad(SIZE, C, inside=(180, 40, 40), outside=(60, 140, 60), clutter=25, illum=0.3, jpeg=90, seed=2)
    assert corner_err(detect_photo_rectangle(jpg), C) < 0.3


def test_the_bent_sides_of_a_distorted_sheet_are_followed():
    K = np.array([[400.0, 0, 235], [0, 400, 205], [0, 0, 1]])
    dist = np.array([-0.3, 0.12, 0, 0, 0])
    Cd = np.array([[60.0, 40], [70, 360], [430, 370], [420, 30]])  # ideal corners
    d = detect_photo_rectangle(draw_quad(SIZE, Cd, inside=200, outside=70, clutter=10, jpeg=90, K=K, dist=dist, seed=6))
    assert np.all(d.line_rms > 1.0)  # bent by the lens: 1.9-2.3 px
    c, _, rms = refit(d, cv_undistorter(K, dist))
    assert np.all(rms < 0.15) and np.max(np.linalg.norm(c - Cd, axis=1)) < 0.1


def test_failures_are_feature_errors():
    rng = np.random.default_rng(0)
    with pytest.raises(FeatureError, match="flat.png: no (quadrilateral|candidate)"):
        detect_photo_rectangle(rng.integers(100, 110, (200, 300)).astype(np.uint8), name="flat.png")
    with pytest.raises(InputError, match="too small"):
        detect_photo_rectangle(np.zeros((8, 8), np.uint8))
    with pytest.raises(InputError, match="polarity"):
        detect_photo_rectangle(np.zeros((80, 80), np.uint8), polarity="grey")


def test_read_photo_keeps_grey_images_grey(tmp_path):
    g = np.tile(np.arange(64, dtype=np.uint8), (32, 1))
    write_png(tmp_path / "g.png", np.repeat(g[..., None], 3, axis=2))
    assert read_photo(tmp_path / "g.png").shape == (32, 64)
    rgb = np.zeros((32, 64, 3), np.uint8)
    rgb[..., 0] = 200
    write_png(tmp_path / "c.png", rgb)
    assert read_photo(tmp_path / "c.png").shape == (32, 64, 3)
    with pytest.raises(InputError, match="no such file"):
        read_photo(tmp_path / "missing.png")


KB = np.array([[530.0, 0, 335], [0, 532, 236], [0, 0, 1]])
DB = np.array([-0.3, 0.12, 0, 0, 0])


def test_chessboard_corners_lines_and_printed_border():
    R = Rotation.from_euler("xyz", [20, -25, 5], degrees=True).as_matrix()
    t = np.array([-4.0, -2.5, 12.0])
    img = draw_chessboard((640, 480), R, t, KB, DB, seed=3)
    b = find_chessboard(img, (9, 6))
    truth = chessboard_truth(R, t, KB, DB)
    if b.grid[0, 0].sum() > b.grid[-1, -1].sum() or np.linalg.norm(b.grid[0, 0] - truth[0, 0]) > 1:
        truth = truth[::-1, ::-1]  # the canonical order starts at the diagonal end with the smaller u + v
    assert b.grid.shape == (6, 9, 2) and b.grid[0, 0].sum() < b.grid[-1, -1].sum()
    assert np.max(np.linalg.norm(b.grid - truth, axis=-1)) < 0.25  # measured 0.15 px (findChessboardCornersSB)
    rows, cols = grid_lines(b.grid)
    assert len(rows) == 6 and len(cols) == 9 and rows[0].shape == (9, 2)
    border = outer_border(img, b)
    # the squares' outer edge, one square beyond the inner corners, in the ideal image
    sq = np.array([[-1, -1, 0], [9, -1, 0], [9, 6, 0], [-1, 6, 0]], float)
    ideal = cv2.projectPoints(sq, cv2.Rodrigues(R)[0], t, KB, np.zeros(5))[0].reshape(-1, 2)
    c, _, rms = refit(border, cv_undistorter(KB, DB))
    err = np.min(np.linalg.norm(c[:, None] - ideal[None], axis=-1), axis=1)
    assert np.all(rms < 0.2) and np.max(err) < 0.3
    with pytest.raises(FeatureError, match="found a 9x6 chessboard"):
        find_chessboard(np.full((120, 160), 128, np.uint8), (9, 6), name="flat.png")
    with pytest.raises(InputError, match="pattern"):
        find_chessboard(img, (2, 6))


def test_two_equal_sheets_are_rivals(tmp_path, capsys):
    """Issue 18, item 5: two equal sheets in one photograph: the best is taken and the other named as a rival (the
    command warns); one sheet alone, or a board inside its card, has none."""
    from study.cli import main
    from study.world.photo import detect_photo_rectangles, rival_rectangles

    left = [[60, 100], [280, 110], [270, 330], [70, 320]]
    right = [[350, 110], [580, 100], [590, 320], [360, 330]]
    img = np.maximum(draw_quad((640, 480), left, seed=1), draw_quad((640, 480), right, seed=2))
    dets = detect_photo_rectangles(img)
    riv = rival_rectangles(dets)
    centres = sorted(float(d.corners.mean(0)[0]) for d in [dets[0], *riv])
    assert len(riv) == 1 and abs(centres[0] - 170) < 5 and abs(centres[1] - 470) < 5
    assert rival_rectangles(detect_photo_rectangles(draw_quad((640, 480), left, seed=1))) == []
    nested = np.minimum(draw_quad((640, 480), left, seed=1),
                        draw_quad((640, 480), [[120, 160], [220, 165], [215, 270], [125, 265]], inside=90.0,
                                  outside=235.0, seed=3))
    assert rival_rectangles(detect_photo_rectangles(nested)) == []
    write_png(tmp_path / "two.png", np.stack([img] * 3, -1))
    assert main(["detect-rectangle", "--photo", str(tmp_path / "two.png")]) == 0
    out = json.loads(capsys.readouterr().out)
    assert any("another quadrilateral of nearly the same size" in w for w in out["warnings"])


def test_a_sheet_with_a_printed_board_on_a_light_wall():
    """The sheet's outline (not the printed board's) is found when the wall is only 25 grey levels darker than
    the sheet (drawn through a lens, blur, noise, JPEG): the second, low-contrast pass (LOW_CONTRAST) finds it;
    at the default contrast alone none of these views had an outline."""
    from scipy.spatial.transform import Rotation

    from study.world.photo import detect_photo_rectangle

    KM_ = np.array([[530.0, 0, 335.0], [0, 532.0, 236.0], [0, 0, 1]])
    D_ = np.array([-0.28, 0.10, 0, 0, 0])
    rng = np.random.default_rng(3)
    m, n, sheet_ok, board_hit = 1.5, 0, 0, 0
    while n < 6:
        R = Rotation.from_euler("xyz", rng.uniform([-30, -30, -20], [30, 30, 20]), degrees=True).as_matrix()
        t = np.array([rng.uniform(-4.5, -3.5), rng.uniform(-3, -2), rng.uniform(13, 15.0)])
        rv = cv2.Rodrigues(R)[0]
        sheet = cv2.projectPoints(np.array([[-1 - m, -1 - m, 0], [9 + m, -1 - m, 0], [9 + m, 6 + m, 0], [-1 - m, 6 + m, 0]]),
                                  rv, t, KM_, D_)[0].reshape(-1, 2)
        board = cv2.projectPoints(np.array([[-1.0, -1, 0], [9, -1, 0], [9, 6, 0], [-1, 6, 0]]), rv, t, KM_, D_)[0].reshape(-1, 2)
        if sheet.min() < 10 or sheet[:, 0].max() > 630 or sheet[:, 1].max() > 470:
            continue
        img = draw_chessboard((640, 480), R, t, KM_, D_, margin=m, background=200.0, seed=n, jpeg=90)
        n += 1
        try:
            c = detect_photo_rectangle(img).corners
        except FeatureError:
            continue
        # the corners are the intersections of the lines fitted to the bent sides: a few px from the true corners,
        # 1.5 squares (~40 px) from the board's
        sheet_ok += np.max(np.min(np.linalg.norm(c[:, None] - sheet[None], axis=-1), axis=1)) < 10
        board_hit += np.max(np.min(np.linalg.norm(c[:, None] - board[None], axis=-1), axis=1)) < 10
    assert sheet_ok >= 5 and board_hit == 0, (sheet_ok, board_hit)


#: (content, hands, polarity) -> the least number of the 4 views whose outline is found within 3 px: measured on
#: 6 views per case (issue 17, item 3): bright sheets 6/6 with up to one hand, text 3/6 and photo 4/6 with two; a dark
#: sheet on a white wall 6/6 plain, with text 2-3/6 (a photograph printed on a dark sheet is taken for the outline)
SHEET_CASES = {("text", 0, "bright"): 4, ("text", 1, "bright"): 4, ("photo", 0, "bright"): 4,
               ("photo", 1, "bright"): 4, ("text", 2, "bright"): 1, ("photo", 2, "bright"): 1,
               (None, 1, "dark"): 3, ("text", 0, "dark"): 1}


@pytest.mark.parametrize("content,hands,polarity", list(SHEET_CASES))
def test_held_sheets_with_text_photo_and_hands_on_a_light_wall(content, hands, polarity):
    """A sheet printed with text or a photograph, held by hands over its sides, on a wall only ~30 grey levels darker
    (or lighter) than the sheet (study.world.drawn.held_sheets): the outline found against the drawing's corners."""
    from study.world.drawn import held_sheets
    from study.world.photo import detect_photo_rectangle

    found = 0
    for img, truth in held_sheets(4, content=content, hands=hands, polarity=polarity, seed=17):
        try:
            c = detect_photo_rectangle(img, polarity=polarity).corners
        except FeatureError:
            continue
        found += np.max(np.min(np.linalg.norm(c[:, None] - truth[None], axis=-1), axis=1)) < 3.0
    assert found >= SHEET_CASES[(content, hands, polarity)], found
