"""What the cameras of the visual-control loop see: image features of the object, the tool and calibration
rectangles, from a scene in the robot frame W_r.

Two observers share one interface (``observe(H_e) -> [per-camera dict]``, ``calibration_corners(j, R, t)``):

* :class:`AnalyticObserver`: exact projection (:func:`study.geometry.camera.project_world`) of the feature points
  plus seeded Gaussian pixel noise of ``noise_px`` per coordinate. Fast; used by the robustness sweeps.
* :class:`RenderedObserver`: renders both cameras with :mod:`study.world.render` and extracts the features with
  :mod:`study.world.features` (sub-pixel edges and corners, the bar's axis and tip); ``noise_px`` is added to the
  detected coordinates on top of the detection error. Used for the headline runs and Figs. 6-9.

Per camera, ``observe`` returns ``{"object": (4, 2) P1..P4 or None, "tool": (2,) the tool point,
"tool_quad": (4, 2) or None, "bar": (2, 2) [base, tip] or None}``. The object is a static white rectangular
frame: a failed detection (the tool crossing its band) returns ``None`` and the loop keeps the last good
measurement. The tool point is the centre of the tool rectangle (the intersection of its image diagonals,
which is the image of the centre under any perspective) or the bar's tip.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from study.errors import FeatureError, InputError, StudyError
from study.geometry.camera import project_world, rectangle_corners
from study.geometry.so3 import cross
from study.world.features import color_mask, detect_bar, detect_quad_edges, detect_rectangle
from study.world.primitives import Quad
from study.world.render import Renderer


def diagonal_centre(corners: np.ndarray) -> np.ndarray:
    """Image of a rectangle's centre: the intersection of the diagonals P1P3 and P2P4 of ``(..., 4, 2)``."""
    c = np.asarray(corners, dtype=float)
    h = np.concatenate([c, np.ones(c.shape[:-1] + (1,))], axis=-1)
    x = cross(cross(h[..., 0, :], h[..., 2, :]), cross(h[..., 1, :], h[..., 3, :]))
    if np.any(np.abs(x[..., 2]) < 1e-12):
        raise FeatureError("rectangle: the image diagonals are parallel (degenerate quadrilateral)")
    return x[..., :2] / x[..., 2:3]


class _Base:
    """Shared scene geometry (a :class:`study.world.workcell.WorkCell`)."""

    def __init__(self, scene: Any, noise_px: float, seed: int) -> None:
        if not (np.isfinite(noise_px) and noise_px >= 0):
            raise InputError(f"noise_px: expected a non-negative number of pixels, got {noise_px!r}")
        self.scene = scene
        self.noise_px = float(noise_px)
        self.rng = np.random.default_rng(seed)

    def _noise(self, shape: tuple[int, ...]) -> np.ndarray:
        return self.rng.normal(0.0, self.noise_px, shape) if self.noise_px > 0 else np.zeros(shape)

    def close(self) -> None:
        pass

    def __enter__(self) -> "_Base":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class AnalyticObserver(_Base):
    """Exact projections plus seeded Gaussian pixel noise (no occlusion, no detection)."""

    name = "analytic"

    def calibration_corners(self, j: int, R: np.ndarray, t: np.ndarray, a: float, b: float) -> np.ndarray:
        cam = self.scene.cameras[j]
        uv = project_world(rectangle_corners(a, b), R, t, cam.intrinsics)
        return uv + self._noise(uv.shape)

    def observe(self, H_e: np.ndarray) -> list[dict]:
        sc = self.scene
        if getattr(self, "_object_exact", None) is None:  # the object is static: its exact image, projected once
            self._object_exact = [project_world(sc.object_corners, cam.R, cam.t, cam.intrinsics) for cam in sc.cameras]
        out = []
        for cam, obj in zip(sc.cameras, self._object_exact):
            d: dict = {"object": None, "tool": None, "tool_quad": None, "bar": None}
            d["object"] = obj + self._noise(obj.shape)
            if sc.tool_kind == "rectangle":
                q = project_world(sc.tool_corners(H_e), cam.R, cam.t, cam.intrinsics)
                q = q + self._noise(q.shape)
                d["tool_quad"] = q
                d["tool"] = diagonal_centre(q)
            else:
                bar = project_world(np.stack(sc.bar_ends(H_e)), cam.R, cam.t, cam.intrinsics)
                bar = bar + self._noise(bar.shape)
                d["bar"] = bar
                d["tool"] = bar[1]
            out.append(d)
        return out


class RenderedObserver(_Base):
    """Render both cameras with :class:`study.world.render.Renderer` and detect the features in the images."""

    name = "rendered"

    def __init__(self, scene: Any, noise_px: float, seed: int, image_noise: float = 2.0, blur_px: float = 0.6) -> None:
        super().__init__(scene, noise_px, seed)
        self.renderer = Renderer(scene.image_size)
        self.image_noise = float(image_noise)
        self.blur_px = float(blur_px)
        self._frame = 0
        self.failures: dict[str, int] = {}

    def close(self) -> None:
        if getattr(self, "renderer", None) is not None:
            self.renderer.close()
            self.renderer = None

    def _render(self, prims: list, j: int) -> np.ndarray:
        cam = self.scene.cameras[j]
        self._frame += 1
        seed = int(self.rng.integers(0, 2**31 - 1))
        fr = self.renderer.render(prims, cam.intrinsics, cam.R, cam.t, noise_sigma=self.image_noise,
                                  blur_sigma=self.blur_px, seed=seed)
        return fr.rgb

    def image(self, H_e: np.ndarray, j: int) -> np.ndarray:
        """The rendered image of camera ``j`` with the end effector at ``H_e`` (figures)."""
        return self._render(self.scene.primitives(H_e), j)

    def calibration_corners(self, j: int, R: np.ndarray, t: np.ndarray, a: float, b: float) -> np.ndarray:
        out = []
        for Ri, ti in zip(R, t):
            cam = self.scene.cameras[j]
            self._frame += 1
            seed = int(self.rng.integers(0, 2**31 - 1))
            rgb = self.renderer.render([Quad(rectangle_corners(a, b), color=(1.0, 1.0, 1.0))], cam.intrinsics, Ri, ti,
                                       noise_sigma=self.image_noise, blur_sigma=self.blur_px, seed=seed).rgb
            c = detect_rectangle(rgb, (1.0, 1.0, 1.0), name=f"calibration view (camera {j + 1})")
            out.append(c + self._noise(c.shape))
        return np.array(out)

    def _count(self, what: str) -> None:
        self.failures[what] = self.failures.get(what, 0) + 1

    def observe(self, H_e: np.ndarray) -> list[dict]:
        sc = self.scene
        prims = sc.primitives(H_e)
        out = []
        for j in range(len(sc.cameras)):
            rgb = self._render(prims, j)
            d: dict = {"object": None, "tool": None, "tool_quad": None, "bar": None}
            try:
                q = detect_quad_edges(rgb, sc.object_color, marker=False, name=f"camera {j + 1} object")["corners"]
                d["object"] = self._label_p1(rgb, q) + self._noise((4, 2))
            except StudyError:
                self._count(f"object_c{j + 1}")
            try:
                if sc.tool_kind == "rectangle":
                    q = detect_rectangle(rgb, sc.tool_color, marker=False, name=f"camera {j + 1} tool")
                    q = q + self._noise(q.shape)
                    d["tool_quad"] = q
                    d["tool"] = diagonal_centre(q)
                else:
                    bar = detect_bar(rgb, sc.tool_color, sc.tip_color, name=f"camera {j + 1} bar")
                    bar = bar + self._noise(bar.shape)
                    d["bar"] = bar
                    d["tool"] = bar[1]
            except StudyError:
                self._count(f"tool_c{j + 1}")
            out.append(d)
        return out

    def _label_p1(self, rgb: np.ndarray, corners: np.ndarray) -> np.ndarray:
        """Rotate the cyclic order of the detected object corners so that P1 is the corner nearest the blue
        P1 patch on the frame's band (the frame's hole shows the background, so the detector's own
        marker rule, "pixels inside the quad of another colour", cannot be used)."""
        sc = self.scene
        m = color_mask(rgb, np.asarray(sc.marker_color) * 255.0, 60.0)
        vv, uu = np.nonzero(m)
        if uu.size < 5:
            raise FeatureError("object: P1 patch not found")
        muv = np.array([uu.mean(), vv.mean()])
        k = int(np.argmin(np.linalg.norm(corners - muv, axis=1)))
        return np.roll(corners, -k, axis=0)
