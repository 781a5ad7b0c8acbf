"""Figures of the rendered-image studies (issue 4), drawn from their cached tables.

Each function takes the DataFrame(s) read from ``results/tables/`` and returns the Figure; the
``scripts/fig_render_*.py`` scripts read the CSVs and save with :func:`study.figures.save_figure`.
"""
from __future__ import annotations

import numpy as np
import pandas as pd

from study.figures import plt
from study.render_study import noise_sweep_summary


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
