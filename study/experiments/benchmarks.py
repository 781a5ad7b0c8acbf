"""Benchmarks against a peer measured in the same run, on the same inputs (``make bench``, results/bench/).

Timings depend on the machine and on its load, so what is reported is the *ratio* to a peer that solves the
same problem in the same process, interleaved pass by pass with this package's code; accuracy is measured
against the analytic truth on the same inputs.

* :func:`detection_benchmark`: :func:`study.world.features.detect_rectangle` against two OpenCV pipelines on
  the rendered views of ``scripts/render_corners.py`` (768x576): ``cv_contour`` (Otsu threshold, largest
  contour, ``approxPolyDP`` to 4 corners, ``cornerSubPix``) and ``cv_lsd`` (LSD segments on the sides of the
  coarse contour quad, a length-weighted total-least-squares line per side, corners as intersections).
* :func:`size_benchmark`: the same detectors on the paper's calibration geometry (C1 of
  scenes/calibration_c1.toml, kx 2500, its views at 2.8-3.6 m) with the rectangle scaled so that it spans about
  55-120, 140-300, 280-600 and 320-690 px across (the third is the paper's 300 x 200 mm half-sides, ~470 x 310 px), to
  show how each detector's cost grows with the rectangle's size.
* The refinement's peer (``cv2.calibrateCamera`` on the same views, the metric rectangle given) is measured by
  scripts/bench_calibration.py (results/bench/calibration.csv).
* :func:`photo_benchmark`: ``calibrate_images`` on OpenCV's 14 chessboard photographs (files read, the chessboard
  target, and the card's edges) against OpenCV's own pipeline on the same files (``imread``,
  ``findChessboardCorners`` + ``cornerSubPix`` + ``calibrateCamera``, k1 k2 p1 p2 k3), in process and as whole
  processes (``study calibrate-images`` against a Python process running the OpenCV pipeline; CPU time of the
  child processes, interpreter start-up and imports included).

The peers do not order corners: their error is taken after the best of the 24 assignments to the true corners;
this package's detector is scored in its own P1..P4 order.
"""
from __future__ import annotations

import itertools
import os
import resource
import subprocess
import sys
import time
from typing import Callable

import cv2
import numpy as np
import pandas as pd

from study.errors import StudyError
from study.experiments.real import calibrate_images
from study.experiments.real_study import PHOTOS, image_dir
from study.experiments.render import calibration_views, render_quads, square_pixel
from study.geometry.camera import project_world, rectangle_corners
from study.world.features import detect_rectangle
from study.world.photo import read_photo
from study.world.primitives import Quad
from study.world.render import Renderer
from study.world.specs import load_spec


# ------------------------------------------------------------------------------------------------- peers
def _contour_quad(gray: np.ndarray) -> np.ndarray:
    _, th = cv2.threshold(gray, 0, 255, cv2.THRESH_BINARY | cv2.THRESH_OTSU)
    cs = cv2.findContours(th, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)[0]
    if not cs:
        raise StudyError("cv_contour: no contour")
    c = max(cs, key=cv2.contourArea)
    q = cv2.approxPolyDP(c, 0.02 * cv2.arcLength(c, True), True)
    if len(q) != 4:
        raise StudyError(f"cv_contour: contour polygon has {len(q)} vertices")
    return q.reshape(4, 2).astype(float)


def cv_contour(img: np.ndarray) -> np.ndarray:
    """OpenCV peer 1: Otsu, the largest outer contour, ``approxPolyDP`` to 4 corners, ``cornerSubPix`` (5x5)."""
    gray = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY)
    c = _contour_quad(gray).astype(np.float32).reshape(-1, 1, 2)
    cv2.cornerSubPix(gray, c, (5, 5), (-1, -1), (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.01))
    return c.reshape(4, 2).astype(float)


def cv_lsd(img: np.ndarray, lsd=None) -> np.ndarray:
    """OpenCV peer 2: LSD segments within 3 px and 5 deg of the coarse contour quad's sides, a TLS line per
    side through the segments' end points (weighted by length), corners as intersections."""
    lsd = lsd if lsd is not None else cv2.createLineSegmentDetector(cv2.LSD_REFINE_STD)
    gray = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY)
    quad = _contour_quad(gray)
    segs = lsd.detect(gray)[0]
    if segs is None:
        raise StudyError("cv_lsd: no segments")
    segs = segs.reshape(-1, 4).astype(float)
    p, q = segs[:, :2], segs[:, 2:]
    length = np.linalg.norm(q - p, axis=1)
    lines = []
    for i in range(4):
        a, b = quad[i], quad[(i + 1) % 4]
        t = (b - a) / np.linalg.norm(b - a)
        n = np.array([-t[1], t[0]])
        cosang = np.abs(((q - p) / np.maximum(length, 1e-9)[:, None]) @ t)
        near = (np.abs((p - a) @ n) < 3) & (np.abs((q - a) @ n) < 3) & (cosang > np.cos(np.radians(5))) & (length > 8)
        if not near.any():
            raise StudyError(f"cv_lsd: no segment on side {i}")
        pts = np.concatenate([p[near], q[near]])
        w = np.concatenate([length[near], length[near]])
        c = (pts * w[:, None]).sum(axis=0) / w.sum()
        d = pts - c
        nn = np.linalg.eigh((d * w[:, None]).T @ d)[1][:, 0]
        lines.append(np.array([nn[0], nn[1], nn @ c]))
    return np.array([np.linalg.solve(np.array([lines[i - 1][:2], lines[i][:2]]),
                                     np.array([lines[i - 1][2], lines[i][2]])) for i in range(4)])


# ------------------------------------------------------------------------------------------------ images
def corner_views(calib_spec: str = "scenes/calibration_c1.toml", rig_spec: str = "scenes/render_rig.toml"):
    """The clean image set of :func:`study.experiments.render.corners_study` (C1, C2 and their square-pixel
    variants in the calibration views; the rig placements in both cameras): ``(images, truths (n, 4, 2))``."""
    imgs, truths = [], []
    with Renderer() as r:
        for cam in ("C1", "C2"):
            seq, R, t = calibration_views(cam, spec=calib_spec)
            for K in (seq.camera, square_pixel(seq.camera)):
                imgs += render_quads(r, K, R, t, seq.a, seq.b)
                truths += list(project_world(rectangle_corners(seq.a, seq.b), R, t, K))
        rig = load_spec(rig_spec)
        for rc in rig.sample_placements():
            quad = Quad(rc.corners_w, color=(1.0, 1.0, 1.0))
            for cam in rig.cameras:
                imgs.append(r.render([quad], cam.intrinsics, cam.R, cam.t).rgb)
                truths.append(project_world(rc.corners_w, cam.R, cam.t, cam.intrinsics))
    return imgs, np.array(truths)


# ----------------------------------------------------------------------------------------------- harness
def _errors(det: np.ndarray, truth: np.ndarray, ordered: bool) -> np.ndarray:
    if ordered:
        return det - truth
    best = min(itertools.permutations(range(4)), key=lambda p: float(np.sum((det[list(p)] - truth) ** 2)))
    return det[list(best)] - truth


def _time_detectors(imgs, truths, passes: int) -> pd.DataFrame:
    """One row per detector (module doc) on ``imgs``: detected views, corner RMS / max (px), frames/s (best and
    median pass, wall clock; best pass, CPU time), the ratios to this package's detector; passes interleaved."""
    cv2.setNumThreads(1)
    lsd = cv2.createLineSegmentDetector(cv2.LSD_REFINE_STD)
    white = (1.0, 1.0, 1.0)
    methods: dict[str, tuple[Callable[[np.ndarray], np.ndarray], bool]] = {
        "study": (detect_rectangle, True),
        "study_by_colour": (lambda im: detect_rectangle(im, white), True),
        "cv_contour": (cv_contour, False),
        "cv_lsd": (lambda im: cv_lsd(im, lsd), False),
    }
    wall = {m: [] for m in methods}
    cpu = {m: [] for m in methods}
    errors: dict[str, list] = {}
    for k in range(max(passes, 1)):
        for m, (fn, ordered) in methods.items():
            out = []
            w0, c0 = time.perf_counter(), time.process_time()
            for im in imgs:
                try:
                    out.append(fn(im))
                except StudyError:
                    out.append(None)
            wall[m].append(time.perf_counter() - w0)
            cpu[m].append(time.process_time() - c0)
            if k == 0:
                errors[m] = [None if d is None else _errors(np.asarray(d, float), tr, ordered)
                             for d, tr in zip(out, truths)]
    rows = []
    n = len(imgs)
    for m in methods:
        e = np.array([x for x in errors[m] if x is not None]).reshape(-1, 4, 2)
        dist = np.linalg.norm(e, axis=-1)
        rows.append({"detector": m, "images": n, "detected": len(e), "passes": len(wall[m]),
                     "corner_rms_px": float(np.sqrt(np.mean(dist ** 2))) if e.size else np.nan,
                     "corner_max_px": float(dist.max()) if e.size else np.nan,
                     "fps_best": n / min(wall[m]), "fps_median": n / float(np.median(wall[m])),
                     "fps_cpu_best": n / max(min(cpu[m]), 1e-9)})
    df = pd.DataFrame(rows)
    ref = df[df.detector == "study"].iloc[0]
    df["speed_vs_study"] = df.fps_cpu_best / ref.fps_cpu_best
    df["rms_vs_study"] = df.corner_rms_px / ref.corner_rms_px
    df["image_size"] = f"{imgs[0].shape[1]}x{imgs[0].shape[0]}"
    df["threads"] = os.environ.get("OMP_NUM_THREADS", "")
    df["load_avg_1min"] = round(os.getloadavg()[0], 2)
    return df


#: Scales of the paper's rectangle in :func:`size_benchmark` (1.0: 300 x 200 mm half-sides, ~470 x 310 px in C1;
#: 1.15: up to ~690 px across, the top of issue 20's 60-700 px range).
SIZE_SCALES = (0.2, 0.5, 1.0, 1.15)


def size_benchmark(passes: int = 5, n_views: int = 20, scales: tuple[float, ...] = SIZE_SCALES,
                   calib_spec: str = "scenes/calibration_c1.toml") -> pd.DataFrame:
    """:func:`detection_benchmark`'s detectors on ``n_views`` calibration views of C1 (``calib_spec``) with the
    rectangle's half-sides scaled by each of ``scales`` (same poses): one row per detector and scale, with the
    smallest and largest width (px) of the rectangle across the views."""
    seq, R, t = calibration_views("C1", n_views, spec=calib_spec)
    frames = []
    with Renderer() as r:
        for s in scales:
            imgs = render_quads(r, seq.camera, R, t, s * seq.a, s * seq.b)
            truths = np.array(project_world(rectangle_corners(s * seq.a, s * seq.b), R, t, seq.camera))
            width = np.ptp(truths[..., 0], axis=-1)
            df = _time_detectors(imgs, truths, passes)
            df.insert(0, "rectangle_scale", s)
            df.insert(1, "width_px_min", float(width.min()))
            df.insert(2, "width_px_max", float(width.max()))
            frames.append(df)
    return pd.concat(frames, ignore_index=True)


def detection_benchmark(passes: int = 5, calib_spec: str = "scenes/calibration_c1.toml",
                        rig_spec: str = "scenes/render_rig.toml") -> pd.DataFrame:
    """Frames per second and corner accuracy of this package's detector and the OpenCV peers (module doc).

    ``passes`` passes over the images; within a pass every detector runs over all images in turn (rendering
    is not timed). One row per detector: detected views, corner RMS / max (px) against the analytic
    projection, frames/s of the best and the median pass (wall clock) and of the best pass in process CPU
    time, and the ratios ``speed_vs_study`` (detector fps / study fps, best pass, CPU time) and
    ``rms_vs_study`` (detector RMS / study RMS).
    """
    imgs, truths = corner_views(calib_spec, rig_spec)
    return _time_detectors(imgs, truths, passes)


_CV_PIPELINE = """
import sys, cv2, numpy as np
cv2.setNumThreads(1)
obj = np.zeros((54, 3), np.float32); obj[:, :2] = np.mgrid[0:9, 0:6].T.reshape(-1, 2)
O, I, size = [], [], None
for f in sys.argv[1:]:
    g = cv2.imread(f, cv2.IMREAD_GRAYSCALE); size = g.shape[::-1]
    ok, c = cv2.findChessboardCorners(g, (9, 6), flags=cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE)
    if ok:
        O.append(obj); I.append(cv2.cornerSubPix(g, c, (11, 11), (-1, -1), (3, 30, 0.001)))
print(cv2.calibrateCamera(O, I, size, None, None)[0])
"""


def opencv_photo_pipeline(paths) -> np.ndarray:
    """OpenCV's calibration sample on image files: (k1 k2 p1 p2 k3 model) ``[kx, ky, u0, v0]``."""
    obj = np.zeros((54, 3), np.float32)
    obj[:, :2] = np.mgrid[0:9, 0:6].T.reshape(-1, 2)
    O, Ip, size = [], [], None
    for f in paths:
        g = cv2.imread(str(f), cv2.IMREAD_GRAYSCALE)
        size = g.shape[::-1]
        ok, c = cv2.findChessboardCorners(g, (9, 6), flags=cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE)
        if ok:
            O.append(obj)
            Ip.append(cv2.cornerSubPix(g, c, (11, 11), (-1, -1), (3, 30, 0.001)))
    K = cv2.calibrateCamera(O, Ip, size, None, None)[1]
    return np.array([K[0, 0], K[1, 1], K[0, 2], K[1, 2]])


def photo_benchmark(passes: int = 5, process_passes: int = 3, directory=None) -> pd.DataFrame:
    """CPU seconds of this package's calibration of photographs and of OpenCV's pipeline on the same 14 files
    (module doc), interleaved pass by pass, one thread. One row per method: the best and the median pass (CPU
    s), ``speed_vs_opencv`` (OpenCV's best / this method's best: 1 = as fast, above 1 faster) and the answer's
    ``kx``, ``u0`` (a check that the timed runs did the work)."""
    cv2.setNumThreads(1)
    d = image_dir() if directory is None else directory
    paths = [str(d / f"{n}.jpg") for n in PHOTOS]

    def ours(target):
        def run():
            imgs = [read_photo(p) for p in paths]
            return calibrate_images(imgs, PHOTOS, target).calibration.K
        return run

    def proc(cmd):
        def run():
            r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
            subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, env={**os.environ, "OMP_NUM_THREADS": "1"})
            r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
            return (r1.ru_utime + r1.ru_stime) - (r0.ru_utime + r0.ru_stime)
        return run

    inproc = {"OpenCV pipeline (in process)": lambda: opencv_photo_pipeline(paths),
              "study chessboard (in process)": ours("chessboard"),
              "study card edges (in process)": ours("rectangle")}
    procs = {"OpenCV pipeline (python process)": proc([sys.executable, "-c", _CV_PIPELINE, *paths]),
             "study calibrate-images --target chessboard (process)": proc(
                 [sys.executable, "-m", "study", "calibrate-images", *paths, "--target", "chessboard"])}
    cpu = {m: [] for m in list(inproc) + list(procs)}
    K = {}
    for k in range(max(passes, 1)):
        for m, fn in inproc.items():
            c0 = time.process_time()
            K[m] = fn()
            cpu[m].append(time.process_time() - c0)
        if k < process_passes:
            for m, fn in procs.items():
                cpu[m].append(fn())
    rows = []
    for m, ts in cpu.items():
        rows.append({"method": m, "photos": len(paths), "passes": len(ts), "cpu_s_best": min(ts),
                     "cpu_s_median": float(np.median(ts)),
                     "kx": float(K[m][0]) if m in K else np.nan, "u0": float(K[m][2]) if m in K else np.nan})
    df = pd.DataFrame(rows)
    ref_in = df[df.method == "OpenCV pipeline (in process)"].cpu_s_best.iloc[0]
    ref_pr = df[df.method == "OpenCV pipeline (python process)"].cpu_s_best.iloc[0]
    df["speed_vs_opencv"] = [(ref_pr if "process)" in m and "in process" not in m else ref_in) / t
                             for m, t in zip(df.method, df.cpu_s_best)]
    df["threads"] = os.environ.get("OMP_NUM_THREADS", "")
    df["load_avg_1min"] = round(os.getloadavg()[0], 2)
    return df


__all__ = ["SIZE_SCALES", "corner_views", "cv_contour", "cv_lsd", "detection_benchmark", "opencv_photo_pipeline",
           "photo_benchmark", "size_benchmark"]
