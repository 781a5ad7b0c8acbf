"""The simulated work cell of Sec. VII: cameras C1, C2 in the robot frame W_r, the object, the tool, and the
render primitives that show them (everything in W_r, mm).

Built from ``scenes/experiment{1,2}.toml`` by :mod:`study.world.specs` (the paper prints no geometry; every
number of the set-up is a documented choice in those files). The object is a white rectangular frame (its
rectangle P1..P4 of Fig. 1, half-sides a, b) with a blue patch at P1; the tool is a coloured rectangle
(Experiment 1) or a bar (Experiment 2) whose end point is the origin of the end-effector frame E.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from study.control import R_OE_DESIRED, ControlSettings
from study.geometry.camera import Camera, rectangle_corners
from study.world.primitives import Bar, Quad


@dataclass(frozen=True)
class WorkCell:
    """The simulated work cell: cameras, object and tool geometry (everything in W_r, mm)."""

    cameras: tuple[Camera, Camera]
    image_size: tuple[int, int]
    object_center: np.ndarray
    object_R: np.ndarray  # W_o's axes in W_r (columns)
    a: float
    b: float
    band_mm: float
    object_color: tuple[float, float, float]
    marker_color: tuple[float, float, float]
    tool_kind: str  # "rectangle" | "bar"
    tool_half: tuple[float, float] = (45.0, 30.0)
    bar_length: float = 220.0
    bar_radius: float = 5.0
    tool_color: tuple[float, float, float] = (0.95, 0.5, 0.1)
    tip_color: tuple[float, float, float] = (0.9, 0.1, 0.1)

    @property
    def object_corners(self) -> np.ndarray:
        """P1..P4 (4, 3) in W_r."""
        return rectangle_corners(self.a, self.b) @ self.object_R.T + self.object_center

    @property
    def desired_R(self) -> np.ndarray:
        """True desired end-effector orientation in W_r: ``rR_o oR_ed`` (tool z along -normal)."""
        return self.object_R @ R_OE_DESIRED

    def tool_corners(self, H_e: np.ndarray) -> np.ndarray:
        ta, tb = self.tool_half
        return rectangle_corners(ta, tb) @ H_e[:3, :3].T + H_e[:3, 3]

    def bar_ends(self, H_e: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        tip = H_e[:3, 3]
        return tip - self.bar_length * H_e[:3, 2], tip.copy()

    def primitives(self, H_e: np.ndarray | None) -> list:
        """Render primitives: the object's frame (four strips and the P1 patch) and the tool at ``H_e``."""
        a, b, w = self.a, self.b, self.band_mm

        def quad(x0: float, x1: float, y0: float, y1: float, z: float = 0.0) -> np.ndarray:
            c = np.array([[x1, y1, z], [x0, y1, z], [x0, y0, z], [x1, y0, z]])
            return c @ self.object_R.T + self.object_center

        strips = [quad(-a, a, b - w, b), quad(-a, a, -b, -b + w), quad(-a, -a + w, -b + w, b - w),
                  quad(a - w, a, -b + w, b - w)]
        prims = [Quad(s, color=self.object_color, marker=False) for s in strips]
        prims.append(Quad(quad(a - 0.8 * w, a - 0.25 * w, b - 0.8 * w, b - 0.25 * w, 0.5), color=self.marker_color,
                          marker=False))
        if H_e is not None:
            if self.tool_kind == "rectangle":
                prims.append(Quad(self.tool_corners(H_e), color=self.tool_color, marker=False))
            else:
                p0, p1 = self.bar_ends(H_e)
                prims.append(Bar(p0, p1, radius=self.bar_radius, color=self.tool_color, tip_color=self.tip_color))
        return prims


@dataclass(frozen=True)
class ExperimentSpec:
    """One experiment of Sec. VII: the work cell, the start pose, the control settings, the robot's execution
    noise, the start-up self-calibration sequence (Sec. III) and the baseline's nominal calibration errors."""

    number: int
    name: str
    seed: int
    noise_px: float
    scene: WorkCell
    start_H: np.ndarray
    control: ControlSettings
    exec_noise_mm: float
    exec_noise_deg: float
    calib_views: int
    calib_half: tuple[float, float]
    calib_distance_mm: tuple[float, float]
    calib_tilt_deg: tuple[float, float]
    calib_roll_deg: tuple[float, float]
    r12_frames: int
    calib_refine: bool
    baseline_intrinsic_rel: float
    baseline_extrinsic_deg: float
    baseline_extrinsic_mm: float
    raw: dict = field(default_factory=dict, repr=False)
