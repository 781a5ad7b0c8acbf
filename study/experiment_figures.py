"""Figures 6-9 of Sec. VII and the robustness figure, drawn from the experiment tables (no re-run of the
loops: the scenes of Figs. 6 and 9 are re-rendered from the logged true poses)."""
from __future__ import annotations

import numpy as np
import pandas as pd
from scipy.spatial.transform import Rotation

from study.robot import pose_matrix

METHOD_LABEL = {"pose_based": "pose-based (ours, Sec. V)", "position_based": "position-based [2]"}


def pose_at(df: pd.DataFrame, idx: int) -> np.ndarray:
    """The true end-effector pose logged in row ``idx`` of a trajectory table."""
    r = df.iloc[idx]
    R = Rotation.from_quat([r.qx, r.qy, r.qz, r.qw]).as_matrix()
    return pose_matrix(R, np.array([r.x_mm, r.y_mm, r.z_mm]))


def render_scene(spec, H: np.ndarray) -> list[np.ndarray]:
    """Noise-free images of both cameras with the end effector at ``H``."""
    from study.render import Renderer

    sc = spec.scene
    with Renderer(sc.image_size) as r:
        return [r.render(sc.primitives(H), cam.K, cam.R, cam.t).rgb for cam in sc.cameras]


def scenes_figure(images: list[list[np.ndarray]], row_titles: list[str], cols=("camera C1", "camera C2")):
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(images), 2, figsize=(8.0, 3.1 * len(images)))
    axes = np.atleast_2d(axes)
    for i, row in enumerate(images):
        for j, img in enumerate(row):
            ax = axes[i, j]
            ax.imshow(img)
            ax.set_xticks([])
            ax.set_yticks([])
            ax.grid(False)
            ax.set_title(f"{row_titles[i]}, {cols[j]}", fontsize=8)
    fig.tight_layout()
    return fig


def trajectory_3d(ax, df: pd.DataFrame, target: np.ndarray, label: str, **kw) -> None:
    ax.plot(df.x_mm, df.y_mm, df.z_mm, marker=".", ms=3, label=label, **kw)
    ax.scatter(*df.iloc[0][["x_mm", "y_mm", "z_mm"]].to_numpy(), marker="o", s=20, color=kw.get("color", "C0"))
    ax.scatter(*target, marker="*", s=80, color="k")
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_zlabel("z (mm)")


def unwrap_deg(x: pd.Series | np.ndarray) -> np.ndarray:
    return np.degrees(np.unwrap(np.radians(np.asarray(x, dtype=float))))
