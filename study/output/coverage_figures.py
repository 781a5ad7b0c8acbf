"""Figure of the calibrated-error-bar study (:mod:`study.experiments.coverage`), drawn from its cached table.

``coverage_figure(df)`` takes ``results/tables/coverage.csv`` and returns the Figure: left, the coverage of every
estimate's 95 % interval over all kinds (and, for the near-singular kinds, per kind) with its 95 % range (binomial;
for calibrate-images the sets share one pool of photographs (Hoeffding)) and the target band 95 +- 3 %; a row outside the band whose every
answer outside its interval carries a warning is labelled with its warned fraction, an all-kinds row whose every kind
meets the contract says so, and the title counts the kinds (estimate, parameter, kind) that meet neither; right, per kind,
the fraction of cases answered without a warning, answered with one, and refused.
"""
from __future__ import annotations

import numpy as np
import pandas as pd

from study.experiments.coverage import BAND, TARGET, figure_rows
from study.output.figures import plt

#: estimate labels, in the order drawn
LABELS = {"closed_form_4": "closed form, model 4", "closed_form_4_noise_given": "closed form 4, noise given",
          "refined_4": "ML refinement, model 4", "closed_form_3": "closed form, model 3",
          "closed_form_1": "closed form, model 1", "camera_pose_R1w": "camera-pose R1w",
          "camera_pose_R12": "camera-pose R12", "camera_pose_t1": "camera-pose t1 (size given)",
          "line_pose_direction": "line-pose direction", "plane_pose_normal": "plane-pose normal",
          "calibrate_images": "calibrate-images, chessboards without distortion"}


def coverage_figure(df: pd.DataFrame) -> "plt.Figure":
    """coverage: the coverage of each estimate (all kinds) and the answered / warned / refused fractions per kind."""
    allr = figure_rows(df).copy()
    allr["label"] = [
        (f"{LABELS.get(e, e)}" + ("" if p in ("angle", "t") else f": {p}") + ("" if k == "all" else f", {k} only"))
        for e, p, k in zip(allr.estimate, allr.parameter, allr.kind)]
    if "criterion" in allr:  # rows outside the band whose every answer outside its interval is warned
        allr["label"] = [lab + (f" [warned {w / max(a, 1):.0%}]" if c == "warned" else
                                " [each kind in the band or warned]" if c == "kinds" else "")
                         for lab, c, w, a in zip(allr.label, allr.criterion, allr.warned, allr.answered)]
    fig, ax = plt.subplots(1, 2, figsize=(11, 8.0), constrained_layout=True, gridspec_kw={"width_ratios": [1.1, 1]})
    y = np.arange(len(allr))[::-1]
    n = allr.with_interval.to_numpy(float)
    p = allr.coverage.to_numpy(float)
    se = allr.coverage_se.to_numpy(float) if "coverage_se" in allr else np.sqrt(TARGET * (1 - TARGET) / np.maximum(n, 1))
    half = 1.96 * se
    ax[0].axvspan(TARGET - BAND, TARGET + BAND, color="C2", alpha=0.15, label="target 95 +- 3 %")
    ax[0].axvline(TARGET, color="C2", lw=0.8)
    ax[0].errorbar(p, y, xerr=half, fmt="o", color="k", ms=4, capsize=2,
                   label="coverage +- 1.96 se (binomial at 0.95; calibrate-images: sets from one pool)")
    ax[0].set_yticks(y)
    ax[0].set_yticklabels([f"{lab} (n={int(k)})" for lab, k in zip(allr.label, n)], fontsize=7)
    ax[0].set_xlim(min(0.8, 0.05 * np.floor(20 * (np.nanmin(p - half) if len(p) else 0.8))), 1.0)
    ax[0].set_xlabel("fraction of answers whose 95 % interval holds the truth")
    unwarned = int(allr.off50_unwarned.sum())
    if "criterion" in df:
        kinds = df[df.kind != "all"]
        failing = int(kinds.criterion.isin(["few", "fails"]).sum())
        title = (f"answers > 50 % off without a warning: {unwarned}; kinds neither in the band nor warned: {failing} "
                 f"of {len(kinds)}")
    else:
        title = f"all kinds; answers > 50 % off without a warning: {unwarned}"
    ax[0].set_title(title, fontsize=9)
    ax[0].legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.4, -0.07), ncol=1, frameon=False)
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
