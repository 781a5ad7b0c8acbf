"""Calibration-accuracy figures drawn from the cached tables (results/tables/calibration_accuracy.csv,
calibration_tilt.csv, calibration_roll.csv): RMS error against pixel noise, the number of views, the views' tilt
and their roll spread, for the closed forms, the ML refinement and the Cramer-Rao bound."""
from __future__ import annotations

import pandas as pd

from study.output.figures import plt

PANELS = (("rms_rel_kx", "RMS relative error of kx"), ("rms_rel_ky", "RMS relative error of ky"),
          ("rms_u0_px", "RMS error of u0 (px)"), ("rms_v0_px", "RMS error of v0 (px)"))
#: (camera, method, model) -> label, style
CURVES = {("calibration_c1", "closed_form", 4): ("closed form, model 4 (17)+(15)", dict(color="C0", marker="o")),
          ("calibration_c1", "ml_refined", 4): ("ML refinement, model 4", dict(color="C3", marker="s")),
          ("calibration_c1", "crb", 4): ("Cramer-Rao bound, model 4", dict(color="k", ls="--")),
          ("calibration_c1_square", "closed_form", 3): ("closed form, model 3 (21)+(19), square-pixel C1",
                                                        dict(color="C2", marker="^", ms=4)),
          ("calibration_c1_square", "crb", 3): ("bound, model 3, square-pixel C1", dict(color="C2", ls=":")),
          ("calibration_c1_square", "closed_form", 1): ("closed form, model 1 (19), square-pixel C1, known (u0, v0)",
                                                        dict(color="C1", marker="v", ms=4)),
          ("calibration_c1_square", "crb", 1): ("bound, model 1, square-pixel C1", dict(color="C1", ls=":"))}


def _plot(df: pd.DataFrame, x: str, title: str, stem: str, logx: bool, xlabel: str, curves=CURVES) -> dict:
    fig, axes = plt.subplots(2, 2, figsize=(10, 7.5), sharex=True)
    for ax, (col, ylabel) in zip(axes.ravel(), PANELS):
        for (cam, meth, model), (label, style) in curves.items():
            if col in ("rms_u0_px", "rms_v0_px") and model == 1:
                continue  # model 1 is given the principal point
            d = df[(df.camera == cam) & (df.method == meth) & (df.model == model)].sort_values(x)
            if d.empty:
                continue
            ax.plot(d[x], d[col], label=label, **style)
        ax.set_yscale("log")
        if logx:
            ax.set_xscale("log")
        ax.set_ylabel(ylabel)
    for ax in axes[1]:
        ax.set_xlabel(xlabel)
    axes[0, 0].legend(fontsize=7)
    fig.suptitle(title)
    fig.tight_layout()
    return {stem: fig}


def calibration_figures(acc: pd.DataFrame, tilt: pd.DataFrame) -> dict:
    """``{"calibration_noise", "calibration_views", "calibration_tilt": figure}`` from the accuracy and tilt tables."""
    figs = {}
    noisy = acc[(acc.n_views == 12) & (acc.sigma_px > 0)]
    figs.update(_plot(noisy, "sigma_px", "Calibration error against corner noise (12 views of C1; bound = sqrt(mean CRB variance))",
          "calibration_noise", True, "pixel noise sigma (px)"))
    views = acc[acc.sigma_px == 0.5]
    figs.update(_plot(views, "n_views", "Calibration error against the number of views (sigma = 0.5 px)",
          "calibration_views", False, "number of views"))
    tilt = tilt.assign(tilt_mid=tilt.tilt_deg.map(lambda s: sum(float(x) for x in s.split("-")) / 2))
    sigma = tilt.sigma_px.iloc[0]
    n = tilt.n_views.iloc[0]
    figs.update(_plot(tilt, "tilt_mid", f"Calibration error against the views' tilt from fronto-parallel ({n} views of C1, "
          f"sigma = {sigma:g} px)", "calibration_tilt", False, "tilt of the optical axis from the rectangle's "
          "normal (deg, bin centre)", {k: v for k, v in CURVES.items() if k[0] == "calibration_c1"}))
    return figs


def roll_figure(df: pd.DataFrame) -> "plt.Figure":
    """Model-4 calibration error against the roll spread of the views (calibration_roll.csv)."""
    fig, axes = plt.subplots(1, 3, figsize=(10.5, 3.2))
    for method, style in (("closed_form", "o-"), ("crb", "s--")):
        d = df[df.method == method].sort_values("roll_range_deg")
        label = "closed form (16)-(17)+(15)" if method == "closed_form" else "Cramer-Rao bound"
        axes[0].plot(d.roll_range_deg, 100 * d.rms_rel_kx, style, label=label)
        axes[1].plot(d.roll_range_deg, d.rms_u0_px, style, label=label)
        axes[2].plot(d.roll_range_deg, d.rms_v0_px, style, label=label)
    for ax, yl in zip(axes, ("RMS kx error (%)", "RMS u0 error (px)", "RMS v0 error (px)")):
        ax.set_xlabel("roll range of the views (+- deg)")
        ax.set_ylabel(yl)
        ax.set_yscale("log")
    axes[0].legend(fontsize=7)
    fig.suptitle("C1, 12 views, 0.2 px: spreading the views' roll makes v0 observable", fontsize=9)
    fig.tight_layout()
    return fig
