"""Figure of the calibrated-error-bar study (:mod:`study.experiments.coverage`), drawn from its cached table.

``coverage_figure(df)`` takes ``results/tables/coverage.csv`` and returns the Figure: left, the coverage of every
estimate's 95 % interval over all kinds (and, for the near-singular kinds, per kind) with its binomial 95 % range
and the target band 95 +- 3 %; right, per kind,
the fraction of cases answered without a warning, answered with one, and refused.
"""
from __future__ import annotations

import numpy as np
import pandas as pd

from study.output.figures import plt

#: estimate labels, in the order drawn
LABELS = {"closed_form_4": "closed form, model 4", "closed_form_4_noise_given": "closed form 4, noise given",
          "refined_4": "ML refinement, model 4", "closed_form_3": "closed form, model 3",
          "closed_form_1": "closed form, model 1", "camera_pose_R1w": "camera-pose R1w",
          "camera_pose_R12": "camera-pose R12", "camera_pose_t1": "camera-pose t1 (size given)",
          "line_pose_direction": "line-pose direction", "plane_pose_normal": "plane-pose normal",
          "calibrate_images": "calibrate-images, chessboards without distortion"}
#: per-kind rows drawn besides the all-kinds ones (the near-singular kinds of issue 18): (estimate, kind)
KIND_ROWS = (("line_pose_direction", "near_epipolar"), ("line_pose_direction", "short_baseline"),
             ("plane_pose_normal", "general"), ("plane_pose_normal", "short_baseline"),
             ("closed_form_4", "minimal"), ("closed_form_3", "minimal"), ("closed_form_1", "minimal"))


def coverage_figure(df: pd.DataFrame) -> "plt.Figure":
    """coverage: the coverage of each estimate (all kinds) and the answered / warned / refused fractions per kind."""
    allr = df[df.kind == "all"].copy()
    allr["label"] = [f"{LABELS.get(e, e)}: {p}" if p not in ("angle", "t") else LABELS.get(e, e)
                     for e, p in zip(allr.estimate, allr.parameter)]
    extra = []
    for est, kind in KIND_ROWS:
        r = df[(df.estimate == est) & (df.kind == kind)]
        if len(r):
            r = r.iloc[[0]].copy()  # kx for the calibrations
            par = r.parameter.iloc[0]
            r["label"] = f"{LABELS.get(est, est)}{'' if par in ('angle', 't') else ': ' + par}, {kind} only"
            extra.append(r)
    if extra:
        allr = pd.concat([allr] + extra, ignore_index=True)
    fig, ax = plt.subplots(1, 2, figsize=(11, 6.4), constrained_layout=True, gridspec_kw={"width_ratios": [1.1, 1]})
    y = np.arange(len(allr))[::-1]
    n = allr.with_interval.to_numpy(float)
    p = allr.coverage.to_numpy(float)
    half = 1.96 * np.sqrt(np.clip(p * (1 - p), 1e-4, None) / np.maximum(n, 1))
    ax[0].axvspan(0.92, 0.98, color="C2", alpha=0.15, label="target 95 +- 3 %")
    ax[0].axvline(0.95, color="C2", lw=0.8)
    ax[0].errorbar(p, y, xerr=half, fmt="o", color="k", ms=4, capsize=2, label="coverage (binomial 95 %)")
    ax[0].set_yticks(y)
    ax[0].set_yticklabels([f"{lab} (n={int(k)})" for lab, k in zip(allr.label, n)], fontsize=7)
    ax[0].set_xlim(min(0.8, 0.05 * np.floor(20 * (np.nanmin(p - half) if len(p) else 0.8))), 1.0)
    ax[0].set_xlabel("fraction of answers whose 95 % interval holds the truth")
    unwarned = int(allr.off50_unwarned.sum())
    ax[0].set_title(f"all kinds; answers > 50 % off without a warning: {unwarned}", fontsize=9)
    ax[0].legend(fontsize=7, loc="lower left")
    first = df[(df.kind != "all")].groupby(["estimate", "kind"], sort=False).first().reset_index()
    first = first[first.estimate.isin(["closed_form_4", "camera_pose_R1w", "line_pose_direction", "plane_pose_normal"])]
    lab = [f"{LABELS[e].split(',')[0].split(' R1w')[0]}: {k}" for e, k in zip(first.estimate, first.kind)]
    cases = first.cases.to_numpy(float)
    refused = first.refused.to_numpy(float) / cases
    warned = first.warned.to_numpy(float) / cases
    clean = 1.0 - refused - warned
    yy = np.arange(len(first))[::-1]
    ax[1].barh(yy, clean, color="C0", label="answered, no warning")
    ax[1].barh(yy, warned, left=clean, color="C1", label="answered with a warning")
    ax[1].barh(yy, refused, left=clean + warned, color="C3", label="refused")
    ax[1].set_yticks(yy)
    ax[1].set_yticklabels(lab, fontsize=7)
    ax[1].set_xlim(0, 1)
    ax[1].set_xlabel("fraction of the kind's cases")
    ax[1].legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.09), ncol=3, frameon=False)
    return fig
