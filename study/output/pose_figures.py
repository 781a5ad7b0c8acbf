"""Figures of the pose (Sec. IV) and sensitivity (Sec. VI) studies, drawn from their cached tables.

Each function takes the DataFrame(s) read from ``results/tables/`` and returns the Figure; the
``scripts/fig_*.py`` scripts read the CSVs and save with :func:`study.output.figures.save_figure`.
"""
from __future__ import annotations

import numpy as np
import pandas as pd

from study.output.figures import plt
from study.geometry.pose import MIN_PLANE_ANGLE_DEG


def line_direction_figure(by_noise: pd.DataFrame, by_angle: pd.DataFrame,
                          min_plane_angle_deg: float = MIN_PLANE_ANGLE_DEG) -> "plt.Figure":
    """pose_line_direction: error against pixel noise (pose_line_direction_noise.csv, lines with plane
    angle > ``min_plane_angle_deg``) and against the interpretation-plane angle (..._plane_angle.csv)."""
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.8), constrained_layout=True)
    ax[0].loglog(by_noise.sigma_px, by_noise.median_deg, "o-", label="median (MC)")
    ax[0].loglog(by_noise.sigma_px, by_noise.rms_deg, "s-", label="RMS (MC)")
    ax[0].loglog(by_noise.sigma_px, by_noise.predicted_rms_deg, "k--", label="RMS, first order (51)+(57)")
    ax[0].set_xlabel("pixel noise sigma (px)")
    ax[0].set_ylabel("line-direction error (deg)")
    ax[0].set_title(f"{int(by_noise.n_lines[0])} lines, plane angle > {min_plane_angle_deg} deg")
    ax[0].legend(fontsize=7)
    for s, g in by_angle.groupby("sigma_px"):
        mid = np.sqrt(np.maximum(g.plane_angle_lo_deg, 0.25) * g.plane_angle_hi_deg)
        line, = ax[1].loglog(mid, g.median_deg, "o-", label=f"{s:g} px")
        ax[1].loglog(mid, g.predicted_rms_deg, "--", color=line.get_color(), lw=0.8)
    ax[1].axvline(min_plane_angle_deg, color="grey", lw=0.8)
    ax[1].set_xlabel("angle between the interpretation planes (deg)")
    ax[1].set_ylabel("median error (deg); dashed: first-order RMS")
    ax[1].legend(fontsize=7, title="sigma")
    return fig


def relative_rotation_figure(df: pd.DataFrame) -> "plt.Figure":
    """pose_relative_rotation: 1R2 error against noise per group size and method, and against the group
    size at 0.5 px (pose_relative_rotation.csv)."""
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.8), constrained_layout=True)
    for i, (m, g) in enumerate(df.groupby("lines_per_group")):
        for meth, st in (("svd", "o-"), ("paper", "x--")):
            h = g[g.method == meth]
            ax[0].loglog(h.sigma_px, h.R12_median_deg, st, color=f"C{i}", label=f"m={m} {meth}")
    ax[0].set_xlabel("pixel noise sigma (px)")
    ax[0].set_ylabel("median error of 1R2 (deg)")
    ax[0].legend(fontsize=6, ncol=2)
    h = df[df.sigma_px == 0.5]
    for meth, st in (("svd", "o-"), ("paper", "x--")):
        g = h[h.method == meth]
        ax[1].plot(g.lines_per_group, g.R12_median_deg, st, label=f"1R2 {meth}")
        ax[1].plot(g.lines_per_group, g.R1w_median_deg, st, alpha=0.5, label=f"1Rw {meth}")
    ax[1].set_xlabel("lines per group m")
    ax[1].set_ylabel("median error at 0.5 px (deg)")
    ax[1].legend(fontsize=7)
    return fig


def linearization_figure(line: pd.DataFrame, cr: pd.DataFrame) -> "plt.Figure":
    """sensitivity_linearization: Monte-Carlo over first-order RMS for the line pose
    (sensitivity_linearization_line.csv) and the cross ratio (..._cross_ratio.csv, trials without failure)."""
    crv = cr[cr.failed == 0]
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.8), constrained_layout=True)
    sc = ax[0].scatter(line.predicted_rms_deg, line.mc_over_predicted, c=np.log10(line.sigma_px), s=14, cmap="viridis")
    ax[0].set_xscale("log")
    ax[0].axhspan(0.9, 1.1, color="grey", alpha=0.2)
    ax[0].set_xlabel("first-order RMS line-direction error (deg), per plane-angle bin")
    ax[0].set_ylabel("Monte-Carlo RMS / first-order RMS")
    ax[0].set_title("line pose (51)+(57)")
    fig.colorbar(sc, ax=ax[0], label="log10 sigma (px)")
    ax[1].scatter(crv.pred67_rms_rel, crv.mc_over_pred67, s=10, label="MC / (67)")
    ax[1].scatter(crv.pred67_rms_rel, crv.mc_over_pred69, s=10, marker="x", label="MC / (69)")
    ax[1].set_xscale("log")
    ax[1].set_yscale("log")
    ax[1].axhspan(0.9, 1.1, color="grey", alpha=0.2)
    ax[1].set_xlabel("first-order RMS relative distance error (67)")
    ax[1].set_ylabel("Monte-Carlo RMS / model RMS")
    ax[1].set_title("cross-ratio distance (trials without failure)")
    ax[1].legend(fontsize=7)
    return fig
