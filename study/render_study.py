"""The chain on rendered images (issue 4): corner accuracy, self-calibration and ``1R2`` from renders.

Every study here renders with :class:`study.render.Renderer`, detects with :mod:`study.features` and feeds
the corners to :func:`study.calibration.calibrate` and :func:`study.pose.rotation_from_rectangle`, next to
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

from study.camera import C1, C2, Intrinsics, project_world, rectangle_corners, rotation_angle_deg
from study.errors import StudyError

CAMERAS = {"C1": C1, "C2": C2}


def square_pixel(K: Intrinsics) -> Intrinsics:
    """The model-1/3 ground truth for ``K``: ``kx = ky = (kx + ky) / 2``, same principal point."""
    k = 0.5 * (K.kx + K.ky)
    return Intrinsics(k, k, K.u0, K.v0)


def render_quads(renderer, K: Intrinsics, R: np.ndarray, t: np.ndarray, a: float, b: float) -> list[np.ndarray]:
    """Clean renders (uint8 RGB) of the white, P1-marked rectangle (a, b) in every view ``(R[i], t[i])``."""
    from study.render import Quad

    quad = Quad(rectangle_corners(a, b), color=(1.0, 1.0, 1.0))
    return [renderer.render([quad], K, R[i], t[i]).rgb for i in range(len(R))]


def detect_all(images: Iterable[np.ndarray], **kw) -> tuple[np.ndarray, np.ndarray]:
    """Corners (n, 4, 2) of every image (NaN rows where detection failed) and the ok mask (n,)."""
    from study.features import detect_rectangle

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
    from study.scenes import load_spec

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
    from study.calibration import calibrate

    return calibrate(corners, model, principal_point=(K.u0, K.v0) if model == 1 else None)


def matching_noise(truth: np.ndarray, sigma: float, trials: int, seed: int) -> np.ndarray:
    """``trials`` copies of the analytic corners plus N(0, sigma^2) per coordinate: (trials, n, 4, 2)."""
    rng = np.random.default_rng(seed)
    return truth[None] + rng.normal(0.0, sigma, (trials,) + truth.shape)


def relative_rotation_errors(rig, rects, renderer=None, K_used: tuple[Intrinsics, Intrinsics] | None = None,
                             corners: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """Angle (deg) between ``1R2`` from each placement's two views and the rig's true ``1R2``.

    ``corners`` (two (n, 4, 2) arrays) are used when given, else the placements are rendered and detected.
    ``K_used`` are the intrinsics fed to :func:`study.pose.rotation_from_rectangle` (default: the truth).
    """
    from study.pose import relative_rotation, rotation_from_rectangle

    K1, K2 = K_used or (rig.cameras[0].K, rig.cameras[1].K)
    c1, c2 = corners if corners is not None else rig_corners(rig, rects, renderer)[0]
    R1 = rotation_from_rectangle(c1, K1)
    R2 = rotation_from_rectangle(c2, K2)
    R12 = relative_rotation(R1, R2)
    return rotation_angle_deg(R12, rig.relative_rotation(0, 1))


def rig_corners(rig, rects, renderer) -> tuple[tuple[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray], np.ndarray]:
    """Detected corners in cameras 1 and 2, their analytic truth, and the mask of placements detected in
    both images."""
    from study.features import detect_rectangle
    from study.render import Quad

    det = [[], []]
    tru = [[], []]
    ok = np.ones(len(rects), bool)
    for i, rc in enumerate(rects):
        quad = Quad(rc.corners_w, color=(1.0, 1.0, 1.0))
        for j in (0, 1):
            cam = rig.cameras[j]
            fr = renderer.render([quad], cam.K, cam.R, cam.t)
            tru[j].append(project_world(rc.corners_w, cam.R, cam.t, cam.K))
            try:
                det[j].append(detect_rectangle(fr.rgb, name=f"placement {i} camera {j + 1}"))
            except StudyError:
                det[j].append(tru[j][-1] * np.nan)
                ok[i] = False
    return (np.array(det[0]), np.array(det[1])), (np.array(tru[0]), np.array(tru[1])), ok


def corner_table(label: str, K: Intrinsics, det: np.ndarray, truth: np.ndarray, ok: np.ndarray):
    """Long table: one row per (view, corner) with detected and true (u, v), errors and the camera."""
    import pandas as pd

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
    from study.camera import project_world, rectangle_corners
    from study.render import Renderer, degrade
    from study.scenes import load_spec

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
