"""Figures 6-9 of Sec. VII and the robustness figure, drawn from the experiment tables (no re-run of the
loops: the scenes of Figs. 6 and 9 are re-rendered from the logged true poses)."""
from __future__ import annotations

import numpy as np
import pandas as pd

from study.output.figures import plt

from study.geometry.so3 import from_quaternion_xyzw
from study.world.render import Renderer
from study.world.robot import pose_matrix

METHOD_LABEL = {"pose_based": "pose-based (ours, Sec. V)", "position_based": "position-based [2]"}


def pose_at(df: pd.DataFrame, idx: int) -> np.ndarray:
    """The true end-effector pose logged in row ``idx`` of a trajectory table."""
    r = df.iloc[idx]
    R = from_quaternion_xyzw([r.qx, r.qy, r.qz, r.qw])
    return pose_matrix(R, np.array([r.x_mm, r.y_mm, r.z_mm]))


def render_scene(spec, H: np.ndarray) -> list[np.ndarray]:
    """Noise-free images of both cameras with the end effector at ``H``."""
    sc = spec.scene
    with Renderer(sc.image_size) as r:
        return [r.render(sc.primitives(H), cam.intrinsics, cam.R, cam.t).rgb for cam in sc.cameras]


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


def trajectory_panels(fig, dfs: list[tuple[pd.DataFrame, str, str]], target: np.ndarray, title: str,
                      mark_constant: bool = False) -> None:
    """Trajectories of the tool point in W_r, readable where a 3-D plot along the view direction is not: each
    coordinate against the control step (left), and the distance of the tool point from the straight line from its
    start to the object's centre (right: how far the path is from a line, which (43) assumes).
    ``dfs``: (trajectory rows of one method, label, colour)."""
    gs = fig.add_gridspec(3, 2, width_ratios=[1.25, 1.0], hspace=0.12, wspace=0.3)
    axes = [fig.add_subplot(gs[i, 0]) for i in range(3)]
    for a in axes[1:]:
        a.sharex(axes[0])
    for i, (k, ax) in enumerate(zip("xyz", axes)):
        for df, label, color in dfs:
            ax.plot(df.step, df[f"{k}_mm"], ".-", ms=3, color=color, label=label)
            if mark_constant:
                c = df[df.phase == "constant"]
                ax.plot(c.step, c[f"{k}_mm"], "o", ms=5, mfc="none", color="C3",
                        label=f"first {len(c)} steps: constant step length (42)")
        ax.axhline(target[i], color="k", ls=":", lw=1, label="object centre")
        ax.set_ylabel(f"{k}_r (mm)")
        if i < 2:
            ax.tick_params(labelbottom=False)
    axes[-1].set_xlabel("control step")
    axes[0].legend(fontsize=6, loc="best")
    integer_steps(*axes)
    axp = fig.add_subplot(gs[:, 1])
    for df, label, color in dfs:
        P = df[["x_mm", "y_mm", "z_mm"]].to_numpy(float)
        u = (target - P[0]) / np.linalg.norm(target - P[0])
        d = P - P[0]
        dev = np.linalg.norm(d - np.outer(d @ u, u), axis=-1)
        axp.plot(df.step, dev, ".-", ms=3, color=color, label=label)
        if mark_constant:
            c = df.phase.to_numpy() == "constant"
            axp.plot(df.step[c], dev[c], "o", ms=5, mfc="none", color="C3")
    axp.set_xlabel("control step")
    axp.set_ylabel("distance from the straight line start -> object centre (mm)")
    axp.set_title("departure from a straight approach", fontsize=7)
    integer_steps(axp)
    fig.suptitle(title, fontsize=8)


def integer_steps(*axes) -> None:
    """Control steps are whole numbers: integer ticks on the x axes."""
    from matplotlib.ticker import MaxNLocator

    for ax in axes:
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))


def unwrap_deg(x: pd.Series | np.ndarray) -> np.ndarray:
    return np.degrees(np.unwrap(np.radians(np.asarray(x, dtype=float))))


def fig6_scenes(df: pd.DataFrame, spec) -> "plt.Figure":
    """Fig. 6: rendered scenes of Experiment 1 at the start and at the end (both cameras), from the logged poses
    of the trajectory table ``df``; ``spec`` the experiment's :class:`study.world.workcell.ExperimentSpec`."""
    imgs = [render_scene(spec, pose_at(df, 0)), render_scene(spec, pose_at(df, len(df) - 1))]
    fig = scenes_figure(imgs, ["(a) start", f"(b) end, step {int(df.step.iloc[-1])}"])
    return fig


def fig7_figures(df: pd.DataFrame, spec) -> dict:
    """Fig. 7 (a)-(d) of Experiment 1: trajectory, Euler angles desired and reached, estimated direction
    components, distances in Cartesian and image space: ``{stem: figure}``."""
    figs = {}
    target = spec.scene.object_center
    # (a) trajectory
    fig = plt.figure(figsize=(7.4, 4.6))
    trajectory_panels(fig, [(df, "tool end point", "C0")], target,
                      f"Fig. 7(a) trajectory of the tool end point in W_r ({len(df) - 1} steps)", mark_constant=True)
    figs["fig7a_trajectory"] = fig
    # (b) Euler angles
    fig, axes = plt.subplots(3, 1, figsize=(5.2, 5.0), sharex=True)
    for ax, k in zip(axes, ("roll", "pitch", "yaw")):
        reached = unwrap_deg(df[f"{k}_deg"])
        des = unwrap_deg(df[f"desired_{k}_deg"])
        est = unwrap_deg(df[f"est_desired_{k}_deg"])
        # keep the three on the same branch as the reached angle
        des += 360.0 * np.round((reached[-1] - des[-1]) / 360.0)
        est += 360.0 * np.round((reached[-1] - est[-1]) / 360.0)
        ax.plot(df.step, reached, ".-", label="reached (true)")
        ax.plot(df.step, est, "--", label="desired, estimated 1R_r^-1 1R_ed")
        ax.plot(df.step, des, ":", color="k", label="desired, true")
        ax.set_ylabel(f"{k} (deg)")
    axes[0].legend(fontsize=7)
    axes[-1].set_xlabel("control step")
    axes[0].set_title("Fig. 7(b) Euler angles of the end effector in W_r (R = Rz Ry Rx)", fontsize=8)
    integer_steps(*axes)
    figs["fig7b_euler"] = fig
    # (c) estimated direction components
    fig, ax = plt.subplots(figsize=(5.2, 3.4))
    for i, k in enumerate("xyz"):
        ax.plot(df.step, df[f"est_dir_{k}"], ".-", color=f"C{i}", label=f"estimated {k}")
        ax.plot(df.step, df[f"true_dir_{k}"], ":", color=f"C{i}", label=f"true {k}")
    ax.set_xlabel("control step")
    ax.set_ylabel("component of (1R_r)^-1 1P'_oe")
    ax.legend(fontsize=7, ncol=3)
    ax.set_title("Fig. 7(c) direction from the end effector to the object, in W_r", fontsize=8)
    integer_steps(ax)
    figs["fig7c_direction"] = fig
    # (d) distances
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(5.2, 5.0), sharex=True)
    ax1.plot(df.step, df.true_distance_mm, "k-", label="true")
    ax1.plot(df.step, df.est_distance_mm, "o-", ms=3, label="cross ratio (43), filtered")
    ax1.plot(df.step, df.raw_distance_mm, "x", ms=4, label="cross ratio, fused raw")
    ax1.set_ylabel("tool-object distance (mm)")
    ax1.legend(fontsize=7)
    ax2.plot(df.step, df.image_distance_c1_px, ".-", label="camera C1 (r_de1)")
    ax2.plot(df.step, df.image_distance_c2_px, ".-", label="camera C2 (r_de2)")
    ax2.set_ylabel("image distance (px)")
    ax2.set_xlabel("control step")
    ax2.legend(fontsize=7)
    ax1.set_title("Fig. 7(d) distances in Cartesian and image space", fontsize=8)
    integer_steps(ax1, ax2)
    figs["fig7d_distances"] = fig
    return figs


def fig8_figures(df: pd.DataFrame, spec) -> dict:
    """Fig. 8 (a)-(c) of Experiment 2: trajectories of both methods, tool directions in the robot frame,
    estimated distances: ``{stem: figure}``."""
    figs = {}
    target = spec.scene.object_center
    methods = [("pose_based", "C0"), ("position_based", "C1")]
    fig = plt.figure(figsize=(7.4, 4.6))
    trajectory_panels(fig, [(df[df.method == m], METHOD_LABEL[m], c) for m, c in methods], target,
                      "Fig. 8(a) trajectories of the tool tip in W_r")
    figs["fig8a_trajectories"] = fig
    fig, axes = plt.subplots(3, 1, figsize=(5.2, 5.0), sharex=True)
    des = spec.scene.desired_R[:, 2]
    for i, (ax, k) in enumerate(zip(axes, "xyz")):
        for m, c in methods:
            d = df[df.method == m]
            ax.plot(d.step, d[f"tool_dir_{k}"], ".-", color=c, label=METHOD_LABEL[m])
        ax.axhline(des[i], color="k", ls=":", label="desired (-normal)")
        ax.set_ylabel(f"a_{k}")
    axes[0].legend(fontsize=7)
    axes[-1].set_xlabel("control step")
    axes[0].set_title("Fig. 8(b) tool direction (true) in the robot frame", fontsize=8)
    integer_steps(*axes)
    figs["fig8b_tool_directions"] = fig
    fig, (ax1, ax2, ax3) = plt.subplots(3, 1, figsize=(5.2, 6.6), sharex=True)
    for m, c in methods:
        d = df[df.method == m]
        lab = "cross ratio (43), filtered" if m == "pose_based" else "stereo triangulation"
        # the true distance as a wide pale band under the estimate: visible where the two coincide
        ax1.plot(d.step, d.true_distance_mm, "-", lw=6, alpha=0.3, color=c, solid_capstyle="round",
                 label=f"{METHOD_LABEL[m]}: true", zorder=1)
        ax1.plot(d.step, d.est_distance_mm, "o-", ms=3, lw=1, color=c, label=f"{METHOD_LABEL[m]}: {lab}", zorder=3)
        for cam, ls in (("c1", "-"), ("c2", "--")):
            ax2.plot(d.step, d[f"image_distance_{cam}_px"], ls, marker=".", ms=3, color=c,
                     label=f"{METHOD_LABEL[m]}, camera {cam.upper()}")
        ax3.semilogy(d.step, (d.est_distance_mm - d.true_distance_mm).abs().clip(lower=1e-3), ".-", color=c,
                     label=METHOD_LABEL[m])
    ax1.set_ylabel("Cartesian distance (mm)")
    ax1.legend(fontsize=6)
    ax2.set_ylabel("image distance r_de (px)")
    ax2.legend(fontsize=6)
    ax3.set_ylabel("|estimated - true| (mm)")
    ax3.set_xlabel("control step")
    ax3.legend(fontsize=6)
    ax1.set_title("Fig. 8(c) tool-object distances in Cartesian and image space", fontsize=8)
    integer_steps(ax1, ax2, ax3)
    fig.tight_layout()
    figs["fig8c_distances"] = fig
    return figs


def fig9_end_scenes(df: pd.DataFrame, spec) -> "plt.Figure":
    """Fig. 9: rendered end-stage scenes of Experiment 2 with the pose-based and the position-based method."""
    imgs, titles = [], []
    for tag, m in (("(a)", "pose_based"), ("(b)", "position_based")):
        d = df[df.method == m].reset_index(drop=True)
        imgs.append(render_scene(spec, pose_at(d, len(d) - 1)))
        titles.append(f"{tag} {METHOD_LABEL[m]}, step {int(d.step.iloc[-1])}")
    return scenes_figure(imgs, titles)


def robustness_figure(df: pd.DataFrame) -> "plt.Figure":
    """Final position and orientation errors of both methods against pixel noise, intrinsic and extrinsic
    calibration error (median and 10-90 % band over the seeds of each cell; Experiment 2 geometry)."""
    df = df[df.experiment == 2]
    axes_ = [("noise", "pixel noise sigma (px)"), ("intrinsic", "intrinsic error (relative)"),
             ("extrinsic", "extrinsic error (deg; baseline: + 5 mm/deg;\npose-based: C1 misaligned from W_r)")]
    fig, axs = plt.subplots(2, 3, figsize=(10.0, 5.6))
    for j, (axis, xl) in enumerate(axes_):
        for m, c in (("pose_based", "C0"), ("position_based", "C1")):
            d = df[(df.axis == axis) & (df.method == m)].sort_values("level")
            for i, (q, unit) in enumerate((("pos", "mm"), ("ori", "deg"))):
                ax = axs[i, j]
                ax.plot(d.level, d[f"{q}_median_{unit}"], "o-", color=c, label=METHOD_LABEL[m])
                ax.fill_between(d.level, d[f"{q}_p10_{unit}"], d[f"{q}_p90_{unit}"], color=c, alpha=0.2)
                ax.set_yscale("log")
        axs[1, j].set_xlabel(xl, fontsize=8)
    axs[0, 0].set_ylabel("final position error (mm)")
    axs[1, 0].set_ylabel("final orientation error (deg)")
    axs[0, 0].legend(fontsize=7)
    n = int(df.seeds.iloc[0])
    fig.suptitle(f"Experiment 2 geometry, analytic observer, {n} seeds per point (median, 10-90 % band)", fontsize=9)
    fig.tight_layout()
    return fig
