"""Checks of Sec. III's statements that no other study computes, each able to print another number than the paper's.

* :func:`minimal_views` - the minimal view counts of models 1, 3 and 4 (Sec. III, VIII) found by solving the
  paper's stacked equations (19), (21), (17) directly from the views' vanishing points
  (:func:`study.geometry.calibration.screen_views`, which has no count guard): for n = 1, 2, ... views, the
  numerical rank of the stacked system and, at full rank, the recovered intrinsics. The minimal count is the
  smallest n at which every seeded trial has full column rank and recovers the noise-free truth; the count of
  (17) equations at that point is the number the text says resolves u0, h2, h3.
* :func:`perpendicular_groups` - a group of sides perpendicular to the optical axis (n_z = 0, o_z = 0) has its
  vanishing point at infinity (Sec. III, "Discussions").
* :func:`parallelism_and_error` - the parallelism index (18) against the closed form's error over the tilt
  bins of the calibration study ("the smaller Fp is, the more robust (15) will be").
* :func:`metric_free` - the closed forms never use the rectangle's sizes a, b: every view its own unknown
  rectangle (VIII, "without requiring metric knowledge of the target").
* :func:`box_one_view` - the three-parameter model from one view of three groups of orthogonal parallels (VIII):
  the three visible faces of a box, analytic and rendered (:func:`study.world.features.detect_box_faces`).

Every random draw comes from ``default_rng([spec seed, STREAMS[name]])``; the streams are written in the notes.
"""
from __future__ import annotations

import numpy as np
import pandas as pd

from study.errors import DegenerateGeometryError, StudyError
from study.experiments.calibration import TILTS, make_cell, with_tilt
from study.geometry.calibration import calibrate, parallelism_index, screen_views
from study.geometry.camera import Intrinsics, look_at, project_world, rectangle_corners
from study.world.features import detect_box_faces
from study.world.primitives import Box, box_corners
from study.world.render import Renderer
from study.world.sampling import CalibrationSequence
from study.geometry.so3 import cross

#: the random streams of this module (second element of ``default_rng([spec seed, stream])``)
STREAMS = {"minimal_views": 199, "metric_free": 198, "metric_free_sizes": 197, "min_equations": 196, "box_views": 195}
#: relative singular-value threshold of the numerical rank (column-equilibrated systems)
RANK_TOL = 1e-9
#: a recovered intrinsic counts as exact below this relative error (noise-free data, rounding only)
EXACT_REL = 1e-6


def _vps(corners: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Vanishing points (n, 2) of the views' two groups, with no count or conditioning guard."""
    s = screen_views(corners)
    if not np.all(s.vanishing_ok):
        raise DegenerateGeometryError(f"views {np.flatnonzero(~s.vanishing_ok).tolist()}: no finite vanishing point")
    return s.terms.vp_h, s.terms.vp_v


def _rank(A: np.ndarray) -> int:
    if A.size == 0:
        return 0
    cn = np.linalg.norm(A, axis=0)
    sv = np.linalg.svd(A / np.where(cn > 0, cn, 1.0), compute_uv=False)
    return int(np.sum(sv > RANK_TOL * sv[0])) if sv.size and sv[0] > 0 else 0


def _lstsq(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    cn = np.linalg.norm(A, axis=0)
    x = np.linalg.lstsq(A / cn, b, rcond=None)[0]
    return x / cn


def stacked_model4(ph: np.ndarray, pv: np.ndarray, pairs: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(17) for view pairs (i, j), consecutive (i, i+1) unless ``pairs (m, 2)`` are given: rows
    ``[u_i1+u_i2-u_j1-u_j2, v_i1+v_i2-v_j1-v_j2, -(v_i1 v_i2 - v_j1 v_j2)]`` for the unknowns ``[u0, h3, h2]``,
    right-hand side ``u_i1 u_i2 - u_j1 u_j2``."""
    su, sv = ph[:, 0] + pv[:, 0], ph[:, 1] + pv[:, 1]
    puu, pvv = ph[:, 0] * pv[:, 0], ph[:, 1] * pv[:, 1]
    n = len(ph)
    i, j = (np.arange(n - 1), np.arange(1, n)) if pairs is None else (pairs[:, 0], pairs[:, 1])
    A = np.stack([su[i] - su[j], sv[i] - sv[j], -(pvv[i] - pvv[j])], -1)
    return A, puu[i] - puu[j]


def stacked_model3(ph: np.ndarray, pv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(21) for consecutive view pairs: rows ``[u_hv2+u_vv2-u_hv1-u_vv1, v_hv2+v_vv2-v_hv1-v_vv1]`` for
    ``[u0, v0]``, right-hand side ``u_hv2 u_vv2 - u_hv1 u_vv1 + v_hv2 v_vv2 - v_hv1 v_vv1``."""
    su, sv = ph[:, 0] + pv[:, 0], ph[:, 1] + pv[:, 1]
    pp = ph[:, 0] * pv[:, 0] + ph[:, 1] * pv[:, 1]
    A = np.stack([su[1:] - su[:-1], sv[1:] - sv[:-1]], -1)
    return A, pp[1:] - pp[:-1]


def solve_views(corners: np.ndarray, model: int, principal_point: tuple[float, float] | None = None) -> tuple[int, int, np.ndarray | None]:
    """Guard-free solution of model 1 (19), 3 (21)+(19) or 4 (17)+(16)+(15) from ``corners (n, 4, 2)``.

    Returns ``(rank, unknowns, [kx, ky, u0, v0] or None)``: the numerical rank of the stacked linear system and
    its number of unknowns (model 1: one equation (19) per view for ``k^2``); the intrinsics when the rank is full.
    """
    ph, pv = _vps(corners)
    n = len(ph)
    if model == 1:
        u0, v0 = principal_point
        k2 = -((ph[:, 0] - u0) * (pv[:, 0] - u0) + (ph[:, 1] - v0) * (pv[:, 1] - v0))
        r = _rank(np.ones((n, 1)))  # one equation (19) per view for the one unknown k^2
        if r < 1 or not np.all(k2 > 0):
            return r, 1, None
        k = float(np.sqrt(np.mean(k2)))
        return r, 1, np.array([k, k, u0, v0])
    if model == 3:
        A, b = stacked_model3(ph, pv)
        r = _rank(A)
        if r < 2:
            return r, 2, None
        u0, v0 = _lstsq(A, b)
        k2 = -((ph[:, 0] - u0) * (pv[:, 0] - u0) + (ph[:, 1] - v0) * (pv[:, 1] - v0))
        k = float(np.sqrt(np.mean(k2)))
        return r, 2, np.array([k, k, u0, v0])
    A, b = stacked_model4(ph, pv)
    r = _rank(A)
    if r < 3:
        return r, 3, None
    u0, h3, h2 = _lstsq(A, b)
    v0 = h3 / h2
    h1 = -np.mean((ph[:, 0] - u0) * (pv[:, 0] - u0) + h2 * (ph[:, 1] - v0) * (pv[:, 1] - v0))
    kx = float(np.sqrt(h1))
    return r, 3, np.array([kx, kx / np.sqrt(h2), u0, v0])


def minimal_views(seq: CalibrationSequence, seqsq: CalibrationSequence, trials: int = 50, max_views: int = 6) -> tuple[pd.DataFrame, dict]:
    """For each model the smallest n with full rank and exact recovery in every trial (table: one row per model
    and n: trials at full rank, trials exact, the worst relative error at full rank)."""
    rows, vals = [], {}
    rng = np.random.default_rng([seq.seed, STREAMS["minimal_views"]])
    for model, s in ((1, seqsq), (3, seqsq), (4, seq)):
        K = s.camera
        poses = [s.sample(max_views, rng) for _ in range(trials)]
        found = None
        for n in range(1, max_views + 1):
            full = exact = 0
            worst = 0.0
            rank_seen = set()
            for R, t in poses:
                uv = s.project(R[:n], t[:n])
                r, p, est = solve_views(uv, model, (K.u0, K.v0) if model == 1 else None)
                rank_seen.add(r)
                if est is not None:
                    full += 1
                    err = float(np.max(np.abs(est / K.array - 1)))
                    worst = max(worst, err)
                    exact += err < EXACT_REL
            rows.append({"model": model, "camera": s.name, "n_views": n, "unknowns": p, "trials": trials,
                         "ranks": "/".join(str(x) for x in sorted(rank_seen)), "full_rank_trials": full,
                         "exact_trials": exact, "worst_rel_error": worst if full else np.nan,
                         "seed": f"{seq.seed}/{STREAMS['minimal_views']}"})
            if found is None and exact == trials:
                found = n
        prev = [r for r in rows if r["model"] == model and r["n_views"] == (found or 0) - 1]
        at = [r for r in rows if r["model"] == model and r["n_views"] == found][0] if found else None
        note = (f"guard-free (19)/(21)/(17) from the views' vanishing points, {trials} seeded noise-free pose sets "
                f"(default_rng([{seq.seed}, {STREAMS['minimal_views']}])): {found} view(s) give full rank "
                f"{at['ranks'] if at else '-'} of {at['unknowns'] if at else '-'} unknowns and recover the intrinsics "
                f"(worst relative error {at['worst_rel_error']:.1e})" if at else "no view count up to "
                f"{max_views} recovers the intrinsics in every trial")
        if prev:
            note += f"; {found - 1} view(s): rank {prev[0]['ranks']}, {prev[0]['exact_trials']} of {trials} exact"
        vals[f"min_views_model{model}"] = {"value": found if found else -1, "note": note}
        one = [r for r in rows if r["model"] == model and r["n_views"] == 1][0]
        if model != 1:
            continue
        vals["model1_one_view_max_rel_error"] = {
            "value": float(one["worst_rel_error"]) if one["full_rank_trials"] == trials else None,
            "note": f"largest relative error of the intrinsics from ONE noise-free view, model {model}, over {trials} "
                    f"seeded poses ({one['full_rank_trials']} of {trials} at full rank; seed {one['seed']})"}
    eq_rows, eq_vals = min_equations_eq17(seq, poses=trials)
    vals.update(eq_vals)
    return pd.DataFrame(rows + eq_rows), vals


def min_equations_eq17(seq: CalibrationSequence, poses: int = 50, max_equations: int = 6) -> tuple[list[dict], dict]:
    """The smallest number m of (17) equations that resolves its three unknowns u0, h2, h3 (Sec. III): for m = 1,
    2, ... equations, each from its own pair of noise-free views (views 2q and 2q+1, so no equation is a sum of
    others and the count does not follow from the view count: m equations use 2m views), the numerical rank of the
    stack and, at rank 3, whether ``[u0, h3, h2]`` equals the truth ``[u0, v0 (kx/ky)^2, (kx/ky)^2]``. Table rows
    with ``model = "eq17"``."""
    K = seq.camera
    h2 = (K.kx / K.ky) ** 2
    truth = np.array([K.u0, K.v0 * h2, h2])
    rng = np.random.default_rng([seq.seed, STREAMS["min_equations"]])
    disjoint = np.array([(2 * q, 2 * q + 1) for q in range(max_equations)])
    sets = []
    for _ in range(poses):
        R, t = seq.sample(2 * max_equations, rng)
        sets.append((_vps(seq.project(R, t)), disjoint))
    rows, found = [], None
    for m in range(1, max_equations + 1):
        full = exact = 0
        worst, ranks = 0.0, set()
        for (ph, pv), order in sets:
            A, b = stacked_model4(ph, pv, order[:m])
            r = _rank(A)
            ranks.add(r)
            if r == 3:
                full += 1
                err = float(np.max(np.abs(_lstsq(A, b) / truth - 1)))
                worst = max(worst, err)
                exact += err < EXACT_REL
        rows.append({"model": "eq17", "camera": seq.name, "n_views": 2 * m, "equations": m, "unknowns": 3,
                     "trials": poses, "ranks": "/".join(str(x) for x in sorted(ranks)), "full_rank_trials": full,
                     "exact_trials": exact, "worst_rel_error": worst if full else np.nan,
                     "seed": f"{seq.seed}/{STREAMS['min_equations']}"})
        if found is None and exact == poses:
            found = m
    at = [r for r in rows if r["equations"] == found]
    prev = [r for r in rows if r["equations"] == (found or 0) - 1]
    note = (f"(17) equations each from its own pair of noise-free views (m equations from 2m views, no equation a "
            f"combination of others), {poses} seeded sets (default_rng([{seq.seed}, {STREAMS['min_equations']}])): " +
            (f"{found} equations give rank {at[0]['ranks']} and u0, h3, h2 to {at[0]['worst_rel_error']:.1e}"
             if at else f"no count up to {max_equations} resolves u0, h2, h3 in every set") +
            (f"; {found - 1}: rank {prev[0]['ranks']}" if prev else ""))
    return rows, {"min_equations_eq17": {"value": found if found else -1, "note": note}}


def perpendicular_groups(seq: CalibrationSequence) -> dict:
    """|m'31| / |(m'11, m'21)| (and the same for m'32) of groups perpendicular to the optical axis: 0 means the
    vanishing point is at infinity, so (15) has no equation from that group."""
    K, a, b = seq.camera, seq.a, seq.b
    worst = 0.0
    fp = []
    for eye, group in (([0.0, -1500.0, 2500.0], "h"), ([1500.0, 0.0, 2500.0], "v"), ([0.0, 0.0, 3000.0], "hv")):
        R, t = look_at(eye, [0.0, 0.0, 0.0], (0.0, 1.0, 0.0))
        uv = project_world(rectangle_corners(a, b), R, t, K)
        tm = screen_views(uv[None]).terms
        for g in group:
            third = tm.m31p[0] if g == "h" else tm.m32p[0]
            plane = np.hypot(tm.m11p[0], tm.m21p[0]) if g == "h" else np.hypot(tm.m12p[0], tm.m22p[0])
            worst = max(worst, float(abs(third) / plane))
        fp.append(parallelism_index(uv))
    fpm = float(np.min(np.abs(np.array(fp) - 1.0)[np.array(fp) > 0.999]))
    return {"perpendicular_group_vp_third": {
        "value": worst, "note": "largest |m'31|/|(m'11, m'21)| (resp. m'32) of the groups perpendicular to the optical "
        f"axis (n_z = 0, o_z = 0 and a fronto-parallel view, guard-free screen_views): the vanishing point is at "
        f"infinity; their parallelism indices (18) are 1 within {fpm:.1e}"}}


def parallelism_and_error(seq: CalibrationSequence, trials: int = 300, n: int = 12, sigma: float = 0.2) -> tuple[pd.DataFrame, dict]:
    """Mean parallelism index (18) of the views of each tilt bin of the calibration study against the closed form's
    RMS error there (model 4, ``n`` views, ``sigma`` px, the study's own cells: ``make_cell`` with the same codes)."""
    rows = []
    for code, tilt in enumerate(TILTS, start=1):
        cell = make_cell(with_tilt(seq, tilt), n, sigma, trials, tilt_code=code)
        clean = cell.seq.project(cell.R.reshape(-1, 3, 3), cell.t.reshape(-1, 3))
        fp = parallelism_index(clean)  # (T n, 2)
        res = calibrate(cell.uv, 4)
        est = res.array[res.valid]
        K = seq.camera.array
        rel = est / K - 1
        rows.append({"tilt_deg": f"{tilt[0]:g}-{tilt[1]:g}", "mean_fp": float(fp.mean()), "max_fp": float(fp.max()),
                     "rms_rel_kx": float(np.sqrt(np.mean(rel[:, 0] ** 2))),
                     "rms_u0_px": float(np.sqrt(np.mean((est[:, 2] - K[2]) ** 2))),
                     "rms_v0_px": float(np.sqrt(np.mean((est[:, 3] - K[3]) ** 2))),
                     "valid": int(res.valid.sum()), "trials": trials, "n_views": n, "sigma_px": sigma,
                     "seed": cell.seed})
    df = pd.DataFrame(rows)
    rho = _spearman(df.mean_fp.to_numpy(), df.rms_rel_kx.to_numpy())
    rho_pp = _spearman(df.mean_fp.to_numpy(), np.hypot(df.rms_u0_px, df.rms_v0_px).to_numpy())
    vals = {"fp_error_spearman": {
        "value": [round(rho, 4), round(rho_pp, 4)],
        "note": f"Spearman correlations over the {len(df)} tilt bins ({df.tilt_deg.iloc[0]} ... {df.tilt_deg.iloc[-1]} deg) "
        f"of the views' mean parallelism index (18) ({df.mean_fp.max():.4f} ... {df.mean_fp.min():.4f}) with the closed "
        f"form's RMS error of kx ({100 * df.rms_rel_kx.iloc[0]:.1f} ... {100 * df.rms_rel_kx.iloc[-1]:.1f} %) and of the "
        f"principal point ({np.hypot(df.rms_u0_px, df.rms_v0_px).iloc[0]:.0f} ... "
        f"{np.hypot(df.rms_u0_px, df.rms_v0_px).iloc[-1]:.0f} px): model 4, {n} views, {sigma} px, {trials} trials per bin"}}
    return df, vals


def _spearman(x: np.ndarray, y: np.ndarray) -> float:
    rx = np.argsort(np.argsort(x)).astype(float)
    ry = np.argsort(np.argsort(y)).astype(float)
    return float(np.corrcoef(rx, ry)[0, 1])


def metric_free(seq: CalibrationSequence, trials: int = 50, n: int = 8) -> dict:
    """Model 4 from ``n`` noise-free views in which every view shows its own rectangle of random sizes a, b in
    [50, 500] mm (never given to the calibration): the largest relative error of kx, ky, u0, v0."""
    rng = np.random.default_rng([seq.seed, STREAMS["metric_free"]])
    rs = np.random.default_rng([seq.seed, STREAMS["metric_free_sizes"]])
    worst = 0.0
    K = seq.camera
    for _ in range(trials):
        R, t = seq.sample(n, rng)
        ab = rs.uniform(50.0, 500.0, (n, 2))
        uv = np.stack([project_world(rectangle_corners(a, b), Ri, ti, K) for (a, b), Ri, ti in zip(ab, R, t)])
        res = calibrate(uv, 4)
        worst = max(worst, float(np.max(np.abs(res.array / K.array - 1))))
    return {"metric_free_max_rel_error": {
        "value": worst, "note": f"model 4 from {n} noise-free views, each of its own rectangle with a, b ~ U(50, 500) mm "
        f"unknown to the calibration, {trials} seeded trials (default_rng([{seq.seed}, {STREAMS['metric_free']}]) poses, "
        f"[{seq.seed}, {STREAMS['metric_free_sizes']}] sizes): largest relative error of kx, ky, u0, v0"}}


#: the box of :func:`box_one_view`: half a metre away from an isometric view, turned so no axis is special
BOX_SIZE_MM = (220.0, 180.0, 200.0)
BOX_EYE_MM = (1150.0, -1000.0, 1050.0)
BOX_EULER_Z_DEG = 12.0


#: the seeded rendered views of the box (:func:`box_view_poses`): the box's yaw and the eye's azimuth, elevation and
#: distance drawn around the module's view (BOX_EYE_MM, BOX_EULER_Z_DEG), so that its three faces stay visible
BOX_VIEWS = 32
BOX_YAW_DEG = (0.0, 30.0)
BOX_AZIMUTH_JITTER_DEG, BOX_ELEVATION_JITTER_DEG, BOX_DISTANCE_JITTER = 12.0, 8.0, 0.15


def box_faces_truth(K: Intrinsics, yaw_deg: float = BOX_EULER_Z_DEG,
                    eye_mm: tuple[float, float, float] | np.ndarray = BOX_EYE_MM) -> tuple[np.ndarray, np.ndarray, np.ndarray, object]:
    """The visible faces of the module's box (yawed by ``yaw_deg``) seen from ``eye_mm`` in a camera ``K`` (exact
    corners ``(f, 4, 2)``), R, t, and the :class:`study.world.primitives.Box` for the renderer."""
    c, s = np.cos(np.radians(yaw_deg)), np.sin(np.radians(yaw_deg))
    Rb = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    box = Box(Rb, [0.0, 0.0, 0.0], list(BOX_SIZE_MM), color=(0.3, 0.5, 0.9))
    eye = np.asarray(eye_mm, dtype=float)
    R, t = look_at(tuple(eye), [0.0, 0.0, 0.0], up=(0.0, 0.0, 1.0))
    C = box_corners(box.size) @ Rb.T
    faces = ([4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7], [0, 3, 2, 1])
    vis = []
    for f in faces:
        P = C[list(f)]
        nrm = cross(P[1] - P[0], P[3] - P[0])
        if (eye - P.mean(0)) @ nrm > 0:
            vis.append(project_world(P, R, t, K))
    return np.array(vis), R, t, box


def box_view_poses(seed: int, n: int = BOX_VIEWS) -> list[tuple[float, np.ndarray]]:
    """``n`` seeded ``(yaw_deg, eye_mm)`` views of the box (stream ``box_views``): yaw uniform in
    :data:`BOX_YAW_DEG`, the eye's azimuth and elevation within the jitters of the module's eye, its distance within
    +- :data:`BOX_DISTANCE_JITTER`."""
    rng = np.random.default_rng([seed, STREAMS["box_views"]])
    e = np.asarray(BOX_EYE_MM, dtype=float)
    dist = float(np.linalg.norm(e))
    az0, el0 = np.arctan2(e[1], e[0]), np.arcsin(e[2] / dist)
    out = []
    for _ in range(n):
        yaw = float(rng.uniform(*BOX_YAW_DEG))
        az = az0 + np.radians(rng.uniform(-BOX_AZIMUTH_JITTER_DEG, BOX_AZIMUTH_JITTER_DEG))
        el = el0 + np.radians(rng.uniform(-BOX_ELEVATION_JITTER_DEG, BOX_ELEVATION_JITTER_DEG))
        d = dist * (1.0 + rng.uniform(-BOX_DISTANCE_JITTER, BOX_DISTANCE_JITTER))
        out.append((yaw, d * np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])))
    return out


def box_one_view(K: Intrinsics, render: bool = True, seed: int = 0, views: int = BOX_VIEWS) -> tuple[pd.DataFrame, dict]:
    """Model 3 (k, u0, v0) from ONE view of a box: its three visible faces are three rectangles whose sides fall in
    three orthogonal groups, so (20) gives one equation per face and (21) is solved from the single view. Noise-free
    corners (exact projections, guard-free rank) and, with ``render``, the faces detected in each of ``views``
    rendered images of seeded views (:func:`box_view_poses` with ``seed``): each one view calibrated on its own; a
    view whose faces are not all found or whose calibration fails counts as a failure (an infinite error)."""
    uv, R, t, box = box_faces_truth(K)
    r, p, est = solve_views(uv, 3)
    rows = [{"source": "analytic", "view": -1, "seed": "", "yaw_deg": BOX_EULER_Z_DEG, "faces": len(uv), "rank": r,
             "unknowns": p,
             **dict(zip(("k_rel_err", "u0_err_px", "v0_err_px"),
                        (est[0] / K.kx - 1, est[2] - K.u0, est[3] - K.v0) if est is not None else (np.nan,) * 3))}]
    vals = {"box_one_view_max_rel_error": {
        "value": float(np.max(np.abs(est / K.array - 1))) if est is not None else None,
        "note": f"one view of a {BOX_SIZE_MM[0]:g} x {BOX_SIZE_MM[1]:g} x {BOX_SIZE_MM[2]:g} mm box (three orthogonal "
        f"groups): its {len(uv)} visible faces give (21) of rank {r} of {p} unknowns (u0, v0) and (19) for k; the "
        f"largest relative error of k, u0, v0, noise free"}}
    if len(uv) == 3:
        r2, _, _ = solve_views(uv[:2], 3)
        vals["box_one_view_max_rel_error"]["note"] += f" (two of the faces: rank {r2})"
    if render:
        k_err, pp_err = [], []
        with Renderer((768, 576)) as rd:
            for i, (yaw, eye) in enumerate(box_view_poses(seed, views)):
                _, Rv, tv, bx = box_faces_truth(K, yaw, eye)
                fr = rd.render([bx], K, Rv, tv)
                row = {"source": "rendered", "view": i, "seed": f"{seed}/{STREAMS['box_views']}", "yaw_deg": yaw,
                       "eye_x_mm": eye[0], "eye_y_mm": eye[1], "eye_z_mm": eye[2], "faces": 0, "rank": 2, "unknowns": 2,
                       "k_rel_err": np.nan, "u0_err_px": np.nan, "v0_err_px": np.nan}
                try:
                    faces = detect_box_faces(fr.rgb, bx.color)
                    row["faces"] = len(faces)
                    if len(faces) < 3:
                        raise DegenerateGeometryError(f"{len(faces)} faces found")
                    res = calibrate(np.array([f["corners"] for f in faces]), 3)
                    row.update(k_rel_err=res.kx / K.kx - 1, u0_err_px=res.u0 - K.u0, v0_err_px=res.v0 - K.v0)
                    k_err.append(abs(res.kx / K.kx - 1) * 100)
                    pp_err.append(float(np.hypot(res.u0 - K.u0, res.v0 - K.v0)))
                except StudyError as e:
                    row["failure"] = str(e).splitlines()[0][:120]
                    k_err.append(np.inf)
                    pp_err.append(np.inf)
                rows.append(row)
        k_err, pp_err = np.array(k_err), np.array(pp_err)
        failed = int(np.sum(~np.isfinite(k_err)))
        base = (f"model 3 from the box faces detected in each of {views} rendered 768 x 576 images (square-pixel C1) of "
                f"seeded views (yaw {BOX_YAW_DEG[0]:g}-{BOX_YAW_DEG[1]:g} deg, eye within +-{BOX_AZIMUTH_JITTER_DEG:g} deg "
                f"azimuth, +-{BOX_ELEVATION_JITTER_DEG:g} deg elevation, +-{BOX_DISTANCE_JITTER:.0%} distance; seed "
                f"{seed}/{STREAMS['box_views']}), one view each; {failed} failed (counted as infinite errors)")
        for name, e, unit in (("k_err_pct", k_err, "|k error| (%)"), ("pp_err_px", pp_err, "principal-point error (px)")):
            fin = e[np.isfinite(e)]
            med = float(np.median(e))
            vals[f"box_rendered_{name}_p90"] = {
                "value": round(float(np.percentile(e, 90)), 4) if np.isfinite(np.percentile(e, 90)) else None,
                "note": f"90th percentile of the {unit}: {base}; median {med:.3g}, largest finite "
                        f"{float(fin.max()) if fin.size else float('nan'):.3g}"}
            vals[f"box_rendered_{name}_median"] = {"value": round(med, 4), "note": f"median {unit}: {base}"}
        vals["box_rendered_failed"] = {"value": failed, "note": f"views whose calibration failed: {base}"}
    return pd.DataFrame(rows), vals


def calibration_claims(c1: CalibrationSequence, c1sq: CalibrationSequence, render: bool = True) -> tuple[dict[str, pd.DataFrame], dict]:
    """Every check of this module: ``({table name: DataFrame}, values)``."""
    mv, vals = minimal_views(c1, c1sq)
    vals.update(perpendicular_groups(c1))
    fp, v = parallelism_and_error(c1)
    vals.update(v)
    vals.update(metric_free(c1))
    box, v = box_one_view(c1sq.camera, render=render, seed=c1sq.seed)
    vals.update(v)
    return {"claims_minimal_views": mv, "claims_parallelism": fp, "claims_box_one_view": box}, vals


__all__ = ["minimal_views", "perpendicular_groups", "parallelism_and_error", "metric_free", "box_one_view", "box_view_poses",
           "calibration_claims", "solve_views", "stacked_model3", "stacked_model4"]
