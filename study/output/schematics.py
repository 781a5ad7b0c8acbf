"""The paper's schematic figures (Figs. 1-5) redrawn from the scene specs.

Each ``figN_*`` function takes the geometry (cameras as :class:`study.geometry.camera.Camera`, ``x_c = R x_w + t``,
eq. (2); rectangles as corners P1..P4 in world coordinates) and returns a matplotlib figure; the thin scripts
``scripts/figN_*.py`` load the specs and save the figure with :func:`study.output.figures.save_figure`. Nothing here
estimates anything: image points are exact projections (model (1)), vanishing points those of the projected sides
(the points ``[m'11/m'31, m'21/m'31]`` and ``[m'12/m'32, m'22/m'32]`` of Sec. III,
:func:`study.geometry.calibration.vanishing_points`).
"""
from __future__ import annotations

import numpy as np

from study.errors import DegenerateGeometryError
from study.geometry.calibration import vanishing_points
from study.geometry.camera import Camera, Intrinsics, project_world
from study.geometry.so3 import angle_between_deg, angle_deg
from study.output.figures import plt

AXIS_COLORS = ("tab:red", "tab:green", "tab:blue")
GROUP_X = "tab:orange"  # lines parallel to the world X axis (P2 -> P1, P3 -> P4)
GROUP_Y = "tab:purple"  # lines parallel to the world Y axis (P3 -> P2, P4 -> P1)


# ------------------------------------------------------------------------------------------ drawing
def _set_equal_3d(ax, points: np.ndarray, pad: float = 0.05, zoom: float = 1.0) -> None:
    p = np.asarray(points, float).reshape(-1, 3)
    lo, hi = p.min(0), p.max(0)
    span = np.maximum(hi - lo, 1e-9)
    lo, hi = lo - pad * span, hi + pad * span
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(tuple(hi - lo), zoom=zoom)


RIG_LABELS = ("x_w (mm)", "y_w (mm)", "z_w (mm, up)")


def _style_3d(ax, elev: float, azim: float, labels: tuple[str, str, str] = ("x (mm)", "y (mm)", "z (mm)"),
              ticks: tuple[int, int, int] = (4, 4, 4)) -> None:
    """View, axis labels and at most ``ticks`` tick labels per axis (more crowd each other in a 3-D view)."""
    from matplotlib.ticker import MaxNLocator

    ax.view_init(elev=elev, azim=azim)
    ax.set_xlabel(labels[0], labelpad=2, fontsize=7)
    ax.set_ylabel(labels[1], labelpad=2, fontsize=7)
    ax.set_zlabel(labels[2], labelpad=2, fontsize=7)
    for axis, n in zip((ax.xaxis, ax.yaxis, ax.zaxis), ticks):
        axis.set_major_locator(MaxNLocator(n))
    ax.tick_params(labelsize=6, pad=0)


def draw_frame(ax, origin: np.ndarray, axes_cols: np.ndarray, length: float, name: str,
               labels: tuple[str, str, str] = ("x", "y", "z"), lw: float = 1.6) -> None:
    """Three arrows from ``origin`` along the columns of ``axes_cols`` (unit axes in world coordinates)."""
    o = np.asarray(origin, float)
    for i in range(3):
        d = axes_cols[:, i] * length
        ax.quiver(*o, *d, color=AXIS_COLORS[i], lw=lw, arrow_length_ratio=0.18)
        ax.text(*(o + 1.15 * d), labels[i], color=AXIS_COLORS[i], fontsize=7)
    if name:  # behind the origin, away from all three arrows and their labels
        ax.text(*(o - 0.45 * length * axes_cols.sum(axis=1)), name, fontsize=8, weight="bold", ha="center", va="center")


def draw_camera(ax, cam: Camera, depth: float, color: str = "0.35", axes_len: float | None = None) -> np.ndarray:
    """The camera's frame (x right, y down, z optical axis) and its viewing frustum to ``depth``."""
    c = cam.center
    fr = cam.frustum(depth)
    for p in fr:
        ax.plot(*np.stack([c, p]).T, color=color, lw=0.6)
    ax.plot(*np.vstack([fr, fr[:1]]).T, color=color, lw=0.8)
    draw_frame(ax, c, cam.R.T, axes_len or 0.45 * depth, cam.name)
    return fr


def draw_rectangle(ax, corners_w: np.ndarray, face: str = "0.85", labels: bool = True, edge: str = "k") -> None:
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    c = np.asarray(corners_w, float)
    ax.add_collection3d(Poly3DCollection([c], facecolor=face, edgecolor=edge, alpha=0.6, lw=0.8))
    for (a, b), col in zip(((1, 0), (2, 3), (2, 1), (3, 0)), (GROUP_X, GROUP_X, GROUP_Y, GROUP_Y)):
        ax.plot(*np.stack([c[a], c[b]]).T, color=col, lw=2.0)
    if labels:
        centre = c.mean(0)
        for i, p in enumerate(c):
            ax.text(*(p + 0.12 * (p - centre)), f"P{i + 1}", fontsize=7)


def rectangle_frame(corners_w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Centre and axes (columns n, o, a) of the rectangle P1..P4: +X from P2 to P1, +Y from P4 to P1."""
    c = np.asarray(corners_w, float)
    n = c[0] - c[1]
    o = c[0] - c[3]
    n = n / np.linalg.norm(n)
    o = o - (o @ n) * n
    o = o / np.linalg.norm(o)
    return c.mean(0), np.stack([n, o, np.cross(n, o)], axis=1)


# -------------------------------------------------------------------------------------------- Fig. 1
def pick_readable_view(K: Intrinsics, R: np.ndarray, t: np.ndarray, corners_w: np.ndarray,
                       image_size: tuple[int, int]) -> int:
    """Index of the view whose farther vanishing point is nearest the image centre (a readable Fig. 1)."""
    centre = (np.asarray(image_size, float) - 1) / 2
    best, best_d = -1, np.inf
    for i in range(len(R)):
        uv = project_world(corners_w, R[i], t[i], K)
        try:
            vh, vv = vanishing_points(uv)
        except DegenerateGeometryError:
            continue
        d = max(np.linalg.norm(vh - centre), np.linalg.norm(vv - centre))
        if d < best_d:
            best, best_d = i, d
    if best < 0:
        raise DegenerateGeometryError("views: no view has two finite vanishing points")
    return best


def _image_axes(ax, cam: Camera, uv: np.ndarray, vps: tuple[np.ndarray, np.ndarray] | None, full: bool) -> None:
    """The imaged rectangle in ``ax``: sides coloured by group, extended to the vanishing points ``vps``."""
    W, H = cam.image_size
    ax.add_patch(plt.Rectangle((0, 0), W - 1, H - 1, fill=False, lw=1.2, color="k"))
    sides = (((1, 0), 0, GROUP_X), ((2, 3), 0, GROUP_X), ((2, 1), 1, GROUP_Y), ((3, 0), 1, GROUP_Y))
    for (a, b), g, col in sides:
        if vps is not None:
            vp = vps[g]
            far = uv[a] if np.linalg.norm(uv[a] - vp) > np.linalg.norm(uv[b] - vp) else uv[b]
            ax.plot(*np.stack([far, vp]).T, color=col, lw=0.8, ls="--")
        ax.plot(*np.stack([uv[a], uv[b]]).T, color=col, lw=2.0)
    if full:
        for i, p in enumerate(uv):
            ax.plot(*p, "ko", ms=3)
            ax.annotate(f"P{i + 1} [u{i + 1}, v{i + 1}]", p, textcoords="offset points", xytext=(4, 4), fontsize=7)
    ax.set_aspect("equal")
    ax.set_xlabel("u (px)")
    ax.set_ylabel("v (px)")
    ax.tick_params(labelsize=7)


def fig1_parallels(cam: Camera, corners_w: np.ndarray, title: str = "") -> "plt.Figure":
    """Fig. 1: the rectangle P1..P4, its image quadrangle, and the imaging lines meeting at the vanishing points."""
    uv = cam.project(corners_w)
    vh, vv = vanishing_points(uv)
    fig = plt.figure(figsize=(13.0, 4.6))
    gs = fig.add_gridspec(1, 3, width_ratios=[1.25, 1.0, 1.0], wspace=0.35)
    ax = fig.add_subplot(gs[0], projection="3d")
    dist = np.linalg.norm(cam.center - corners_w.mean(0))
    depth = 0.5 * dist
    draw_rectangle(ax, corners_w)
    centre, axes = rectangle_frame(corners_w)
    half = 0.5 * np.linalg.norm(corners_w[0] - corners_w[1])
    draw_frame(ax, centre, axes, 0.6 * half, "", labels=("x", "y", "z"))
    fr = draw_camera(ax, cam, depth, axes_len=0.12 * dist)
    img_pts = cam.image_points_in_world(uv, depth)
    for p in corners_w:
        ax.plot(*np.stack([cam.center, p]).T, color="0.55", lw=0.5, ls="--")
    ax.plot(*np.vstack([img_pts, img_pts[:1]]).T, color="k", lw=1.0)
    _set_equal_3d(ax, np.vstack([corners_w, fr, cam.center[None]]))
    cam_dir = cam.center - centre
    _style_3d(ax, elev=30, azim=float(np.degrees(np.arctan2(cam_dir[1], cam_dir[0]))) + 60.0)
    ax.set_title("(a) rectangle P1..P4, camera and image plane", fontsize=8)

    ax2 = fig.add_subplot(gs[1])
    _image_axes(ax2, cam, uv, None, full=True)
    W, H = cam.image_size
    ax2.set_xlim(-10, W + 10)
    ax2.set_ylim(H + 10, -10)  # v grows downward
    ax2.set_title(f"(b) the quadrangle in the {W} x {H} image", fontsize=8)

    ax3 = fig.add_subplot(gs[2])
    _image_axes(ax3, cam, uv, (vh, vv), full=False)
    ax3.plot(*vh, "s", color=GROUP_X, ms=6)
    ax3.plot(*vv, "s", color=GROUP_Y, ms=6)
    pts = np.vstack([uv, vh, vv, [[0, 0], [W - 1, H - 1]]])
    lo, hi = pts.min(0), pts.max(0)
    span = hi - lo
    ax3.set_xlim(lo[0] - 0.1 * span[0], hi[0] + 0.1 * span[0])
    ax3.set_ylim(hi[1] + 0.25 * span[1], lo[1] - 0.25 * span[1])
    for vp, col, txt in ((vh, GROUP_X, "X group: [m'11/m'31, m'21/m'31]"), (vv, GROUP_Y, "Y group: [m'12/m'32, m'22/m'32]")):
        left = vp[0] < (W - 1) / 2  # write the label away from the image, where the lines are
        ax3.annotate(txt, vp, textcoords="offset points", xytext=(-6 if left else 6, 8 if vp[1] < (H - 1) / 2 else -14),
                     fontsize=7, color=col, ha="left" if left else "right")
    ax3.set_title("(c) imaging lines extended to the vanishing points", fontsize=8)
    if title:
        fig.suptitle(title, fontsize=9)
    return fig


# -------------------------------------------------------------------------------------------- Fig. 2
def fig2_world_frame(corners_w: np.ndarray, title: str = "") -> "plt.Figure":
    """Fig. 2: two groups of parallels (the rectangle's sides extended), world frame W, P1..P4 on them."""
    c = np.asarray(corners_w, float)
    centre, axes = rectangle_frame(c)
    n, o = axes[:, 0], axes[:, 1]
    a_half = 0.5 * np.linalg.norm(c[0] - c[1])
    b_half = 0.5 * np.linalg.norm(c[0] - c[3])
    ext = 1.7
    fig = plt.figure(figsize=(6.4, 4.8))
    ax = fig.add_subplot(1, 1, 1, projection="3d")
    for s in (-1, 1):  # X group: lines y = +-b ; Y group: x = +-a
        p = centre + s * b_half * o
        ax.plot(*np.stack([p - ext * a_half * n, p + ext * a_half * n]).T, color=GROUP_X, lw=1.8)
        q = centre + s * a_half * n
        ax.plot(*np.stack([q - ext * b_half * o, q + ext * b_half * o]).T, color=GROUP_Y, lw=1.8)
    ax.text(*(centre - b_half * o - ext * a_half * n), "group 1 (parallel to X_w)  ", color=GROUP_X, fontsize=7,
            ha="right")
    ax.text(*(centre - a_half * n - ext * b_half * o), "group 2 (parallel to Y_w)  ", color=GROUP_Y, fontsize=7,
            ha="right")
    for i, p in enumerate(c):
        ax.scatter(*p, color="k", s=12)
        ax.text(*(p + 0.18 * (p - centre)), f"P{i + 1}", fontsize=8, ha="center")
    draw_frame(ax, centre, axes, 0.8 * min(a_half, b_half), "O_w", labels=("X_w", "Y_w", "Z_w"), lw=2.0)
    pts = np.vstack([c + ext * (c - centre), centre + 0.8 * min(a_half, b_half) * axes[:, 2]])
    _set_equal_3d(ax, pts)
    _style_3d(ax, elev=30, azim=-60, ticks=(5, 5, 2))
    ax.set_title(title or "world frame W of two groups of parallels", fontsize=9)
    return fig


# -------------------------------------------------------------------------------------------- Fig. 3
def fig3_camera_frames(cams: list[Camera], corners_w: np.ndarray, title: str = "",
                       labels: tuple[str, str, str] = RIG_LABELS) -> "plt.Figure":
    """Fig. 3: the frames C1 and C2 (origin at the optical centre, z along the optical axis, x right, y
    down), their frusta, the translation 1T2 (O_c1 -> O_c2, written in C1) and the angle of 1R2."""
    if len(cams) < 2:
        raise InputError("cameras: Fig. 3 needs two cameras")
    c1, c2 = cams[0], cams[1]
    fig = plt.figure(figsize=(7.2, 5.4))
    ax = fig.add_subplot(1, 1, 1, projection="3d")
    draw_rectangle(ax, corners_w, labels=False)
    centre, axes = rectangle_frame(corners_w)
    half = 0.5 * np.linalg.norm(corners_w[0] - corners_w[1])
    draw_frame(ax, centre, axes, 0.8 * half, "W", labels=("X_w", "Y_w", "Z_w"))
    dist = max(np.linalg.norm(c.center - centre) for c in (c1, c2))
    pts = [corners_w]
    for cam in (c1, c2):
        pts.append(draw_camera(ax, cam, 0.25 * dist, axes_len=0.08 * dist))
        pts.append(cam.center[None])
    d = c2.center - c1.center
    ax.quiver(*c1.center, *d, color="k", lw=1.2, arrow_length_ratio=0.06)
    R12 = c1.R @ c2.R.T  # 1R2 = 1Rw (2Rw)^-1, Sec. IV-A
    T12 = c1.R @ d      # O_c1 -> O_c2 written in C1
    ax.text(*(c1.center + 0.5 * d), " 1T2, 1R2", fontsize=8)
    _set_equal_3d(ax, np.vstack(pts), zoom=1.25)
    _style_3d(ax, elev=28, azim=-58, labels=labels)
    ang = float(angle_deg(np.eye(3), R12))
    ax.set_title((title + "\n" if title else "") +
                 f"|1T2| = {np.linalg.norm(T12):.0f} mm, 1T2 (in C1) = [{T12[0]:.0f}, {T12[1]:.0f}, {T12[2]:.0f}] mm, "
                 f"rotation angle of 1R2 = {ang:.1f}°", fontsize=8)
    return fig


# -------------------------------------------------------------------------------------------- Fig. 4
def fig4_pose_sketch(cams: list[Camera], p0: np.ndarray, p1: np.ndarray, fractions1=(0.1, 0.55),
                     fractions2=(0.35, 0.9), title: str = "", labels: tuple[str, str, str] = RIG_LABELS) -> "plt.Figure":
    """Fig. 4: a line L_k (through p0, p1), points P11, P12 seen by C1 and *different* points P21, P22 seen
    by C2, the rays 1P_c1i / 1P_c2i and the two interpretation planes; their intersection is 1L_p12."""
    if len(cams) < 2:
        raise InputError("cameras: Fig. 4 needs two cameras")
    c1, c2 = cams[0], cams[1]
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    L = p1 - p0
    P1 = np.array([p0 + f * L for f in fractions1])
    P2 = np.array([p0 + f * L for f in fractions2])
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    fig = plt.figure(figsize=(12.0, 4.6))
    ax = fig.add_axes([-0.04, -0.05, 0.6, 1.05], projection="3d")
    ext = np.stack([p0 - 0.15 * L, p1 + 0.15 * L])
    ax.plot(*ext.T, color="k", lw=2.0)
    ax.text(*(p1 + 0.3 * L), "L_k", fontsize=9)
    dist = max(np.linalg.norm(c.center - p0) for c in (c1, c2))
    pts = [ext]
    for cam, P, col, tag in ((c1, P1, "tab:blue", "1"), (c2, P2, "tab:red", "2")):
        pts.append(draw_camera(ax, cam, 0.12 * dist, axes_len=0.08 * dist))
        pts.append(cam.center[None])
        ax.add_collection3d(Poly3DCollection([np.vstack([cam.center, P])], facecolor=col, alpha=0.15, edgecolor=col))
        for j, p in enumerate(P):
            ax.plot(*np.stack([cam.center, p]).T, color=col, lw=0.8)
            ax.scatter(*p, color=col, s=14)  # named in the image panels: in 3-D the four points are too close
    ax.quiver(*P1[0], *(P1[1] - P1[0]), color="tab:green", lw=2.2, arrow_length_ratio=0.15)
    up = np.array([0.0, 0.0, 1.0]) * 0.6 * np.linalg.norm(L)
    ax.text(*(P1[1] + up), "1L_p12 (P11 -> P12)", color="tab:green", fontsize=8, ha="center")
    _set_equal_3d(ax, np.vstack(pts), zoom=1.4)
    _style_3d(ax, elev=24, azim=-62, labels=labels)
    ang = float(angle_between_deg(np.cross(P1[0] - c1.center, P1[1] - c1.center),
                                  np.cross(P2[0] - c2.center, P2[1] - c2.center)))
    ang = min(ang, 180.0 - ang)
    fig.text(0.02, 0.9, f"interpretation planes of C1 (blue: P11, P12) and C2 (red: P21, P22), {ang:.1f}° apart;\n"
             "their intersection is the direction 1L_p12 of L_k", fontsize=8)
    for k, (cam, P, col, tag) in enumerate(((c1, P1, "tab:blue", "1"), (c2, P2, "tab:red", "2"))):
        axi = fig.add_axes([0.58 + 0.22 * k, 0.2, 0.19, 0.6])
        W, H = cam.image_size
        axi.add_patch(plt.Rectangle((0, 0), W - 1, H - 1, fill=False, color="k"))
        seg = cam.project(ext)
        axi.plot(*seg.T, color="k", lw=1.5)
        uv = cam.project(P)
        axi.plot(*uv.T, "o", color=col, ms=4)
        for j, q in enumerate(uv):
            axi.annotate(f"P{tag}{j + 1}", q, textcoords="offset points", xytext=(3, 4), fontsize=7, color=col)
        axi.set_xlim(-20, W + 20)
        axi.set_ylim(H + 20, -20)
        axi.set_aspect("equal")
        axi.tick_params(labelsize=6)
        axi.set_xlabel("u (px)", fontsize=7)
        axi.set_ylabel("v (px)", fontsize=7, labelpad=1)
        axi.set_title(f"image of {cam.name}", fontsize=8)
    if title:
        fig.suptitle(title, fontsize=9)
    return fig


# -------------------------------------------------------------------------------------------- Fig. 5
def fig5_configuration(cams: list[Camera], object_w: np.ndarray, tool_w: np.ndarray | None, ee_position: np.ndarray,
                       ee_R: np.ndarray, base: np.ndarray | None = None, bar: tuple | None = None,
                       title: str = "") -> "plt.Figure":
    """Fig. 5: robot frame W_r, cameras C1 (axes parallel to W_r) and C2, object W_o (white rectangle),
    tool (coloured rectangle ``tool_w``, or a bar ``(base, tip)``) on the end effector E, and P_oe from E
    to W_o. The arm is only sketched."""
    fig = plt.figure(figsize=(7.6, 5.6))
    ax = fig.add_subplot(1, 1, 1, projection="3d")
    base = np.zeros(3) if base is None else np.asarray(base, float)
    obj_c, obj_axes = rectangle_frame(object_w)
    ee = np.asarray(ee_position, float)
    scale = max(np.linalg.norm(obj_c - base), np.linalg.norm(ee - base), 1.0)
    draw_frame(ax, base, np.eye(3), 0.18 * scale, "W_r", labels=("x_r", "y_r", "z_r"))
    shoulder = base + np.array([0.0, 0.0, 0.45 * scale])
    elbow = 0.5 * (shoulder + ee) + np.array([0.0, 0.0, 0.25 * scale])
    ax.plot(*np.stack([base, shoulder, elbow, ee]).T, color="0.4", lw=5, solid_capstyle="round", alpha=0.7)
    draw_rectangle(ax, object_w, face="white", labels=False)
    draw_frame(ax, obj_c, obj_axes, 0.1 * scale, "W_o")
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    if tool_w is not None:
        ax.add_collection3d(Poly3DCollection([np.asarray(tool_w, float)], facecolor="tab:orange", edgecolor="k", alpha=0.9))
    if bar is not None:
        ax.plot(*np.stack([np.asarray(bar[0], float), np.asarray(bar[1], float)]).T, color="tab:orange", lw=4)
    draw_frame(ax, ee, np.asarray(ee_R, float), 0.1 * scale, "E")
    ax.quiver(*ee, *(obj_c - ee), color="tab:green", lw=1.5, arrow_length_ratio=0.08)
    ax.text(*(0.5 * (ee + obj_c)), " P_oe", color="tab:green", fontsize=8)
    pts = [object_w, base[None], ee[None]] + ([tool_w] if tool_w is not None else []) + \
        ([np.stack(bar)] if bar is not None else [])
    for cam in cams:
        d = np.linalg.norm(cam.center - obj_c)
        pts.append(draw_camera(ax, cam, 0.12 * d, axes_len=0.08 * d))
        pts.append(cam.center[None])
    _set_equal_3d(ax, np.vstack(pts), zoom=1.15)
    _style_3d(ax, elev=20, azim=-40, labels=("x_r (mm)", "y_r (mm)", "z_r (mm)"))
    ax.set_title(title or "configuration of the pose-based visual control (Experiment 1)", fontsize=9)
    return fig


# ------------------------------------------------------------------------- cameras from the loaded specs
def rig_cameras(rig) -> list[Camera]:
    """The cameras of a ``rig`` spec (:func:`study.world.specs.load_spec`)."""
    return list(rig.cameras)


def experiment_cameras(spec) -> list[Camera]:
    """The cameras of an experiment spec (:class:`study.world.workcell.ExperimentSpec`), in W_r."""
    return list(spec.scene.cameras)
