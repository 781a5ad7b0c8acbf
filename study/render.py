"""Headless rendering of rectangles, boxes and bars with exact ground truth (pyrender, flat shading).

Conventions (the only place where they meet):

* World coordinates are millimetres; a camera sees ``x_c = R x_w + t`` (eq. (2)), in the paper's camera
  frame (x right, y down, z forward); pixels follow model (1) with pixel centres at integers.
* pyrender's camera looks down -z with y up, and its ``IntrinsicsCamera(cx, cy)`` are OpenGL window
  coordinates, whose pixel *edges* are at integers. :func:`gl_camera_pose` converts the extrinsics and
  :meth:`Renderer._set_camera` passes ``cx = u0 + 0.5, cy = v0 + 0.5``. Derivation: pyrender's projection
  ``P[0,2] = 1 - 2 cx / W``, ``P[1,2] = 2 cy / H - 1`` gives the window column ``x_win = fx x/Z + cx``
  and, after pyrender flips rows so that row 0 is the top, ``y_row = fy y_c/Z + cy``; the centre of pixel
  ``i`` is at ``i + 0.5`` in window coordinates, so ``u = x_win - 0.5`` and ``v = y_row - 0.5``.
* Flat (unlit) shading: a surface's colour is exactly its ``color``; edges are anti-aliased by pyrender's
  4x multisampling, so an edge pixel is a coverage-weighted blend of the two sides (what the sub-pixel
  edge fits of :mod:`study.features` rely on). Box faces get a fixed, baked shade per face so that
  neighbouring faces differ.
* The P1 marker of a :class:`Quad` is a small square patch of a distinct colour, inside the quad at the P1
  corner (from 8 % to 23 % of each side from P1), lifted 0.5 mm off the quad's front face (the side its
  normal ``(P2 - P1) x (P4 - P1)`` points to). Seen from the back, the marker is hidden.

Platform: ``PYOPENGL_PLATFORM`` if set (``egl`` or ``osmesa``); otherwise EGL (Mesa's software renderer
when no GPU) is probed in a subprocess, then OSMesa; neither working raises :class:`RenderError`.
pyrender 0.1.45 still uses ``np.infty`` (removed in numpy 2): :func:`_import_pyrender` restores the alias
before importing it, here only.
"""
from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np

from study.camera import Intrinsics, project, world_to_camera
from study.errors import InputError, RenderError

RENDER_VERSION = "render-1"  # bump when a change alters rendered pixels (invalidates the cache)
CACHE_DIR = Path("results/cache/render")
BACKGROUND = (0.18, 0.18, 0.20)
ZNEAR_MM, ZFAR_MM = 50.0, 50000.0
MARKER_INSET, MARKER_SIZE, MARKER_LIFT_MM = 0.08, 0.15, 0.5
_FLIP = np.diag([1.0, -1.0, -1.0])  # paper camera axes (x right, y down, z forward) <-> OpenGL (x, y up, -z)
#: P1 marker colours (the default bar colours, orange and purple, are kept out of this palette)
_PALETTE = ((0.1, 0.2, 0.95), (0.9, 0.1, 0.1), (0.1, 0.8, 0.1))
_pyrender = None


# ----------------------------------------------------------------------------------------------- platform
def _probe(platform: str) -> str | None:
    """Try to open a 16x16 offscreen context with ``platform`` in a subprocess; None if it works."""
    code = ("import numpy as np\nnp.infty = np.inf\nimport pyrender\n"
            "r = pyrender.OffscreenRenderer(16, 16)\nr.delete()\n")
    env = dict(os.environ, PYOPENGL_PLATFORM=platform)
    try:
        p = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=60)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return str(exc)
    if p.returncode == 0:
        return None
    lines = [ln for ln in (p.stderr or "").strip().splitlines() if ln.strip()]
    return lines[-1] if lines else f"exit status {p.returncode}"


def select_platform() -> str:
    """The PyOpenGL platform to use: ``$PYOPENGL_PLATFORM``, else the first of EGL, OSMesa that works."""
    env = os.environ.get("PYOPENGL_PLATFORM")
    if env:
        if env not in ("egl", "osmesa"):
            raise RenderError(f"PYOPENGL_PLATFORM={env!r}: headless rendering needs 'egl' or 'osmesa'")
        return env
    why = {}
    for plat in ("egl", "osmesa"):
        err = _probe(plat)
        if err is None:
            os.environ["PYOPENGL_PLATFORM"] = plat
            return plat
        why[plat] = err
    raise RenderError(f"no headless OpenGL: EGL failed ({why['egl']}); OSMesa failed ({why['osmesa']}); "
                      "install Mesa's EGL (bash scripts/check_sysdeps.sh)")


def _import_pyrender():
    """Import pyrender once, with numpy 2's missing ``np.infty`` restored and the platform selected."""
    global _pyrender
    if _pyrender is None:
        select_platform()
        if not hasattr(np, "infty"):
            np.infty = np.inf  # pyrender 0.1.45 (mesh.py, Mesh.bounds) predates numpy 2
        import pyrender

        _pyrender = pyrender
    return _pyrender


# --------------------------------------------------------------------------------------------- primitives
def _color(c: Any, name: str) -> tuple[float, float, float]:
    arr = np.asarray(c, dtype=float).reshape(-1)
    if arr.shape not in ((3,), (4,)) or not np.all(np.isfinite(arr)) or np.any(arr < 0) or np.any(arr > 1):
        raise InputError(f"{name}: expected (r, g, b) floats in [0, 1], got {c!r}")
    if np.issubdtype(np.asarray(c).dtype, np.integer) and np.any(arr > 0) and not np.all(np.isin(arr, (0, 1))):
        raise InputError(f"{name}: integer colour {c!r}; use floats in [0, 1]")
    return tuple(float(x) for x in arr[:3])


def _rotation(R: Any, name: str) -> np.ndarray:
    R = np.asarray(R, dtype=float)
    if R.shape != (3, 3) or not np.all(np.isfinite(R)):
        raise InputError(f"{name}: expected a finite 3x3 rotation matrix")
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
        raise InputError(f"{name}: not a rotation (R R^T != I or det R < 0)")
    return R


def _vec3(v: Any, name: str) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise InputError(f"{name}: expected 3 finite numbers")
    return v


def marker_color_for(color: Sequence[float]) -> tuple[float, float, float]:
    """The palette colour farthest from ``color`` (and from the background): the default P1 marker."""
    c = np.asarray(color, dtype=float)
    bg = np.asarray(BACKGROUND)
    score = [min(np.linalg.norm(np.asarray(p) - c), np.linalg.norm(np.asarray(p) - bg) * 1.5) for p in _PALETTE]
    return _PALETTE[int(np.argmax(score))]


@dataclass(frozen=True, eq=False)
class Quad:
    """A flat quadrilateral with corners P1..P4 (4, 3) in order, in world mm; see the module doc for the
    P1 marker (a patch of ``marker_color``, default: :func:`marker_color_for` ``color``)."""

    corners_w: np.ndarray
    color: tuple[float, float, float] = (1.0, 1.0, 1.0)
    marker: bool = True
    marker_color: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        c = np.asarray(self.corners_w, dtype=float)
        if c.shape != (4, 3) or not np.all(np.isfinite(c)):
            raise InputError("Quad.corners_w: expected 4 finite 3-D corners P1..P4")
        n = np.cross(c[1] - c[0], c[3] - c[0])
        if np.linalg.norm(n) < 1e-9 * max(1.0, np.abs(c).max()) ** 2:
            raise InputError("Quad.corners_w: degenerate quad (P1, P2, P4 collinear)")
        object.__setattr__(self, "corners_w", c)
        object.__setattr__(self, "color", _color(self.color, "Quad.color"))
        mc = marker_color_for(self.color) if self.marker_color is None else _color(self.marker_color, "Quad.marker_color")
        object.__setattr__(self, "marker_color", mc)

    @property
    def normal(self) -> np.ndarray:
        n = np.cross(self.corners_w[1] - self.corners_w[0], self.corners_w[3] - self.corners_w[0])
        return n / np.linalg.norm(n)

    def marker_corners(self) -> np.ndarray:
        """The marker patch's 4 corners (world mm): ``P1 + s (P2 - P1) + t (P4 - P1)`` for ``s, t`` in
        ``[MARKER_INSET, MARKER_INSET + MARKER_SIZE]`` (fractions of each side), lifted off the front face."""
        P = self.corners_w
        e1, e2 = P[1] - P[0], P[3] - P[0]
        lo, hi = MARKER_INSET, MARKER_INSET + MARKER_SIZE
        pts = [P[0] + a * e1 + b * e2 for a, b in ((lo, lo), (hi, lo), (hi, hi), (lo, hi))]
        return np.array(pts) + MARKER_LIFT_MM * self.normal


@dataclass(frozen=True, eq=False)
class Box:
    """A cuboid: ``x_w = R x_box + center``, edges ``size`` (3,) along the box axes; corners in
    :func:`box_corners` order."""

    R: np.ndarray
    center: np.ndarray
    size: np.ndarray
    color: tuple[float, float, float] = (0.8, 0.8, 0.8)

    def __post_init__(self) -> None:
        object.__setattr__(self, "R", _rotation(self.R, "Box.R"))
        object.__setattr__(self, "center", _vec3(self.center, "Box.center"))
        s = _vec3(self.size, "Box.size")
        if np.any(s <= 0):
            raise InputError("Box.size: every edge length must be positive")
        object.__setattr__(self, "size", s)
        object.__setattr__(self, "color", _color(self.color, "Box.color"))

    @property
    def corners_w(self) -> np.ndarray:
        return box_corners(self.size) @ self.R.T + self.center


def box_corners(size: Sequence[float]) -> np.ndarray:
    """Box corners in its own frame: bottom face (z = -sz/2) counter-clockwise from (-,-), then the top."""
    sx, sy, sz = np.asarray(size, dtype=float) / 2
    sq = np.array([[-sx, -sy], [sx, -sy], [sx, sy], [-sx, sy]])
    return np.concatenate([np.c_[sq, np.full(4, -sz)], np.c_[sq, np.full(4, sz)]])


@dataclass(frozen=True, eq=False)
class Bar:
    """A thin cylinder of ``radius`` from the base ``p0`` to the tip ``p1`` (world mm); the tip is marked by
    a sphere of ``tip_color`` and radius 1.8 ``radius`` centred on ``p1`` (its image centre is the tip)."""

    p0: np.ndarray
    p1: np.ndarray
    radius: float = 4.0
    color: tuple[float, float, float] = (0.95, 0.6, 0.1)
    tip_color: tuple[float, float, float] = (0.6, 0.1, 0.8)

    def __post_init__(self) -> None:
        p0, p1 = _vec3(self.p0, "Bar.p0"), _vec3(self.p1, "Bar.p1")
        if np.linalg.norm(p1 - p0) <= 0:
            raise InputError("Bar: p0 and p1 coincide")
        if not (np.isfinite(self.radius) and self.radius > 0):
            raise InputError("Bar.radius: expected a positive number")
        object.__setattr__(self, "p0", p0)
        object.__setattr__(self, "p1", p1)
        object.__setattr__(self, "radius", float(self.radius))
        object.__setattr__(self, "color", _color(self.color, "Bar.color"))
        object.__setattr__(self, "tip_color", _color(self.tip_color, "Bar.tip_color"))

    @property
    def tip_radius(self) -> float:
        return 1.8 * self.radius


Primitive = Quad | Box | Bar


# ------------------------------------------------------------------------------------------------- frames
@dataclass
class Frame:
    """One rendered image: ``rgb (H, W, 3) uint8``, ``depth (H, W) float32`` (z_c in mm, 0 = background)
    and ``truth`` (K, R, t and the exact projections of every primitive's corners / end points)."""

    rgb: np.ndarray
    depth: np.ndarray
    truth: dict = field(default_factory=dict)


def gl_camera_pose(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """pyrender camera-to-world pose (4, 4) of a paper camera with extrinsics ``x_c = R x_w + t`` (2).

    ``x_w = R^T (x_c - t)`` and ``x_c = F x_gl`` with ``F = diag(1, -1, -1)``, so the pose is
    ``[[R^T F, -R^T t], [0, 1]]``. This is the one place where the two conventions meet.
    """
    R = np.asarray(R, dtype=float)
    t = np.asarray(t, dtype=float)
    T = np.eye(4)
    T[:3, :3] = R.T @ _FLIP
    T[:3, 3] = -R.T @ t
    return T


def _project_or_none(points_w: np.ndarray, R: np.ndarray, t: np.ndarray, K: Intrinsics) -> list | None:
    pc = world_to_camera(points_w, R, t)
    if np.any(pc[..., 2] <= 0):
        return None
    return project(pc, K).tolist()


def primitive_truth(p: Primitive, K: Intrinsics, R: np.ndarray, t: np.ndarray, image_size: tuple[int, int]) -> dict:
    """Ground truth of one primitive in one view: world points and their projections (None if behind)."""
    W, H = image_size
    if isinstance(p, Quad):
        d = {"type": "quad", "color": list(p.color), "corners_w": p.corners_w.tolist(),
             "corners_uv": _project_or_none(p.corners_w, R, t, K)}
        pts = d["corners_uv"]
    elif isinstance(p, Box):
        d = {"type": "box", "color": list(p.color), "R": p.R.tolist(), "center": p.center.tolist(),
             "size": p.size.tolist(), "corners_w": p.corners_w.tolist(),
             "corners_uv": _project_or_none(p.corners_w, R, t, K)}
        pts = d["corners_uv"]
    else:
        ends = np.stack([p.p0, p.p1])
        uv = _project_or_none(ends, R, t, K)
        d = {"type": "bar", "color": list(p.color), "tip_color": list(p.tip_color), "radius": p.radius,
             "p0_w": p.p0.tolist(), "p1_w": p.p1.tolist(), "ends_uv": uv}
        pts = uv
    d["in_image"] = bool(pts is not None and all(0 <= u <= W - 1 and 0 <= v <= H - 1 for u, v in pts))
    return d


# ----------------------------------------------------------------------------------------------- renderer
def _shade(normal_w: np.ndarray) -> float:
    light = np.array([0.35, -0.45, 0.82])
    light /= np.linalg.norm(light)
    return float(0.55 + 0.45 * abs(normal_w @ light))


class Renderer:
    """A reusable headless renderer of fixed image size; a context manager that frees its GL context.

    The pyrender scene lives across calls: a primitive's mesh is built once (keyed by its geometry and
    colour) and only node poses change between frames, so repeated renders of a moving tool are cheap.
    """

    def __init__(self, image_size: tuple[int, int] = (768, 576)) -> None:
        try:
            W, H = (int(x) for x in image_size)
        except (TypeError, ValueError):
            raise InputError(f"image_size: expected [W, H], got {image_size!r}") from None
        if not (8 <= W <= 8192 and 8 <= H <= 8192):
            raise InputError(f"image_size: expected 8..8192 pixels per side, got {[W, H]}")
        self.image_size = (W, H)
        pyr = _import_pyrender()
        self._pyr = pyr
        try:
            self._gl = pyr.OffscreenRenderer(W, H)
        except Exception as exc:  # noqa: BLE001 - any GL failure becomes one clear line
            raise RenderError(f"cannot open a {os.environ.get('PYOPENGL_PLATFORM')} offscreen context "
                              f"({exc.__class__.__name__}: {str(exc).splitlines()[0] if str(exc) else ''}); "
                              "run bash scripts/check_sysdeps.sh") from None
        self._scene = pyr.Scene(bg_color=np.array([*BACKGROUND, 1.0]), ambient_light=np.ones(3))
        self._cam = pyr.IntrinsicsCamera(fx=1000.0, fy=1000.0, cx=W / 2, cy=H / 2, znear=ZNEAR_MM, zfar=ZFAR_MM)
        self._cam_node = self._scene.add(self._cam, pose=np.eye(4))
        self._nodes: dict[tuple, Any] = {}

    # context manager / cleanup
    def __enter__(self) -> "Renderer":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Free the GL context. pyrender's EGL ``delete_context`` calls ``eglTerminate`` on the display,
        which is shared by every context of the process and would kill other live renderers; here only
        this renderer's context is destroyed."""
        gl = getattr(self, "_gl", None)
        if gl is None:
            return
        plat = getattr(gl, "_platform", None)
        if plat is not None and hasattr(plat, "_egl_display"):
            def _delete_own_context(plat=plat) -> None:
                from OpenGL.EGL import EGL_NO_CONTEXT, EGL_NO_SURFACE, eglDestroyContext, eglMakeCurrent

                if plat._egl_display is not None and plat._egl_context is not None:
                    eglMakeCurrent(plat._egl_display, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT)
                    eglDestroyContext(plat._egl_display, plat._egl_context)
                plat._egl_context = None
                plat._egl_display = None

            plat.delete_context = _delete_own_context
        gl.delete()
        self._gl = None

    def __del__(self) -> None:  # pragma: no cover - best effort
        try:
            self.close()
        except Exception:  # noqa: BLE001
            pass

    # meshes
    def _material(self, color: Sequence[float]):
        return self._pyr.MetallicRoughnessMaterial(baseColorFactor=[float(c) for c in color] + [1.0],
                                                   metallicFactor=0.0, roughnessFactor=1.0, doubleSided=True)

    def _poly_mesh(self, polys: list[tuple[np.ndarray, Sequence[float]]]):
        prims = []
        for pts, color in polys:
            pts = np.asarray(pts, dtype=np.float32)
            idx = np.array([[0, 1, 2], [0, 2, 3]], dtype=np.uint32)
            prims.append(self._pyr.Primitive(positions=pts, indices=idx, material=self._material(color)))
        return self._pyr.Mesh(primitives=prims)

    def _mesh_and_pose(self, p: Primitive) -> tuple[tuple, Any, np.ndarray]:
        if isinstance(p, Quad):
            # geometry in the quad's own frame (origin P1, x along P1->P2, z along the normal), so a rigid
            # quad that moves (a tool) only changes its node pose
            P = p.corners_w
            ex = (P[1] - P[0]) / np.linalg.norm(P[1] - P[0])
            ez = p.normal
            T = np.eye(4)
            T[:3, :3] = np.stack([ex, np.cross(ez, ex), ez], axis=1)
            T[:3, 3] = P[0]
            local = (P - P[0]) @ T[:3, :3]
            key = ("quad", np.round(local, 6).tobytes(), p.color, p.marker, p.marker_color)
            polys = [(local, p.color)]
            if p.marker:
                polys.append(((p.marker_corners() - P[0]) @ T[:3, :3], p.marker_color))
            return key, (lambda: self._poly_mesh(polys)), T
        if isinstance(p, Box):
            key = ("box", p.size.tobytes(), p.color, p.R.tobytes())
            c = box_corners(p.size)
            faces = [(0, 3, 2, 1), (4, 5, 6, 7), (0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7)]
            polys = []
            for f in faces:
                q = c[list(f)]
                n = p.R @ np.cross(q[1] - q[0], q[3] - q[0])
                polys.append((q, tuple(np.clip(np.asarray(p.color) * _shade(n / np.linalg.norm(n)), 0, 1))))
            pose = np.eye(4)
            pose[:3, 3] = p.center
            pose[:3, :3] = p.R
            # shading depends on R: keep R in the key, but put the geometry in the box frame
            return key, (lambda: self._poly_mesh(polys)), pose
        import trimesh

        L = float(np.linalg.norm(p.p1 - p.p0))
        key = ("bar", L, p.radius, p.color, p.tip_color)

        def build():
            cyl = trimesh.creation.cylinder(radius=p.radius, height=L, sections=24)
            cyl.apply_translation([0, 0, L / 2])
            sph = trimesh.creation.icosphere(subdivisions=2, radius=p.tip_radius)
            sph.apply_translation([0, 0, L])
            m = self._pyr.Mesh.from_trimesh(cyl, material=self._material(p.color), smooth=False)
            m2 = self._pyr.Mesh.from_trimesh(sph, material=self._material(p.tip_color), smooth=False)
            return self._pyr.Mesh(primitives=m.primitives + m2.primitives)

        z = (p.p1 - p.p0) / L
        a = np.array([1.0, 0, 0]) if abs(z[0]) < 0.9 else np.array([0, 1.0, 0])
        x = np.cross(a, z)
        x /= np.linalg.norm(x)
        pose = np.eye(4)
        pose[:3, :3] = np.stack([x, np.cross(z, x), z], axis=1)
        pose[:3, 3] = p.p0
        return key, build, pose

    def _sync(self, primitives: Sequence[Primitive]) -> None:
        wanted: dict[tuple, tuple] = {}
        for p in primitives:
            if not isinstance(p, (Quad, Box, Bar)):
                raise InputError(f"primitives: expected Quad, Box or Bar, got {type(p).__name__}")
            key, build, pose = self._mesh_and_pose(p)
            k = key
            i = 0
            while k in wanted:
                i += 1
                k = key + (i,)
            wanted[k] = (build, pose)
        for k in list(self._nodes):
            if k not in wanted:
                self._scene.remove_node(self._nodes.pop(k))
        for k, (build, pose) in wanted.items():
            if k in self._nodes:
                self._scene.set_pose(self._nodes[k], pose)
            else:
                self._nodes[k] = self._scene.add(build(), pose=pose)

    def _set_camera(self, K: Intrinsics, R: np.ndarray, t: np.ndarray) -> None:
        self._cam.fx, self._cam.fy = K.kx, K.ky
        self._cam.cx, self._cam.cy = K.u0 + 0.5, K.v0 + 0.5  # window coordinates: pixel edges at integers
        self._scene.set_pose(self._cam_node, gl_camera_pose(R, t))

    def render(self, primitives: Sequence[Primitive], K: Intrinsics, R: Any, t: Any, noise_sigma: float = 0.0,
               blur_sigma: float = 0.0, seed: int | None = None) -> Frame:
        """Render ``primitives`` seen by camera ``K`` with extrinsics ``x_c = R x_w + t`` (eq. (2)).

        ``blur_sigma`` (px) applies a Gaussian blur, then ``noise_sigma`` (grey levels of 255) adds
        Gaussian noise drawn from ``numpy.random.default_rng(seed)`` (a seed is required with noise).
        """
        if self._gl is None:
            raise RenderError("Renderer: already closed")
        if not isinstance(K, Intrinsics):
            raise InputError("K: expected study.camera.Intrinsics")
        R = _rotation(R, "R")
        t = _vec3(t, "t")
        for nm, v in (("noise_sigma", noise_sigma), ("blur_sigma", blur_sigma)):
            if not (np.isfinite(v) and v >= 0):
                raise InputError(f"{nm}: expected a non-negative number, got {v!r}")
        if noise_sigma > 0 and seed is None:
            raise InputError("seed: image noise needs a seed (determinism)")
        self._sync(primitives)
        self._set_camera(K, R, t)
        flags = self._pyr.RenderFlags.FLAT
        try:
            rgb, depth = self._gl.render(self._scene, flags=flags)
        except Exception as exc:  # noqa: BLE001
            raise RenderError(f"render failed ({exc.__class__.__name__}: {exc})") from None
        rgb = np.ascontiguousarray(rgb[..., :3])
        depth = np.ascontiguousarray(depth, dtype=np.float32)
        if blur_sigma > 0 or noise_sigma > 0:
            rgb = degrade(rgb, noise_sigma, blur_sigma, seed)
        truth = {"image_size": list(self.image_size), "K": K.as_dict(), "R": R.tolist(), "t": t.tolist(),
                 "noise_sigma": float(noise_sigma), "blur_sigma": float(blur_sigma), "seed": seed,
                 "primitives": [primitive_truth(p, K, R, t, self.image_size) for p in primitives]}
        return Frame(rgb=rgb, depth=depth, truth=truth)


def degrade(rgb: np.ndarray, noise_sigma: float = 0.0, blur_sigma: float = 0.0, seed: int | None = None) -> np.ndarray:
    """Gaussian blur (``blur_sigma`` px) then additive Gaussian noise (``noise_sigma`` grey levels), uint8."""
    img = rgb.astype(np.float32)
    if blur_sigma > 0:
        from scipy.ndimage import gaussian_filter

        img = gaussian_filter(img, sigma=(blur_sigma, blur_sigma, 0), mode="nearest", truncate=3.5)
    if noise_sigma > 0:
        img += np.float32(noise_sigma) * np.random.default_rng(seed).standard_normal(img.shape, dtype=np.float32)
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


# ------------------------------------------------------------------------------------------ PNG and views
def png_bytes(rgb: np.ndarray) -> bytes:
    """PNG bytes of an RGB uint8 image, with no metadata (the same image gives the same bytes)."""
    import io

    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(rgb, dtype=np.uint8), "RGB").save(buf, format="PNG", compress_level=6)
    return buf.getvalue()


def write_png(path: str | os.PathLike, rgb: np.ndarray) -> Path:
    from study.io import atomic_write

    data = png_bytes(rgb)

    def _w(tmp: str) -> None:
        Path(tmp).write_bytes(data)

    return atomic_write(path, _w)


def read_png(path: str | os.PathLike) -> np.ndarray:
    """An image file as ``(H, W, 3) uint8``; a missing or unreadable file raises :class:`InputError`."""
    from PIL import Image, UnidentifiedImageError

    p = Path(path)
    try:
        with Image.open(p) as im:
            return np.asarray(im.convert("RGB"), dtype=np.uint8).copy()
    except FileNotFoundError:
        raise InputError(f"{p}: no such file") from None
    except IsADirectoryError:
        raise InputError(f"{p}: is a directory, expected an image") from None
    except (UnidentifiedImageError, Image.DecompressionBombError, OSError, ValueError):
        raise InputError(f"{p}: not a readable image") from None


def parse_views_spec(spec: Any, name: str = "spec") -> dict:
    """Validate the ``render-views`` spec: image_size, camera, rectangle {a, b}, poses [{R, t}]."""
    from study.io import as_points, field

    if not isinstance(spec, dict):
        raise InputError(f"{name}: expected a JSON object")
    size = field(spec, "image_size", name)
    if (not isinstance(size, list) or len(size) != 2
            or not all(isinstance(x, int) and not isinstance(x, bool) for x in size)):
        raise InputError(f"{name}.image_size: expected [W, H] integers, got {size!r}")
    if not all(8 <= x <= 8192 for x in size):
        raise InputError(f"{name}.image_size: expected 8..8192 pixels per side, got {size}")
    K = Intrinsics.from_mapping(field(spec, "camera", name), f"{name}.camera")
    rect = field(spec, "rectangle", name)
    ab = []
    for k in ("a", "b"):
        v = field(rect, k, f"{name}.rectangle")
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (np.isfinite(v) and v > 0):
            raise InputError(f"{name}.rectangle.{k}: expected a positive number, got {v!r}")
        ab.append(float(v))
    poses = field(spec, "poses", name)
    if not isinstance(poses, list) or not poses:
        raise InputError(f"{name}.poses: expected a non-empty list of {{R, t}}")
    from study.camera import rectangle_corners

    corners = rectangle_corners(*ab)
    Rs, ts = [], []
    for i, p in enumerate(poses):
        nm = f"{name}.poses[{i}]"
        R = _rotation(as_points(field(p, "R", nm), f"{nm}.R", (3, 3)), f"{nm}.R")
        t = as_points(field(p, "t", nm), f"{nm}.t", (3,))
        if np.any(world_to_camera(corners, R, t)[:, 2] <= ZNEAR_MM):
            raise InputError(f"{nm}: a rectangle corner is behind the camera (or nearer than {ZNEAR_MM:g} mm)")
        Rs.append(R)
        ts.append(t)
    return {"image_size": tuple(size), "K": K, "a": ab[0], "b": ab[1], "R": np.array(Rs), "t": np.array(ts)}


def spec_hash(spec: Any) -> str:
    """Cache key of a spec: SHA-256 of its canonical JSON and :data:`RENDER_VERSION`."""
    text = json.dumps(spec, sort_keys=True, separators=(",", ":"), default=float)
    return hashlib.sha256(f"{RENDER_VERSION}\n{text}".encode()).hexdigest()[:24]


def render_views(spec: dict, out_dir: str | os.PathLike, cache_dir: str | os.PathLike | None = CACHE_DIR,
                 renderer: Renderer | None = None) -> dict:
    """Render ``spec``'s rectangle (P1..P4 = [a,b,0], [-a,b,0], [-a,-b,0], [a,-b,0], white, P1 marked) in
    every pose to ``out_dir/view_000.png ...`` and write ``out_dir/truth.json``; returns the truth.

    Renders are cached in ``cache_dir/<spec_hash>/``: a repeated spec is a file copy.
    """
    from study.camera import rectangle_corners
    from study.io import read_json, write_json

    v = parse_views_spec(spec)
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: exists and is not a directory")
    n = len(v["R"])
    names = [f"view_{i:03d}.png" for i in range(n)]
    cdir = Path(cache_dir) / spec_hash(spec) if cache_dir is not None else None
    if cdir is not None and (cdir / "truth.json").exists() and all((cdir / f).exists() for f in names):
        out.mkdir(parents=True, exist_ok=True)
        for f in names + ["truth.json"]:
            shutil.copyfile(cdir / f, out / f)
        return read_json(out / "truth.json")
    quad = Quad(rectangle_corners(v["a"], v["b"]), color=(1.0, 1.0, 1.0), marker=True)
    own = renderer is None
    r = Renderer(v["image_size"]) if own else renderer
    if tuple(r.image_size) != tuple(v["image_size"]):
        raise InputError(f"renderer image size {r.image_size} differs from the spec's {v['image_size']}")
    views = []
    try:
        for i in range(n):
            fr = r.render([quad], v["K"], v["R"][i], v["t"][i])
            write_png(out / names[i], fr.rgb)
            pt = fr.truth["primitives"][0]
            views.append({"file": names[i], "R": v["R"][i].tolist(), "t": v["t"][i].tolist(),
                          "corners": pt["corners_uv"], "in_image": pt["in_image"]})
    finally:
        if own:
            r.close()
    truth = {"image_size": list(v["image_size"]), "camera": v["K"].as_dict(),
             "rectangle": {"a": v["a"], "b": v["b"]}, "corners_w": quad.corners_w.tolist(),
             "marker": {"corner": "P1", "color": list(quad.marker_color)},
             "convention": "x_c = R x_w + t, paper camera frame (y down); pixel centres at integers",
             "views": views}
    write_json(out / "truth.json", truth)
    if cdir is not None:
        cdir.mkdir(parents=True, exist_ok=True)
        for f in names + ["truth.json"]:
            shutil.copyfile(out / f, cdir / f)
    return truth
