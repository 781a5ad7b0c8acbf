"""Calibrated error bars (beyond the paper): does the reported 95 % interval hold the truth in 95 % of the cases?

Seeded random scenes, well-posed and near-degenerate ("the kinds"), go through the same assessed pipelines as the
``study`` command (:mod:`study.geometry.assessed`: screening, the paper's estimators, first-order uncertainty,
warnings, refusals); the refinement is called through :func:`study.geometry.refine.refine`'s public API. For every
estimate the study counts the cases answered and refused, how often the truth lies inside the reported 95 % interval
(the coverage; an angle: the error within the reported 95 % bound), the answers that carry a warning, and the
answers more than 50 % off (kx, ky: relative error above 0.5; u0, v0: more than half the image width / height
away; a rotation or direction: more than 29 deg away, i.e. a unit vector more than 0.5 away) with and without a
warning. The contract: coverage 95 +- 3 % for every estimate over the answered cases, and no answer more than 50 %
off without a warning.

Calibration kinds (camera C1 of the paper, 768 x 576; models 3 and 1 on C1 with square pixels, kx = ky = 2400):
``normal`` (tilt 25-55 deg, azimuth 15-75 deg from the rectangle's axes, roll +-20 deg), ``small_tilt`` (3-10 deg,
nearly fronto-parallel), ``near_axis`` (azimuth within 2 deg of an axis: one group of sides nearly parallel in the
image), ``no_roll`` (the horizon level in every view), ``few_views`` (4-6), ``near_identical`` (2-3 poses, each
repeated with 0.05 deg of pose jitter), ``copies`` (normal views, some of them given twice with the same corners),
``tiny`` (rectangles 4-11 px across), ``distant`` (20-40 m away, 15-40 px), ``minimal`` (exactly the views the
model needs: 4, 3, 1; no residuals, so the command assumes 0.5 px of corner noise, and these sets are drawn at that
noise: the coverage of the assumed-noise error bars when the assumption holds; the noise-given estimate is the same
answer and is left out; its own count ``minimal``). Views 4-15 (few_views 4-6), noise sigma in {0.05, 0.1, 0.2,
0.5} px. Estimates: closed form model 4 with the noise estimated from the residuals (the
command's default) and with the noise given; the ML refinement (model 4, noise estimated); models 3 and 1 (noise
estimated; model 1 given the true principal point).

Pose kinds (the two-camera rig ``scenes/pose_two_cameras.toml``, C1 and C2): camera-pose of a 300 x 200 mm
rectangle (``normal`` tilt 20-50 deg, ``small_tilt`` 2-8 deg, ``small``: a 75 x 50 mm rectangle, 20-30 px across), R_1w, R_12 and t_1 (size
given) at the given noise; line-pose of random segments (``general``), of segments within 0.3-3 deg of an
epipolar plane (``near_epipolar``: interpretation planes nearly coincident, just above the 0.5 deg limit) and, near
the singular regime, of random segments seen by two cameras 5-80 mm apart (``short_baseline``: a rig per segment,
:func:`free_rig`; interpretation planes a fraction of a degree to a few degrees apart).

Plane-pose kinds (:func:`plane_points`: a rig per case, C1 at the origin and C2 converging on a plane patch 1.5-3 m
away, 3-12 points): ``general`` (baseline 300-700 mm, patch radius 100-400 mm) and ``short_baseline`` (10-60 mm,
50-300 mm: few points, small plane angles, the near-singular regime of :func:`study.geometry.assessed.
assess_plane_pose`). Every answer outside its own interval without a warning is counted (``outside_unwarned``).

calibrate-images (estimate ``calibrate_images``, kind ``chessboard_no_distortion``): the command's defaults (model 4,
the lens model chosen by the information criterion, the joint fit on every corner) on sets of 6 drawn chessboard
photographs (320 x 240, a camera without lens distortion): a pool of ``images`` photographs is drawn and detected once
(:func:`photo_task`), and ``image_sets`` sets of 6 distinct photographs of the pool are calibrated from their
detections. The sets share photographs, so the coverage's standard error is :func:`pooled_coverage_se`'s, not the
binomial one.

The contract (:func:`criterion`, column ``criterion``): a row meets it when its coverage lies within 95 +- 3 % with
two standard errors at most 3 % (``MIN_CASES`` = 212 answers with an interval for a binomial at 0.95; ``band``), or
when every answer outside its interval carries a warning (``warned``: the warned fraction is in the table and on the
figure); else ``few`` (too few draws to tell) or ``fails``. ``figure_rows_failing`` counts the figure's rows that
meet neither; the per-kind rows of the calibration and pose kinds are smaller than MIN_CASES (the all-kinds rows
are not).

Every draw comes from ``numpy.random.default_rng([SEED, study code, kind code, case])``; the seeds are in the
table. Cost: about 50 s of CPU with the default counts (two workers: about half a minute).
"""
from __future__ import annotations

import functools
import math

import numpy as np
import pandas as pd

from study.errors import StudyError
from study.geometry.assessed import (DEFAULT_MINIMAL_NOISE_PX, assess_calibration, assess_camera_pose, assess_line_pose,
                                     assess_plane_pose)
from study.geometry.calibration import MIN_VIEWS
from study.geometry.camera import C1, C2, Intrinsics, look_at, project_world, rectangle_corners
from study.geometry.so3 import angle_between_deg, angle_deg, cross, exp, rot
from study.experiments.engine import Engine
from study.experiments.real import ImageFeatures, detect_features, features_to_views, self_calibrate
from study.world.drawn import chessboard_truth, draw_chessboard
from study.world.rig import Rig
from study.world.specs import load_spec

SEED = 20060511
IMAGE_SIZE = (768, 576)
SIGMAS = (0.05, 0.1, 0.2, 0.5)
SQUARE = Intrinsics(2400.0, 2400.0, C1.u0, C1.v0)
#: angle (deg) beyond which a rotation or a unit direction is "more than 50 % off" (|d_hat - d| > 0.5)
OFF_ANGLE_DEG = math.degrees(2 * math.asin(0.25))

#: calibration kinds: sampler parameters (distance mm, tilt deg, azimuth deg from an axis, roll deg, half-sides mm)
CAL_KINDS: dict[str, dict] = {
    "normal": {"roll": (-180.0, 180.0)},
    "small_tilt": {"tilt": (3.0, 10.0)},
    "near_axis": {"az": (-2.0, 2.0)},
    "no_roll": {"roll": (0.0, 0.0)},
    "few_views": {"views": (4, 6)},
    "near_identical": {"repeat": True},
    "copies": {"copies": True},
    "tiny": {"ab": (4.0, 3.0), "dist": (2500.0, 4000.0)},
    "distant": {"dist": (20000.0, 40000.0)},
    "minimal": {"minimal": True},
}
#: cases of a calibration kind per ``counts["calibration"]`` (and ``counts["refine"]``): the well-posed kind answers
#: mostly without a warning, so its coverage must be in the band, which takes MIN_CASES answers
CAL_SHARE = {"normal": 3}
CAL_DEFAULT = {"dist": (2500.0, 4000.0), "tilt": (25.0, 55.0), "az": (15.0, 75.0), "roll": (-20.0, 20.0),
               "ab": (300.0, 200.0), "views": (4, 15)}
POSE_KINDS: dict[str, dict] = {"normal": {"tilt": (20.0, 50.0), "scale": 1.0},
                               "small_tilt": {"tilt": (2.0, 8.0), "scale": 1.0},
                               "small": {"tilt": (20.0, 50.0), "scale": 0.25}}
#: cases of a pose kind per ``counts["pose"]`` (the kinds answered mostly without a warning: MIN_CASES answers)
POSE_SHARE = {"normal": 2, "small_tilt": 2}
LINE_KINDS = ("general", "near_epipolar", "short_baseline")
#: plane-pose kinds (two cameras of a free rig, k points on a plane patch about 1.5-3 m away): camera baseline (mm),
#: points k, patch radius (mm)
PLANE_KINDS: dict[str, dict] = {"general": {"baseline": (300.0, 700.0), "points": (3, 12), "patch": (100.0, 400.0)},
                                "short_baseline": {"baseline": (10.0, 60.0), "points": (3, 12), "patch": (50.0, 300.0)}}
#: cases of a plane kind per ``counts["plane"]`` (the short baseline refuses about 70 %: twice the cases, so that
#: its answers reach MIN_CASES)
PLANE_SHARE = {"general": 1, "short_baseline": 2}
#: camera baseline (mm) of the line-pose kind ``short_baseline`` (interpretation planes within a few degrees)
LINE_SHORT_BASELINE_MM = (5.0, 80.0)
#: cases per kind (calibration, refinement subset, camera pose, line pose, plane pose (see PLANE_SHARE), minimal
#: calibration sets; calibrate-images: photographs of the pool (about 40 ms of CPU each) and sets (about 50 ms))
COUNTS = {"calibration": 75, "refine": 60, "pose": 120, "lines": 600, "plane": 400, "minimal": 120, "images": 100,
          "image_sets": 150}
_CODES = {"calibration": 1, "pose": 2, "lines": 3, "plane": 4, "images": 5}

COLUMNS = ["estimate", "parameter", "kind", "cases", "answered", "refused", "with_interval", "covered", "coverage",
           "warned", "off50", "off50_unwarned", "pp300_unwarned", "outside_unwarned", "coverage_se", "se_source",
           "criterion", "seed"]
#: the contract: coverage TARGET +- BAND; a row meets it with enough answers that 2 standard errors of a binomial at
#: TARGET are at most BAND: n >= 4 TARGET (1 - TARGET) / BAND^2 = MIN_CASES
TARGET, BAND = 0.95, 0.03
MIN_CASES = math.ceil(4 * TARGET * (1 - TARGET) / BAND ** 2)
#: per-kind rows drawn besides the all-kinds ones (the near-singular kinds of issue 18): (estimate, kind)
KIND_ROWS = (("line_pose_direction", "near_epipolar"), ("line_pose_direction", "short_baseline"),
             ("plane_pose_normal", "general"), ("plane_pose_normal", "short_baseline"),
             ("closed_form_4", "minimal"), ("closed_form_3", "minimal"), ("closed_form_1", "minimal"))


# ------------------------------------------------------------------------------------------------ sampling
def sample_views(rng: np.random.Generator, n: int, K: Intrinsics, a: float, b: float, dist, tilt, az, roll,
                 jitter_px: float = 40.0, margin_px: float = 5.0) -> tuple[np.ndarray, np.ndarray]:
    """``n`` poses ``(R (n,3,3), t (n,3))`` of a camera looking at the rectangle P1..P4 (plane z = 0): distance,
    tilt from the normal, azimuth (deg from the rectangle's x axis, in a random quadrant), roll about the optical
    axis, uniform in the given ranges; the aim jittered by ``jitter_px``; all corners ``margin_px`` inside the image.
    Candidates are drawn in batches (numpy, one batch of ``2 n`` at a time) and the first ``n`` inside are kept."""
    W, H = IMAGE_SIZE
    m = max(8, 2 * n)
    Rs, ts = [], []
    ez, ey, ex = np.array([0.0, 0.0, 1.0]), np.array([0.0, 1.0, 0.0]), np.array([1.0, 0.0, 0.0])
    P = rectangle_corners(a, b)
    for _ in range(100):
        d = rng.uniform(*dist, m)
        ti = np.radians(rng.uniform(*tilt, m))
        phi = np.radians(rng.uniform(*az, m) + 90.0 * rng.integers(0, 4, m))
        ro = np.radians(rng.uniform(*roll, m))
        j = rng.normal(0.0, jitter_px, (m, 2))
        dirn = np.stack([np.sin(ti) * np.cos(phi), np.sin(ti) * np.sin(phi), np.cos(ti)], -1)
        z = -dirn
        ref = np.where((np.abs(np.sin(ti)) > 1e-3)[:, None], ez, ey)
        x = cross(z, ref)
        x /= np.linalg.norm(x, axis=-1, keepdims=True)
        Rcw = (rot(ey, -np.arctan(j[:, 0] / K.kx)) @ rot(ex, np.arctan(j[:, 1] / K.ky)) @ rot(ez, ro)
               @ np.stack([x, cross(z, x), z], axis=-2))
        t = -np.einsum("mij,mj->mi", Rcw, d[:, None] * dirn)
        pc = np.einsum("mij,nj->mni", Rcw, P) + t[:, None, :]
        zc = np.where(pc[..., 2] > 0, pc[..., 2], np.nan)
        u = K.kx * pc[..., 0] / zc + K.u0
        v = K.ky * pc[..., 1] / zc + K.v0
        ok = np.all((u >= margin_px) & (u <= W - 1 - margin_px) & (v >= margin_px) & (v <= H - 1 - margin_px), -1)
        for i in np.flatnonzero(ok):
            Rs.append(Rcw[i])
            ts.append(t[i])
            if len(Rs) == n:
                return np.array(Rs), np.array(ts)
    raise StudyError(f"coverage: could not place {n} views (distance {dist}, tilt {tilt})")


def calibration_case(kind: str, case: int, K: Intrinsics = C1, model: int = 4) -> dict:
    """One seeded calibration scene of ``kind``: corners (n, 4, 2), sigma, the poses; same draws for every model
    (``minimal``: exactly the views ``model`` needs, at the noise the command assumes for them). The estimates of
    one scene share it (a small per-process cache; the returned arrays are not to be changed)."""
    views = MIN_VIEWS[model] if CAL_KINDS[kind].get("minimal") else 0
    return _calibration_case(kind, case, tuple(float(x) for x in K.array), views)


@functools.lru_cache(maxsize=8)
def _calibration_case(kind: str, case: int, k: tuple, minimal_views: int) -> dict:
    K = Intrinsics(*k)
    p = {**CAL_DEFAULT, **CAL_KINDS[kind]}
    seed = [SEED, _CODES["calibration"], list(CAL_KINDS).index(kind), case]
    rng = np.random.default_rng(seed)
    n = int(rng.integers(p["views"][0], p["views"][1] + 1))
    sigma = float(rng.choice(SIGMAS))
    if p.get("minimal"):
        n, sigma = minimal_views, DEFAULT_MINIMAL_NOISE_PX
    a, b = p["ab"]
    if kind == "tiny":
        s = rng.uniform(0.7, 1.8)  # 4-11 px across at 2.5-4 m
        a, b = a * s, b * s
    if p.get("repeat"):
        base = int(rng.integers(2, 4))
        R0, t0 = sample_views(rng, base, K, a, b, p["dist"], p["tilt"], p["az"], p["roll"])
        idx = rng.integers(0, base, n)
        R = np.stack([exp(rng.normal(0.0, math.radians(0.05), 3)) @ R0[i] for i in idx])
        t = t0[idx] + rng.normal(0.0, 1.0, (n, 3))
    else:
        R, t = sample_views(rng, n, K, a, b, p["dist"], p["tilt"], p["az"], p["roll"])
    uv = project_world(rectangle_corners(a, b), R, t, K) + rng.normal(0.0, sigma, (n, 4, 2))
    if p.get("copies"):
        k = int(rng.integers(1, max(2, n // 2) + 1))
        uv = np.concatenate([uv, uv[rng.integers(0, n, k)]])
    uv.setflags(write=False)
    return {"corners": uv, "sigma": sigma, "seed": "/".join(map(str, seed))}


# ------------------------------------------------------------------------------------------------ scoring
class _Tally:
    """Counts per (estimate, parameter, kind)."""

    def __init__(self) -> None:
        self.rows: dict[tuple[str, str, str], dict] = {}

    def _get(self, est: str, par: str, kind: str, seed: str) -> dict:
        key = (est, par, kind)
        if key not in self.rows:
            self.rows[key] = {"estimate": est, "parameter": par, "kind": kind, "cases": 0, "answered": 0,
                              "refused": 0, "with_interval": 0, "covered": 0, "warned": 0, "off50": 0,
                              "off50_unwarned": 0, "pp300_unwarned": 0, "outside_unwarned": 0, "seed": seed}
        return self.rows[key]

    def refused(self, est: str, pars, kind: str, seed: str) -> None:
        for par in pars:
            r = self._get(est, par, kind, seed)
            r["cases"] += 1
            r["refused"] += 1

    def answer(self, est: str, par: str, kind: str, seed: str, covered: bool | None, warned: bool, off50: bool,
               pp300: bool = False) -> None:
        r = self._get(est, par, kind, seed)
        r["cases"] += 1
        r["answered"] += 1
        if covered is not None:
            r["with_interval"] += 1
            r["covered"] += int(covered)
            r["outside_unwarned"] += int(not covered and not warned)
        r["warned"] += int(warned)
        r["off50"] += int(off50)
        r["off50_unwarned"] += int(off50 and not warned)
        r["pp300_unwarned"] += int(pp300 and not warned)

    def table(self) -> pd.DataFrame:
        df = pd.DataFrame(list(self.rows.values()))
        tot = df.groupby(["estimate", "parameter"], sort=False).sum(numeric_only=True).reset_index()
        tot["kind"] = "all"
        tot["seed"] = f"{SEED}/*"
        df = pd.concat([df, tot], ignore_index=True)
        df["coverage"] = np.where(df.with_interval > 0, df.covered / df.with_interval.where(df.with_interval > 0, 1),
                                  np.nan)
        # the standard error of a coverage of TARGET over independent cases (the rule of the band: 2 se <= BAND)
        df["coverage_se"] = np.sqrt(TARGET * (1 - TARGET) / df.with_interval.where(df.with_interval > 0, np.nan))
        df["se_source"] = "binomial at 0.95"
        df["criterion"] = ""
        return df[COLUMNS]


class _Events:
    """Records a task's :class:`_Tally` calls, to be replayed in task order into the one tally (the sweep runs its
    tasks on :class:`study.experiments.engine.Engine`, possibly in other processes)."""

    def __init__(self) -> None:
        self.calls: list[tuple[str, tuple, dict]] = []

    def refused(self, *args, **kw) -> None:
        self.calls.append(("refused", args, kw))

    def answer(self, *args, **kw) -> None:
        self.calls.append(("answer", args, kw))

    def replay(self, tally: _Tally) -> None:
        for name, args, kw in self.calls:
            getattr(tally, name)(*args, **kw)


def _score_intrinsics(tally: _Tally, est: str, kind: str, seed: str, K: Intrinsics, values, ci, fixed,
                      warned: bool) -> None:
    truth = K.array
    for j, nm in enumerate(("kx", "ky", "u0", "v0")):
        if fixed[j]:
            continue
        lo, hi = ci[j]
        covered = bool(lo <= truth[j] <= hi) if np.isfinite(lo) and np.isfinite(hi) else None
        if j < 2:
            off = abs(values[j] / truth[j] - 1.0) > 0.5
            pp = False
        else:
            off = abs(values[j] - truth[j]) > 0.5 * IMAGE_SIZE[j - 2]
            pp = abs(values[j] - truth[j]) > 300.0
        tally.answer(est, nm, kind, seed, covered, warned, off, pp)


CAL_ESTIMATES = {  # name: (model, noise given, refine, camera)
    "closed_form_4": (4, False, False, C1),
    "closed_form_4_noise_given": (4, True, False, C1),
    "refined_4": (4, False, True, C1),
    "closed_form_3": (3, False, False, SQUARE),
    "closed_form_1": (1, False, False, SQUARE),
}


def calibration_tasks(counts: dict) -> list[tuple[str, int, str]]:
    """``(kind, case, estimate)`` of every calibration case, in the table's order."""
    out = []
    for kind in CAL_KINDS:
        minimal = bool(CAL_KINDS[kind].get("minimal"))
        share = CAL_SHARE.get(kind, 1)
        for case in range(counts["minimal"] if minimal else counts["calibration"] * share):
            for est, (_, given, ref, _) in CAL_ESTIMATES.items():
                # a minimal set's noise given is its assumed noise: the same answer as without it
                if not (ref and case >= counts["refine"] * share) and not (minimal and given):
                    out.append((kind, case, est))
    return out


def calibration_task(task: tuple[str, int, str]) -> _Events:
    """One calibration estimate on one seeded scene (its seed comes from the kind and the case)."""
    kind, case, est = task
    model, given, ref, K = CAL_ESTIMATES[est]
    ev = _Events()
    sc = calibration_case(kind, case, K, model)
    pars = ("kx", "ky", "u0", "v0") if model != 1 else ("kx", "ky")
    try:
        a = assess_calibration(sc["corners"], model, principal_point=(K.u0, K.v0) if model == 1 else None,
                               image_size=IMAGE_SIZE, noise_px=sc["sigma"] if given else None, refine=ref)
    except StudyError:
        ev.refused(est, pars, kind, sc["seed"])
        return ev
    _score_intrinsics(ev, est, kind, sc["seed"], K, a.values, a.ci95, a.fixed, bool(a.warnings))
    return ev


# ------------------------------------------------------------------------------------------------ poses
def _rect_in_rig(rig: Rig, rng: np.random.Generator, a: float, b: float, tilt):
    """A rectangle pose ``(R_1r, t_1r)`` in camera 1's frame, seen whole by both cameras, its front facing them."""
    for _ in range(5000):
        ctr = np.array([rng.uniform(-150, 150), rng.uniform(-100, 100), rng.uniform(1800, 2200)])
        toward = -ctr / np.linalg.norm(ctr)
        ti = math.radians(rng.uniform(*tilt))
        az = rng.uniform(0, 2 * math.pi)
        e1 = cross(toward, [0.0, 1.0, 0.0])
        e1 /= np.linalg.norm(e1)
        e2 = cross(toward, e1)
        nrm = math.cos(ti) * toward + math.sin(ti) * (math.cos(az) * e1 + math.sin(az) * e2)
        x0 = cross(nrm, [0.0, 1.0, 0.0])
        x0 /= np.linalg.norm(x0)
        spin = rng.uniform(0, 2 * math.pi)
        x = math.cos(spin) * x0 + math.sin(spin) * cross(nrm, x0)
        R = np.stack([x, cross(nrm, x), nrm], axis=1)  # columns: rectangle axes in camera 1 (rig frame)
        X = rectangle_corners(a, b) @ R.T + ctr
        ok = True
        for cam in (1, 2):
            _, inside = rig.view(X, cam)
            c = rig.cameras[cam - 1]
            if not inside.all() or (c.R @ nrm) @ (X.mean(0) @ c.R.T + c.t) >= 0:
                ok = False
                break
        if ok:
            return R, ctr, X
    raise StudyError("coverage: could not place a rectangle in both cameras")


def pose_tasks(counts: dict) -> list[tuple[int, int]]:
    """``(kind index, case)`` of every camera-pose case, in the table's order."""
    return [(kc, case) for kc, kind in enumerate(POSE_KINDS)
            for case in range(counts["pose"] * POSE_SHARE.get(kind, 1))]


def pose_task(task: tuple[int, int], rig: Rig | None = None) -> _Events:
    """R_1w, R_12 (two cameras) and t_1 (one camera, size given) of one seeded rectangle (module docstring)."""
    kc, case = task
    rig = load_spec("pose_two_cameras") if rig is None else rig
    kind, p = list(POSE_KINDS.items())[kc]
    K1, K2 = rig.cameras[0].intrinsics, rig.cameras[1].intrinsics
    ev = _Events()
    seed = [SEED, _CODES["pose"], kc, case]
    rng = np.random.default_rng(seed)
    sd = "/".join(map(str, seed))
    sigma = float(rng.choice(SIGMAS))
    a, b = 150.0 * p["scale"], 100.0 * p["scale"]
    R, ctr, X = _rect_in_rig(rig, rng, a, b, p["tilt"])
    uv1 = rig.view(X, 1)[0] + rng.normal(0, sigma, (4, 2))
    uv2 = rig.view(X, 2)[0] + rng.normal(0, sigma, (4, 2))
    R1w = rig.cameras[0].R @ R  # rectangle axes in camera 1
    R2w = rig.cameras[1].R @ R
    try:
        ans = assess_camera_pose(uv1, K1, uv2, K2, noise_px=sigma)
    except StudyError:
        ev.refused("camera_pose_R1w", ("angle",), kind, sd)
        ev.refused("camera_pose_R12", ("angle",), kind, sd)
    else:
        w = bool(ans.warnings)
        e1 = float(angle_deg(ans.cameras[0].R, R1w))
        ev.answer("camera_pose_R1w", "angle", kind, sd, e1 <= ans.cameras[0].bound95_deg, w, e1 > OFF_ANGLE_DEG)
        e12 = float(angle_deg(ans.R12, R1w @ R2w.T))
        ev.answer("camera_pose_R12", "angle", kind, sd, e12 <= ans.R12_bound95_deg, w, e12 > OFF_ANGLE_DEG)
    t1 = rig.cameras[0].R @ ctr + rig.cameras[0].t
    try:
        one = assess_camera_pose(uv1, K1, noise_px=sigma, half_sides=(a, b))
    except StudyError:
        ev.refused("camera_pose_t1", ("t",), kind, sd)
        return ev
    cam = one.cameras[0]
    d = cam.t - t1
    m2 = float(d @ np.linalg.solve(cam.t_cov, d)) if np.all(np.isfinite(cam.t_cov)) else math.inf
    # 95 % ellipsoid of a 3-D Gaussian: chi2_3(0.95) = 7.815
    ev.answer("camera_pose_t1", "t", kind, sd, m2 <= 7.8147, bool(one.warnings),
              float(np.linalg.norm(d) / np.linalg.norm(t1)) > 0.5)
    return ev


def _lines(rig: Rig, rng: np.random.Generator, n: int, near_epipolar: bool):
    """``n`` segments seen by both cameras (camera 2 sees other points of the same line); near_epipolar: within
    0.3-3 deg of the plane through the segment's centre and both optical centres."""
    C1w = -rig.cameras[0].R.T @ rig.cameras[0].t
    C2w = -rig.cameras[1].R.T @ rig.cameras[1].t
    out = []
    for _ in range(100 * n):
        c = rng.uniform([-150, -100, 1800], [150, 100, 2200])
        if near_epipolar:
            e = cross(c - C1w, C2w - C1w)
            e /= np.linalg.norm(e)
            din = rng.normal(size=3)
            din -= (din @ e) * e
            din /= np.linalg.norm(din)
            phi = math.radians(rng.uniform(0.3, 3.0)) * rng.choice([-1.0, 1.0])
            d = math.cos(phi) * din + math.sin(phi) * e
        else:
            d = rng.normal(size=3)
            d /= np.linalg.norm(d)
        L = rng.uniform(150, 300)
        A, B = c - 0.5 * L * d, c + 0.5 * L * d
        sa, sb = rng.uniform(0.0, 0.3), rng.uniform(0.7, 1.0)
        X1 = np.stack([A, B])
        X2 = np.stack([A + sa * (B - A), A + sb * (B - A)])
        p1, ok1 = rig.view(X1, 1)
        p2, ok2 = rig.view(X2, 2)
        if ok1.all() and ok2.all() and np.linalg.norm(p1[1] - p1[0]) > 20 and np.linalg.norm(p2[1] - p2[0]) > 20:
            Lc = rig.cameras[0].R @ (B - A)
            out.append((p1, p2, Lc / np.linalg.norm(Lc)))
            if len(out) == n:
                break
    p1, p2, L = (np.stack(x) for x in zip(*out))
    return p1, p2, L


def free_rig(rng: np.random.Generator, baseline, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Camera 2 ``(R_2, t_2)`` (x_c2 = R_2 x_c1 + t_2) of a two-camera rig in camera 1's frame: centre at a random
    offset of length ``baseline`` (mm, uniform in the range; mostly sideways), converging on ``target`` (jittered by
    50 mm). Camera 1 is C1 at the origin looking along +z, camera 2 is C2."""
    bl = rng.uniform(*baseline)
    off = rng.normal(size=3)
    off[2] *= 0.3
    off = bl * off / np.linalg.norm(off)
    return look_at(off, target + rng.normal(0, 50, 3), up=(0.0, -1.0, 0.0))


def _in_image(p: np.ndarray, margin: float = 5.0) -> bool:
    W, H = IMAGE_SIZE
    return bool(np.all((p[:, 0] > margin) & (p[:, 0] < W - 1 - margin) & (p[:, 1] > margin)
                       & (p[:, 1] < H - 1 - margin)))


def plane_points(rng: np.random.Generator, baseline, points, patch) -> tuple[np.ndarray, np.ndarray, np.ndarray,
                                                                           np.ndarray]:
    """A seeded plane-pose scene: ``(points1 (k, 2), points2 (k, 2), R_12, n)`` exact, with the true normal ``n`` in
    camera 1 oriented as :func:`study.geometry.pose.plane_normal_from_points` orients it ((P0->P1) x (P0->P2)).
    The rig is :func:`free_rig`; the plane passes through a point 1.5-3 m in front of camera 1, tilted 0-60 deg from
    the line of sight; the k points (``points`` range) lie in a disc of radius ``patch`` (mm, range) on it."""
    for _ in range(1000):
        ctr = np.array([rng.uniform(-200, 200), rng.uniform(-150, 150), rng.uniform(1500, 3000)])
        R2, t2 = free_rig(rng, baseline, ctr)
        toward = -ctr / np.linalg.norm(ctr)
        tilt = math.radians(rng.uniform(0.0, 60.0))
        e1 = cross(toward, [0.0, 1.0, 0.0])
        e1 /= np.linalg.norm(e1)
        e2 = cross(toward, e1)
        az = rng.uniform(0, 2 * math.pi)
        nrm = math.cos(tilt) * toward + math.sin(tilt) * (math.cos(az) * e1 + math.sin(az) * e2)
        u = cross(nrm, e1)
        u /= np.linalg.norm(u)
        v = cross(nrm, u)
        k = int(rng.integers(points[0], points[1] + 1))
        r = rng.uniform(*patch) * np.sqrt(rng.uniform(0, 1, k))
        th = rng.uniform(0, 2 * math.pi, k)
        X = ctr + (r * np.cos(th))[:, None] * u + (r * np.sin(th))[:, None] * v
        p1 = project_world(X, np.eye(3), np.zeros(3), C1)
        p2 = project_world(X, R2, t2, C2)
        if (_in_image(p1) and _in_image(p2) and np.all((X @ R2.T + t2)[:, 2] > 0)
                and np.min(np.linalg.norm(p1[1:] - p1[0], axis=1)) > 5):
            n = nrm if cross(X[1] - X[0], X[2] - X[0]) @ nrm > 0 else -nrm
            return p1, p2, R2.T, n
    raise StudyError("coverage: could not place the plane's points in both cameras")


def plane_tasks(counts: dict) -> list[tuple[int, int]]:
    """``(kind index, case)`` of every plane-pose case, in the table's order."""
    return [(kc, case) for kc, kind in enumerate(PLANE_KINDS) for case in range(counts["plane"] * PLANE_SHARE[kind])]


def plane_task(task: tuple[int, int]) -> _Events:
    """The normal of one seeded plane (:func:`plane_points`) through ``assess_plane_pose`` at the given noise."""
    kc, case = task
    kind, p = list(PLANE_KINDS.items())[kc]
    ev = _Events()
    seed = [SEED, _CODES["plane"], kc, case]
    rng = np.random.default_rng(seed)
    sd = "/".join(map(str, seed))
    p1, p2, R12, n = plane_points(rng, **p)
    sigma = float(rng.choice(SIGMAS))
    q1 = p1 + rng.normal(0, sigma, p1.shape)
    q2 = p2 + rng.normal(0, sigma, p2.shape)
    try:
        ans = assess_plane_pose(q1, q2, C1, C2, R12, noise_px=sigma)
    except StudyError:
        ev.refused("plane_pose_normal", ("angle",), kind, sd)
        return ev
    e = float(angle_between_deg(ans.normal, n))
    ev.answer("plane_pose_normal", "angle", kind, sd, e <= ans.bound95_deg, bool(ans.warnings), e > OFF_ANGLE_DEG)
    return ev


def _short_baseline_lines(rng: np.random.Generator, n: int):
    """``n`` segments (about 1.8-2.2 m away) seen by two cameras :data:`LINE_SHORT_BASELINE_MM` apart, each with its
    own rig (:func:`free_rig`): interpretation planes within a few degrees of each other. Returns the points, the
    truths and the rigs' R_12 (n, 3, 3)."""
    out = []
    for _ in range(100 * n):
        c = rng.uniform([-150, -100, 1800], [150, 100, 2200])
        R2, t2 = free_rig(rng, LINE_SHORT_BASELINE_MM, c)
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        L = rng.uniform(150, 300)
        A, B = c - 0.5 * L * d, c + 0.5 * L * d
        sa, sb = rng.uniform(0.0, 0.3), rng.uniform(0.7, 1.0)
        X2 = np.stack([A + sa * (B - A), A + sb * (B - A)])
        p1 = project_world(np.stack([A, B]), np.eye(3), np.zeros(3), C1)
        p2 = project_world(X2, R2, t2, C2)
        if (_in_image(p1) and _in_image(p2) and np.all((X2 @ R2.T + t2)[:, 2] > 0)
                and np.linalg.norm(p1[1] - p1[0]) > 20 and np.linalg.norm(p2[1] - p2[0]) > 20):
            out.append((p1, p2, d, R2.T))
            if len(out) == n:
                break
    return tuple(np.stack(x) for x in zip(*out))


def line_task(task: tuple[int, int], rig: Rig | None = None) -> _Events:
    """Line directions of one kind, line by line (module docstring); ``task = (kind index, lines)``."""
    kc, n_lines = task
    rig = load_spec("pose_two_cameras") if rig is None else rig
    kind = LINE_KINDS[kc]
    K1, K2 = rig.cameras[0].intrinsics, rig.cameras[1].intrinsics
    counts = {"lines": n_lines}
    ev = _Events()
    seed = [SEED, _CODES["lines"], kc]
    rng = np.random.default_rng(seed)
    sd = "/".join(map(str, seed))
    if kind == "short_baseline":
        return _short_baseline_line_task(rng, n_lines, kind, sd, ev)
    p1, p2, Lt = _lines(rig, rng, counts["lines"], kind == "near_epipolar")
    sig = rng.choice(SIGMAS, len(p1))
    for s in SIGMAS:
        sel = np.flatnonzero(sig == s)
        if not len(sel):
            continue
        q1 = p1[sel] + rng.normal(0, s, p1[sel].shape)
        q2 = p2[sel] + rng.normal(0, s, p2[sel].shape)
        ans = assess_line_pose(q1, q2, K1, K2, rig.R_12, noise_px=float(s))
        for k in range(len(sel)):
            if ans.status[k] != "ok":
                ev.refused("line_pose_direction", ("angle",), kind, sd)
                continue
            e = float(angle_between_deg(ans.directions[k], Lt[sel[k]]))
            ev.answer("line_pose_direction", "angle", kind, sd, e <= ans.bound95_deg[k], bool(ans.warnings[k]),
                         e > OFF_ANGLE_DEG)
    return ev


def _short_baseline_line_task(rng: np.random.Generator, n_lines: int, kind: str, sd: str, ev: _Events) -> _Events:
    """Line-pose near its singular regime: a rig per line with a baseline of :data:`LINE_SHORT_BASELINE_MM`."""
    p1, p2, Lt, R12 = _short_baseline_lines(rng, max(1, n_lines))
    sig = rng.choice(SIGMAS, len(p1))
    for k in range(len(p1)):
        s = float(sig[k])
        q1 = p1[k:k + 1] + rng.normal(0, s, (1, 2, 2))
        q2 = p2[k:k + 1] + rng.normal(0, s, (1, 2, 2))
        ans = assess_line_pose(q1, q2, C1, C2, R12[k], noise_px=s)
        if ans.status[0] != "ok":
            ev.refused("line_pose_direction", ("angle",), kind, sd)
            continue
        e = float(angle_between_deg(ans.directions[0], Lt[k]))
        ev.answer("line_pose_direction", "angle", kind, sd, e <= ans.bound95_deg[0], bool(ans.warnings[0]),
                  e > OFF_ANGLE_DEG)
    return ev


# ------------------------------------------------------------------------------------------- calibrate-images
#: the camera of the calibrate-images kind (320 x 240, no lens distortion: a modest resolution, so that a photograph
#: is drawn in about 35 ms of CPU) and its chessboard views per set
IMAGES_K = np.array([[265.0, 0.0, 167.5], [0.0, 266.0, 118.0], [0.0, 0.0, 1.0]])
IMAGES_SIZE = (320, 240)
IMAGES_PER_SET = 6
IMAGES_PARS = ("kx", "ky", "u0", "v0")
IMAGES_KIND = "chessboard_no_distortion"


def chessboard_photo(rng: np.random.Generator) -> np.ndarray:
    """One drawn photograph (:func:`study.world.drawn.draw_chessboard`, 9 x 6 inner corners, grey noise 1.5, blur
    0.7) of a chessboard before the distortion-free camera :data:`IMAGES_K`, rotated up to 35 deg about x and y and
    30 deg about z, about 11 squares away, every inner corner at least 12 px inside the image."""
    W, H = IMAGES_SIZE
    for _ in range(1000):
        R = exp(np.radians(rng.uniform([-35, -35, -30], [35, 35, 30])))
        t = rng.uniform([-4.5, -3.0, 10.5], [-3.5, -2.0, 12.5])
        uv = chessboard_truth(R, t, IMAGES_K, None).reshape(-1, 2)
        if np.all((uv > 12) & (uv < [W - 13, H - 13])):
            return draw_chessboard(IMAGES_SIZE, R, t, IMAGES_K, None, seed=int(rng.integers(1 << 31)))
    raise StudyError("coverage: could not place the chessboard")


def photo_task(index: int) -> ImageFeatures:
    """The detections of pool photograph ``index`` (drawn from its own seed; the detector of ``calibrate-images``,
    :func:`study.experiments.real.detect_features`, as the command runs it)."""
    rng = np.random.default_rng([SEED, _CODES["images"], 0, index])
    return detect_features(chessboard_photo(rng), f"board{index}", "chessboard", pattern=(9, 6))


def image_sets(counts: dict) -> list[np.ndarray]:
    """The pool photographs of every set: ``counts["image_sets"]`` seeded draws of :data:`IMAGES_PER_SET` distinct
    photographs out of the ``counts["images"]`` of the pool."""
    P = counts["images"]
    if P < IMAGES_PER_SET:
        return []
    rng = np.random.default_rng([SEED, _CODES["images"], 1])
    return [np.sort(rng.choice(P, IMAGES_PER_SET, replace=False)) for _ in range(counts["image_sets"])]


def images_task(task: tuple[int, list[ImageFeatures]]) -> tuple[_Events, list | None]:
    """calibrate-images (its defaults: model 4, the lens model chosen by the information criterion, the joint fit on
    every corner) on one set of pool photographs, from their detections (the command's steps after the detector:
    :func:`study.experiments.real.features_to_views`, :func:`study.experiments.real.self_calibrate`); the interval
    is the command's ``ci95``. Warned as the command warns (``study.cli.calibrate_images``: no maximum-likelihood
    step, photographs not used, lines dropped, the fit's own warnings). Returns the events and, per parameter,
    whether the interval held the truth (None: refused or no interval), for :func:`pooled_coverage_se`."""
    case, feats = task
    ev = _Events()
    sd = f"{SEED}/{_CODES['images']}/1/{case}"
    views, excluded = features_to_views(feats)
    boards = [f.board.grid if f.board is not None else None for f in feats]
    try:
        cal = self_calibrate(views, IMAGES_SIZE, model=4, distortion="auto", refine=True, excluded=excluded,
                             boards=boards)
    except StudyError:
        ev.refused("calibrate_images", IMAGES_PARS, IMAGES_KIND, sd)
        return ev, None
    warned = (not cal.converged or bool(cal.rejected) or bool(cal.dropped_lines) or bool(cal.warnings)
              or (cal.refined is not None and bool(cal.refined.warnings)))
    truth = np.array([IMAGES_K[0, 0], IMAGES_K[1, 1], IMAGES_K[0, 2], IMAGES_K[1, 2]])
    vals = np.asarray(cal.intrinsics.array, dtype=float)
    ci = cal.ci95 or {}
    hits: list = []
    for j, nm in enumerate(IMAGES_PARS):
        iv = ci.get(nm)
        covered = None if iv is None or not np.all(np.isfinite(iv)) else bool(iv[0] <= truth[j] <= iv[1])
        hits.append(covered)
        off = abs(vals[j] / truth[j] - 1.0) > 0.5 if j < 2 else abs(vals[j] - truth[j]) > 0.5 * IMAGES_SIZE[j - 2]
        ev.answer("calibrate_images", nm, IMAGES_KIND, sd, covered, warned, off,
                  j >= 2 and abs(vals[j] - truth[j]) > 300.0)
    return ev, hits


def pooled_coverage_se(sets: list[np.ndarray], hits: list, pool: int) -> np.ndarray:
    """Standard error (per parameter) of the coverage of random sets of ``k`` photographs drawn from one pool of
    ``pool`` photographs (an incomplete U-statistic: the sets share photographs, so the binomial standard error
    would be too small). Hoeffding's decomposition: ``var = k^2 zeta_1 / pool + p (1 - p) / S`` (``S`` sets,
    ``p`` the coverage); ``zeta_1``, the variance of a photograph's own effect, is the variance over photographs of
    the coverage of the sets that hold it, less its sampling part (``p (1 - p) / c_i`` for a photograph in ``c_i``
    sets), at least 0."""
    rows = [(s_, h) for s_, h in zip(sets, hits) if h is not None]
    out = np.full(len(IMAGES_PARS), np.nan)
    if len(rows) < 2:
        return out
    k = len(rows[0][0])
    member = np.zeros((len(rows), pool), bool)
    for r, (s_, _) in enumerate(rows):
        member[r, s_] = True
    for j in range(len(IMAGES_PARS)):
        ok = np.array([h[j] is not None for _, h in rows])
        if ok.sum() < 2:
            continue
        y = np.array([bool(h[j]) for _, h in rows], float)[ok]
        m = member[ok]
        p = float(y.mean())
        c = m.sum(0)
        used = c >= 2
        if used.sum() < 2:
            continue
        h_i = (m[:, used].T @ y) / c[used]
        zeta1 = max(0.0, float(np.var(h_i, ddof=1) - np.mean(p * (1 - p) / c[used])))
        out[j] = math.sqrt(k * k * zeta1 / pool + p * (1 - p) / len(y))
    return out


def _task(task: tuple) -> _Events:
    """The engine's task function: ``("calibration" | "pose" | "lines" | "plane", sub-task)``."""
    what, sub = task
    return {"calibration": calibration_task, "pose": pose_task, "lines": line_task, "plane": plane_task,
            "photo": photo_task, "images": images_task}[what](sub)


# ------------------------------------------------------------------------------------------------ the study
def criterion(coverage: float, se: float, with_interval: int, outside_unwarned: int) -> str:
    """The contract of a row (module docstring): ``"band"`` (coverage within :data:`TARGET` +- :data:`BAND` and two
    standard errors at most :data:`BAND`: enough draws that the band means something), ``"warned"`` (every answer
    outside its interval carries a warning; a kind whose error bars do not hold in the band is then honest in
    words), ``"refused"`` (no answer with an interval: every case refused), ``"few"`` (none of these, with too few
    draws to tell) or ``"fails"`` (none of these, with enough draws). An all-kinds row that is none of the first
    three is ``"kinds"`` when every one of its kinds is (:func:`coverage_study`)."""
    if with_interval == 0:
        return "refused"
    if outside_unwarned == 0:
        return "warned" if not (abs(coverage - TARGET) <= BAND and 2 * se <= BAND) else "band"
    if with_interval > 0 and abs(coverage - TARGET) <= BAND and 2 * se <= BAND:
        return "band"
    return "few" if not (2 * se <= BAND) else "fails"


def figure_rows(df: pd.DataFrame) -> pd.DataFrame:
    """The rows the figure draws: every estimate and parameter over all kinds, then the near-singular kinds
    :data:`KIND_ROWS` (each of their parameters)."""
    allr = df[df.kind == "all"]
    extra = [df[(df.estimate == est) & (df.kind == kind)] for est, kind in KIND_ROWS]
    return pd.concat([allr] + [e for e in extra if len(e)], ignore_index=True)


def coverage_study(counts: dict | None = None, engine: Engine | None = None) -> tuple[pd.DataFrame, dict]:
    """The whole study: ``(table, values)``; the table has one row per (estimate, parameter, kind) and an ``all``
    row per (estimate, parameter), with the coverage's standard error and the row's :func:`criterion`; the values
    (area ``coverage``) are the ``all`` coverages, the refusal and warning fractions, the count of answers more than
    50 % off without a warning and the rows of the figure that meet neither criterion.

    The cases are seeded tasks run by ``engine`` (:class:`study.experiments.engine.Engine`; ``None``: serially in
    this process); their results are tallied in task order, so the table's bytes do not depend on the workers.
    The rig is ``scenes/pose_two_cameras.toml``. calibrate-images runs in two rounds: the pool photographs (drawn
    and detected), then the sets (calibrated from the pool's detections)."""
    counts = {**COUNTS, **(counts or {})}
    sets = image_sets(counts)
    tasks = ([("calibration", t) for t in calibration_tasks(counts)] + [("pose", t) for t in pose_tasks(counts)]
             + [("lines", (kc, counts["lines"])) for kc in range(len(LINE_KINDS))]
             + [("plane", t) for t in plane_tasks(counts)]
             + [("photo", i) for i in range(counts["images"] if sets else 0)])
    eng = Engine(workers=1) if engine is None else engine
    tally = _Tally()
    feats = []
    for ev in eng.map(_task, tasks, desc="coverage"):
        if isinstance(ev, _Events):
            ev.replay(tally)
        else:
            feats.append(ev)
    hits = []
    if sets:
        for ev, h in eng.map(_task, [("images", (k, [feats[i] for i in s])) for k, s in enumerate(sets)],
                             desc="coverage sets"):
            ev.replay(tally)
            hits.append(h)
    df = tally.table()
    if sets:
        se = pooled_coverage_se(sets, hits, counts["images"])
        for j, nm in enumerate(IMAGES_PARS):
            df.loc[(df.estimate == "calibrate_images") & (df.parameter == nm), "coverage_se"] = se[j]
        df.loc[df.estimate == "calibrate_images", "se_source"] = "pooled sets (Hoeffding)"
    df["criterion"] = [criterion(c, e, int(n), int(o)) for c, e, n, o in
                       zip(df.coverage, df.coverage_se, df.with_interval, df.outside_unwarned)]
    # an all-kinds row outside the band meets the contract when each of its kinds does ("kinds")
    ok = {"band", "warned", "refused"}
    for i in df.index[(df.kind == "all") & ~df.criterion.isin(ok)]:
        own = df[(df.estimate == df.at[i, "estimate"]) & (df.parameter == df.at[i, "parameter"]) & (df.kind != "all")]
        if len(own) and own.criterion.isin(ok).all():
            df.at[i, "criterion"] = "kinds"
    allr = df[df.kind == "all"]
    vals: dict = {}
    for _, r in allr.iterrows():
        key = f"{r.estimate}_{r.parameter}"
        vals[f"coverage_{key}"] = {"value": float(r.coverage), "note": (
            f"fraction of the {int(r.with_interval)} answered cases with an interval whose 95 % interval holds the "
            f"truth ({r.estimate}, {r.parameter}; all kinds; target 0.95 +- 0.03; standard error "
            f"{r.coverage_se:.3f}, {r.se_source})")}
        vals[f"refused_{key}"] = {"value": float(r.refused / r.cases), "note": f"fraction of the {int(r.cases)} cases "
                                  f"refused ({r.estimate}, {r.parameter})"}
        vals[f"warned_{key}"] = {"value": float(r.warned / max(r.answered, 1)), "note": f"fraction of the "
                                 f"{int(r.answered)} answers with a warning ({r.estimate}, {r.parameter})"}
    vals["off50_unwarned_total"] = {"value": int(allr.off50_unwarned.sum()), "note": (
        "answers more than 50 % off (kx, ky relative; u0, v0 by half the image; angles by 29 deg) without a warning, "
        f"over every estimate and kind ({int(allr.answered.sum())} parameter answers); target 0")}
    vals["off50_total"] = {"value": int(allr.off50.sum()), "note": "answers more than 50 % off, warned or not"}
    vals["outside_unwarned_total"] = {"value": int(allr.outside_unwarned.sum()), "note": (
        "answers outside their own 95 % interval without a warning, over every estimate and kind (about 5 % of the "
        "answers without a warning are expected there)")}
    vals["pp300_unwarned_total"] = {"value": int(allr.pp300_unwarned.sum()), "note": (
        "principal points more than 300 px off without a warning; target 0")}
    cov = allr.coverage.dropna()
    vals["coverage_min"] = {"value": float(cov.min()), "note": "smallest coverage over the estimates (target >= 0.92)"}
    vals["coverage_max"] = {"value": float(cov.max()), "note": "largest coverage over the estimates (target <= 0.98)"}
    fig = figure_rows(df)
    bad = fig[fig.criterion.isin(["few", "fails"])]
    vals["figure_rows_failing"] = {"value": int(len(bad)), "note": (
        f"rows of the figure ({len(fig)}: every estimate over all kinds and the near-singular kinds) with neither "
        f"the coverage within 95 +- 3 % (2 standard errors at most 3 %, i.e. about {MIN_CASES} answers) nor a warning "
        f"on every answer outside its interval; target 0"
        + (": " + ", ".join(f"{r.estimate} {r.parameter} {r.kind} ({r.criterion})" for _, r in bad.iterrows())
           if len(bad) else ""))}
    vals["figure_rows_warned"] = {"value": int((fig.criterion == "warned").sum()), "note": (
        "rows of the figure outside the band (or with too few draws for it) whose every answer outside its interval "
        "carries a warning")}
    kinds = df[df.kind != "all"]
    kbad = kinds[kinds.criterion.isin(["few", "fails"])]
    vals["kind_rows_failing"] = {"value": int(len(kbad)), "note": (
        f"per-kind rows of the table ({len(kinds)}: estimate, parameter, kind) with neither the coverage within 95 +- "
        "3 % (2 standard errors at most 3 %) nor a warning on every answer outside its interval (nor every case "
        "refused); target 0" + (": " + ", ".join(f"{r.estimate} {r.parameter} {r.kind} ({r.criterion}, "
                                                 f"{r.coverage:.3f} of {int(r.with_interval)})"
                                                 for _, r in kbad.iterrows()) if len(kbad) else ""))}
    vals["cases_total"] = {"value": int(allr.cases.sum()), "note": "parameter cases of the study (all estimates)"}
    return df, vals
