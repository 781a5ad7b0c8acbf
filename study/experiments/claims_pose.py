"""Checks of Sec. IV-VI's statements that no other study computes, each able to print another number than the paper's.

* :func:`lines_per_group` - "at least two lines in each group" (IV-A): the numerical rank of (28) built from 1, 2, 3
  image lines of a group, and whether (29) then recovers the world axis.
* :func:`plane_and_cuboid_chain` - plane normal and cuboid pose (IV-B2) end to end through the two cameras, camera 2
  seeing other points of each line than camera 1 (no point correspondence), noise free.
* :func:`case2_special_case` - "Case 2 ... the errors will reach the maximum values" (VI-A), on random lines of a rig
  with ``1R2 = I`` (the text's special case): the fraction of lines whose (55) coefficient signs are the Case 2
  pattern.
* :func:`worked_example_exact` - Case 1 (58) and the "maximum errors" (59) of the VI-A example, against the exact
  (non-linear) change of (49)/(56) instead of the first-order one.
* :func:`correlated_band_deg` - VII-B: "the two equations, (32) and (34), were linearly correlated": the plane angle
  that the feature noise makes indistinguishable from 0 (measured), fixed before any direction error is looked at.
* :func:`moving_camera_cure` - VII-B: "with the active pose adjustment of the cameras, this problem could be solved":
  lines whose (32), (34) are correlated, before and after translating camera 2 (``1R2`` unchanged) off camera 1's
  interpretation plane.
* :func:`offset_compensation_printed` - (41) as printed against the position it is meant to keep.

Every random draw comes from ``default_rng([spec seed, STREAMS[name]])``; the streams are written in the notes.
"""
from __future__ import annotations

import itertools

import numpy as np
import pandas as pd

from study import control as ctl
from study.geometry import sensitivity as sens
from study.geometry.camera import C1, C2, Intrinsics, back_project, project_world
from study.geometry.pose import cuboid_rotation, interpretation_plane_angle_deg, line_direction
from study.geometry.so3 import angle_between_deg, angle_deg, axis_angle, cross, rot
from study.experiments.pose import sample_parallels
from study.world.primitives import box_corners
from study.world.rig import Rig
from study.world.workcell import ExperimentSpec

STREAMS = {"lines_per_group": 301, "plane": 302, "case2_lines": 303, "cure_lines": 304, "cure_noise": 305,
           "cure_band": 306}
EXACT_DEG = 1e-6


def _rank(A: np.ndarray, tol: float = 1e-9) -> int:
    sv = np.linalg.svd(A, compute_uv=False)
    return int(np.sum(sv > tol * sv[0])) if sv.size and sv[0] > 0 else 0


# -------------------------------------------------------------------------------------------- IV-A
def axis_from_lines(lines: np.ndarray, K: Intrinsics) -> tuple[int, np.ndarray | None]:
    """(28)-(29) for one group of image lines ``(k, 2, 2)``: the rank of M and, at rank 2, the unit axis
    ``[1, n'_wy, n'_wz] / norm`` (assuming ``n_wx != 0`` as the text does)."""
    p = back_project(lines, K)  # (k, 2, 3): [x', y', 1]
    xi, yi, xj, yj = p[:, 0, 0], p[:, 0, 1], p[:, 1, 0], p[:, 1, 1]
    M = np.stack([xj - xi, xi * yj - xj * yi], -1)
    L = yj - yi
    r = _rank(M)
    if r < 2:
        return r, None
    N = np.linalg.solve(M.T @ M, M.T @ L)  # (29)
    n = np.array([1.0, N[0], N[1]])
    return r, n / np.linalg.norm(n)


def lines_per_group(rig: Rig, rectangles: int = 50) -> tuple[pd.DataFrame, dict]:
    """Smallest number of lines per group at which (28) has full rank and (29) gives the exact axes, noise free."""
    rng = np.random.default_rng([rig.seed, STREAMS["lines_per_group"]])
    _, x1, y1, _, _, R1w, _ = sample_parallels(rig, 3, rectangles, rng)
    K1 = rig.cameras[0].intrinsics
    rows, found = [], None
    for m in (1, 2, 3):
        full, exact, worst = 0, 0, 0.0
        for i in range(len(R1w)):
            for group, axis in ((x1[i, :m], R1w[i][:, 0]), (y1[i, :m], R1w[i][:, 1])):
                r, n = axis_from_lines(group, K1)
                if n is not None:
                    full += 1
                    e = float(min(angle_between_deg(n, axis), angle_between_deg(-n, axis)))
                    worst = max(worst, e)
                    exact += e < EXACT_DEG
        rows.append({"lines_per_group": m, "groups": 2 * len(R1w), "full_rank": full, "exact": exact,
                     "worst_axis_error_deg": worst if full else np.nan, "seed": f"{rig.seed}/{STREAMS['lines_per_group']}"})
        if found is None and exact == 2 * len(R1w):
            found = m
    df = pd.DataFrame(rows)
    one = df.iloc[0]
    return df, {"min_lines_per_group": {
        "value": found or -1,
        "note": f"(28) from the image lines of each group of {len(R1w)} seeded noise-free rectangles of "
        f"scenes/{rig.name}.toml (default_rng([{rig.seed}, {STREAMS['lines_per_group']}])), no count guard: one line "
        f"gives rank 1 ({int(one.full_rank)} of {int(one.groups)} groups at full rank), {found} lines give rank 2 and "
        f"(29) recovers the axes to {df.iloc[(found or 1) - 1].worst_axis_error_deg:.1e} deg"}}


# -------------------------------------------------------------------------------------------- IV-B2
def _unmatched(rig: Rig, A: np.ndarray, B: np.ndarray, f1=(0.0, 1.0), f2=(0.25, 0.8)) -> tuple[np.ndarray, np.ndarray]:
    """Image points of segments A -> B (..., 3): camera 1 at fractions ``f1``, camera 2 at the other fractions ``f2``."""
    P1 = np.stack([A + f * (B - A) for f in f1], -2)
    P2 = np.stack([A + f * (B - A) for f in f2], -2)
    return rig.view(P1, 1)[0], rig.view(P2, 2)[0]


def plane_and_cuboid_chain(rig: Rig) -> dict:
    """Plane normal from three points and the cuboid pose from three edges, both through :func:`line_direction`
    with unmatched points (camera 2 sees other points of every line), against the truth, noise free."""
    K1, K2, R12, Rc1 = rig.cameras[0].intrinsics, rig.cameras[1].intrinsics, rig.R_12, rig.cameras[0].R
    Rp = rot(np.array([1.0, 0.0, 0.0]), np.radians(35.0)) @ rot(np.array([0.0, 1.0, 0.0]), np.radians(-25.0))
    P = np.array([[0, 0, 0], [150, 0, 0], [20, 110, 0], [90, 140, 0]], float) @ Rp.T + rig.target
    n_true = Rc1 @ Rp[:, 2]
    vals = {}
    ranks, errs, found = {}, {}, None
    for k in (2, 3, 4):  # k plane points, the lines through each pair of them
        pairs = list(itertools.combinations(range(k), 2))
        A = np.stack([P[i] for i, _ in pairs])
        B = np.stack([P[j] for _, j in pairs])
        p1, p2 = _unmatched(rig, A, B)
        D = line_direction(p1, p2, K1, K2, R12)
        ranks[k] = _rank(D)
        if ranks[k] >= 2:
            n = np.linalg.svd(D)[2][-1]  # the direction orthogonal to every measured one: the plane's normal
            errs[k] = float(min(angle_between_deg(n, n_true), angle_between_deg(-n, n_true)))
            if found is None and errs[k] < EXACT_DEG:
                found = k
    vals["plane_chain_min_points"] = {
        "value": found or -1,
        "note": f"plane points, the lines through each pair measured from unmatched points (camera 2 at other "
        f"fractions of each segment): 2 points give rank {ranks[2]}, 3 give rank {ranks[3]} (normal to "
        f"{errs.get(3, float('nan')):.1e} deg), 4 give rank {ranks[4]}; the smallest number with the exact normal"}
    vals["plane_chain_normal_error_deg"] = {
        "value": errs.get(3),
        "note": f"the plane's normal from three points (the direction orthogonal to the three measured directions "
        f"P0P1, P0P2, P1P2, rank {ranks[3]}), each from unmatched points in C1 and C2, noise free: error against the "
        f"true normal"}
    vals["plane_chain_independent_vectors"] = {
        "value": ranks[3], "note": "numerical rank of the three directions P0P1, P0P2, P1P2 measured from unmatched points"}
    # a 160 x 100 x 120 mm box at the rig's target, turned so that no edge is parallel to an image axis
    box_R = rot(np.array([0.0, 0.0, 1.0]), np.radians(25.0)) @ rot(np.array([1.0, 0.0, 0.0]), np.radians(-60.0))
    C = box_corners([160.0, 100.0, 120.0]) @ box_R.T + rig.target
    # box_corners: bottom face counter-clockwise from (-,-): edges 0->1 (+x), 1->2 (+y), 0->4 (+z)
    A = C[[0, 1, 0]]
    B = C[[1, 2, 4]]
    p1, p2 = _unmatched(rig, A, B, (0.1, 0.6), (0.3, 0.95))
    D = line_direction(p1, p2, K1, K2, R12)
    E = cuboid_rotation(D[0], D[1], D[2])
    truth = Rc1 @ box_R
    e3 = float(angle_deg(E, truth))
    E2 = cuboid_rotation(D[0], D[1], cross(D[0], D[1]))
    e2 = float(angle_deg(E2, truth))
    vals["cuboid_chain_error_deg"] = {
        "value": e3, "note": f"cuboid pose from three edges of a 160 x 100 x 120 mm box at scenes/{rig.name}.toml's target, each direction from "
        f"unmatched points in C1 and C2 (Sec. IV-B1), then cuboid_rotation: rotation error vs the true box axes; "
        f"two edges and their vector product give {e2:.1e} deg"}
    return vals


# -------------------------------------------------------------------------------------------- VI-A
def identity_rig_lines(n: int, seed: int, baseline_mm: float = 250.0, K1: Intrinsics = C1,
                       K2: Intrinsics = C2) -> tuple[np.ndarray, np.ndarray]:
    """Random segments seen by two cameras with the same orientation (``1R2 = I``), camera 2 ``baseline_mm`` to the
    right: image points ``(m, 2, 2)`` in each (camera 2 at other points of the line), both inside 768 x 576, plane
    angle > 2 deg."""
    rng = np.random.default_rng([seed, STREAMS["case2_lines"]])
    c = rng.uniform([-50.0, -150.0, 1800.0], [300.0, 150.0, 2400.0], (8 * n, 3))
    d = rng.normal(size=(8 * n, 3))
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    L = rng.uniform(150.0, 300.0, 8 * n)
    A, B = c - 0.5 * L[:, None] * d, c + 0.5 * L[:, None] * d
    t2 = np.array([-baseline_mm, 0.0, 0.0])
    p1 = project_world(np.stack([A, B], 1), np.eye(3), np.zeros(3), K1)
    p2 = project_world(np.stack([A + 0.2 * (B - A), A + 0.85 * (B - A)], 1), np.eye(3), t2, K2)
    inside = lambda p: np.all((p[..., 0] > 5) & (p[..., 0] < 762) & (p[..., 1] > 5) & (p[..., 1] < 570), -1)  # noqa: E731
    ok = inside(p1) & inside(p2)
    ok &= interpretation_plane_angle_deg(p1, p2, K1, K2, np.eye(3)) > 2.0
    idx = np.flatnonzero(ok)[:n]
    return p1[idx], p2[idx]


def case2_special_case(n: int = 500, seed: int = 20060502) -> dict:
    """Fraction of lines (1R2 = I rig) for which a Case 2 sign pattern is the maximum of both |dLx| and |dLy| under
    (55): the signs of the (55) coefficients of dLx, and those of dLy, are +-a Case 2 pattern
    ``(e_u, e_v, -e_u, -e_v, -e_u, -e_v, e_u, e_v)`` (e_u and e_v of either sign)."""
    p1, p2 = identity_rig_lines(n, seed)
    J = sens.approx_coefficients(p1, p2, C1, C2, C1.kx)  # (m, 2, 8)
    pats = [np.array([eu, ev, -eu, -ev, -eu, -ev, eu, ev]) for eu, ev in ((1.0, 1.0), (1.0, -1.0))]
    both = np.ones(len(p1), bool)
    each = []
    for row in (0, 1):
        s = np.sign(J[:, row])
        hit = np.zeros(len(p1), bool)
        for pat in pats:
            hit |= np.all(s == pat, -1) | np.all(s == -pat, -1)
        each.append(float(hit.mean()))
        both &= hit
    return {"case2_max_fraction_special_case": {
        "value": round(float(both.mean()), 4),
        "note": f"{len(p1)} random lines seen by two cameras with 1R2 = I (C2 250 mm to the right of C1, seed "
        f"[{seed}, {STREAMS['case2_lines']}]): a Case 2 pattern (e_u, e_v of either sign) is the sign pattern of the "
        f"(55) coefficients, so the linearized maximum, of dLx for {each[0]:.0%}, of dLy for {each[1]:.0%} and of both "
        f"for {both.mean():.0%} of the lines"}}


def _example_L(P1: np.ndarray, P2: np.ndarray, K1: Intrinsics, K2: Intrinsics) -> tuple[float, float, np.ndarray]:
    a, b = sens.line_coefficients(P1, P2, K1, K2)
    Lx, Ly = sens.line_ratios(a, b)
    return float(Lx), float(Ly), sens.direction_from_ratios(Lx, Ly)


def worked_example_exact() -> dict:
    """(58) and (59) of the VI-A example against the exact change of (49) and (56)."""
    P1, P2 = sens.EXAMPLE_POINTS1, sens.EXAMPLE_POINTS2
    vals = {}
    # Case 1: every coordinate + e_uv = 1 px, k = 1000 for both cameras (principal points of C1, C2)
    K1k = Intrinsics(1000.0, 1000.0, C1.u0, C1.v0)
    K2k = Intrinsics(1000.0, 1000.0, C2.u0, C2.v0)
    Lx, Ly, _ = _example_L(P1, P2, K1k, K2k)
    Lx1, Ly1, _ = _example_L(P1 + 1.0, P2 + 1.0, K1k, K2k)
    vals["eq58_exact_dL"] = {"value": [Lx1 - Lx, Ly1 - Ly],
                             "note": "exact change of (49) when all eight coordinates of the VI-A points move by e_uv = 1 px "
                             "(Case 1), k = 1000 for both cameras, 1R2 = I; (58) gives e_uv/k = 0.001 for both"}
    # (59): the maximum over every sign pattern of +-0.1 px on the eight coordinates, exact
    Lx0, Ly0, L0 = _example_L(P1, P2, C1, C2)
    best = np.zeros(5)
    for signs in itertools.product((-1.0, 1.0), repeat=8):
        d = 0.1 * np.array(signs).reshape(2, 2, 2)
        lx, ly, L = _example_L(P1 + d[0], P2 + d[1], C1, C2)
        best = np.maximum(best, np.abs([lx - Lx0, ly - Ly0, *(L - L0)]))
    vals["eq59_exact_max_dL"] = {
        "value": [float(x) for x in best[:2]],
        "note": "largest exact |change| of Lx, Ly of (49) over the 256 sign patterns of +-0.1 px on the eight "
        "coordinates of the VI-A example (C1, C2, 1R2 = I); (59) gives 0.3064, 0.1053 (first order, Case 2)"}
    vals["eq59_exact_max_dL12"] = {
        "value": [float(x) for x in best[2:]],
        "note": "largest exact |change| of 1L12x, 1L12y, 1L12z of (56) over the same 256 patterns; (57) with (59) gives "
        "0.0180, 0.0048, 0.0445"}
    for j, c in enumerate("xyz"):  # one value per component, for claims that judge them beside other scalars
        vals[f"eq59_exact_max_dL12{c}"] = {
            "value": float(best[2 + j]),
            "note": f"largest exact |change| of 1L12{c} of (56) over the same 256 patterns (an element of eq59_exact_max_dL12)"}
    return vals


# -------------------------------------------------------------------------------------------- VII-B
def _reaim(R: np.ndarray, old_centre: np.ndarray, new_centre: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Camera rotation after moving from ``old_centre`` to ``new_centre``: turned by the smallest rotation that keeps
    its optical axis on ``target``."""
    a = (target - old_centre) / np.linalg.norm(target - old_centre)
    b = (target - new_centre) / np.linalg.norm(target - new_centre)
    ax = cross(a, b)
    s = np.linalg.norm(ax)
    if s < 1e-15:
        return R
    dR = rot(ax / s, np.arctan2(s, a @ b))  # world a -> world b
    return R @ dR.T


#: (32) and (34) are "linearly correlated" when the angle between the two interpretation planes cannot be told from 0
#: at the study's own feature noise: within BAND_Z standard deviations of the measured plane angle (the two-sided 5 %
#: test of "the planes differ"), that sd measured from BAND_DRAWS seeded noise draws on the same lines (the median
#: over the lines of each line's sd). Fixed before the direction errors are looked at; not the library's 0.5 deg
#: refusal threshold (MIN_PLANE_ANGLE_DEG), which is a guard, not a measurement
BAND_Z, BAND_DRAWS = 1.96, 64


def _cure_lines(rig: Rig, samples: int) -> tuple[np.ndarray, ...]:
    """The random lines of :func:`moving_camera_cure` (stream ``cure_lines``): end points A, B, camera 2's points X2,
    the two images p1, p2, the in-view mask and the true plane angle (deg)."""
    s = rig.studies["lines"]
    rng = np.random.default_rng([rig.seed, STREAMS["cure_lines"]])
    lo, hi = np.asarray(s["center_min_mm"], float), np.asarray(s["center_max_mm"], float)
    c = rng.uniform(lo, hi, (samples, 3))
    d = rng.normal(size=(samples, 3))
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    L = rng.uniform(150.0, 300.0, samples)
    A, B = c - 0.5 * L[:, None] * d, c + 0.5 * L[:, None] * d
    cam1, cam2 = rig.cameras[0], rig.cameras[1]
    K1, K2, R12 = cam1.intrinsics, cam2.intrinsics, rig.R_12
    X1 = np.stack([A, B], 1)
    X2 = np.stack([A + 0.2 * (B - A), A + 0.8 * (B - A)], 1)
    p1, ok1 = rig.view(X1, 1)
    p2, ok2 = rig.view(X2, 2)
    ok = ok1.all(-1) & ok2.all(-1)
    ang = interpretation_plane_angle_deg(p1, p2, K1, K2, R12)
    return A, B, X1, X2, p1, p2, ok, ang


def correlated_band_deg(rig: Rig, sigma: float = 0.2, samples: int = 6000, draws: int = BAND_DRAWS) -> tuple[float, float]:
    """``(band, sd)``: :data:`BAND_Z` times ``sd``, the median over the in-view lines of :func:`moving_camera_cure`
    of the standard deviation of their measured interpretation-plane angle at ``sigma`` px (``draws`` seeded draws,
    stream ``cure_band``). Planes closer than the band cannot be told apart at that noise: (32) and (34) are
    correlated within the measurement."""
    _, _, _, _, p1, p2, ok, _ = _cure_lines(rig, samples)
    cam1, cam2 = rig.cameras[0], rig.cameras[1]
    rng = np.random.default_rng([rig.seed, STREAMS["cure_band"]])
    q1, q2 = p1[ok], p2[ok]
    meas = np.stack([interpretation_plane_angle_deg(q1 + rng.normal(0.0, sigma, q1.shape),
                                                    q2 + rng.normal(0.0, sigma, q2.shape),
                                                    cam1.intrinsics, cam2.intrinsics, rig.R_12) for _ in range(draws)])
    sd = float(np.median(meas.std(axis=0, ddof=1)))
    return BAND_Z * sd, sd


def moving_camera_cure(rig: Rig, shift_mm: float = 250.0, sigma: float = 0.2, trials: int = 100,
                       samples: int = 6000, band_deg: float | None = None) -> tuple[pd.DataFrame, dict]:
    """Lines whose two interpretation planes are within ``band_deg`` ((32) and (34) correlated; default
    :func:`correlated_band_deg` at ``sigma``), before and after camera 2 is moved by ``shift_mm`` along the normal of
    camera 1's interpretation plane and turned back onto the rig's target (the new ``1R2`` taken as known: Sec. IV-A
    re-determines it from a rectangle). Direction error at ``sigma`` px (median over ``trials`` noise draws) per
    line."""
    if band_deg is None:
        band_deg, _ = correlated_band_deg(rig, sigma, samples)
    A, B, X1, X2, p1, p2, ok, ang = _cure_lines(rig, samples)
    cam1, cam2 = rig.cameras[0], rig.cameras[1]
    K1, K2, R12 = cam1.intrinsics, cam2.intrinsics, rig.R_12
    sel = np.flatnonzero(ok & (ang < band_deg))
    # camera 1's interpretation plane normal, in the rig frame
    nrm = cross(A[sel] - cam1.center, B[sel] - cam1.center)
    nrm /= np.linalg.norm(nrm, axis=-1, keepdims=True)
    noise = np.random.default_rng([rig.seed, STREAMS["cure_noise"]])
    W, H = rig.image_size
    rows = []
    for k, i in enumerate(sel):
        ctr2 = cam2.center + shift_mm * nrm[k]
        R2m = _reaim(cam2.R, cam2.center, ctr2, rig.target)
        R12m = cam1.R @ R2m.T
        p2m = project_world(X2[i], R2m, -R2m @ ctr2, K2)
        seen = bool(np.all((p2m >= 5) & (p2m <= [W - 6, H - 6])))
        ang2 = float(interpretation_plane_angle_deg(p1[i], p2m, K1, K2, R12m))
        truth = (B[i] - A[i]) @ cam1.R.T
        truth /= np.linalg.norm(truth)
        errs = []
        for q2, r12 in ((p2[i], R12), (p2m, R12m)):
            e1 = noise.normal(0.0, sigma, (trials, 2, 2))
            e2 = noise.normal(0.0, sigma, (trials, 2, 2))
            Ld = line_direction(p1[i] + e1, q2 + e2, K1, K2, r12, min_plane_angle_deg=0.0)
            errs.append(float(np.median(angle_between_deg(Ld, truth))))
        rows.append({"line": int(i), "plane_angle_deg": float(ang[i]), "plane_angle_moved_deg": ang2, "seen_moved": seen,
                     "median_err_deg": errs[0], "median_err_moved_deg": errs[1]})
    df = pd.DataFrame(rows)
    df.insert(0, "seed", f"{rig.seed}/{STREAMS['cure_lines']}/{STREAMS['cure_noise']}")
    seen = df[df.seen_moved]
    solved = float((seen.median_err_moved_deg <= 1.0).mean()) if len(seen) else float("nan")
    before = float((df.median_err_deg <= 1.0).mean()) if len(df) else float("nan")
    n_ok = int(ok.sum())
    within = f"within {band_deg:.3f} deg (the band of correlated_band_deg)"
    return df, {"correlated_lines_frac": {
        "value": round(len(df) / max(n_ok, 1), 5),
        "note": f"{len(df)} of {n_ok} random lines of scenes/{rig.name}.toml (stream {STREAMS['cure_lines']}) have "
        f"interpretation planes {within}; {int(np.sum(ok & (ang < 0.5)))} within the library's 0.5 deg guard"},
        "correlated_lines_median_err_deg": {
        "value": round(float(df.median_err_deg.median()), 3),
        "note": f"median over the {len(df)} lines with correlated (32), (34) (planes {within}) of their median "
        f"direction error at {sigma} px, (30)-(35) with no plane-angle check"}, "cure_moved_camera_solved_frac": {
        "value": round(solved, 4),
        "note": f"{len(df)} of {n_ok} random lines of scenes/{rig.name}.toml have interpretation planes {within}; "
        f"with camera 2 moved {shift_mm:g} mm off camera 1's plane and re-aimed at the target, the new 1R2 taken as known ({len(seen)} still in view) the planes "
        f"are {seen.plane_angle_moved_deg.median():.1f} deg apart (median) and {solved:.0%} of them give the direction "
        f"within 1 deg at {sigma} px (median of {trials} draws; {before:.0%} before the move, median error "
        f"{df.median_err_deg.median():.1f} deg before, {seen.median_err_moved_deg.median():.2f} deg after)"}}


def offset_compensation_printed(spec: ExperimentSpec) -> dict:
    """How far (41) as printed moves the end effector during the first pose adjustment of Experiment ``spec`` (the
    text: "the position of the end effector is assumed to be fixed during the pose adjustment"), under both ways
    (47) can be composed with the measured pose, and how far the form used moves it."""
    H = spec.start_H
    R_em, T_em = H[:3, :3], H[:3, 3]
    R_rea = ctl.pose_error(ctl.R_1R_ALIGNED, ctl.R_1R_ALIGNED @ spec.scene.desired_R, R_em)
    R_ec = ctl.step_rotation(R_rea, spec.control.k_theta)
    printed = -R_ec @ T_em
    left = R_ec @ T_em + printed           # H_ec H_em (the robot's convention, W_r)
    right = T_em + R_em @ printed           # H_em H_ec (in the tool frame)
    used = R_ec @ T_em + ctl.offset_compensation(R_ec, T_em)
    _, th = axis_angle(R_ec)
    return {"eq41_printed_drift_mm": {
        "value": round(float(np.linalg.norm(left - T_em)), 3),
        "note": f"Experiment {spec.number}'s first pose adjustment ({np.degrees(th):.1f} deg at rT_em = "
        f"[{T_em[0]:.0f}, {T_em[1]:.0f}, {T_em[2]:.0f}] mm): with (41) as printed, rT_e1 = -rR_ec rT_em, the end "
        f"effector moves by {np.linalg.norm(left - T_em):.0f} mm when (47) acts in W_r (to the robot's base) and by "
        f"{np.linalg.norm(right - T_em):.0f} mm when it acts in the tool frame; the form used, (I - rR_ec) rT_em, "
        f"moves it by {np.linalg.norm(used - T_em):.1e} mm"}}


def pose_claims(rig: Rig, spec1: ExperimentSpec) -> tuple[dict[str, pd.DataFrame], dict]:
    """Every check of this module: ``({table name: DataFrame}, values)``."""
    lp, vals = lines_per_group(rig)
    vals.update(plane_and_cuboid_chain(rig))
    vals.update(case2_special_case(seed=rig.seed))
    vals.update(worked_example_exact())
    band, band_sd = correlated_band_deg(rig)
    vals["correlated_band_deg"] = {
        "value": round(band, 4),
        "note": f"{BAND_Z:g} x {band_sd:.4f} deg: the median over the random lines of scenes/{rig.name}.toml of the "
        f"standard deviation of their measured interpretation-plane angle at 0.2 px ({BAND_DRAWS} draws, stream "
        f"{STREAMS['cure_band']}); planes closer than this cannot be told apart (two-sided 5 % test): (32) and (34) "
        f"are correlated within the measurement"}
    cure, v = moving_camera_cure(rig, band_deg=band)
    short, v150 = moving_camera_cure(rig, shift_mm=150.0, band_deg=band)
    v["cure_moved_camera_solved_frac"]["note"] += (f"; a 150 mm move ({short.plane_angle_moved_deg.median():.1f} deg) "
                                                   f"gives {v150['cure_moved_camera_solved_frac']['value']:.0%}")
    cure.insert(1, "shift_mm", 250.0)
    vals.update(v)
    vals.update(offset_compensation_printed(spec1))
    return {"claims_lines_per_group": lp, "claims_moving_camera": cure}, vals


__all__ = ["lines_per_group", "plane_and_cuboid_chain", "case2_special_case", "worked_example_exact",
           "correlated_band_deg", "moving_camera_cure", "offset_compensation_printed", "pose_claims"]
