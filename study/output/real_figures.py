"""Figures of the real-photograph study and of ``study calibrate-images`` (issue 10).

* :func:`real_calibration_figure` (results/tables/real_calibration.csv): each method's error against OpenCV's
  metric calibration of the same photographs, chessboard and card, with the issue's targets shaded.
* :func:`opencv_peer_figure` (results/tables/calibration_vs_opencv.csv): accuracy of
  the closed form, the refinement and OpenCV on the same synthetic views.
* :func:`overlay` (an RGB image): a photograph with the measured points, the fitted lines (mapped back through
  the distortion, so they follow the bent edges) and, for a rejected view, the reason; :func:`overlays_figure`
  puts a few of them side by side.
* :func:`residual_figure`: per view, the refinement's reprojection RMS and the screen's orthogonality residual,
  rejected views marked.
"""
from __future__ import annotations

import textwrap
from typing import Sequence

import cv2
import numpy as np
import pandas as pd

from study.experiments.real import ImageFeatures, RealCalibration
from study.output.figures import plt

#: The issue's targets (max |kx|, |ky| error in %, max |u0|, |v0| error in px) per image set.
TARGETS = {"chessboard": (1.5, 4.0), "card": (5.0, 15.0)}
_GREEN, _BLUE, _RED, _ORANGE = (40, 200, 40), (40, 120, 255), (230, 40, 40), (255, 160, 0)


def real_calibration_figure(df: pd.DataFrame) -> "plt.Figure":
    """real_calibration: errors of every method and stage against OpenCV's default model (the table's rows)."""
    sets = [s for s in ("chessboard", "card") if s in set(df.image_set)]
    fig, axes = plt.subplots(len(sets), 2, figsize=(9.5, 2.0 + 1.7 * len(sets)), squeeze=False)
    for row, image_set in enumerate(sets):
        d = df[(df.image_set == image_set) & (df.stage != "reference")]
        labels = [f"{m} ({s})" for m, s in zip(d.method, d.stage)]
        y = np.arange(len(d))[::-1]
        f_tol, p_tol = TARGETS[image_set]
        for col, (qa, qb, tol, unit) in enumerate((("kx_err_pct", "ky_err_pct", f_tol, "%"),
                                                   ("u0_err_px", "v0_err_px", p_tol, "px"))):
            ax = axes[row, col]
            ax.axvspan(-tol, tol, color="C2", alpha=0.12, label=f"target +-{tol:g} {unit}")
            ax.plot(d[qa], y, "o", color="C0", label=qa.split("_")[0])
            ax.plot(d[qb], y, "s", mfc="none", color="C3", label=qb.split("_")[0])
            ax.axvline(0, color="0.3", lw=0.8)
            lim = 1.2 * max(tol, float(np.nanmax(np.abs(d[[qa, qb]].to_numpy()))))
            ax.set_xscale("symlog", linthresh=1.0, linscale=0.6)
            ax.set_xlim(-lim, lim)
            ticks = [t for t in (-50, -20, -10, -5, -2, -1, 0, 1, 2, 5, 10, 20, 50) if abs(t) < lim]
            ax.set_xticks(ticks, [f"{t:g}" for t in ticks], fontsize=7)
            ax.xaxis.set_minor_locator(plt.NullLocator())
            ax.set_yticks(y, labels if col == 0 else [""] * len(y), fontsize=7)
            ax.set_xlabel(f"error vs OpenCV ({unit})")
            ax.set_title(f"{image_set}: {'focal lengths' if col == 0 else 'principal point'}", fontsize=9)
            if row == 0:
                ax.legend(fontsize=6, loc="lower right")
    ref = df[df.stage == "reference"].iloc[0]
    fig.suptitle(f"Self-calibration from parallels on OpenCV's photographs vs its metric calibration "
                 f"(kx {ref.kx:.1f}, ky {ref.ky:.1f}, u0 {ref.u0:.1f}, v0 {ref.v0:.1f})", fontsize=9)
    fig.tight_layout()
    return fig


def opencv_peer_figure(df: pd.DataFrame) -> "plt.Figure":
    """calibration_vs_opencv: RMS kx error and u0 error against the noise (the most views), and the RMS kx error
    against the number of views (the middle noise level)."""
    views = sorted(set(df.views))
    sig = sorted(set(df.sigma_px))[len(set(df.sigma_px)) // 2]
    fig, ax = plt.subplots(1, 3, figsize=(10, 3.2))
    styles = {"closed form": ("C1", "^"), "refinement": ("C0", "o"), "OpenCV, metric rectangle": ("C2", "s"),
              "OpenCV, unit square": ("C3", "x")}
    n = max(views)
    for m, (c, mk) in styles.items():
        d = df[(df.method == m) & (df.views == n)].sort_values("sigma_px")
        ax[0].plot(d.sigma_px, d.kx_rms_pct, mk + "-", color=c, label=m)
        ax[1].plot(d.sigma_px, d.u0_rms_px, mk + "-", color=c, label=m)
        d = df[(df.method == m) & (df.sigma_px == sig)].sort_values("views")
        ax[2].plot(d.views, d.kx_rms_pct, mk + "-", color=c, label=m)
    for a, lab in zip(ax[:2], ("kx error, RMS (%)", "u0 error, RMS (px)")):
        a.set_yscale("log")
        a.set_xlabel("corner noise sigma (px)")
        a.set_ylabel(lab)
        a.set_title(f"{n} views", fontsize=9)
    ax[2].set_yscale("log")
    ax[2].set_xlabel("views")
    ax[2].set_ylabel("kx error, RMS (%)")
    ax[2].set_title(f"sigma {sig:g} px", fontsize=9)
    ax[0].legend(fontsize=6)
    fig.suptitle("The same synthetic views: our self-calibration (no metric size) vs OpenCV calibrateCamera", fontsize=9)
    fig.tight_layout()
    return fig


def _poly(img: np.ndarray, pts: np.ndarray, color, thickness: int = 1) -> None:
    ok = np.all(np.isfinite(pts), axis=1) & np.all(np.abs(pts) < 1e5, axis=1)
    p = np.round(pts[ok] * 4).astype(np.int32).reshape(-1, 1, 2)  # 2 fractional bits
    if len(p) >= 2:
        cv2.polylines(img, [p], False, color, thickness, cv2.LINE_AA, shift=2)


def _curve(line: np.ndarray, pts: np.ndarray, dist, extend: float = 0.05) -> np.ndarray:
    """The undistorted line ``[nx, ny, c]`` between the projections of ``pts`` (undistorted), ``extend`` of
    its length beyond each end, sampled every ~2 px and mapped back to measured pixels through ``dist``."""
    n = line[:2]
    tdir = np.array([-n[1], n[0]])
    foot = line[2] * n
    s = (pts - foot) @ tdir
    lo, hi = float(s.min()), float(s.max())
    L = hi - lo
    t = np.linspace(lo - extend * L, hi + extend * L, max(int(L / 2), 8))
    return dist.distort(foot + t[:, None] * tdir)


def overlay(image: np.ndarray, features: ImageFeatures, cal: RealCalibration | None, index: int) -> np.ndarray:
    """``image`` (grey or RGB) as RGB uint8 with what the calibration used of view ``index``.

    Measured points green (a chessboard's corners as dots, a sheet's edge points as a thin trace); the lines
    fitted through the view's vanishing points blue, mapped back through the distortion (so a good fit lies
    on the bent edge); lines dropped as not straight red; a view not used has a red frame and the reason.
    """
    img = np.asarray(image)
    rgb = np.repeat(img[..., None], 3, axis=2).copy() if img.ndim == 2 else img[..., :3].copy()
    rgb = np.ascontiguousarray(rgb.astype(np.uint8))
    H, W = rgb.shape[:2]
    used = cal is not None and index in cal.used
    reason = ""
    if cal is not None:
        reason = next((r for i, r in cal.rejected if i == index), "")
    elif features.error:
        reason = features.error
    if features.rectangle is not None:
        for p in features.rectangle.edge_points:
            for q in p[::2]:
                cv2.circle(rgb, (int(round(q[0])), int(round(q[1]))), 1, _GREEN, -1)
    if features.board is not None:
        if features.border is not None:
            for p in features.border.edge_points:
                for q in p[::3]:
                    cv2.circle(rgb, (int(round(q[0])), int(round(q[1]))), 1, _ORANGE, -1)
        for q in features.board.image_points:
            cv2.circle(rgb, (int(round(q[0])), int(round(q[1]))), 3, _GREEN, 1, cv2.LINE_AA)
    if cal is not None and cal.board is not None and used:  # the joint fit's reprojected corners, blue crosses
        j = cal.used.index(index)
        proj = features.board.image_points - cal.board.residuals[j]
        for q in proj:
            c = (int(round(q[0])), int(round(q[1])))
            cv2.drawMarker(rgb, c, _BLUE, cv2.MARKER_CROSS, 5, 1, cv2.LINE_AA)
    geo = cal.geometry[index] if cal is not None and index < len(cal.geometry) else None
    if geo is not None:
        view = features.view()
        bad = cal_bad_lines(cal, index)
        lines = list(view.lines_x) + list(view.lines_y)
        fitted = list(geo.vx.lines) + list(geo.vy.lines)
        for j, (pts, ln) in enumerate(zip(lines, fitted)):
            und = cal.distortion.undistort(pts) if np.any(cal.distortion.coeffs) else pts
            _poly(rgb, _curve(ln, und, cal.distortion), _RED if j in bad else _BLUE, 1)
        if used:
            for k, c in enumerate(geo.corners):
                cv2.putText(rgb, f"P{k + 1}", (int(np.clip(c[0], 5, W - 30)), int(np.clip(c[1], 15, H - 5))),
                            cv2.FONT_HERSHEY_SIMPLEX, 0.45, _ORANGE, 1, cv2.LINE_AA)
    status = "used" if used else ("rejected: " + reason if reason else "not used")
    if used and index in (cal.per_view_rms_px if cal is not None else {}):
        status += f" (reprojection RMS {cal.per_view_rms_px[index]:.2f} px)"
    cv2.rectangle(rgb, (0, 0), (W - 1, H - 1), _GREEN if used else _RED, 3)
    caption(rgb, f"{features.name}: {status}", _GREEN if used else _RED)
    return rgb


def caption(rgb: np.ndarray, text: str, color, refused: str = "") -> None:
    """Write ``text`` (wrapped, at most 6 lines) at the top of ``rgb`` in place: white letters of one stroke
    width on a dark banner (legible on any photograph; no outline of another width around the letters), a
    coloured bar on the left saying used (green) or not (red)."""
    H, W = rgb.shape[:2]
    font, scale, lh = cv2.FONT_HERSHEY_SIMPLEX, 0.45, 17
    char_w = cv2.getTextSize("n", font, scale, 1)[0][0]
    lines_txt = textwrap.wrap(text, width=max(20, (W - 24) // max(char_w, 1)))[:6]
    h = 8 + lh * len(lines_txt)
    band = rgb[3:3 + h, 3:W - 3].astype(np.float32)
    rgb[3:3 + h, 3:W - 3] = (0.25 * band).astype(np.uint8)  # darkened, the photograph still visible
    rgb[3:3 + h, 3:8] = color
    for k, t in enumerate(lines_txt):
        cv2.putText(rgb, t, (12, 3 + lh * (k + 1) - 2), font, scale, (255, 255, 255), 1, cv2.LINE_AA)


def cal_bad_lines(cal: RealCalibration, index: int) -> set[int]:
    """Indices (into the view's rows + columns) of the lines the calibration dropped as not straight."""
    return {j for i, j, _ in cal.dropped_lines if i == index}


def overlays_figure(images: Sequence[np.ndarray], features: Sequence[ImageFeatures], cals: Sequence[RealCalibration],
                    indices: Sequence[int], titles: Sequence[str]) -> "plt.Figure":
    """A row per calibration, one column per chosen view: :func:`overlay` images side by side."""
    fig, ax = plt.subplots(len(cals), len(indices), figsize=(3.2 * len(indices), 2.5 * len(cals)), squeeze=False)
    for r, (feats, cal, title) in enumerate(zip(features, cals, titles)):
        for c, i in enumerate(indices):
            ax[r, c].imshow(overlay(images[i], feats[i], cal, i))
            ax[r, c].set_axis_off()
            ax[r, c].set_title(f"{title}: {feats[i].name}", fontsize=8)
    fig.suptitle("Fitted lines (blue) through the least-squares vanishing points, drawn back through the "
                 "estimated distortion; measured points green", fontsize=9)
    fig.tight_layout()
    return fig


def residual_figure(cal: RealCalibration) -> "plt.Figure":
    """Per view: the refinement's corner reprojection RMS (px) and the leave-one-out orthogonality residual
    of the screen (deg); rejected views in red with their index."""
    n = len(cal.names)
    x = np.arange(n)
    rms = np.array([cal.per_view_rms_px.get(i, np.nan) for i in range(n)])
    res = np.abs(np.asarray(cal.screen_residual_deg, dtype=float))
    rej = {i for i, _ in cal.rejected}
    col = ["C3" if i in rej else "C0" for i in range(n)]
    fig, ax = plt.subplots(2, 1, figsize=(max(5.0, 0.45 * n + 2), 4.2), sharex=True)
    ax[0].bar(x, np.nan_to_num(rms), color=col)
    ax[0].set_ylabel("reprojection RMS (px)")
    ax[1].bar(x, np.nan_to_num(res), color=col)
    ax[1].set_ylabel("|90 deg - angle| (deg)")
    ax[1].set_xticks(x, cal.names, rotation=60, ha="right", fontsize=7)
    for i in rej:
        ax[1].annotate("rejected", (i, 0), xytext=(0, 3), textcoords="offset points", ha="center", fontsize=6, color="C3")
    title = (f"refined: kx {cal.K[0]:.1f}, ky {cal.K[1]:.1f}, u0 {cal.K[2]:.1f}, v0 {cal.K[3]:.1f}"
             if cal.refined is not None else f"closed form ({cal.refine_note})")
    fig.suptitle(textwrap.shorten(title, 120), fontsize=8)
    fig.tight_layout()
    return fig
