"""Assessed answers (beyond the paper): each estimate with its uncertainty, the views or lines it used, the inputs
it refused with a reason, and warnings in words.

These are the pipelines behind the ``study`` command and the calibrated-error-bar study
(:mod:`study.experiments.coverage`): screening of degenerate inputs
(:func:`study.geometry.calibration.screen_views`), the paper's estimators, their first-order uncertainty
(:mod:`study.geometry.uncertainty`) and the checks that turn a badly determined answer into a warning or a
refusal:

* :func:`assess_calibration`: the closed forms (12)-(21) and, optionally, the maximum-likelihood refinement
  (:func:`study.geometry.refine.refine`, through its public API). Copies of a view (within ``DUPLICATE_PX``, or
  within half the corner noise once it is known) and views too small to measure are rejected; with the noise known
  (given, or estimated from the residuals in a first pass) a group of sides whose vanishing point lies within the
  noise is rejected for the closed forms (a noise-aware form of the parallelism check (18)). An answer whose 95 %
  interval of kx or ky reaches 0 is refused; one determined to worse than ``REL_WARN`` is answered with a warning
  naming the likely cause (views nearly fronto-parallel, one group of sides nearly parallel in the image, a level
  horizon in every view, few or small views).
* :func:`assess_camera_pose`: ``R_cw`` of a rectangle in one or two cameras (Sec. IV-A) with angular standard
  deviations, ``R_12``, the translation when the rectangle's size is known, and the corner-order checks: the
  orientation of P1..P4 on screen (signed area) and the aspect ``b / a`` each camera sees (a list shifted by one
  corner swaps a and b).
* :func:`assess_line_pose`: line directions (30)-(35) answered line by line, with the Sec. VI-A uncertainty.
* :func:`assess_plane_pose`: a plane's normal from points seen by both cameras (Sec. IV-B2), degenerate segments
  left out with a warning, the near-singular regime refused.

Thresholds are module constants; every warning and refusal states the number it compares.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from study.errors import DegenerateGeometryError, InputError, StudyError
from study.geometry.calibration import (DUPLICATE_PX, MIN_VIEWS, CalibrationResult, calibrate, check_corners,
                                        check_model, screen_views)
from study.geometry.camera import Intrinsics, rectangle_corners
from study.geometry.distortion import distort
from study.geometry.pose import MIN_PLANE_ANGLE_DEG, interpretation_plane_angle_deg, line_direction, rotation_from_rectangle
from study.geometry.refine import refine as ml_refine
from study.geometry.uncertainty import (rectangle_aspect, NAMES, IntrinsicsUncertainty, angle_bound, closed_form_uncertainty,
                                        distinct_pose_groups, line_direction_uncertainty, normal_quantile, relative_rotation_cov,
                                        plane_normal_uncertainty, rotation_uncertainty, t_quantile, translation_from_rectangle)
from study.geometry.pose import cuboid_rotation
from study.geometry.uncertainty import numeric_cov

#: Warn when the 95 % interval of kx or ky is wider than +- this fraction of the value.
REL_WARN = 0.10
#: Warn when the 95 % interval of u0 or v0 is wider than +- this fraction of the image width / height (or of kx
#: when no image size is known: PP_WARN_FRAC_K).
PP_WARN_FRAC = 0.10
PP_WARN_FRAC_K = 0.05
#: Warn when a rotation or a direction is determined only to more than this (95 % bound of its error angle, deg).
ANGLE_WARN_DEG = 5.0
#: Refuse a line direction whose 95 % error bound exceeds this (deg): the direction is not determined. (The bound
#: itself holds 94-96 % of the errors up to 60 deg for lines near an epipolar plane, thanks to the widening for the
#: uncertainty of |c1 x c2| in :func:`study.geometry.uncertainty.line_direction_uncertainty`.)
LINE_REFUSE_DEG = 30.0
#: Refuse a line direction whose interpretation planes are less than this many of their noise's standard deviations
#: from coincident (``|c1 x c2|`` against its first-order standard deviation,
#: :class:`study.geometry.uncertainty.DirectionUncertainty`'s ``snr``): there the first order fails (the coverage
#: study's line-pose ``short_baseline`` kind: 95 % of the errors within the bound above 5, 41 % between 2 and 3).
LINE_MIN_SNR = 5.0
#: Refuse a camera rotation whose 95 % error bound exceeds this (deg).
ROTATION_REFUSE_DEG = 30.0
#: Smallest corner noise (px) assumed when the noise is estimated, not given: sub-pixel corner detectors reach about
#: 0.02-0.05 px on real images, and this package's renders give 0.025 px RMS; an estimate below the floor (e.g. from
#: a few views that happen to agree, or noise-free input) would make the error bars and the screening of
#: undetermined vanishing points meaningless.
NOISE_FLOOR_PX = 0.01
#: Default corner / point noise of the pose commands when none is given (px per coordinate).
DEFAULT_POSE_NOISE_PX = 0.5
#: Corner noise assumed for the error bars of a minimal calibration set (no redundancy to estimate it) when none is
#: given (px per coordinate), as the pose commands assume DEFAULT_POSE_NOISE_PX.
DEFAULT_MINIMAL_NOISE_PX = 0.5
#: An estimated noise more than this factor above a given one (with at least NOISE_CHECK_DOF degrees of freedom)
#: means the given noise is too small or the model does not fit.
NOISE_RATIO_WARN = 2.0
NOISE_CHECK_DOF = 3.0
#: The distinct-pose check of the calibration stops counting at this many pairwise distinct poses
#: (:func:`study.geometry.uncertainty.distinct_pose_groups`): more than the models need, and enough that views
#: repeating a few poses are still found, while the count (and the work) does not depend on the number of views.
ENOUGH_POSES = 16
#: From this many views on, the closed form (answered without the refinement) is checked against the
#: maximum-likelihood refinement: its bias is second order in the noise and does not shrink with more views, while
#: its standard errors do (3,000 views at 0.5 px: kx and ky about 10 px high, 3.5 standard errors, while the
#: refinement is unbiased); below, the bias is a small fraction of the error bars (about 0.2 of them at 15 views).
BIAS_CHECK_VIEWS = 50
#: Warn when the closed form and the refinement differ by more than this many standard deviations of their
#: difference (Hausman's test: an efficient estimate's difference from a consistent one has the variance
#: ``se_cf^2 - se_ml^2``; 3: about 1 in 370 well-posed sets per parameter).
BIAS_CHECK_Z = 3.0


def _fmt_pct(x: float) -> str:
    return f"{100 * x:.0f} %" if x >= 0.1 else f"{100 * x:.1f} %"


def _join(causes: list[str]) -> str:
    return "; ".join(causes)


# ------------------------------------------------------------------------------------------- diagnostics
def _view_rotations(c: np.ndarray, K: np.ndarray) -> np.ndarray | None:
    try:
        return rotation_from_rectangle(c, K)
    except StudyError:
        return None


def diagnose_views(c: np.ndarray, K: np.ndarray, model: int, R: np.ndarray | None = None) -> list[str]:
    """Likely causes, in words, of a badly determined calibration from views ``c`` (m, 4, 2) at intrinsics ``K``
    (``R``: the views' rotations at ``K`` when already computed)."""
    causes = []
    m = len(c)
    R = _view_rotations(c, K) if R is None else R
    if R is not None:
        nz, oz, az = np.abs(R[:, 2, 0]), np.abs(R[:, 2, 1]), np.abs(R[:, 2, 2])
        tilt = np.degrees(np.arccos(np.clip(az, 0.0, 1.0)))
        if np.max(tilt) < 15.0:
            causes.append(f"views nearly fronto-parallel (tilt at most {np.max(tilt):.1f} deg)")
        else:
            ratio = np.minimum(nz, oz) / np.maximum(np.maximum(nz, oz), 1e-300)
            if np.median(ratio) < math.tan(math.radians(6.0)):
                causes.append("one group of sides nearly parallel in the image in most views (the camera's azimuth "
                              "near an axis of the rectangle)")
        # roll: the direction of the horizon (vanishing line of the plane, l ~ K^-T a) in the image
        a = R[:, :, 2]
        psi = np.degrees(np.arctan2(a[:, 0] / K[0], -a[:, 1] / K[1])) % 180.0
        ang = np.radians(2 * psi)
        spread = np.degrees(0.5 * np.sqrt(max(0.0, -2 * np.log(max(np.hypot(np.mean(np.cos(ang)),
                                                                           np.mean(np.sin(ang))), 1e-300)))))
        if m >= 3 and spread < 5.0:
            causes.append(f"the horizon has the same angle in every view (spread {spread:.1f} deg: vary the roll)")
    if m <= MIN_VIEWS[model] + 1:
        causes.append(f"only {m} views (model {model} needs {MIN_VIEWS[model]})")
    ext = np.sqrt(np.abs(0.5 * np.sum(c[:, :, 0] * np.roll(c[:, :, 1], -1, 1) - np.roll(c[:, :, 0], -1, 1) * c[:, :, 1], 1)))
    if np.median(ext) < 60.0:
        causes.append(f"small rectangle images (median {np.median(ext):.0f} px across)")
    return causes


# ------------------------------------------------------------------------------------------ calibration
@dataclass
class AssessedCalibration:
    """The answer of :func:`assess_calibration`.

    ``values``, ``stderr`` (NaN: fixed or unknown), ``ci95`` (4, 2) of ``[kx, ky, u0, v0]`` (the refined ones when
    refined), ``fixed`` (4,) bool; ``noise_px`` / ``noise_source`` ("given", "estimated", "assumed": a minimal set's
    DEFAULT_MINIMAL_NOISE_PX) / ``noise_dof``;
    ``closed_form`` (the :class:`CalibrationResult`, indices of the input) and ``closed_form_uncertainty``;
    ``refined`` (the refinement's result or None) with ``refined_stderr``, ``refined_ci95``; ``views_used`` (closed
    form), ``views_refined`` (None without refinement), ``rejected_views`` ``[(index, reason)]`` (used by no
    estimate), ``closed_form_excluded`` (used only by the refinement); per pose view (``pose_views``): ``R`` (m, 3, 3),
    ``t`` (m, 3) in units of the half-side a, ``per_view_rms_px`` (m,); ``aspect`` b / a (``aspect_stderr``);
    ``warnings`` in words.
    """

    model: int
    values: np.ndarray
    stderr: np.ndarray
    ci95: np.ndarray
    fixed: np.ndarray
    noise_px: float
    noise_source: str
    noise_dof: float
    closed_form: CalibrationResult
    closed_form_uncertainty: IntrinsicsUncertainty
    views_used: list[int]
    rejected_views: list[tuple[int, str]]
    warnings: list[str]
    closed_form_excluded: list[tuple[int, str]] = field(default_factory=list)
    refined: object | None = None
    refined_stderr: np.ndarray | None = None
    refined_ci95: np.ndarray | None = None
    views_refined: list[int] | None = None
    refinement_rejected_views: list[tuple[int, str]] = field(default_factory=list)
    distortion: np.ndarray | None = None
    pose_views: list[int] = field(default_factory=list)
    R: np.ndarray | None = None
    t: np.ndarray | None = None
    per_view_rms_px: np.ndarray | None = None
    aspect: float = math.nan
    aspect_stderr: float = math.nan
    principal_point_given: bool = False
    #: the noise estimated from the residuals before the floor NOISE_FLOOR_PX, and whether the floor was applied
    noise_raw_px: float = math.nan
    noise_floored: bool = False


def _screen(c, noise_px, n):
    dup = DUPLICATE_PX if noise_px is None else max(DUPLICATE_PX, 0.5 * noise_px)
    return screen_views(c, noise_px=noise_px, duplicate_px=dup)


def _closed_form(c, model, principal_point, image_size, scr, n):
    cand = np.flatnonzero(scr.closed_form_ok)
    rejected = dict(scr.reasons)
    if len(cand) < MIN_VIEWS[model]:
        items = sorted(rejected.items())
        rej = "; ".join(f"view {i}: {r}" for i, r in items[:3]) + (" ..." if len(items) > 3 else "")
        raise DegenerateGeometryError(f"corners: only {len(cand)} of {n} views usable, model {model} needs at least "
                                      f"{MIN_VIEWS[model]}" + (f" (rejected {rej})" if items else ""))
    try:
        res = calibrate(c[cand], model, principal_point=principal_point, image_size=image_size)
    except DegenerateGeometryError as exc:
        msg = str(exc).replace(f"of {len(cand)} views usable", f"of {n} views usable")
        raise DegenerateGeometryError(msg) from None
    for i, r in res.rejected_views:
        rejected[int(cand[i])] = r
    res_in = CalibrationResult(kx=res.kx, ky=res.ky, u0=res.u0, v0=res.v0, model=model,
                               views_used=[int(cand[i]) for i in res.views_used],
                               rejected_views=sorted(rejected.items()), principal_point_given=res.principal_point_given,
                               cond=res.cond)
    return res, res_in, cand


def _floored(unc: IntrinsicsUncertainty, c, res, level) -> IntrinsicsUncertainty:
    """``unc`` with an estimated noise below :data:`NOISE_FLOOR_PX` raised to it (same degrees of freedom)."""
    if unc.sigma_source != "estimated" or unc.sigma_px >= NOISE_FLOOR_PX:
        return unc
    f = NOISE_FLOOR_PX / unc.sigma_px if unc.sigma_px > 0 else math.inf
    if not math.isfinite(f):
        out = closed_form_uncertainty(c, res, noise_px=NOISE_FLOOR_PX, level=level)
        out.sigma_source, out.dof, out.floored_from_px = "estimated", unc.dof, unc.sigma_px
        out.quantile = unc.quantile
        hw = out.quantile * out.stderr
        out.ci95 = np.stack([out.values - hw, out.values + hw], -1)
        return out
    unc.floored_from_px = unc.sigma_px
    unc.cov = unc.cov * f * f
    unc.stderr = unc.stderr * f
    unc.design_bias = None if unc.design_bias is None else unc.design_bias * f * f
    unc.sigma_px = NOISE_FLOOR_PX
    hw = unc.quantile * unc.stderr
    unc.ci95 = np.stack([unc.values - hw, unc.values + hw], -1)
    return unc


def _quantile(source: str, dof: float, level: float) -> float:
    if source == "given":
        return normal_quantile(0.5 + level / 2)
    if source == "estimated":
        return t_quantile(0.5 + level / 2, dof)
    return math.nan


def _pose_outputs(c: np.ndarray, K: np.ndarray, aspect: float | None = None, R: np.ndarray | None = None):
    """Closed-form per-view poses at intrinsics ``K``: R by (27)-(29) (given: the same), the aspect b / a (median of
    the views'), t in units of a by least squares at R, and each view's RMS reprojection error (px)."""
    R = rotation_from_rectangle(c, K) if R is None else R
    rho = float(np.median(rectangle_aspect(c, K))) if aspect is None else aspect
    t = translation_from_rectangle(c, K, R, 1.0, rho)
    return R, t, rho, reprojection_rms(c, K, R, t, rho)


def reprojection_rms(c: np.ndarray, K: np.ndarray, R: np.ndarray, t: np.ndarray, rho: float,
                     distortion: object = None) -> np.ndarray:
    """Per-view RMS corner reprojection error (px) of the rectangle ``[+-1, +-rho, 0]`` with poses ``R, t`` (through
    OpenCV's lens model when ``distortion`` coefficients are given)."""
    Xc = np.einsum("nij,kj->nki", R, rectangle_corners(1.0, rho)) + t[:, None, :]
    z = Xc[..., 2]
    if np.any(~(z > 0)):
        return np.full(len(c), np.inf)
    uv = np.stack([K[0] * Xc[..., 0] / z + K[2], K[1] * Xc[..., 1] / z + K[3]], -1)
    if distortion is not None:
        uv = distort(uv, K, distortion)
    return np.sqrt(np.mean(np.sum((uv - c) ** 2, -1), -1))


def _precision_warnings(label: str, values, hw, fixed, image_size, causes) -> tuple[list[str], float]:
    """Warnings for parameters determined worse than REL_WARN / PP_WARN_FRAC; returns them and the largest
    relative half-width of kx, ky."""
    out = []
    rel = [hw[j] / values[j] for j in (0, 1)]
    kx_bad = [NAMES[j] for j in (0, 1) if not fixed[j] and np.isfinite(rel[j]) and rel[j] > REL_WARN]
    parts = []
    if kx_bad:
        parts.append(", ".join(f"{nm} is determined only to +- {_fmt_pct(rel[NAMES.index(nm)])}" for nm in kx_bad))
    for j, nm in ((2, "u0"), (3, "v0")):
        if fixed[j] or not np.isfinite(hw[j]):
            continue
        lim = (PP_WARN_FRAC * image_size[j - 2]) if image_size is not None else PP_WARN_FRAC_K * values[0]
        if hw[j] > lim:
            parts.append(f"{nm} only to +- {hw[j]:.0f} px")
    if parts:
        prefix = f"{_join(causes)}: " if causes else ""
        out.append(f"{prefix}{label}{'; '.join(parts)} (95 %)")
    return out, max(r for r in rel if np.isfinite(r)) if any(np.isfinite(r) for r in rel) else math.nan


def assess_calibration(corners: np.ndarray, model: int, principal_point=None, image_size=None,
                       noise_px: float | None = None, refine: bool = False, level: float = 0.95,
                       distortion: str = "none") -> AssessedCalibration:
    """Self-calibration (Sec. III) with uncertainty, screening and warnings (module docstring).

    Parameters
    ----------
    corners : (n, 4, 2) array
        Rectangle corners P1..P4 of Fig. 1 in each view (px).
    model : {1, 3, 4}
        As :func:`study.geometry.calibration.calibrate`.
    principal_point, image_size
        As :func:`study.geometry.calibration.calibrate` (model 1's principal point, by default the image centre).
    noise_px : float, optional
        Corner noise sigma (px); estimated from the residuals when not given.
    refine : bool
        Also run the maximum-likelihood refinement (:func:`study.geometry.refine.refine`).
    level : float
        Coverage of the reported intervals.
    distortion : {"none", "k1", "k1k2"}
        With ``refine``: the radial lens distortion estimated jointly (:mod:`study.geometry.distortion`).

    Returns
    -------
    AssessedCalibration
        ``values`` ``[kx, ky, u0, v0]`` (refined with ``refine``), ``stderr`` and ``ci95`` (NaN for a parameter held
        fixed), the noise behind them, the views used and rejected with reasons, per-view poses and ``warnings`` in
        words: what ``study calibrate`` prints.

    Raises
    ------
    DegenerateGeometryError
        Too few usable views, an ill-conditioned system, or an answer whose 95 % interval of kx or ky reaches 0
        (the views do not determine it).

    References
    ----------
    Xu, Li, Shen, Tan (2006), Sec. III, (12)-(21); the refinement and error bars are this package's additions.

    Examples
    --------
    >>> from study import Intrinsics, assess_calibration, synthetic_views
    >>> views = synthetic_views(Intrinsics(2499.9, 2364.1, 367.4, 285.2), n=12, seed=1, noise_px=0.2)
    >>> a = assess_calibration(views.corners, 4, image_size=views.image_size, refine=True)
    >>> kx, ky, u0, v0 = a.values
    >>> bool(abs(kx - 2499.9) < 3 * a.stderr[0]), a.warnings
    (True, [])
    """
    model = check_model(model)
    c = check_corners(corners)
    if c.ndim != 3:
        raise InputError(f"corners: expected shape (n, 4, 2), got {list(c.shape)}")
    n = len(c)
    if noise_px is not None and not (math.isfinite(noise_px) and noise_px >= 0):
        raise InputError(f"noise_px: expected a non-negative number, got {noise_px!r}")
    if distortion not in ("none", "k1", "k1k2"):
        raise InputError(f"distortion: expected 'none', 'k1' or 'k1k2', got {distortion!r}")
    if distortion != "none" and not refine:
        raise InputError("distortion: the distortion is estimated by the refinement; refine it too")
    warnings: list[str] = []
    scr = _screen(c, NOISE_FLOOR_PX if noise_px is None else noise_px, n)
    res, res_in, cand = _closed_form(c, model, principal_point, image_size, scr, n)
    unc = _floored(closed_form_uncertainty(c[cand], res, noise_px=noise_px, level=level), c[cand], res, level)
    if noise_px is None and unc.sigma_source == "estimated":
        # second pass: copies and undetermined vanishing points at the estimated noise
        scr2 = _screen(c, unc.sigma_px, n)
        if not np.array_equal(scr2.closed_form_ok, scr.closed_form_ok):
            scr = scr2
            res, res_in, cand = _closed_form(c, model, principal_point, image_size, scr, n)
            unc = _floored(closed_form_uncertainty(c[cand], res, noise_px=None, level=level), c[cand], res, level)
    if unc.sigma_source == "unknown":
        # a minimal set (as many views as unknowns): no residual to estimate the noise from. As line-pose without a
        # noise: error bars from an assumed noise, so that a weak minimal set is refused or warned like any other
        assumed = DEFAULT_MINIMAL_NOISE_PX
        scr2 = _screen(c, assumed, n)
        if not np.array_equal(scr2.closed_form_ok, scr.closed_form_ok):
            scr = scr2
            res, res_in, cand = _closed_form(c, model, principal_point, image_size, scr, n)
        unc = closed_form_uncertainty(c[cand], res, noise_px=assumed, level=level)
        if unc.sigma_source == "given":
            unc.sigma_source = "assumed"
    sigma, source, dof = unc.sigma_px, unc.sigma_source, unc.dof
    if source != "unknown" and sigma > 0:
        groups = distinct_pose_groups(c[res_in.views_used], unc.values, sigma, enough=ENOUGH_POSES)
        k = int(groups.max()) + 1
        if k < MIN_VIEWS[model]:
            members = [[res_in.views_used[i] for i in np.flatnonzero(groups == g)] for g in range(k)]
            raise DegenerateGeometryError(
                f"corners: the {len(groups)} usable views show only {k} distinct poses (views whose rotations "
                f"agree within the noise of {sigma:.3g} px: {members}); model {model} needs {MIN_VIEWS[model]}")
        if k < ENOUGH_POSES and k < len(groups) and (k <= MIN_VIEWS[model] + 1 or 2 * k < len(groups)):
            warnings.append(f"{len(groups)} views show {k} distinct poses (some agree within the noise): only the "
                            "differences between the poses determine the intrinsics")
    if source == "given":
        try:
            est = closed_form_uncertainty(c[cand], res, noise_px=None, level=level)
        except StudyError:
            est = None
        if est is not None and est.sigma_source == "estimated" and est.dof >= NOISE_CHECK_DOF \
                and est.sigma_px > NOISE_RATIO_WARN * sigma:
            warnings.append(f"the residuals imply {est.sigma_px:.3g} px of corner noise, more than the given "
                            f"{sigma:.3g} px: the noise is larger or the views do not fit model {model}"
                            + (" (kx != ky?)" if model != 4 else "") + "; the error bars use the larger value")
            unc = closed_form_uncertainty(c[cand], res, noise_px=est.sigma_px, level=level)
            sigma = est.sigma_px
    values = unc.values
    used_idx = res_in.views_used
    Kcf = values.copy()
    R_cf = _view_rotations(c[used_idx], Kcf)  # once, for the diagnosis and the poses
    causes = diagnose_views(c[used_idx], Kcf, model, R_cf)
    if source == "unknown":
        warnings.append(f"no error bars: {len(used_idx)} views leave no redundancy to estimate the corner noise for "
                        f"model {model} (give the noise, --noise-px)")
    elif source == "assumed":
        warnings.append(f"the corner noise is assumed to be {sigma:g} px: {len(used_idx)} views leave no redundancy to "
                        f"estimate it for model {model} (give the noise, --noise-px); the error bars scale with it"
                        + ("; even at the right noise, model 4's first-order error bars from a minimal set are too "
                           "narrow (kx and v0 hold the truth in about 3 of 4 sets)" if model == 4 else ""))
    elif source == "estimated" and dof < 3:
        warnings.append(f"the corner noise ({sigma:.3g} px) is estimated from only {dof:.1f} residual degrees of "
                        "freedom: wide error bars")
    hw = unc.quantile * unc.stderr
    if source != "unknown":
        for j in (0, 1):
            if not unc.fixed[j] and np.isfinite(hw[j]) and hw[j] >= values[j]:
                cause = f" ({_join(causes)})" if causes else ""
                raise DegenerateGeometryError(
                    f"corners: the views do not determine {NAMES[j]}: its 95 % interval {values[j]:.4g} +- "
                    f"{hw[j]:.3g} reaches 0{cause}")
    w, _ = _precision_warnings("closed form: ", values, hw, unc.fixed, image_size, causes)
    warnings += w
    if model == 1 and principal_point is None:
        warnings.append("the principal point is assumed at the image centre, not measured: k's error bar does not "
                        "include its uncertainty")
    if not refine and source != "unknown" and len(used_idx) >= BIAS_CHECK_VIEWS:
        warnings += _bias_check(c, scr, model, values, unc.stderr, unc.fixed, len(used_idx))
    rejected = dict(res_in.rejected_views)
    out = AssessedCalibration(model=model, values=values, stderr=unc.stderr, ci95=unc.ci95, fixed=unc.fixed,
                              noise_px=sigma, noise_source=source, noise_dof=dof, closed_form=res_in,
                              closed_form_uncertainty=unc, views_used=used_idx, rejected_views=[],
                              warnings=warnings, principal_point_given=principal_point is not None,
                              noise_raw_px=unc.floored_from_px if math.isfinite(unc.floored_from_px) else unc.sigma_px,
                              noise_floored=math.isfinite(unc.floored_from_px))
    if refine:
        _refine_into(out, c, scr, rejected, noise_px, image_size, causes, level, distortion)
    else:
        R, t, rho, rms = _pose_outputs(c[used_idx], Kcf, R=R_cf)
        out.pose_views, out.R, out.t, out.per_view_rms_px, out.aspect = used_idx, R, t, rms, rho
    used_any = set(out.views_used) | set(out.views_refined or [])
    out.rejected_views = sorted((i, r) for i, r in rejected.items() if i not in used_any)
    out.closed_form_excluded = sorted((i, r) for i, r in rejected.items() if i in used_any)
    return out


def _bias_check(c: np.ndarray, scr, model: int, values: np.ndarray, se: np.ndarray, fixed: np.ndarray,
                n_used: int) -> list[str]:
    """Warnings (a list of at most one) when the closed form's answer lies too far from the maximum-likelihood
    refinement's for its error bars (:data:`BIAS_CHECK_Z`): the closed form's bias, second order in the noise, has
    outgrown its standard errors (many views). The refinement's failure leaves the answer unchecked, with no
    warning (the closed form's own checks stand)."""
    idx = np.flatnonzero(scr.refine_ok)
    try:
        ref = ml_refine(c[idx], Intrinsics(*(float(x) for x in values)), model=model)
    except StudyError:
        return []
    se_ml = np.array([ref.stderr[k] for k in NAMES], dtype=float)
    d = np.asarray(values, float) - ref.intrinsics.array
    var = se ** 2 - se_ml ** 2
    sd = np.where(np.isfinite(var) & (var > 0), np.sqrt(np.abs(var)), se)  # not positive: the closed form's own
    z = np.where(fixed | ~np.isfinite(sd) | ~(sd > 0), 0.0, d / np.where(sd > 0, sd, 1.0))
    bad = [j for j in range(4) if abs(z[j]) > BIAS_CHECK_Z]
    if not bad:
        return []
    what = ", ".join(f"{NAMES[j]} by {d[j]:+.3g} px ({z[j]:+.1f} sd)" for j in bad)
    return [f"closed form: with {n_used} views its bias outgrows its error bars: it differs from the maximum-"
            f"likelihood refinement in {what} (more than {BIAS_CHECK_Z:g} standard deviations of the difference; "
            "the bias is second order in the noise and does not shrink with more views): use the refinement "
            "(--refine)"]


def _refine_into(out: AssessedCalibration, c, scr, rejected, noise_px, image_size, causes, level,
                 distortion: str = "none") -> None:
    model = out.model
    idx = np.flatnonzero(scr.refine_ok)
    cf = out.closed_form
    ref = ml_refine(c[idx], Intrinsics(float(cf.kx), float(cf.ky), float(cf.u0), float(cf.v0)), model=model,
                    distortion=distortion)
    views = [int(idx[i]) for i in ref.views_used]
    out.refinement_rejected_views = [(int(idx[i]), r) for i, r in getattr(ref, "rejected_views", None) or []]
    # the refinement's own warnings (a ``warnings`` field, when its version has one), its view indices mapped back
    out.warnings += [f"refinement: {w}" for w in getattr(ref, "warnings", None) or []]
    m = len(views)
    g = {4: 5, 3: 4, 1: 2}[model] + {"none": 0, "k1": 1, "k1k2": 2}[distortion]
    dof = 8 * m - 6 * m - g
    se = np.array([ref.stderr[k] for k in NAMES], dtype=float)
    fixed = out.fixed.copy()
    se = np.where(fixed, np.nan, se)
    s_hat = ref.rms_reprojection_px * math.sqrt(4 * m / dof) if dof > 0 else math.nan
    src = "given" if noise_px is not None else "estimated"
    sigma = s_hat
    out.noise_raw_px, out.noise_floored = float(s_hat), False
    if noise_px is None and math.isfinite(s_hat) and s_hat < NOISE_FLOOR_PX:
        # the same floor as the closed form's (NOISE_FLOOR_PX): exact views give residuals of 1e-14 px
        if s_hat > 0:
            se = se * NOISE_FLOOR_PX / s_hat
        else:  # no residual at all: the error bars at the floor, from the information at the fitted point
            ref0 = ml_refine(c[idx], Intrinsics(float(cf.kx), float(cf.ky), float(cf.u0), float(cf.v0)), model=model,
                             distortion=distortion, sigma_px=NOISE_FLOOR_PX)
            se = np.where(fixed, np.nan, np.array([ref0.stderr[k] for k in NAMES], dtype=float))
        sigma = NOISE_FLOOR_PX
        out.noise_floored = True
    if noise_px is not None and s_hat > 0:
        sigma = noise_px
        if dof >= NOISE_CHECK_DOF and s_hat > NOISE_RATIO_WARN * noise_px:
            sigma = s_hat  # the warning was given by the closed form's check or is given here
            out.warnings.append(f"refinement: the residuals imply {s_hat:.3g} px of corner noise, more than the "
                                f"given {noise_px:.3g} px; the error bars use the larger value")
        se = se * sigma / s_hat
    q = _quantile(src, dof, level)
    vals = ref.intrinsics.array
    hw = q * se
    for j in (0, 1):
        if not fixed[j] and np.isfinite(hw[j]) and hw[j] >= vals[j]:
            cause = f" ({_join(causes)})" if causes else ""
            raise DegenerateGeometryError(f"corners: the refinement does not determine {NAMES[j]}: its 95 % interval "
                                          f"{vals[j]:.4g} +- {hw[j]:.3g} reaches 0{cause}")
    w, _ = _precision_warnings("refined: ", vals, hw, fixed, image_size, causes)
    out.warnings += w
    cf_vals = out.closed_form_uncertainty.values
    cf_hw = out.closed_form_uncertainty.quantile * out.closed_form_uncertainty.stderr
    moved = [NAMES[j] for j in range(4) if not fixed[j] and np.isfinite(cf_hw[j]) and abs(vals[j] - cf_vals[j]) > cf_hw[j]]
    if moved:
        out.warnings.append("the refinement moved " + ", ".join(moved) + " outside the closed form's 95 % interval: "
                            "the likelihood may have a spurious maximum; compare both answers")
    out.refined = ref
    out.refined_stderr = se
    out.refined_ci95 = np.stack([vals - hw, vals + hw], -1)
    out.values, out.stderr, out.ci95 = vals, se, out.refined_ci95
    out.noise_px, out.noise_source, out.noise_dof = float(sigma), src, float(dof) if src == "estimated" else math.inf
    out.views_refined = views
    out.pose_views = views
    out.R, out.t, out.aspect = ref.R, ref.t, float(ref.aspect)
    out.aspect_stderr = float(ref.stderr.get("aspect", math.nan)) * (sigma / s_hat if s_hat > 0 else 1.0)
    dist = getattr(ref, "distortion", None)
    out.distortion = None if dist is None else np.asarray(dist, dtype=float)
    out.per_view_rms_px = reprojection_rms(c[views], vals, ref.R, ref.t, float(ref.aspect),
                                           None if dist is None or not np.any(dist) else dist)


# ------------------------------------------------------------------------------------------ camera pose
def signed_area(c: np.ndarray) -> float:
    """Signed area of the quadrilateral P1..P4 in (u, v) (v down): negative when P1 -> P4 run counter-clockwise on
    screen, as Fig. 1 seen from the rectangle's front (+z side)."""
    c = np.asarray(c, dtype=float)
    x, y = c[:, 0], c[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


@dataclass
class AssessedPose:
    """One camera's rectangle pose: the rotation with its covariance (rotation vector, rad^2), angular ``std_deg``
    and ``bound95_deg``, the aspect b / a with its standard deviation, ``t`` (mm) and ``t_cov`` when the size is
    known, ``front`` (P1..P4 counter-clockwise on screen)."""

    R: np.ndarray
    cov: np.ndarray
    std_deg: float
    bound95_deg: float
    aspect: float
    aspect_std: float
    front: bool
    t: np.ndarray | None = None
    t_cov: np.ndarray | None = None


@dataclass
class AssessedCameraPose:
    """The answer of :func:`assess_camera_pose`: ``cameras`` (one or two :class:`AssessedPose`), ``R12`` with its
    ``R12_cov``, ``R12_std_deg``, ``R12_bound95_deg`` (two cameras), ``noise_px`` and ``warnings``."""

    cameras: list[AssessedPose]
    noise_px: float
    warnings: list[str]
    R12: np.ndarray | None = None
    R12_cov: np.ndarray | None = None
    R12_std_deg: float = math.nan
    R12_bound95_deg: float = math.nan


def _pose_causes(c: np.ndarray, R: np.ndarray) -> list[str]:
    causes = []
    tilt = math.degrees(math.acos(min(1.0, abs(float(R[2, 2])))))
    if tilt < 15.0:
        causes.append(f"rectangle nearly fronto-parallel (tilt {tilt:.1f} deg)")
    ext = math.sqrt(abs(signed_area(c)))
    if ext < 60.0:
        causes.append(f"small rectangle image ({ext:.0f} px across)")
    return causes


def assess_camera_pose(corners1: np.ndarray, K1: Intrinsics | np.ndarray, corners2: np.ndarray | None = None,
                       K2: Intrinsics | np.ndarray | None = None, noise_px: float = DEFAULT_POSE_NOISE_PX,
                       half_sides: tuple[float, float] | None = None, method: str = "svd",
                       K1_cov: np.ndarray | None = None, K2_cov: np.ndarray | None = None,
                       level: float = 0.95) -> AssessedCameraPose:
    """``R_cw`` of a rectangle in one or two cameras (Sec. IV-A), ``R_12``, t with a known size, and the checks.

    Raises :class:`InputError` when the corner order is inconsistent: the two lists run in opposite directions on
    screen (one is reversed), or the cameras see aspects ``b / a`` that disagree beyond their uncertainty (one list
    is shifted by a corner when the two aspects are each other's inverse), or an aspect that disagrees with the given
    half-sides. A rotation determined worse than :data:`ROTATION_REFUSE_DEG` is refused
    (:class:`DegenerateGeometryError`).

    Parameters
    ----------
    corners1 : (4, 2) array
        The rectangle's corners P1..P4 of Fig. 1 in camera 1 (px).
    K1 : Intrinsics or array [kx, ky, u0, v0]
        Camera 1.
    corners2, K2 : optional
        The same rectangle in camera 2: adds ``R_2w`` and ``R_12 = R_1w R_2w^T``.
    noise_px : float
        Corner noise per coordinate (px) of the first-order error bars.
    half_sides : (a, b), optional
        The rectangle's half-sides (mm): adds the translations ``t`` with their covariance.
    method : {"svd", "paper"}
        The null vector by SVD or the paper's normalized least squares (28)-(29).
    K1_cov, K2_cov : (4, 4) arrays, optional
        Covariances of the intrinsics, propagated too.
    level : float
        Coverage of the reported bounds.

    Returns
    -------
    AssessedCameraPose
        ``cameras`` (an :class:`AssessedPose` per camera: ``R``, ``std_deg``, ``bound95_deg``, the aspect, ``t``),
        ``R12`` with ``R12_std_deg`` and ``R12_bound95_deg``, ``warnings``: what ``study camera-pose`` prints.

    References
    ----------
    Xu, Li, Shen, Tan (2006), Sec. IV-A, (27)-(29); the uncertainty and order checks are this package's additions.

    Examples
    --------
    >>> import numpy as np
    >>> from study import Intrinsics, assess_camera_pose, synthetic_views
    >>> v = synthetic_views(Intrinsics(2499.9, 2364.1, 367.4, 285.2), n=1, seed=4, noise_px=0.1)
    >>> ans = assess_camera_pose(v.corners[0], v.camera, noise_px=0.1, half_sides=(v.a, v.b))
    >>> cam = ans.cameras[0]
    >>> err = np.degrees(np.arccos((np.trace(cam.R @ v.R[0].T) - 1) / 2))
    >>> bool(err < cam.bound95_deg < 5), bool(np.linalg.norm(cam.t - v.t[0]) < 0.05 * np.linalg.norm(v.t[0]))
    (True, True)
    """
    if not (math.isfinite(noise_px) and noise_px >= 0):
        raise InputError(f"noise_px: expected a non-negative number, got {noise_px!r}")
    warnings: list[str] = []
    lists = [("corners1", corners1, K1, K1_cov)] + ([("corners2", corners2, K2, K2_cov)] if corners2 is not None else [])
    cams = []
    for name, c, K, Kc in lists:
        c = np.asarray(c, dtype=float)
        try:
            u = rotation_uncertainty(c, K, noise_px, method, half_sides=half_sides, K_cov=Kc, level=level)
        except StudyError as exc:
            raise type(exc)(f"{name}: {exc}") from None
        front = signed_area(c) < 0
        if u.bound95_deg > ROTATION_REFUSE_DEG:
            causes = _pose_causes(c, u.R)
            raise DegenerateGeometryError(
                f"{name}: the rotation is not determined: its 95 % error bound is {u.bound95_deg:.0f} deg at "
                f"{noise_px:g} px of corner noise" + (f" ({_join(causes)})" if causes else ""))
        if u.bound95_deg > ANGLE_WARN_DEG:
            causes = _pose_causes(c, u.R)
            warnings.append((f"{_join(causes)}: " if causes else "") + f"R{name[-1]}w is determined only to "
                            f"+- {u.bound95_deg:.1f} deg (95 %)")
        cams.append(AssessedPose(R=u.R, cov=u.cov_rot, std_deg=u.std_deg, bound95_deg=u.bound95_deg, aspect=u.aspect,
                                 aspect_std=u.aspect_std, front=front, t=u.t, t_cov=u.cov_t))
    _check_order(cams, [n for n, *_ in lists], half_sides, warnings)
    out = AssessedCameraPose(cameras=cams, noise_px=float(noise_px), warnings=warnings)
    if len(cams) == 2:
        R12 = cams[0].R @ cams[1].R.T
        cov = relative_rotation_cov(cams[0].cov, cams[1].cov, R12)
        out.R12, out.R12_cov = R12, cov
        out.R12_std_deg = math.degrees(math.sqrt(max(float(np.trace(cov)), 0.0)))
        out.R12_bound95_deg = math.degrees(float(angle_bound(cov, level)))
        if out.R12_bound95_deg > ANGLE_WARN_DEG:
            warnings.append(f"R12 is determined only to +- {out.R12_bound95_deg:.1f} deg (95 %)")
    return out


def _check_order(cams: list[AssessedPose], names: list[str], half_sides, warnings: list[str]) -> None:
    if len(cams) == 2 and cams[0].front != cams[1].front:
        back = names[0] if not cams[0].front else names[1]
        raise InputError(f"{back}: P1..P4 run clockwise on screen, the other list counter-clockwise: one list is in "
                         "reversed order (both cameras must see the rectangle's corners in the order of Fig. 1)")
    if all(not p.front for p in cams):
        warnings.append(("both lists run" if len(cams) == 2 else "the corners run") + " clockwise on screen: the "
                        "rectangle is seen from its back, or the order is reversed (P1..P4 counter-clockwise as in "
                        "Fig. 1 seen from the front); " + ("R12 is unaffected, " if len(cams) == 2 else "")
                        + "R_cw is then that of the frame with y and z reversed")
    logs = [math.log(p.aspect) for p in cams]
    sds = [p.aspect_std / p.aspect for p in cams]
    if half_sides is not None:
        a, b = half_sides
        ref = math.log(b / a)
        for nm, lg, sd in zip(names, logs, sds):
            if abs(lg - ref) > 4.0 * sd + 0.02:
                shifted = abs(lg + ref) <= 4.0 * sd + 0.02
                raise InputError(f"{nm}: the corners show a rectangle of aspect b/a = {math.exp(lg):.3g} +- "
                                 f"{math.exp(lg) * sd:.2g}, not the given {b / a:.3g}"
                                 + (": the list is shifted by one corner (P1 must be [a, b, 0] of Fig. 1)" if shifted
                                    else ""))
    if len(cams) == 2:
        diff = abs(logs[0] - logs[1])
        comb = math.hypot(*sds)
        if diff > 4.0 * comb + 0.02:
            shifted = abs(logs[0] + logs[1]) <= 4.0 * comb + 0.02
            raise InputError(f"{names[1]}: camera 2 sees a rectangle of aspect b/a = {math.exp(logs[1]):.3g}, camera 1 "
                             f"{math.exp(logs[0]):.3g} (+- {comb:.2g} in log): "
                             + ("one list is shifted by one corner against the other" if shifted
                                else "the two lists do not show the same rectangle in the same order"))
    if any(abs(lg) < 4.0 * sd + 0.02 for lg, sd in zip(logs, sds)):
        warnings.append(f"the rectangle is nearly square (b/a = {math.exp(logs[0]):.3g}): a corner list shifted by one "
                        "corner cannot be detected (it would turn the answer by 90 deg)")


# ------------------------------------------------------------------------------------------ line pose
@dataclass
class AssessedLines:
    """The answer of :func:`assess_line_pose`, line by line: ``directions`` (m, 3) (NaN rows for unanswered lines),
    ``status`` ("ok" or the reason), ``std_deg``, ``bound95_deg``, ``plane_angle_deg``, ``warnings`` per line."""

    directions: np.ndarray
    status: list[str]
    std_deg: np.ndarray
    bound95_deg: np.ndarray
    plane_angle_deg: np.ndarray
    warnings: list[list[str]]
    noise_px: float


#: Largest accepted image coordinate (px) in line-pose input: beyond it, rays overflow to no direction.
MAX_COORD_PX = 1e7


def assess_line_pose(points1: np.ndarray, points2: np.ndarray, K1, K2, R12: np.ndarray,
                     noise_px: float = DEFAULT_POSE_NOISE_PX, min_plane_angle_deg: float | None = None,
                     level: float = 0.95) -> AssessedLines:
    """Line directions (30)-(35) in camera 1, line by line, with the uncertainty of the Sec. VI-A model.

    A line whose two points coincide, whose coordinates exceed :data:`MAX_COORD_PX`, whose interpretation planes are
    within ``min_plane_angle_deg`` (Sec. VII-B) or within :data:`LINE_MIN_SNR` of their noise's standard deviations
    (the near-singular regime where the first order fails), or whose 95 % error bound exceeds
    :data:`LINE_REFUSE_DEG` is not answered: its row is NaN and its status says why; the other lines are answered.

    Parameters
    ----------
    points1, points2 : (m, 2, 2) arrays
        Two image points of each of m lines in camera 1 and camera 2 (any two points of the line; no
        correspondence between the cameras' points is needed).
    K1, K2 : Intrinsics
        The two cameras.
    R12 : (3, 3) array
        The rotation from camera 2 to camera 1 (:func:`study.geometry.pose.relative_rotation`).
    noise_px : float
        Point noise per coordinate (px) of the first-order error bars.
    min_plane_angle_deg : float, optional
        Smallest angle between a line's two interpretation planes (default
        :data:`study.geometry.pose.MIN_PLANE_ANGLE_DEG`).
    level : float
        Coverage of the reported bounds.

    Returns
    -------
    AssessedLines
        Per line: ``directions`` (unit, from the first to the second camera-1 point; NaN when not answered),
        ``status``, ``std_deg``, ``bound95_deg``, ``plane_angle_deg`` and ``warnings``: what ``study line-pose``
        prints.

    References
    ----------
    Xu, Li, Shen, Tan (2006), Sec. IV-B, (30)-(35); the uncertainty is Sec. VI-A's error model.

    Examples
    --------
    >>> import numpy as np
    >>> from study import Intrinsics, assess_line_pose
    >>> from study.geometry.camera import project
    >>> K = Intrinsics(2499.9, 2364.1, 367.4, 285.2)
    >>> X = np.array([[[-200.0, -100, 3000], [150, 120, 3300]]])   # one line, two points (camera-1 frame, mm)
    >>> ans = assess_line_pose(project(X, K), project(X - [400.0, 300, 0], K), K, K, np.eye(3), noise_px=0.1)
    >>> d = (X[0, 1] - X[0, 0]) / np.linalg.norm(X[0, 1] - X[0, 0])
    >>> ans.status, bool(np.allclose(ans.directions[0], d, atol=1e-6))
    (['ok'], True)
    """
    p1 = np.asarray(points1, dtype=float)
    p2 = np.asarray(points2, dtype=float)
    ang_min = MIN_PLANE_ANGLE_DEG if min_plane_angle_deg is None else float(min_plane_angle_deg)
    if not (math.isfinite(noise_px) and noise_px >= 0):
        raise InputError(f"noise_px: expected a non-negative number, got {noise_px!r}")
    m = len(p1)
    D = np.full((m, 3), np.nan)
    std = np.full(m, np.nan)
    b95 = np.full(m, np.nan)
    status = ["ok"] * m
    warns: list[list[str]] = [[] for _ in range(m)]
    big = np.any(np.abs(p1) > MAX_COORD_PX, axis=(1, 2)) | np.any(np.abs(p2) > MAX_COORD_PX, axis=(1, 2))
    with np.errstate(all="ignore"):
        ang = interpretation_plane_angle_deg(np.where(big[:, None, None], 0.0, p1), np.where(big[:, None, None], 0.0, p2),
                                             K1, K2, R12)
    for i in range(m):
        if big[i]:
            status[i] = f"a point lies beyond {MAX_COORD_PX:g} px: no direction can be computed"
            continue
        try:
            d = line_direction(p1[i], p2[i], K1, K2, R12, ang_min)
        except StudyError as exc:
            status[i] = str(exc)
            continue
        if not np.all(np.isfinite(d)) or not abs(np.linalg.norm(d) - 1.0) < 1e-6:
            status[i] = "the direction is not finite (degenerate input)"
            continue
        try:
            u = line_direction_uncertainty(p1[i:i + 1], p2[i:i + 1], K1, K2, R12, noise_px, level)
        except StudyError as exc:
            status[i] = f"no uncertainty: {exc}"
            continue
        sd, bd = float(u.std_deg[0]), float(u.bound95_deg[0])
        if not np.isfinite(bd):
            status[i] = "the direction's uncertainty is not finite (degenerate input)"
            continue
        if float(u.snr[0]) < LINE_MIN_SNR:
            status[i] = (f"direction not determined: the interpretation planes are {ang[i]:.2f} deg apart, only "
                         f"{float(u.snr[0]):.1f} times the noise of that separation at {noise_px:g} px (the first-order "
                         f"bound needs {LINE_MIN_SNR:g}: the problem is nearly singular)")
            std[i], b95[i] = sd, bd
            continue
        if bd > LINE_REFUSE_DEG:
            status[i] = (f"direction not determined: its 95 % error bound is {bd:.0f} deg at {noise_px:g} px of point "
                         f"noise (interpretation planes {ang[i]:.2f} deg apart)")
            std[i], b95[i] = sd, bd
            continue
        D[i], std[i], b95[i] = d, sd, bd
        if bd > ANGLE_WARN_DEG:
            warns[i].append(f"direction determined only to +- {bd:.1f} deg (95 %)"
                            + (f": the interpretation planes are {ang[i]:.2f} deg apart" if ang[i] < 10 else ""))
    return AssessedLines(directions=D, status=status, std_deg=std, bound95_deg=b95, plane_angle_deg=ang,
                         warnings=warns, noise_px=float(noise_px))


# ------------------------------------------------------------------------------------------ plane pose
#: Refuse a plane normal whose 95 % error bound exceeds this (deg): the plane is not determined. (Lower than the
#: line's: with a short baseline the bound estimated from noisy points scatters, and answers whose true bound is
#: larger slip under a higher threshold with too small a bound; the coverage study's short_baseline kind.)
PLANE_REFUSE_DEG = 20.0
#: Refuse a plane normal whose weakest direction carries less information than this multiple of the noise's
#: (:func:`study.geometry.uncertainty.plane_normal_uncertainty`'s snr): the near-singular regime, where the first
#: order does not hold (below 5 even the second-order bound covers about half the answers, Monte Carlo of
#: :data:`study.geometry.uncertainty.PLANE_SECOND_ORDER`).
PLANE_MIN_SNR = 5.0


@dataclass
class AssessedPlane:
    """The answer of :func:`assess_plane_pose`: the unit ``normal`` (camera 1), its covariance ``cov`` (3, 3),
    ``std_deg``, ``bound95_deg``, the points whose segment P0->Pi was used (``used``) and left out (``dropped``,
    ``[(index, reason)]``), ``noise_px`` and ``warnings``."""

    normal: np.ndarray
    cov: np.ndarray
    std_deg: float
    bound95_deg: float
    used: list[int]
    dropped: list[tuple[int, str]]
    noise_px: float
    warnings: list[str]


@dataclass
class AssessedCuboid:
    """The answer of :func:`assess_cuboid_pose`: the rotation ``R`` (columns: the cuboid's axes in camera 1), the
    measured edge ``directions`` (3, 3), ``std_deg``, ``bound95_deg`` (of the rotation's error angle), ``noise_px``
    and ``warnings``."""

    R: np.ndarray
    directions: np.ndarray
    std_deg: float
    bound95_deg: float
    noise_px: float
    warnings: list[str]


def _angles(cov: np.ndarray) -> tuple[float, float]:
    return math.degrees(math.sqrt(max(float(np.trace(cov)), 0.0))), math.degrees(float(angle_bound(cov)))


def assess_cuboid_pose(edges1: np.ndarray, edges2: np.ndarray, K1, K2, R12: np.ndarray,
                       noise_px: float = DEFAULT_POSE_NOISE_PX,
                       min_plane_angle_deg: float | None = None) -> AssessedCuboid:
    """The rotation of a cuboid from three of its edges seen by two cameras (Sec. IV-B2), with its uncertainty.

    Parameters
    ----------
    edges1, edges2 : (3, 2, 2) arrays
        Two image points of the edges along the cuboid's x, y and z axes (right-handed) in camera 1 and camera 2
        (px); each edge as a line of :func:`study.geometry.pose.line_direction`.
    K1, K2 : Intrinsics
        The two cameras.
    R12 : (3, 3) array
        The rotation from camera 2 to camera 1.
    noise_px : float
        Point noise per coordinate (px) of the first-order error bars.
    min_plane_angle_deg : float, optional
        Smallest angle between a line's interpretation planes (default
        :data:`study.geometry.pose.MIN_PLANE_ANGLE_DEG`).

    Returns
    -------
    AssessedCuboid
        ``R`` (columns: the cuboid's axes in camera 1), the measured ``directions``, ``std_deg``, ``bound95_deg``
        and ``warnings``.

    References
    ----------
    Xu, Li, Shen, Tan (2006), Sec. IV-B2: a rigid object's pose from three edge directions, each from (30)-(35).

    Examples
    --------
    >>> import numpy as np
    >>> from study import Intrinsics, assess_cuboid_pose
    >>> from study.geometry.camera import project
    >>> K = Intrinsics(2499.9, 2364.1, 367.4, 285.2)
    >>> O = np.array([-100.0, 50.0, 3000.0])                     # a corner of the cuboid, camera-1 frame (mm)
    >>> axes = np.array([[0.8, 0.0, 0.6], [0.0, 1.0, 0.0], [-0.6, 0.0, 0.8]])   # its x, y, z axes (rows)
    >>> ends = np.stack([np.stack([O, O + 300 * a]) for a in axes])            # (3 edges, 2 points, 3)
    >>> e1 = project(ends, K); e2 = project(ends - [400.0, 300.0, 0], K)   # camera 2: 0.5 m away
    >>> ans = assess_cuboid_pose(e1, e2, K, K, np.eye(3), noise_px=0.1)
    >>> bool(np.allclose(ans.R, axes.T, atol=1e-6)), ans.bound95_deg < 5
    (True, True)
    """
    e1, e2 = np.asarray(edges1, dtype=float), np.asarray(edges2, dtype=float)
    if e1.shape != (3, 2, 2) or e2.shape != (3, 2, 2):
        raise InputError(f"edges: expected 3 edges (along the cuboid's x, y and z axes) of 2 points in each image, "
                         f"got shapes {list(e1.shape)} and {list(e2.shape)}")
    if not (math.isfinite(noise_px) and noise_px >= 0):
        raise InputError(f"noise_px: expected a non-negative number, got {noise_px!r}")
    ang = MIN_PLANE_ANGLE_DEG if min_plane_angle_deg is None else float(min_plane_angle_deg)

    def dirs(x):
        return line_direction(x[:3], x[3:], K1, K2, R12, ang)

    def fun(x):
        d = dirs(x)
        return cuboid_rotation(d[0], d[1], d[2])

    x = np.concatenate([e1, e2])
    d = dirs(x)
    R = cuboid_rotation(d[0], d[1], d[2])
    std, b95 = _angles(numeric_cov(fun, x, noise_px, "rotation"))
    if not math.isfinite(b95):
        raise DegenerateGeometryError("edges: the rotation's uncertainty is not finite (degenerate input)")
    if b95 > ROTATION_REFUSE_DEG:  # as camera-pose: an answer the input does not determine is refused
        raise DegenerateGeometryError(f"edges: the cuboid's rotation is not determined: its 95 % error bound is "
                                      f"{b95:.0f} deg at {noise_px:g} px of point noise")
    warns = [f"the rotation is determined only to +- {b95:.1f} deg (95 %)"] if b95 > ANGLE_WARN_DEG else []
    return AssessedCuboid(np.asarray(R, dtype=float), np.asarray(d, dtype=float), std, b95, float(noise_px), warns)


def assess_plane_pose(points1: np.ndarray, points2: np.ndarray, K1, K2, R12: np.ndarray,
                      noise_px: float = DEFAULT_POSE_NOISE_PX, min_plane_angle_deg: float | None = None,
                      level: float = 0.95) -> AssessedPlane:
    """The normal of a plane through k >= 3 points seen by both cameras (Sec. IV-B2), with its uncertainty.

    The estimator is :func:`study.geometry.pose.plane_normal_from_points` (the weighted least squares of the
    segments P0->Pi). A segment whose two points coincide in an image, whose interpretation planes are within
    ``min_plane_angle_deg`` (default none: the weights take care of such segments), or whose coordinates exceed :data:`MAX_COORD_PX`, is left out with a warning naming the
    point; the answer comes from the rest (at least two segments). The uncertainty is the first-order propagation of
    the point noise through the estimator itself (:func:`study.geometry.uncertainty.plane_normal_uncertainty`: every
    image coordinate, so the shared point P0 and each segment's direction uncertainty are in it), its 95 % bound the quantile of the angle; a
    bound above :data:`PLANE_REFUSE_DEG` is refused, one above :data:`ANGLE_WARN_DEG` warned.

    Parameters
    ----------
    points1, points2 : (k, 2) arrays
        The same k >= 3 points of the plane, in the same order, in the images of camera 1 and camera 2 (px).
    K1, K2 : Intrinsics
        The two cameras.
    R12 : (3, 3) array
        The rotation from camera 2 to camera 1 (:func:`study.geometry.pose.relative_rotation`).
    noise_px : float
        Point noise per coordinate (px) of the first-order error bars.
    min_plane_angle_deg : float, optional
        Leave out a segment whose interpretation planes are within this angle (deg); default none: a nearly
        singular segment gets a small weight instead.
    level : float
        Coverage of the reported bound.

    Returns
    -------
    AssessedPlane
        ``normal`` (sign of (P0->P1) x (P0->P2)), ``cov``, ``std_deg``, ``bound95_deg``, ``used`` / ``dropped``
        points and ``warnings`` (points left out, a normal determined only to more than :data:`ANGLE_WARN_DEG`).

    References
    ----------
    Xu, Li, Shen, Tan (2006), Sec. IV-B2: the normal from two lines of the plane, each from (30)-(35).

    Examples
    --------
    >>> import numpy as np
    >>> from study import Intrinsics, assess_plane_pose
    >>> from study.geometry.camera import project
    >>> K = Intrinsics(2499.9, 2364.1, 367.4, 285.2)
    >>> X = np.array([[-200.0, -150, 3000], [250, -100, 3100], [-50, 200, 2900]])  # camera-1 frame, mm
    >>> X2 = X - [500.0, 0, 0]                                                      # camera 2: 0.5 m to the right
    >>> ans = assess_plane_pose(project(X, K), project(X2, K), K, K, np.eye(3), noise_px=0.1)
    >>> n = np.cross(X[1] - X[0], X[2] - X[0]); n /= np.linalg.norm(n)
    >>> bool(np.degrees(np.arccos(ans.normal @ n)) < 1e-6), ans.bound95_deg < 5
    (True, True)
    """
    p1 = np.asarray(points1, dtype=float)
    p2 = np.asarray(points2, dtype=float)
    if p1.ndim != 2 or p1.shape[1:] != (2,) or p1.shape != p2.shape or len(p1) < 3:
        raise InputError(f"points1/points2: expected the same k >= 3 points in both images, got shapes "
                         f"{list(p1.shape)} and {list(p2.shape)}")
    if not (math.isfinite(noise_px) and noise_px >= 0):
        raise InputError(f"noise_px: expected a non-negative number, got {noise_px!r}")
    # no smallest plane angle by default: a segment whose interpretation planes nearly coincide gets a small weight
    # (a cut on the measured angle would keep exactly the segments whose noise made the angle look larger)
    ang_min = 0.0 if min_plane_angle_deg is None else float(min_plane_angle_deg)
    k = len(p1)
    if np.any(np.abs(p1[0]) > MAX_COORD_PX) or np.any(np.abs(p2[0]) > MAX_COORD_PX):
        raise DegenerateGeometryError(f"points[0]: a coordinate lies beyond {MAX_COORD_PX:g} px: no plane can be computed")
    used: list[int] = []
    dropped: list[tuple[int, str]] = []
    for i in range(1, k):
        if np.any(np.abs(p1[i]) > MAX_COORD_PX) or np.any(np.abs(p2[i]) > MAX_COORD_PX):
            dropped.append((i, f"a coordinate lies beyond {MAX_COORD_PX:g} px"))
            continue
        try:
            line_direction(p1[[0, i]], p2[[0, i]], K1, K2, R12, ang_min)
        except StudyError as exc:
            dropped.append((i, str(exc)))
            continue
        used.append(i)
    warnings = [f"point {i} left out (its segment from point 0: {r})" for i, r in dropped]
    if len(used) < 2:
        raise DegenerateGeometryError(
            f"points: only {len(used)} of the {k - 1} segments from point 0 are usable, a plane needs 2"
            + (f" (point {dropped[0][0]}: {dropped[0][1]})" if dropped else ""))
    n, cov, std, b95, snr = plane_normal_uncertainty(p1, p2, K1, K2, R12, float(noise_px), use=used, level=level)
    if not math.isfinite(b95):
        raise DegenerateGeometryError("points: the normal's uncertainty is not finite (degenerate input)")
    if not snr >= PLANE_MIN_SNR:
        raise DegenerateGeometryError(
            f"points: the plane is not determined: its weakest direction carries {max(snr, 0.0):.2g} times the "
            f"information of the noise at {noise_px:g} px (at least {PLANE_MIN_SNR:g} needed; the segments' "
            "interpretation planes nearly coincide: a longer baseline or more points)")
    if b95 > PLANE_REFUSE_DEG:
        raise DegenerateGeometryError(f"points: the plane is not determined: its normal's 95 % error bound is "
                                      f"{b95:.0f} deg at {noise_px:g} px of point noise")
    if b95 > ANGLE_WARN_DEG:
        warnings.append(f"the normal is determined only to +- {b95:.1f} deg (95 %)")
    return AssessedPlane(normal=n, cov=cov, std_deg=std, bound95_deg=b95, used=used, dropped=dropped,
                         noise_px=float(noise_px), warnings=warnings)
