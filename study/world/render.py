"""Headless rendering of the primitives of :mod:`study.world.primitives` (pyrender, flat shading).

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
  edge fits of :mod:`study.world.features` rely on). Box faces get a fixed, baked shade per face so that
  neighbouring faces differ. The primitives themselves are in :mod:`study.world.primitives`.

Platform: ``PYOPENGL_PLATFORM`` if set (``egl`` or ``osmesa``); otherwise EGL (Mesa's software renderer
when no GPU) is probed in a subprocess, then OSMesa; neither working raises :class:`RenderError`.
pyrender 0.1.45 still uses ``np.infty`` (removed in numpy 2): :func:`_import_pyrender` restores the alias
before importing it, here only.
"""
from __future__ import annotations

import os
import subprocess
import sys
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from study.errors import InputError, RenderError
from study.geometry.camera import Intrinsics
from study.world.primitives import BACKGROUND, Bar, Box, Primitive, Quad, _rotation, _vec3, box_corners, primitive_truth
from study.geometry.so3 import cross

ZNEAR_MM, ZFAR_MM = 50.0, 50000.0
_FLIP = np.diag([1.0, -1.0, -1.0])  # paper camera axes (x right, y down, z forward) <-> OpenGL (x, y up, -z)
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
            T[:3, :3] = np.stack([ex, cross(ez, ex), ez], axis=1)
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
                n = p.R @ cross(q[1] - q[0], q[3] - q[0])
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
        x = cross(a, z)
        x /= np.linalg.norm(x)
        pose = np.eye(4)
        pose[:3, :3] = np.stack([x, cross(z, x), z], axis=1)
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
            raise InputError("K: expected study.geometry.camera.Intrinsics")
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
    """Gaussian blur (``blur_sigma`` px) then additive Gaussian noise (``noise_sigma`` grey levels), uint8.

    The blur is separable, float32, over +-``round(3.5 blur_sigma)`` px with the edge pixels repeated: the
    kernel of ``scipy.ndimage.gaussian_filter(..., mode="nearest", truncate=3.5)``, computed by
    ``cv2.GaussianBlur`` (~8x faster; the two agree within 1e-4 grey levels before rounding)."""
    img = rgb.astype(np.float32)
    if blur_sigma > 0:
        import cv2

        r = int(3.5 * blur_sigma + 0.5)
        img = cv2.GaussianBlur(img, (2 * r + 1, 2 * r + 1), sigmaX=float(blur_sigma), sigmaY=float(blur_sigma),
                               borderType=cv2.BORDER_REPLICATE)
    if noise_sigma > 0:
        img += np.float32(noise_sigma) * np.random.default_rng(seed).standard_normal(img.shape, dtype=np.float32)
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)
