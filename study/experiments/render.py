"""The chain on rendered images (issue 4): corner accuracy, self-calibration and ``1R2`` from renders.

Every study here renders with :class:`study.world.render.Renderer`, detects with :mod:`study.world.features` and feeds
the corners to :func:`study.geometry.calibration.calibrate` and :func:`study.geometry.pose.rotation_from_rectangle`, next to
the same chain fed with the analytic projections plus Gaussian noise of the *measured* corner error
("matching noise"), so that a difference between the two isolates what rendering adds beyond its RMS.

Cameras: model 4 uses the paper's C1 / C2 (Sec. VI-A); models 1 and 3 assume ``kx = ky``, so their ground
truth is the square-pixel camera ``k = (kx + ky) / 2`` with the same principal point (model 1 is given
the true principal point). Views: ``scenes/calibration_c1.toml`` (for C2 the same sampler with C2's
intrinsics); the two-camera rig: ``scenes/render_rig.toml``.
"""
from __future__ import annotations

import dataclasses
from typing import Iterable

import numpy as np
import pandas as pd

from study.errors import StudyError
from study.geometry.calibration import calibrate
from study.geometry.camera import C1, C2, Intrinsics, project_world, rectangle_corners
from study.geometry.pose import relative_rotation, rotation_from_rectangle
from study.geometry.so3 import angle_deg
from study.world.features import detect_rectangle
from study.world.primitives import Quad
from study.world.render import Renderer, degrade
from study.world.specs import load_spec

CAMERAS = {"C1": C1, "C2": C2}


def square_pixel(K: Intrinsics) -> Intrinsics:
    """The model-1/3 ground truth for ``K``: ``kx = ky = (kx + ky) / 2``, same principal point."""
    k = 0.5 * (K.kx + K.ky)
    return Intrinsics(k, k, K.u0, K.v0)


def render_quads(renderer, K: Intrinsics, R: np.ndarray, t: np.ndarray, a: float, b: float) -> list[np.ndarray]:
    """Clean renders (uint8 RGB) of the white, P1-marked rectangle (a, b) in every view ``(R[i], t[i])``."""
    quad = Quad(rectangle_corners(a, b), color=(1.0, 1.0, 1.0))
    return [renderer.render([quad], K, R[i], t[i]).rgb for i in range(len(R))]


def detect_all(images: Iterable[np.ndarray], **kw) -> tuple[np.ndarray, np.ndarray]:
    """Corners (n, 4, 2) of every image (NaN rows where detection failed) and the ok mask (n,)."""
    out, ok = [], []
    for i, img in enumerate(images):
        try:
            out.append(detect_rectangle(img, name=f"view {i}", **kw))
            ok.append(True)
        except StudyError:
            out.append(np.full((4, 2), np.nan))
            ok.append(False)
    return np.array(out), np.array(ok)


def calibration_views(cam: str, n: int | None = None, spec: str = "scenes/calibration_c1.toml"):
    """The calibration sequence of ``spec`` re-targeted to camera ``cam`` (model-4 truth) and its poses."""
    seq = load_spec(spec)
    seq = dataclasses.replace(seq, camera=CAMERAS[cam])
    R, t = seq.sample(n)
    return seq, R, t


def calib_errors(res, K: Intrinsics) -> dict[str, float]:
    """Relative errors (%) of kx, ky and principal-point errors (px) of a single or batched result."""
    arr = np.asarray(res.array, dtype=float)
    return {"kx_err_pct": 100 * (arr[..., 0] - K.kx) / K.kx, "ky_err_pct": 100 * (arr[..., 1] - K.ky) / K.ky,
            "u0_err_px": arr[..., 2] - K.u0, "v0_err_px": arr[..., 3] - K.v0}


def calibrate_model(corners: np.ndarray, model: int, K: Intrinsics):
    """Closed form of ``model`` (model 1 given the true principal point of ``K``)."""
    return calibrate(corners, model, principal_point=(K.u0, K.v0) if model == 1 else None)


def matching_noise(truth: np.ndarray, sigma: float, trials: int, seed: int) -> np.ndarray:
    """``trials`` copies of the analytic corners plus N(0, sigma^2) per coordinate: (trials, n, 4, 2)."""
    rng = np.random.default_rng(seed)
    return truth[None] + rng.normal(0.0, sigma, (trials,) + truth.shape)


def relative_rotation_errors(rig, rects, renderer=None, K_used: tuple[Intrinsics, Intrinsics] | None = None,
                             corners: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """Angle (deg) between ``1R2`` from each placement's two views and the rig's true ``1R2``.

    ``corners`` (two (n, 4, 2) arrays) are used when given, else the placements are rendered and detected.
    ``K_used`` are the intrinsics fed to :func:`study.geometry.pose.rotation_from_rectangle` (default: the truth).
    """
    K1, K2 = K_used or (rig.cameras[0].intrinsics, rig.cameras[1].intrinsics)
    c1, c2 = corners if corners is not None else rig_corners(rig, rects, renderer)[0]
    R1 = rotation_from_rectangle(c1, K1)
    R2 = rotation_from_rectangle(c2, K2)
    R12 = relative_rotation(R1, R2)
    return angle_deg(R12, rig.relative_rotation(0, 1))


def rig_corners(rig, rects, renderer) -> tuple[tuple[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray], np.ndarray]:
    """Detected corners in cameras 1 and 2, their analytic truth, and the mask of placements detected in
    both images."""
    det = [[], []]
    tru = [[], []]
    ok = np.ones(len(rects), bool)
    for i, rc in enumerate(rects):
        quad = Quad(rc.corners_w, color=(1.0, 1.0, 1.0))
        for j in (0, 1):
            cam = rig.cameras[j]
            fr = renderer.render([quad], cam.intrinsics, cam.R, cam.t)
            tru[j].append(project_world(rc.corners_w, cam.R, cam.t, cam.intrinsics))
            try:
                det[j].append(detect_rectangle(fr.rgb, name=f"placement {i} camera {j + 1}"))
            except StudyError:
                det[j].append(tru[j][-1] * np.nan)
                ok[i] = False
    return (np.array(det[0]), np.array(det[1])), (np.array(tru[0]), np.array(tru[1])), ok


def corner_table(label: str, K: Intrinsics, det: np.ndarray, truth: np.ndarray, ok: np.ndarray):
    """Long table: one row per (view, corner) with detected and true (u, v), errors and the camera."""
    n = len(truth)
    view = np.repeat(np.arange(n), 4)
    corner = np.tile(np.arange(1, 5), n)
    d = det.reshape(-1, 2)
    tr = truth.reshape(-1, 2)
    okr = np.repeat(ok, 4)
    du = np.where(okr, d[:, 0] - tr[:, 0], 0.0)
    dv = np.where(okr, d[:, 1] - tr[:, 1], 0.0)
    return pd.DataFrame({"set": label, "kx": K.kx, "ky": K.ky, "u0": K.u0, "v0": K.v0, "view": view,
                         "corner": corner, "u_true": tr[:, 0], "v_true": tr[:, 1],
                         "u_det": np.where(okr, d[:, 0], 0.0), "v_det": np.where(okr, d[:, 1], 0.0),
                         "du": du, "dv": dv, "detected": okr})


def corners_from_table(df, label: str) -> tuple[np.ndarray, np.ndarray, np.ndarray, Intrinsics]:
    """(detected (n,4,2), truth (n,4,2), detected-mask (n,), K) of one set of the corner table."""
    g = df[df["set"] == label].sort_values(["view", "corner"])
    if g.empty:
        raise StudyError(f"render_corners table: no set {label!r}")
    n = len(g) // 4
    det = g[["u_det", "v_det"]].to_numpy().reshape(n, 4, 2)
    tru = g[["u_true", "v_true"]].to_numpy().reshape(n, 4, 2)
    ok = g["detected"].to_numpy().reshape(n, 4).all(axis=1)
    r = g.iloc[0]
    return det, tru, ok, Intrinsics(float(r.kx), float(r.ky), float(r.u0), float(r.v0))


def corners_study(calib_spec: str = "scenes/calibration_c1.toml",
                  rig_spec: str = "scenes/render_rig.toml") -> tuple[pd.DataFrame, dict]:
    """Corners detected in clean renders against the analytic projection: ``(corner table, values)``.

    The calibration views of ``calib_spec`` for C1, C2 and their square-pixel variants (the model-1/3 truths)
    and the rectangle placements of ``rig_spec`` in both rig cameras; one row per (set, view, corner).
    """
    rows = []
    with Renderer() as r:
        for cam in ("C1", "C2"):
            seq, R, t = calibration_views(cam, spec=calib_spec)
            for label, K in ((f"calib_{cam}", seq.camera), (f"calib_{cam}_square", square_pixel(seq.camera))):
                truth = project_world(rectangle_corners(seq.a, seq.b), R, t, K)
                det, ok = detect_all(render_quads(r, K, R, t, seq.a, seq.b))
                rows.append(corner_table(label, K, det, truth, ok))
        rig = load_spec(rig_spec)
        rects = rig.sample_placements()
        (d1, d2), (t1, t2), ok = rig_corners(rig, rects, r)
        for j, (d, tr) in enumerate(((d1, t1), (d2, t2))):
            rows.append(corner_table(f"rig_{rig.cameras[j].name}", rig.cameras[j].intrinsics, d, tr, ~np.isnan(d).any(axis=(1, 2))))
    df = pd.concat(rows, ignore_index=True)

    good = df[df.detected]
    e = np.hypot(good.du, good.dv)
    rms = float(np.sqrt(np.mean(e ** 2)))

    values = {
        "corner_rms_px": {"value": round(rms, 4), "note": "RMS corner error, clean 768x576 renders vs analytic projection"},
        "corner_max_px": {"value": round(float(e.max()), 4), "note": "largest corner error, clean renders"},
        "corner_bias_px": {"value": [round(float(good.du.mean()), 4), round(float(good.dv.mean()), 4)],
                           "note": "mean (du, dv): a half-pixel convention error would show as ~0.5"},
        "corner_views": {"value": int(len(df) // 4), "note": "rendered views in the corner-accuracy table"},
        "corner_views_failed": {"value": int((~df.detected).sum() // 4), "note": "views whose rectangle was not detected"},
    }
    return df, values


def calibration_study(df: pd.DataFrame, rig_spec: str = "scenes/render_rig.toml", trials: int = 500,
                      seed0: int = 20060504) -> tuple[pd.DataFrame, pd.DataFrame, dict]:
    """Self-calibration (models 1, 3, 4) and ``1R2`` from rendered views, against matching noise.

    ``df`` is the corner table of :func:`corners_study`. Calibrates from the rendered corners and from the
    analytic corners plus Gaussian noise whose sigma per coordinate matches the measured corner error of that set
    (``trials`` draws, seeds from ``seed0``); estimates ``1R2`` of ``rig_spec`` from each rectangle placement with the
    true and with the self-calibrated (model 4, from the rendered calibration views) intrinsics. Returns
    ``(calibration table, rotation table, values)``.
    """
    rows, values, selfcal = [], {}, {}
    for cam in ("C1", "C2"):
        for model in (4, 3, 1):
            label = f"calib_{cam}" if model == 4 else f"calib_{cam}_square"
            det, tru, ok, K = corners_from_table(df, label)
            d = (det - tru)[ok]
            sigma = float(np.sqrt(np.mean(d ** 2)))  # per coordinate
            rend = calibrate_model(det[ok], model, K)
            if model == 4:
                selfcal[cam] = rend.intrinsics
            er = {k: float(v) for k, v in calib_errors(rend, K).items()}
            rows.append({"camera": cam, "model": model, "source": "rendered", "stat": "value", "views": int(ok.sum()),
                         "sigma_px": sigma, **er})
            seed = seed0 + 10 * model + (0 if cam == "C1" else 1)
            mc = calibrate_model(matching_noise(tru[ok], sigma, trials, seed), model, K)
            em = {k: np.asarray(v)[mc.valid] for k, v in calib_errors(mc, K).items()}
            for stat, f in (("rms", lambda x: np.sqrt(np.mean(x ** 2))), ("p50_abs", lambda x: np.median(np.abs(x))),
                            ("p95_abs", lambda x: np.percentile(np.abs(x), 95))):
                rows.append({"camera": cam, "model": model, "source": "analytic+noise", "stat": stat,
                             "views": int(ok.sum()), "sigma_px": sigma, "seed": seed, "valid": int(mc.valid.sum()),
                             **{k: float(f(v)) for k, v in em.items()}})
            # where the rendered error falls in the matching-noise distribution (two-sided, per parameter)
            keys = ("kx_err_pct", "ky_err_pct") + (("u0_err_px", "v0_err_px") if model != 1 else ())
            pct = {k: float(np.mean(np.abs(em[k]) <= abs(er[k])) * 100) for k in keys}
            rows.append({"camera": cam, "model": model, "source": "rendered", "stat": "percentile_in_noise",
                         "views": int(ok.sum()), "sigma_px": sigma, **pct})
            kerr = max(abs(er["kx_err_pct"]), abs(er["ky_err_pct"]))
            values[f"calib_{cam}_m{model}_k_err_pct"] = {
                "value": round(kerr, 4),
                "note": f"camera {cam}, model {model}: largest |kx|,|ky| relative error (%) from rendered views"}
            values[f"calib_{cam}_m{model}_k_err_pct_noise_rms"] = {
                "value": round(float(max(rows[-4]["kx_err_pct"], rows[-4]["ky_err_pct"])), 4),
                "note": f"camera {cam}, model {model}: RMS of kx/ky error (%) with analytic corners + matching noise"}
            if model != 1:
                values[f"calib_{cam}_m{model}_pp_err_px"] = {
                    "value": round(float(np.hypot(er["u0_err_px"], er["v0_err_px"])), 3),
                    "note": f"camera {cam}, model {model}: principal-point error (px) from rendered views"}
    cal = pd.DataFrame(rows)

    # relative rotation of the rig's two cameras
    rig = load_spec(rig_spec)
    (d1, t1), (d2, t2) = [corners_from_table(df, f"rig_{c.name}")[:2] for c in rig.cameras[:2]]
    ok = ~(np.isnan(d1).any(axis=(1, 2)) | np.isnan(d2).any(axis=(1, 2)))
    ok &= corners_from_table(df, f"rig_{rig.cameras[0].name}")[2] & corners_from_table(df, f"rig_{rig.cameras[1].name}")[2]
    sig = float(np.sqrt(np.mean(np.concatenate([(d1 - t1)[ok], (d2 - t2)[ok]]) ** 2)))
    e_true = relative_rotation_errors(rig, None, corners=(d1[ok], d2[ok]))
    e_exact = relative_rotation_errors(rig, None, corners=(t1[ok], t2[ok]))
    K_sc = (selfcal[rig.cameras[0].name], selfcal[rig.cameras[1].name])  # rig cameras are C1, C2
    e_sc = relative_rotation_errors(rig, None, K_used=K_sc, corners=(d1[ok], d2[ok]))
    rng_seed = seed0 + 99
    n1 = matching_noise(t1[ok], sig, trials, rng_seed)
    n2 = matching_noise(t2[ok], sig, trials, rng_seed + 1)
    e_mc = relative_rotation_errors(rig, None, corners=(n1, n2))
    rot = pd.DataFrame({"placement": np.flatnonzero(ok), "err_deg_rendered": e_true, "err_deg_rendered_selfcal": e_sc,
                        "err_deg_analytic": e_exact, "err_deg_noise_median": np.median(e_mc, axis=0),
                        "err_deg_noise_p95": np.percentile(e_mc, 95, axis=0)})
    rot.insert(0, "sigma_px", sig)
    rot.insert(1, "noise_seeds", f"{rng_seed}/{rng_seed + 1}")
    values.update({
        "rot12_err_deg_rendered_median": {"value": round(float(np.median(e_true)), 5),
                                          "note": "1R2 error (deg) per rendered placement, true intrinsics: median"},
        "rot12_err_deg_rendered_max": {"value": round(float(np.max(e_true)), 5), "note": "... : largest"},
        "rot12_err_deg_selfcal_median": {"value": round(float(np.median(e_sc)), 5),
                                         "note": "1R2 error (deg), rendered placements, model-4 intrinsics self-calibrated from renders: median"},
        "rot12_err_deg_noise_median": {"value": round(float(np.median(e_mc)), 5),
                                       "note": "1R2 error (deg), analytic corners + matching noise: median over placements and trials"},
        "rot12_placements": {"value": int(ok.sum()), "note": "rectangle placements seen by both rig cameras"},
        "rot12_noise_seeds": {"value": [rng_seed, rng_seed + 1], "note": "default_rng seeds of the matching noise of "
                              "the 1R2 study's cameras 1 and 2 (analytic corners + noise)"},
    })
    return cal, rot, values


def noise_sweep(spec: str = "scenes/calibration_c1.toml", noises: Iterable[float] = (0, 5, 10, 20, 40),
                blurs: Iterable[float] = (0, 1, 2), draws: int = 2, seed0: int = 20060505) -> tuple[pd.DataFrame, dict]:
    """Image noise and blur: how corner error in rendered images turns into calibration error.

    Renders camera C1's calibration views of ``spec`` once, degrades them with Gaussian blur (sigma px) then
    Gaussian noise (sigma grey levels, seeded from ``seed0``), detects the corners and self-calibrates model 4.
    Returns ``(table, values)``.
    """
    noises = [float(x) for x in noises]
    blurs = [float(x) for x in blurs]
    seq, R, t = calibration_views("C1", spec=spec)
    K = seq.camera
    truth = project_world(rectangle_corners(seq.a, seq.b), R, t, K)
    with Renderer(seq.image_size) as r:
        clean = render_quads(r, K, R, t, seq.a, seq.b)
    rows = []
    for bi, blur in enumerate(blurs):
        for ni, noise in enumerate(noises):
            for draw in range(draws if noise > 0 else 1):
                seed = seed0 + 1000 * bi + 100 * ni + draw
                imgs = [degrade(im, noise, blur, seed + 7919 * i) for i, im in enumerate(clean)]
                det, ok = detect_all(imgs)
                e = (det - truth)[ok]
                row = {"blur_px": blur, "noise_grey": noise, "draw": draw, "seed": seed, "views": len(ok),
                       "detected": int(ok.sum()),
                       "corner_rms_px": float(np.sqrt(np.mean(np.sum(e ** 2, axis=-1)))) if ok.any() else np.nan,
                       "corner_bias_u_px": float(e[..., 0].mean()) if ok.any() else np.nan,
                       "corner_bias_v_px": float(e[..., 1].mean()) if ok.any() else np.nan}
                try:
                    res = calibrate_model(det[ok], 4, K)
                    row.update({k: float(v) for k, v in calib_errors(res, K).items()})
                except StudyError as exc:
                    row["calibration_error"] = str(exc)[:80]
                rows.append(row)
    df = pd.DataFrame(rows)

    g = noise_sweep_summary(df)
    worst = g.iloc[-1]
    values = {
        "sweep_corner_rms_px_worst": {"value": round(float(worst.rms), 4),
                                      "note": f"corner RMS at blur {worst.blur_px:g} px, noise {worst.noise_grey:g} grey levels"},
        "sweep_k_err_pct_worst": {"value": round(float(max(worst.k, worst.ky)), 4),
                                  "note": "model-4 kx/ky RMS error (%) at the worst sweep condition"},
        "sweep_detect_rate_min": {"value": round(float(g.det.min() / len(R)), 4),
                                  "note": "lowest fraction of views detected across the sweep"},
    }
    return df, values


REFERENCE = {"views": 8, "placements": 4, "noise_grey": 10.0, "blur_px": 1.0, "noise_seed": 20060506}


def noise_sweep_summary(df):
    """Per (blur, noise) condition of the noise/blur sweep table (render_noise_sweep.csv): mean corner RMS
    ``rms``, RMS of the model-4 kx / ky / v0 errors ``k``, ``ky``, ``v0`` and the mean detected views ``det``."""
    return df.groupby(["blur_px", "noise_grey"]).agg(
        rms=("corner_rms_px", "mean"), k=("kx_err_pct", lambda x: np.sqrt(np.mean(x ** 2))),
        ky=("ky_err_pct", lambda x: np.sqrt(np.mean(x ** 2))),
        v0=("v0_err_px", lambda x: np.sqrt(np.mean(x ** 2))), det=("detected", "mean")).reset_index()


def reference_metrics(calib_spec: str = "scenes/calibration_c1.toml",
                      rig_spec: str = "scenes/render_rig.toml") -> tuple[dict, dict]:
    """The reduced, seeded render study of the CI regression (a few seconds): metrics and tolerances.

    8 calibration views of C1 and of its square-pixel variant, rendered clean and once degraded (blur 1 px,
    noise 10 grey levels, fixed seed); 4 rig placements in both cameras. Tolerances allow for Mesa /
    BLAS differences between machines (pixels may differ in anti-aliasing), not for a convention error.
    """
    ref = REFERENCE
    seq, R, t = calibration_views("C1", n=ref["views"], spec=calib_spec)
    rig = load_spec(rig_spec)
    rects = rig.sample_placements(ref["placements"])
    Ksq = square_pixel(seq.camera)
    with Renderer(seq.image_size) as r:
        imgs = render_quads(r, seq.camera, R, t, seq.a, seq.b)
        imgs_sq = render_quads(r, Ksq, R, t, seq.a, seq.b)
        (d1, d2), (t1, t2), ok_rig = rig_corners(rig, rects, r)
    truth = project_world(rectangle_corners(seq.a, seq.b), R, t, seq.camera)
    truth_sq = project_world(rectangle_corners(seq.a, seq.b), R, t, Ksq)
    det, ok = detect_all(imgs)
    det_sq, ok_sq = detect_all(imgs_sq)
    noisy = [degrade(im, ref["noise_grey"], ref["blur_px"], ref["noise_seed"] + i) for i, im in enumerate(imgs)]
    det_n, ok_n = detect_all(noisy)
    e = (det - truth)[ok]
    en = (det_n - truth)[ok_n]
    m1 = calib_errors(calibrate_model(det_sq[ok_sq], 1, Ksq), Ksq)
    m4 = calib_errors(calibrate_model(det[ok], 4, seq.camera), seq.camera)
    rot = relative_rotation_errors(rig, None, corners=(d1[ok_rig], d2[ok_rig]))
    metrics = {
        "views_detected": int(ok.sum() + ok_sq.sum() + ok_n.sum()),
        "corner_rms_px": float(np.sqrt(np.mean(np.sum(e ** 2, -1)))),
        "corner_max_px": float(np.abs(e).max()),
        "corner_bias_u_px": float(e[..., 0].mean()),
        "corner_bias_v_px": float(e[..., 1].mean()),
        "corner_rms_px_noisy": float(np.sqrt(np.mean(np.sum(en ** 2, -1)))),
        "calib_m1_k_err_pct": float(m1["kx_err_pct"]),
        "calib_m4_kx_err_pct": float(m4["kx_err_pct"]),
        "rot12_err_deg_median": float(np.median(rot)),
    }
    tol = {"views_detected": {"abs": 0}, "corner_rms_px": {"abs": 0.01}, "corner_max_px": {"abs": 0.05},
           "corner_bias_u_px": {"abs": 0.01}, "corner_bias_v_px": {"abs": 0.01},
           "corner_rms_px_noisy": {"abs": 0.01}, "calib_m1_k_err_pct": {"abs": 0.05},
           "calib_m4_kx_err_pct": {"abs": 0.4}, "rot12_err_deg_median": {"abs": 0.03}}
    return metrics, tol
