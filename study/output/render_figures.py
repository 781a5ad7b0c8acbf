"""Figures of the rendered-image studies (issue 4), drawn from their cached tables (and one example figure that
renders, :func:`examples_figure`).

Each function takes the DataFrame(s) read from ``results/tables/`` and returns the Figure; the
``scripts/fig_render_*.py`` scripts read the CSVs and save with :func:`study.output.figures.save_figure`.
"""
from __future__ import annotations

import numpy as np
import pandas as pd

from study.experiments.render import noise_sweep_summary
from study.output.figures import plt
from study.world.features import detect_box_faces, detect_rectangle
from study.world.primitives import Box, Quad
from study.world.render import Renderer


def corners_figure(df: pd.DataFrame) -> "plt.Figure":
    """render_corners: corner error distribution and (du, dv) per set (render_corners.csv)."""
    good = df[df.detected]
    e = np.hypot(good.du, good.dv)
    rms = float(np.sqrt(np.mean(e ** 2)))
    fig, ax = plt.subplots(1, 2, figsize=(8.5, 3.4))
    ax[0].hist(e, bins=40, color="0.3")
    ax[0].axvline(rms, color="C3", label=f"RMS {rms:.3f} px")
    ax[0].axvline(0.1, color="C0", ls="--", label="target 0.1 px")
    ax[0].set_xlabel("corner error |detected - projected| (px)")
    ax[0].set_ylabel("corners")
    ax[0].legend()
    for k, (lab, g) in enumerate(good.groupby("set")):
        ax[1].scatter(g.du, g.dv, s=6, label=lab, alpha=0.7)
    ax[1].set_aspect("equal")
    lim = max(0.3, float(np.abs(good[["du", "dv"]]).max().max()) * 1.1)
    ax[1].set_xlim(-lim, lim)
    ax[1].set_ylim(lim, -lim)
    ax[1].set_xlabel("du (px)")
    ax[1].set_ylabel("dv (px, down)")
    ax[1].legend(fontsize=6, markerscale=2)
    fig.suptitle(f"Corners in clean 768x576 renders vs analytic projection ({len(good)} corners, "
                 f"{int((~df.detected).sum()) // 4} views not detected)")
    return fig


def calibration_figure(cal: pd.DataFrame, rot: pd.DataFrame) -> "plt.Figure":
    """render_calibration: rendered error vs the matching-noise distribution, per camera and model
    (render_calibration.csv); 1R2 errors per placement (render_rotation.csv)."""
    fig, ax = plt.subplots(1, 2, figsize=(9, 3.4))
    labels, rv, nv = [], [], []
    for cam in ("C1", "C2"):
        for model in (4, 3, 1):
            r = cal[(cal.camera == cam) & (cal.model == model) & (cal.stat == "value")].iloc[0]
            n = cal[(cal.camera == cam) & (cal.model == model) & (cal.stat == "p95_abs")].iloc[0]
            labels.append(f"{cam} m{model}")
            rv.append(max(abs(r.kx_err_pct), abs(r.ky_err_pct)))
            nv.append(max(n.kx_err_pct, n.ky_err_pct))
    x = np.arange(len(labels))
    ax[0].bar(x - 0.2, rv, 0.4, label="rendered views", color="C0")
    ax[0].bar(x + 0.2, nv, 0.4, label="analytic + matching noise (95th pct)", color="0.6")
    ax[0].set_xticks(x, labels)
    ax[0].set_ylabel("max(|dkx|, |dky|) / k  (%)")
    ax[0].set_yscale("log")
    ax[0].legend(fontsize=7)
    ax[1].plot(rot.placement, rot.err_deg_rendered, "o", label="rendered, true K")
    ax[1].plot(rot.placement, rot.err_deg_rendered_selfcal, "s", mfc="none", label="rendered, self-calibrated K")
    ax[1].plot(rot.placement, rot.err_deg_noise_p95, "_", color="0.4", ms=10, label="matching noise, 95th pct")
    ax[1].set_xlabel("rectangle placement")
    ax[1].set_ylabel("1R2 error (deg)")
    ax[1].set_yscale("log")
    ax[1].legend(fontsize=7)
    fig.suptitle("Self-calibration and 1R2 from rendered views vs analytic corners with matching noise")
    return fig


def noise_sweep_figure(df: pd.DataFrame) -> "plt.Figure":
    """render_noise_sweep: corner RMS and model-4 error against image noise and blur (render_noise_sweep.csv)."""
    g = noise_sweep_summary(df)
    fig, ax = plt.subplots(1, 3, figsize=(11, 3.3))
    for blur, gg in g.groupby("blur_px"):
        ax[0].plot(gg.noise_grey, gg.rms, "o-", label=f"blur {blur:g} px")
        ax[1].plot(gg.noise_grey, np.maximum(gg.k, gg.ky), "o-", label=f"blur {blur:g} px")
        ax[2].plot(gg.rms, np.maximum(gg.k, gg.ky), "o", label=f"blur {blur:g} px")
    ax[0].set_xlabel("image noise sigma (grey levels)")
    ax[0].set_ylabel("corner RMS (px)")
    ax[1].set_xlabel("image noise sigma (grey levels)")
    ax[1].set_ylabel("model 4: RMS of kx, ky error (%)")
    ax[2].set_xlabel("corner RMS (px)")
    ax[2].set_ylabel("model 4: kx, ky error (%)")
    for a in ax:
        a.legend(fontsize=7)
    fig.suptitle(f"Camera C1, {int(df.views.iloc[0])} rendered views: image noise and blur -> corner error -> "
                 "calibration error")
    return fig


def examples_figure(rig) -> "plt.Figure":
    """Example renders of a ``rig`` spec in its cameras with the detected features overlaid: the first rectangle
    placement and the rig's box, detected rectangle corners (P1 circled) and box face outlines, with their largest
    error (this figure renders: it has no table)."""
    rect = rig.sample_placements(1)[0]
    bx = rig.boxes[0]
    rows = [("rectangle placement 0", [Quad(rect.corners_w, color=(1.0, 1.0, 1.0))]),
            ("box", [Box(bx.R, bx.center, bx.size, color=bx.color)])]
    fig, axes = plt.subplots(2, 2, figsize=(9, 7))
    with Renderer(rig.image_size) as r:
        for (label, prims), axrow in zip(rows, axes):
            for ax, cam in zip(axrow, rig.cameras):
                fr = r.render(prims, cam.intrinsics, cam.R, cam.t)
                ax.imshow(fr.rgb, extent=(-0.5, fr.rgb.shape[1] - 0.5, fr.rgb.shape[0] - 0.5, -0.5))
                truth = np.array(fr.truth["primitives"][0]["corners_uv"])
                try:
                    if isinstance(prims[0], Quad):
                        c = detect_rectangle(fr.rgb, name=cam.name)
                        err = np.abs(c - truth).max()
                        ax.plot(*np.vstack([c, c[:1]]).T, "-", color="C3", lw=0.8)
                        ax.plot(*c[0], "o", mfc="none", color="C3", ms=9)
                        for k, p in enumerate(c):
                            ax.annotate(f"P{k + 1}", p, textcoords="offset points", xytext=(4, 4), color="C3", fontsize=7)
                    else:
                        faces = detect_box_faces(fr.rgb, bx.color, name=cam.name)
                        err = max(np.linalg.norm(f["corners"][:, None] - truth[None], axis=-1).min(axis=1).max()
                                  for f in faces)
                        for f in faces:
                            c = f["corners"]
                            ax.plot(*np.vstack([c, c[:1]]).T, "-", color="y", lw=0.8)
                    ax.set_title(f"{label}, camera {cam.name}: max corner error {err:.3f} px", fontsize=8)
                except Exception as exc:  # noqa: BLE001 - a failure is shown, not hidden
                    ax.set_title(f"{label}, camera {cam.name}: {exc}", fontsize=6, color="r")
                ax.set_xticks([])
                ax.set_yticks([])
                ax.grid(False)
    fig.suptitle("scenes/render_rig.toml rendered (flat shading, 4x MSAA): detected corners P1..P4 and box faces")
    return fig
