"""Simulation studies of Sec. IV (pose detection) and VI (sensitivity) on a seeded two-camera rig.

The rig (``scenes/pose_two_cameras.toml``) is written in camera 1's frame; cameras C1 and C2 of the paper
are the ground truth. Every random draw comes from ``numpy.random.default_rng(seed)`` with the seed taken
from the spec plus a fixed per-study offset (:data:`SEED_OFFSETS`), so every table names its draws.
All sweeps are vectorized over trials and geometries.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from study.errors import DegenerateGeometryError, InputError, StudyError
from study.geometry import sensitivity as sens
from study.geometry.cross_ratio import cross_ratio_distance, cross_ratio_solve, image_distances
from study.geometry.pose import (MIN_PLANE_ANGLE_DEG, cuboid_rotation, interpretation_plane_angle_deg, line_direction,
                                 plane_normal_from_points, relative_rotation, rotation_from_parallels)
from study.geometry.so3 import angle_between_deg, angle_deg, cross, magnitude_deg, rot
from study.world.rig import Rig
from study.world.specs import load_spec, spec_range

SEED_OFFSETS = {"lines": 1, "line_noise": 2, "parallels": 3, "parallels_noise": 4, "cross_ratio": 5}
PLANE_BINS = (0.0, 0.5, 1.0, 2.0, 4.0, 8.0, 12.0, 20.0)


def study_rng(rig: Rig, study: str) -> np.random.Generator:
    """The generator of one study: ``default_rng(rig.seed + SEED_OFFSETS[study])``."""
    return np.random.default_rng(rig.seed + SEED_OFFSETS[study])


def load_rig(spec: str | Path = "pose_two_cameras") -> Rig:
    """The two-camera rig of a ``pose_two_cameras`` scene spec (default: ``scenes/pose_two_cameras.toml``)."""
    rig = load_spec(spec)
    if not isinstance(rig, Rig) or "lines" not in rig.studies:
        raise InputError(f"{spec}: expected a scene spec of kind 'pose_two_cameras'")
    return rig


def _K(rig: Rig, cam: int):
    return rig.cameras[cam - 1].intrinsics


# ------------------------------------------------------------------------------------------ line pose
@dataclass(frozen=True)
class LineSet:
    points1: np.ndarray     # (n, 2, 2)
    points2: np.ndarray     # (n, 2, 2)
    L_true: np.ndarray      # (n, 3) unit, camera 1, from camera-1 point 1 to point 2
    plane_angle: np.ndarray  # (n,) deg


def sample_lines(rig: Rig, n: int | None = None, rng: np.random.Generator | None = None) -> LineSet:
    """Random space segments seen by both cameras, camera 2 seeing other points of the same line."""
    s = rig.studies["lines"]
    n = int(s.get("count", 3000)) if n is None else n
    rng = study_rng(rig, "lines") if rng is None else rng
    lo, hi = np.asarray(s["center_min_mm"], float), np.asarray(s["center_max_mm"], float)
    ln = spec_range(s, "length_mm", (150.0, 300.0), "lines", allow_scalar=False)
    s2a = spec_range(s, "camera2_start", (0.0, 0.3), "lines", allow_scalar=False)
    s2b = spec_range(s, "camera2_end", (0.7, 1.0), "lines", allow_scalar=False)
    out: list[tuple] = []
    got = 0
    for _ in range(100):
        m = 3 * (n - got) + 16
        c = rng.uniform(lo, hi, (m, 3))
        d = rng.normal(size=(m, 3))
        d /= np.linalg.norm(d, axis=-1, keepdims=True)
        L = rng.uniform(*ln, m)
        A, B = c - 0.5 * L[:, None] * d, c + 0.5 * L[:, None] * d
        sa, sb = rng.uniform(*s2a, m), rng.uniform(*s2b, m)
        X1 = np.stack([A, B], 1)
        X2 = np.stack([A + sa[:, None] * (B - A), A + sb[:, None] * (B - A)], 1)
        p1, ok1 = rig.view(X1, 1)
        p2, ok2 = rig.view(X2, 2)
        ok = ok1.all(-1) & ok2.all(-1)
        # reject image segments shorter than 20 px (no detector would report them)
        ok &= (np.linalg.norm(p1[:, 1] - p1[:, 0], axis=-1) > 20) & (np.linalg.norm(p2[:, 1] - p2[:, 0], axis=-1) > 20)
        take = np.flatnonzero(ok)[: n - got]
        Lc = (B - A)[take] @ rig.cameras[0].R.T
        out.append((p1[take], p2[take], Lc / np.linalg.norm(Lc, axis=-1, keepdims=True)))
        got += take.size
        if got >= n:
            break
    p1, p2, Lt = (np.concatenate(x) for x in zip(*out))
    ang = interpretation_plane_angle_deg(p1, p2, _K(rig, 1), _K(rig, 2), rig.R_12)
    return LineSet(p1, p2, Lt, ang)


def line_noise_errors(rig: Rig, ls: LineSet, sigma: float, trials: int, rng: np.random.Generator) -> np.ndarray:
    """Direction errors (deg), shape (trials, n), of :func:`study.geometry.pose.line_direction` under i.i.d.
    Gaussian pixel noise ``sigma`` on all eight coordinates (no plane-angle rejection)."""
    n = ls.points1.shape[0]
    e1 = rng.normal(0.0, sigma, (trials, n, 2, 2))
    e2 = rng.normal(0.0, sigma, (trials, n, 2, 2))
    L = line_direction(ls.points1 + e1, ls.points2 + e2, _K(rig, 1), _K(rig, 2), rig.R_12, min_plane_angle_deg=0.0)
    return angle_between_deg(L, ls.L_true)


def predicted_rms_deg(rig: Rig, ls: LineSet, sigma: float) -> np.ndarray:
    """First-order RMS direction error (deg) per line: ``sigma ||d 1L_p12 / d pixels||_F``, (51)+(57)."""
    J = sens.direction_jacobian(ls.points1, ls.points2, _K(rig, 1), _K(rig, 2), rig.R_12)
    return np.degrees(sigma * np.sqrt((J**2).sum(axis=(-2, -1))))


def line_direction_study(rig: Rig, sigmas: list[float], trials: int, n_lines: int | None = None,
                         min_plane_angle_deg: float = 0.5) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(by noise, by noise x plane-angle bin) tables of MC and first-order direction errors.

    By noise: lines whose true plane angle exceeds ``min_plane_angle_deg``; MC median / RMS / p95 and the
    first-order RMS (root of the mean predicted variance). By bin: the same per plane-angle bin, with the
    ratio MC RMS / predicted RMS (the linearization check).
    """
    ls = sample_lines(rig, n_lines)
    rng = study_rng(rig, "line_noise")
    rows, brows = [], []
    bins = np.digitize(ls.plane_angle, PLANE_BINS) - 1
    for s in sigmas:
        err = line_noise_errors(rig, ls, s, trials, rng)
        pred = predicted_rms_deg(rig, ls, s)
        keep = ls.plane_angle > min_plane_angle_deg
        e = err[:, keep]
        rows.append({"sigma_px": s, "n_lines": int(keep.sum()), "trials": trials, "median_deg": np.median(e),
                     "rms_deg": np.sqrt(np.mean(e**2)), "p95_deg": np.percentile(e, 95),
                     "predicted_rms_deg": np.sqrt(np.mean(pred[keep] ** 2))})
        for b in range(len(PLANE_BINS) - 1):
            sel = bins == b
            if sel.sum() < 5:
                continue
            eb = err[:, sel]
            mc = np.sqrt(np.mean(eb**2))
            pr = np.sqrt(np.mean(pred[sel] ** 2))
            brows.append({"sigma_px": s, "plane_angle_lo_deg": PLANE_BINS[b], "plane_angle_hi_deg": PLANE_BINS[b + 1],
                          "n_lines": int(sel.sum()), "median_deg": np.median(eb), "rms_deg": mc,
                          "p95_deg": np.percentile(eb, 95), "predicted_rms_deg": pr,
                          "mc_over_predicted": mc / pr if pr > 0 else np.nan})
    return pd.DataFrame(rows), pd.DataFrame(brows)


# ------------------------------------------------------------------------------------ relative rotation
def sample_parallels(rig: Rig, m: int, count: int, rng: np.random.Generator) -> tuple[np.ndarray, ...]:
    """``count`` planar grids of m X-lines and m Y-lines; returns world->rig rotations, the X and Y line
    endpoints in camera 1 and camera 2 images ``(count, m, 2, 2)`` and the true R_1w, R_2w."""
    p = rig.studies["parallels"]
    a, b = float(p["a_mm"]), float(p["b_mm"])
    tilt_r = spec_range(p, "tilt_deg", (20.0, 50.0), "parallels", allow_scalar=False)
    marg = float(p.get("azimuth_margin_deg", 15.0))
    jit = np.asarray(p.get("center_jitter_mm", [0.0, 0.0, 0.0]), float)
    ys = np.linspace(-b, b, m) if m > 1 else np.array([0.0])
    xs = np.linspace(-a, a, m) if m > 1 else np.array([0.0])
    LX = np.stack([np.stack([np.stack([-a * np.ones(m), ys, np.zeros(m)], -1),
                             np.stack([a * np.ones(m), ys, np.zeros(m)], -1)], 1)], 0)[0]   # (m, 2, 3)
    LY = np.stack([np.stack([xs, -b * np.ones(m), np.zeros(m)], -1), np.stack([xs, b * np.ones(m), np.zeros(m)], -1)], 1)
    out = {k: [] for k in ("Rw", "x1", "y1", "x2", "y2")}
    got = 0
    for _ in range(100):
        k = 3 * (count - got) + 16
        tilt = np.radians(rng.uniform(*tilt_r, k))
        az = np.radians(rng.uniform(marg, 90 - marg, k) + 90 * rng.integers(0, 4, k))
        spin = np.radians(rng.uniform(0, 360, k))
        # plane normal (world z) points away from camera 1, tilted from the optical axis
        nrm = np.stack([np.sin(tilt) * np.cos(az), np.sin(tilt) * np.sin(az), np.cos(tilt)], -1)
        ref = cross(nrm, [0.0, 1.0, 0.0])
        ref /= np.linalg.norm(ref, axis=-1, keepdims=True)
        Rw = np.stack([ref, cross(nrm, ref), nrm], -1) @ rot(np.broadcast_to([0.0, 0, 1], (k, 3)), spin)
        c = rig.target + rng.uniform(-1, 1, (k, 3)) * jit
        Xx = np.einsum("kij,mpj->kmpi", Rw, LX) + c[:, None, None, :]
        Xy = np.einsum("kij,mpj->kmpi", Rw, LY) + c[:, None, None, :]
        x1, o1 = rig.view(Xx, 1)
        y1, o2 = rig.view(Xy, 1)
        x2, o3 = rig.view(Xx, 2)
        y2, o4 = rig.view(Xy, 2)
        ok = o1.all((-1, -2)) & o2.all((-1, -2)) & o3.all((-1, -2)) & o4.all((-1, -2))
        take = np.flatnonzero(ok)[: count - got]
        for key, v in (("Rw", Rw), ("x1", x1), ("y1", y1), ("x2", x2), ("y2", y2)):
            out[key].append(v[take])
        got += take.size
        if got >= count:
            break
    Rw, x1, y1, x2, y2 = (np.concatenate(out[kk]) for kk in ("Rw", "x1", "y1", "x2", "y2"))
    return Rw, x1, y1, x2, y2, rig.cameras[0].R @ Rw, rig.cameras[1].R @ Rw


def relative_rotation_study(rig: Rig, sigmas: list[float], ms: list[int], trials: int,
                            methods: tuple[str, ...] = ("svd", "paper")) -> pd.DataFrame:
    """Error (deg) of ``R_1w`` and ``R_12 = R_1w R_2w^-1`` against pixel noise and lines per group."""
    rows = []
    rng_g = study_rng(rig, "parallels")
    rng_n = study_rng(rig, "parallels_noise")
    R12_true = rig.R_12
    for m in ms:
        _, x1, y1, x2, y2, R1w, R2w = sample_parallels(rig, m, trials, rng_g)
        for s in sigmas:
            noise = [rng_n.normal(0.0, s, v.shape) for v in (x1, y1, x2, y2)]
            for meth in methods:
                E1 = rotation_from_parallels(x1 + noise[0], y1 + noise[1], _K(rig, 1), meth)
                E2 = rotation_from_parallels(x2 + noise[2], y2 + noise[3], _K(rig, 2), meth)
                e1 = angle_deg(E1, R1w)
                e12 = angle_deg(relative_rotation(E1, E2), R12_true)
                rows.append({"lines_per_group": m, "sigma_px": s, "method": meth, "trials": int(e1.size),
                             "R1w_median_deg": np.median(e1), "R1w_rms_deg": np.sqrt(np.mean(e1**2)),
                             "R12_median_deg": np.median(e12), "R12_rms_deg": np.sqrt(np.mean(e12**2)),
                             "R12_p95_deg": np.percentile(e12, 95)})
    return pd.DataFrame(rows)


# ------------------------------------------------------------------------------------------ cross ratio
def cross_ratio_study(rig: Rig, sigmas: list[float], distances_mm: list[float], step_mm: float, trials: int,
                      n_dirs: int = 8) -> pd.DataFrame:
    """MC of the cross-ratio distance (43) against its first-order model (67) and (69).

    The tool moves in straight steps ``step_mm`` toward the target (rig target point) along ``n_dirs``
    directions; at true distance D the tool images at samples i-2, i-1, i and the target image get
    i.i.d. noise ``sigma`` px per coordinate; ``r``'s from (44), ``d_ed`` from (60). Predicted RMS:
    ``sigma ||grad_(67) . d r / d pixels||`` (correlations of the shared points included), and the
    (69) approximation likewise. Trials with no positive solution are counted as failures.
    """
    rng = study_rng(rig, "cross_ratio")
    dirs = rng.normal(size=(n_dirs, 3))
    dirs[:, 2] = -np.abs(dirs[:, 2]) * 0.5          # approach mostly across the view, somewhat toward camera
    dirs /= np.linalg.norm(dirs, axis=-1, keepdims=True)
    rows = []
    T = rig.target
    for D in distances_mm:
        for j, u in enumerate(dirs):
            pts = np.stack([T - (D + 2 * step_mm) * u, T - (D + step_mm) * u, T - D * u, T])   # i-2, i-1, i, target
            uv, ok = rig.view(pts, 1)
            if not ok.all():
                continue
            r1, r, rd = image_distances(*uv)
            grad = sens.cross_ratio_gradient(step_mm, step_mm, r1, r, rd)
            Jr = sens.image_distance_jacobian(*uv)                  # (3, 8)
            g67 = np.array([grad["r_prev"], grad["r"], grad["r_de"]]) @ Jr
            d_true = cross_ratio_distance(step_mm, step_mm, r1, r, rd)
            g69 = d_true * rd / (r + r1) * np.array([1 / r1, -1 / r, 0.0]) @ Jr
            for s in sigmas:
                noisy = uv[None] + rng.normal(0.0, s, (trials, 4, 2))
                R1, Rr, Rd = image_distances(*np.moveaxis(noisy, 1, 0))
                est, good = cross_ratio_solve(step_mm, step_mm, R1, Rr, Rd)
                rel = (est[good] - D) / D
                rows.append({"distance_mm": D, "direction": j, "sigma_px": s, "r_prev_px": r1, "r_px": r, "r_de_px": rd,
                             "trials": trials, "failed": int((~good).sum()),
                             "mc_rms_rel": float(np.sqrt(np.mean(rel**2))) if rel.size else np.nan,
                             "mc_median_abs_rel": float(np.median(np.abs(rel))) if rel.size else np.nan,
                             "pred67_rms_rel": s * np.linalg.norm(g67) / D, "pred69_rms_rel": s * np.linalg.norm(g69) / D,
                             "d_true_check_mm": float(d_true)})
    df = pd.DataFrame(rows)
    df["mc_over_pred67"] = df["mc_rms_rel"] / df["pred67_rms_rel"]
    df["mc_over_pred69"] = df["mc_rms_rel"] / df["pred69_rms_rel"]
    return df


# ------------------------------------------------------------------------------------ study drivers
def line_direction_results(rig: Rig, trials: int = 100, n_lines: int | None = None,
                           sigmas: tuple[float, ...] = (0.1, 0.2, 0.5, 1.0, 2.0)) -> tuple[pd.DataFrame, pd.DataFrame, dict]:
    """Line direction of Sec. IV-B against noise and plane angle, and the plane / cuboid counts of Sec. IV-B2.

    Returns ``(by_noise, by_plane_angle, values)``: the two tables of :func:`line_direction_study` (with the
    rig's seed) and the values of ``results/values/pose.json`` (noise-free exactness, the degenerate case of
    Sec. VII-B, the minimal number of plane points, the independent vectors of three points, the cuboid edges,
    the 0.5 px median and RMS errors, the degenerate fraction).
    """
    by_noise, by_angle = line_direction_study(rig, list(sigmas), trials, n_lines, MIN_PLANE_ANGLE_DEG)
    by_noise.insert(0, "seed", rig.seed)
    by_angle.insert(0, "seed", rig.seed)
    K1, K2, R_12, R1 = _K(rig, 1), _K(rig, 2), rig.R_12, rig.cameras[0].R
    # noise-free exactness over all sampled lines, and the degenerate case of Sec. VII-B
    ls = sample_lines(rig, n_lines)
    ok = ls.plane_angle > MIN_PLANE_ANGLE_DEG
    L = line_direction(ls.points1[ok], ls.points2[ok], K1, K2, R_12)
    exact = float(np.max(angle_between_deg(L, ls.L_true[ok])))
    flat = ls.plane_angle <= MIN_PLANE_ANGLE_DEG
    try:
        line_direction(ls.points1[flat][:1], ls.points2[flat][:1], K1, K2, R_12)
        detected = False
    except DegenerateGeometryError:
        detected = bool(flat.any())
    # Sec. IV-B2 counts: a plane from three points (two independent vectors), a cuboid from three edges
    Rp = rot(np.array([1.0, 0.0, 0.0]), np.radians(35.0)) @ rot(np.array([0.0, 1.0, 0.0]), np.radians(-25.0))
    P = np.array([[0, 0, 0], [150, 0, 0], [20, 110, 0]], float) @ Rp.T + rig.target
    q1, _ = rig.view(P, 1)
    q2, _ = rig.view(P, 2)
    try:
        plane_normal_from_points(q1[:2], q2[:2], K1, K2, R_12)
        min_pts = 2
    except StudyError:
        n_true = Rp[:, 2] * np.sign(Rp[:, 2] @ cross(P[1] - P[0], P[2] - P[0]))
        n_est = plane_normal_from_points(q1, q2, K1, K2, R_12) @ R1   # camera 1 -> rig
        min_pts = 3 if angle_between_deg(n_est, n_true) < 1e-6 else -1
    seg = [(0, 1), (0, 2), (1, 2)]
    D = line_direction(np.stack([q1[list(ij)] for ij in seg]), np.stack([q2[list(ij)] for ij in seg]), K1, K2, R_12)
    sv = np.linalg.svd(D, compute_uv=False)
    n_indep = int((sv > 1e-9 * sv[0]).sum())
    E = cuboid_rotation(*(Rp @ R1.T).T)
    cub = 3 if np.allclose(E, Rp @ R1.T, atol=1e-12) else -1
    r05 = by_noise.set_index("sigma_px").loc[0.5]
    values = {
        "plane_min_points": {"value": min_pts, "note": "plane_normal_from_points rejects two points and gives the "
                             "exact normal from three (noise-free, unmatched line points, C1/C2 rig)"},
        "plane_independent_vectors": {"value": n_indep, "note": "numerical rank of the three measured directions "
                                      "P0P1, P0P2, P1P2 of three plane points"},
        "cuboid_edges": {"value": cub, "note": "cuboid_rotation uses three edge directions and returns R exactly "
                         "from noise-free ones (two perpendicular edges would fix R too, d3 = d1 x d2; the third is "
                         "redundancy for the orthogonalization)"},
        "line_direction_noise_free_error_deg": {"value": exact, "note": f"max over {int(ok.sum())} random lines "
                                                "seen by C1 and C2 from unmatched points (plane angle > "
                                                f"{MIN_PLANE_ANGLE_DEG} deg)"},
        "degenerate_line_detected": {"value": detected, "note": "a line whose interpretation planes are within "
                                     f"{MIN_PLANE_ANGLE_DEG} deg raises DegenerateGeometryError (Sec. VII-B)"},
        "line_direction_median_deg_sigma0p5": {"value": float(r05["median_deg"]), "note": "median line-direction "
                                               "error at 0.5 px noise, lines with plane angle > 0.5 deg"},
        "line_direction_rms_deg_sigma0p5": {"value": float(r05["rms_deg"]), "note": "RMS of the same (heavy tail "
                                            "from small plane angles)"},
        "degenerate_fraction": {"value": float(flat.mean()), "note": "fraction of random lines of the rig whose "
                                f"interpretation planes are within {MIN_PLANE_ANGLE_DEG} deg"},
    }
    return by_noise, by_angle, values


def relative_rotation_results(rig: Rig, trials: int = 400, sigmas: tuple[float, ...] = (0.1, 0.2, 0.5, 1.0, 2.0),
                              ms: tuple[int, ...] = (2, 3, 5, 10)) -> tuple[pd.DataFrame, dict]:
    """``1R2`` of Sec. IV-A against noise and lines per group (SVD vs the paper's (28)-(29)), the smallest group
    size accepted and the noise-free exactness: ``(table, values)``."""
    df = relative_rotation_study(rig, list(sigmas), list(ms), trials)
    df.insert(0, "seed", rig.seed)
    K1 = _K(rig, 1)
    _, x1, y1, x2, y2, R1w, _ = sample_parallels(rig, 2, 50, study_rng(rig, "parallels"))
    E = rotation_from_parallels(x1, y1, K1)
    exact = float(np.max(magnitude_deg(np.swapaxes(E, -1, -2) @ R1w)))
    try:
        rotation_from_parallels(x1[:, :1], y1[:, :1], K1)
        min_lines = 1
    except StudyError:
        min_lines = 2
    t = df.set_index(["lines_per_group", "sigma_px", "method"])
    vals = {"min_lines_per_group": {"value": min_lines, "note": "rotation_from_parallels rejects one line per "
                                    "group and recovers R exactly from two"},
            "rotation_noise_free_error_deg": {"value": exact, "note": "max R_1w error, 50 rectangles, no noise"}}
    for m in (2, 10):
        for meth in ("svd", "paper"):
            vals[f"R12_median_deg_m{m}_sigma0p5_{meth}"] = {
                "value": float(t.loc[(m, 0.5, meth), "R12_median_deg"]),
                "note": f"median 1R2 error, {m} lines per group, 0.5 px noise, method {meth}"}
    return df, vals


# ------------------------------------------------------------------------------ CI regression reference
REFERENCE_SIZES = {"lines": 300, "line_trials": 20, "rot_trials": 100, "cr_trials": 400}


def reference_metrics(spec: str | Path = "pose_two_cameras") -> tuple[dict, dict]:
    """A reduced, seeded run of every study of this area: ``(metrics, tolerances)`` (a few seconds)."""
    rig = load_rig(spec)
    n = REFERENCE_SIZES
    m: dict[str, float] = {}
    by_noise, by_bin = line_direction_study(rig, [0.5], n["line_trials"], n["lines"])
    m["line_median_deg_s0p5"] = float(by_noise.median_deg[0])
    m["line_rms_deg_s0p5"] = float(by_noise.rms_deg[0])
    m["line_pred_rms_deg_s0p5"] = float(by_noise.predicted_rms_deg[0])
    top = by_bin[by_bin.plane_angle_lo_deg >= 12.0]
    m["line_mc_over_pred_top_bin"] = float(top.mc_over_predicted.iloc[0])
    rot = relative_rotation_study(rig, [0.5], [2, 5], n["rot_trials"]).set_index(["lines_per_group", "method"])
    for k in (2, 5):
        for meth in ("svd", "paper"):
            m[f"R12_median_deg_m{k}_{meth}"] = float(rot.loc[(k, meth), "R12_median_deg"])
    cr = cross_ratio_study(rig, [0.1], [50.0, 150.0], 25.0, n["cr_trials"])
    m["cr_mc_over_pred67_median"] = float(cr.mc_over_pred67.median())
    m["cr_pred67_rms_rel_median"] = float(cr.pred67_rms_rel.median())
    ex = sens.line_example()
    for k in ("Lx", "Ly", "dLx", "dLy"):
        m[f"example_{k}"] = float(ex[k])
    m["example_dL12z"] = float(ex["dL"][2])
    tol = {k: ({"abs": 1e-9} if k.startswith("example_") or k.startswith("cr_pred") else {"rel": 1e-6}) for k in m}
    return m, tol
