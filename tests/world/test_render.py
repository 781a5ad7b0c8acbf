"""Headless rendering and feature extraction against the analytic projection of the same spec."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

from study.geometry.camera import C1, C2, Intrinsics, look_at, project_world, rectangle_corners  # noqa: E402
from study.errors import FeatureError, InputError  # noqa: E402
from study.world.features import detect_bar, detect_quad_edges, detect_rectangle  # noqa: E402
from study.world.images import png_bytes  # noqa: E402
from study.world.primitives import Bar, Box, Quad  # noqa: E402
from study.world.render import Renderer, gl_camera_pose  # noqa: E402
from study.world.views import render_views  # noqa: E402
from study.world.specs import load_spec  # noqa: E402

pytestmark = pytest.mark.render
SPEC = load_spec("scenes/calibration_c1.toml")


@pytest.fixture(scope="module")
def renderer():
    with Renderer() as r:
        yield r


@pytest.fixture(scope="module")
def views():
    return SPEC.sample(8)


def _render_rect(renderer, R, t, K=C1, **kw):
    quad = Quad(rectangle_corners(SPEC.a, SPEC.b), color=(1.0, 1.0, 1.0))
    return renderer.render([quad], K, R, t, **kw)


def test_pyrender_numpy2_infty_alias():
    from study.world.render import _import_pyrender

    pyr = _import_pyrender()
    import trimesh

    m = pyr.Mesh.from_trimesh(trimesh.creation.box(extents=[2.0, 4.0, 6.0]))
    assert np.allclose(m.bounds, [[-1, -2, -3], [1, 2, 3]])  # Mesh.bounds uses np.infty


def test_gl_camera_pose_is_the_paper_camera_flipped():
    R, t = look_at([500.0, -3000.0, 1200.0], [0.0, 0.0, 0.0])
    T = gl_camera_pose(R, t)
    x_w = np.array([[120.0, -40.0, 10.0], [-300.0, 200.0, 0.0]])
    x_gl = (np.linalg.inv(T) @ np.c_[x_w, np.ones(2)].T).T[:, :3]
    x_c = x_w @ R.T + t
    assert np.allclose(x_gl, x_c * [1, -1, -1], atol=1e-9)


def test_rendered_corners_match_analytic_projection(renderer, views):
    R, t = views
    err = []
    for i in range(len(R)):
        fr = _render_rect(renderer, R[i], t[i])
        truth = project_world(rectangle_corners(SPEC.a, SPEC.b), R[i], t[i], C1)
        assert np.allclose(fr.truth["primitives"][0]["corners_uv"], truth)
        err.append(detect_rectangle(fr.rgb) - truth)  # also checks the order P1..P4
    err = np.array(err)
    rms = np.sqrt(np.mean(np.sum(err ** 2, axis=-1)))
    assert rms <= 0.1
    assert np.abs(err).max() < 0.4
    # a half-pixel convention error would show as a common offset of ~0.5 px
    assert np.all(np.abs(err.mean(axis=(0, 1))) < 0.05)


def test_half_pixel_trap_would_be_caught(views, monkeypatch):
    """Without the +0.5 of OpenGL window coordinates every corner moves by (0.5, 0.5) px."""
    R, t = views

    def wrong(self, K, R, t):
        self._cam.fx, self._cam.fy, self._cam.cx, self._cam.cy = K.kx, K.ky, K.u0, K.v0
        self._scene.set_pose(self._cam_node, gl_camera_pose(R, t))

    monkeypatch.setattr(Renderer, "_set_camera", wrong)
    with Renderer() as r:
        fr = _render_rect(r, R[0], t[0])
    err = detect_rectangle(fr.rgb) - project_world(rectangle_corners(SPEC.a, SPEC.b), R[0], t[0], C1)
    assert np.allclose(err.mean(axis=0), [-0.5, -0.5], atol=0.1)


def test_other_camera_and_rows_point_down(renderer):
    """C2, a fronto-parallel rectangle above the optical axis: it must appear in the upper image half."""
    R = np.diag([1.0, -1.0, -1.0])  # camera on +z looking down -z; world y up = image up
    t = np.array([0.0, 0.0, 3000.0])
    quad = Quad(rectangle_corners(100, 60) + [0, 150, 0], color=(1.0, 1.0, 1.0))
    fr = renderer.render([quad], C2, R, t)
    c = detect_rectangle(fr.rgb)
    # 0.16 px, not 0.15: the sides are axis-aligned, the worst case of a 4x MSAA render. The top side
    # (true v = 96.818) covers row 97 by 0.682, rendered as 3 of 4 samples (0.75: the edge at 96.75), and the
    # 50 % crossing of a ramp one pixel wide, linear between the pixel centres 96 (0) and 97 (0.75), is at
    # 96.667: measured 0.151 px off (the previous scipy/Hough detector, whose profiles sat 0.012 px off the
    # pixel rows, measured 0.1495). Sides at other angles average these steps out (0.025 px RMS, other tests).
    assert np.allclose(c, fr.truth["primitives"][0]["corners_uv"], atol=0.16)
    assert c[:, 1].max() < C2.v0  # above the principal point: v grows downward
    # depth of a fronto-parallel plane is its distance
    u, v = np.rint(c.mean(axis=0)).astype(int)
    assert fr.depth[v, u] == pytest.approx(3000.0, abs=0.5) and fr.depth[5, 5] == 0.0


@pytest.mark.parametrize("roll_deg", [90.0, 180.0, 270.0])
def test_corner_order_follows_the_marker(renderer, views, roll_deg):
    R, t = views
    a = np.radians(roll_deg)
    Rz = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    Rr, tr = Rz @ R[1], Rz @ t[1]  # roll the camera about its optical axis
    K = Intrinsics(C1.kx, C1.ky, 384.0, 288.0)
    fr = _render_rect(renderer, Rr, tr, K=K)
    truth = np.array(fr.truth["primitives"][0]["corners_uv"])
    if not fr.truth["primitives"][0]["in_image"]:
        pytest.skip("rolled view leaves the image")
    assert np.abs(detect_rectangle(fr.rgb) - truth).max() < 0.4


def test_back_view_and_missing_rectangle_are_reported(renderer):
    R, t = look_at([300.0, -400.0, -3000.0], [0.0, 0.0, 0.0])  # from below the plane: the back face
    fr = _render_rect(renderer, R, t)
    with pytest.raises(FeatureError, match="marker"):
        detect_rectangle(fr.rgb)
    assert detect_rectangle(fr.rgb, marker=False).shape == (4, 2)
    with pytest.raises(FeatureError, match="no bright quadrilateral"):
        detect_rectangle(np.full((576, 768, 3), 40, np.uint8), name="blank.png")
    with pytest.raises(FeatureError, match="colour"):
        detect_rectangle(fr.rgb, color=(0.0, 1.0, 0.0))


def test_corner_out_of_image_and_occlusion_are_reported(renderer):
    R, t = look_at([200.0, -300.0, 1500.0], [250.0, 0.0, 0.0])  # the rectangle runs off the image
    fr = _render_rect(renderer, R, t)
    assert not fr.truth["primitives"][0]["in_image"]
    with pytest.raises(FeatureError, match="border"):
        detect_rectangle(fr.rgb)
    R, t = look_at([400.0, -500.0, 3000.0], [0.0, 0.0, 0.0])
    quad = Quad(rectangle_corners(SPEC.a, SPEC.b), color=(1.0, 1.0, 1.0))
    blocker = Box(np.eye(3), [0.0, 150.0, 100.0], [500.0, 200.0, 50.0], color=(0.2, 0.7, 0.2))
    fr = renderer.render([quad, blocker], C1, R, t)
    with pytest.raises(FeatureError, match="occluded|not a quadrilateral|marker"):
        detect_rectangle(fr.rgb, color=(1.0, 1.0, 1.0))


def test_coloured_tool_in_front_of_the_object(renderer):
    R, t = look_at([300.0, -2500.0, 600.0], [0.0, 0.0, 0.0])
    Rq = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])  # a vertical rectangle facing -y (the camera)
    obj = Quad(rectangle_corners(150, 100) @ Rq.T, color=(1.0, 1.0, 1.0))
    tool = Quad(rectangle_corners(40, 30) @ Rq.T + [20.0, -300.0, 10.0], color=(0.95, 0.5, 0.1))
    fr = renderer.render([obj, tool], C1, R, t)
    for k, col in ((0, (1.0, 1.0, 1.0)), (1, (0.95, 0.5, 0.1))):
        c = detect_quad_edges(fr.rgb, col)["corners"]
        assert np.abs(c - fr.truth["primitives"][k]["corners_uv"]).max() < 0.3


def test_bar_axis_and_tip(renderer):
    R, t = look_at([300.0, -2500.0, 600.0], [0.0, 0.0, 0.0])
    bar = Bar([150.0, -100.0, 200.0], [-60.0, 0.0, -50.0], radius=4.0)
    fr = renderer.render([bar], C1, R, t)
    base, tip = detect_bar(fr.rgb, bar.color, bar.tip_color)
    p0, p1 = np.array(fr.truth["primitives"][0]["ends_uv"])
    assert np.linalg.norm(tip - p1) < 0.3
    d = (p1 - p0) / np.linalg.norm(p1 - p0)
    off = d[0] * (base - p0)[1] - d[1] * (base - p0)[0]
    assert abs(off) < 0.5  # the base point lies on the image of the axis
    with pytest.raises(FeatureError, match="bar tip"):
        detect_bar(fr.rgb, bar.color, (0.0, 1.0, 0.0))


def test_box_truth_and_faces(renderer):
    R, t = look_at([1500.0, -2500.0, 1500.0], [0.0, 0.0, 0.0])
    box = Box(np.eye(3), [0.0, 0.0, 100.0], [400.0, 300.0, 200.0], color=(0.3, 0.5, 0.9))
    fr = renderer.render([box], C1, R, t)
    uv = np.array(fr.truth["primitives"][0]["corners_uv"])
    assert np.allclose(uv, project_world(box.corners_w, R, t, C1))
    # the silhouette spans the projected corners' bounding box (to the pixel)
    vv, uu = np.nonzero(np.abs(fr.rgb.astype(int) - fr.rgb[0, 0]).sum(axis=2) > 30)
    assert uu.min() == pytest.approx(uv[:, 0].min(), abs=1.0) and vv.max() == pytest.approx(uv[:, 1].max(), abs=1.0)


def test_same_spec_same_bytes_and_cache(tmp_path, views):
    R, t = views
    spec = {"image_size": [768, 576], "camera": C1.as_dict(), "rectangle": {"a": SPEC.a, "b": SPEC.b},
            "poses": [{"R": R[i].tolist(), "t": t[i].tolist()} for i in range(2)]}
    a = render_views(spec, tmp_path / "a", cache_dir=None)
    render_views(spec, tmp_path / "b", cache_dir=None)
    for f in ("view_000.png", "view_001.png", "truth.json"):
        assert (tmp_path / "a" / f).read_bytes() == (tmp_path / "b" / f).read_bytes()
    render_views(spec, tmp_path / "c", cache_dir=tmp_path / "cache")
    (cached,) = list((tmp_path / "cache").iterdir())
    (cached / "view_000.png").write_bytes(b"sentinel")  # a cache hit copies the cached file
    render_views(spec, tmp_path / "d", cache_dir=tmp_path / "cache")
    assert (tmp_path / "d" / "view_000.png").read_bytes() == b"sentinel"
    assert np.allclose(a["views"][1]["corners"], project_world(rectangle_corners(SPEC.a, SPEC.b), R[1], t[1], C1))


def test_noise_is_seeded(renderer, views):
    R, t = views
    a = _render_rect(renderer, R[0], t[0], noise_sigma=3.0, blur_sigma=0.8, seed=5)
    b = _render_rect(renderer, R[0], t[0], noise_sigma=3.0, blur_sigma=0.8, seed=5)
    c = _render_rect(renderer, R[0], t[0], noise_sigma=3.0, blur_sigma=0.8, seed=6)
    assert png_bytes(a.rgb) == png_bytes(b.rgb) != png_bytes(c.rgb)
    with pytest.raises(InputError, match="seed"):
        _render_rect(renderer, R[0], t[0], noise_sigma=1.0)


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "study", *args], capture_output=True, text=True,
                          env=dict(os.environ, PYOPENGL_PLATFORM="egl"), timeout=600)


def test_cli_render_and_detect(tmp_path, views):
    R, t = views
    spec = {"image_size": [768, 576], "camera": C1.as_dict(), "rectangle": {"a": SPEC.a, "b": SPEC.b},
            "poses": [{"R": R[2].tolist(), "t": t[2].tolist()}]}
    (tmp_path / "s.json").write_text(json.dumps(spec))
    p = _cli("render-views", str(tmp_path / "s.json"), "--out", str(tmp_path / "out"))
    assert p.returncode == 0, p.stderr
    p = _cli("detect-rectangle", str(tmp_path / "out" / "view_000.png"))
    assert p.returncode == 0, p.stderr
    corners = np.array(json.loads(p.stdout)["views"][0]["corners"])
    truth = json.loads((tmp_path / "out" / "truth.json").read_text())["views"][0]["corners"]
    assert np.abs(corners - truth).max() < 0.3


@pytest.mark.parametrize("mutate, msg", [
    (lambda s: s.pop("camera"), "missing field 'camera'"),
    (lambda s: s.update(image_size=[768]), "image_size"),
    (lambda s: s["rectangle"].update(a=-1), "rectangle.a"),
    (lambda s: s.update(poses=[]), "poses"),
    (lambda s: s["poses"][0].update(R=[[1, 0, 0], [0, 1, 0], [0, 0, 2]]), r"poses\[0\].R: not a rotation"),
    (lambda s: s["poses"][0].update(t=[0, 0, -3000]), r"poses\[0\]: a rectangle corner is behind"),
])
def test_cli_bad_specs(tmp_path, mutate, msg):
    spec = {"image_size": [768, 576], "camera": C1.as_dict(), "rectangle": {"a": 300.0, "b": 200.0},
            "poses": [{"R": np.diag([1.0, -1, -1]).tolist(), "t": [0.0, 0.0, 3000.0]}]}
    mutate(spec)
    (tmp_path / "s.json").write_text(json.dumps(spec))
    p = _cli("render-views", str(tmp_path / "s.json"), "--out", str(tmp_path / "o"))
    assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1
    assert "s.json" in p.stderr
    import re

    assert re.search(msg, p.stderr), p.stderr


def test_cli_detect_errors(tmp_path):
    from study.world.images import write_png

    write_png(tmp_path / "blank.png", np.full((100, 120, 3), 30, np.uint8))
    (tmp_path / "x.png").write_text("not an image")
    for f, msg in (("blank.png", "no bright quadrilateral"), ("x.png", "not a readable image"),
                   ("missing.png", "no such file")):
        p = _cli("detect-rectangle", str(tmp_path / f))
        assert p.returncode == 2 and len(p.stderr.strip().splitlines()) == 1
        assert f in p.stderr and msg in p.stderr, p.stderr


def test_frame_shaped_object_with_tool_in_its_hole(renderer):
    """A window-like frame (four strips) with a tool seen through the hole: the outer corners."""
    R, t = look_at([250.0, -2200.0, 500.0], [0.0, 0.0, 0.0])
    Rq = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])
    a, b, w = 150.0, 100.0, 35.0

    def rect(x0, x1, y0, y1):
        return np.array([[x1, y1, 0], [x0, y1, 0], [x0, y0, 0], [x1, y0, 0]]) @ Rq.T

    strips = [rect(-a, a, b - w, b), rect(-a, a, -b, -b + w), rect(-a, -a + w, -b, b), rect(a - w, a, -b, b)]
    prims = [Quad(s, color=(1.0, 1.0, 1.0), marker=False) for s in strips]
    prims.append(Quad(rect(20, 60, -20, 10) + [0.0, -200.0, 0.0], color=(0.95, 0.5, 0.1), marker=False))
    fr = renderer.render(prims, C1, R, t)
    c = detect_quad_edges(fr.rgb, (1.0, 1.0, 1.0), marker=False)["corners"]
    truth = project_world(rectangle_corners(a, b) @ Rq.T, R, t, C1)
    d = np.linalg.norm(c[:, None] - truth[None], axis=-1).min(axis=1)  # order aside (no marker)
    assert d.max() < 0.3


def test_platform_selection(monkeypatch):
    from study.errors import RenderError
    from study.world.render import _probe, select_platform

    monkeypatch.setenv("PYOPENGL_PLATFORM", "glx")
    with pytest.raises(RenderError, match="PYOPENGL_PLATFORM='glx'"):
        select_platform()
    monkeypatch.setenv("PYOPENGL_PLATFORM", "egl")
    assert select_platform() == "egl"
    assert _probe("egl") is None  # EGL (Mesa's software renderer here) opens a context in a subprocess
    err = _probe("no-such-platform")
    assert isinstance(err, str) and err


def test_no_headless_platform_is_one_clear_error(monkeypatch):
    import study.world.render as rd
    from study.errors import RenderError

    monkeypatch.delenv("PYOPENGL_PLATFORM", raising=False)
    monkeypatch.setattr(rd, "_probe", lambda plat: f"{plat} unavailable")
    with pytest.raises(RenderError, match=r"EGL failed \(egl unavailable\); OSMesa failed \(osmesa unavailable\)"):
        rd.select_platform()
    monkeypatch.setattr(rd, "_probe", lambda plat: None if plat == "osmesa" else "no EGL")
    assert rd.select_platform() == "osmesa"  # the fallback is taken when EGL fails
    monkeypatch.setenv("PYOPENGL_PLATFORM", "egl")  # restore for the rest of the session


def test_box_faces_and_corners(renderer):
    from scipy.spatial.transform import Rotation

    from study.world.features import detect_box_faces

    R, t = look_at([-1200.0, -2600.0, 900.0], [0.0, 0.0, 100.0])
    box = Box(Rotation.from_euler("z", 35, degrees=True).as_matrix(), [0.0, 0.0, 100.0], [400.0, 300.0, 200.0],
              color=(0.3, 0.5, 0.9))
    fr = renderer.render([box], C1, R, t)
    uv = np.array(fr.truth["primitives"][0]["corners_uv"])
    faces = detect_box_faces(fr.rgb, box.color)
    assert len(faces) == 3  # a general view shows three faces
    found = set()
    for f in faces:
        d = np.linalg.norm(f["corners"][:, None] - uv[None], axis=-1)
        assert d.min(axis=1).max() < 0.2
        found |= set(d.argmin(axis=1).tolist())
    assert len(found) == 7  # the seven visible corners of the cuboid
    with pytest.raises(FeatureError, match="box"):
        detect_box_faces(fr.rgb, (0.9, 0.1, 0.1))
