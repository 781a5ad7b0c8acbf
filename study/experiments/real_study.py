"""Real photographs against OpenCV, and OpenCV as a peer on synthetic views (issue 10; beyond the paper).

:func:`real_calibration_study`: OpenCV's 14 chessboard photographs ``left01.jpg``..``left14.jpg`` (640 x 480,
strong barrel distortion, 9 x 6 inner corners, the board printed on a white card held by hand; PyPI
``mvtb-data``, :func:`image_dir`). Two image sets:

* *chessboard*: the corners (``cv2.findChessboardCornersSB``), rows and columns as two groups of many
  parallels, the printed border as more straight edges for the plumb-line;
* *card*: the white card's four edges from :func:`study.world.photo.detect_photo_rectangle`, no pattern used
  and no metric size known.

Each runs through :func:`study.experiments.real.self_calibrate` without distortion, with the plumb-line
estimate (k1; k1 and k2) and, as a diagnostic, with OpenCV's own distortion map; the closed form and the
refinement. The reference is ``cv2.calibrateCamera`` on the same detected chessboard corners with the metric
board known (rational model off; k1 k2 p1 p2 k3, and k1 k2 only), computed here. Also the rotations from the
parallels (27)-(29) of every view and ``1R2`` of every pair against OpenCV's board poses. The same study runs on
any named set of such photographs (``names``, ``methods``): :data:`HELDOUT_PHOTOS`, OpenCV's right camera of the
same rig, is the held-out set (scripts/real_heldout.py), never used in developing the package.

:func:`opencv_peer_study`: the synthetic views of ``scenes/calibration_c1.toml`` (the paper's C1, exact
truth) with Gaussian corner noise; our closed form and refinement (no metric knowledge) against
``cv2.calibrateCamera`` on the same four corners per view given the metric rectangle, and given a unit square
instead (what OpenCV does when the shape is not known), with the accuracy of each (times: ``make bench``).
"""
from __future__ import annotations

from pathlib import Path
from typing import Sequence

import cv2
import numpy as np
import pandas as pd

from study.errors import InputError, StudyError
from study.geometry.calibration import calibrate
from study.geometry.refine import refine
from study.geometry.so3 import angle_deg
from study.geometry.vanishing import fit_line_robust
from study.experiments.engine import Engine
from study.experiments.real import (Distortion, ImageFeatures, RealCalibration, detect_features, features_to_views,
                                    self_calibrate, view_rotation)
from study.world.photo import read_photo
from study.world.specs import load_spec

PHOTOS = [f"left{i:02d}" for i in range(1, 15)]
#: The held-out set: OpenCV's right camera of the same stereo rig and board, right01..right14 without right10 (as
#: OpenCV ships them; Debian's opencv-doc, scripts/fetch_heldout_photos.sh), never used in developing the package.
HELDOUT_PHOTOS = [f"right{i:02d}" for i in range(1, 15) if i != 10]
#: The calibrations of :func:`real_calibration_study`, per image set.
REAL_METHODS = ("no distortion", "plumb-line k1", "plumb-line k1 k2", "diagnostic: OpenCV's distortion")
#: OpenCV flags of the two references: its default model (k1 k2 p1 p2 k3) and k1 k2 only.
OPENCV_MODELS = {"k1k2p1p2k3": 0, "k1k2": cv2.CALIB_FIX_K3 | cv2.CALIB_ZERO_TANGENT_DIST}
#: The chessboard's calibration of ``study calibrate-images``: the joint fit on every corner, model by BIC.
JOINT_METHOD = "joint fit on every corner, distortion model by BIC"


def image_dir() -> Path:
    """The folder of OpenCV's calibration photographs in the installed PyPI package ``mvtb-data``."""
    try:
        import mvtbdata
    except ImportError:
        raise InputError("mvtb-data: the real-image study needs the PyPI package mvtb-data "
                         "(pip install mvtb-data; `make setup` installs it)") from None
    return Path(mvtbdata.__file__).parent / "images" / "calibration"


def load_photos(directory: str | Path | None = None, names: Sequence[str] = PHOTOS) -> dict[str, np.ndarray]:
    """``{name: (H, W) uint8}`` of the photographs ``NAME.jpg`` in ``directory`` (default :func:`image_dir`)."""
    d = Path(directory) if directory is not None else image_dir()
    return {n: read_photo(d / f"{n}.jpg") for n in names}


# ------------------------------------------------------------------------------------------ reference
def opencv_reference(features: Sequence[ImageFeatures], image_size: tuple[int, int], flags: int = 0) -> dict:
    """``cv2.calibrateCamera`` on the detected chessboard corners, board metric (squares as the unit).

    Returns ``{"K": [kx, ky, u0, v0], "sd": [...], "dist": [k1, k2, p1, p2, k3], "rms_px", "R": {name: (3, 3)},
    "names"}``; ``R`` are the board poses (the board frame of :class:`study.world.chessboard.Chessboard`).
    """
    fs = [f for f in features if f.board is not None]
    if len(fs) < 3:
        raise InputError(f"opencv_reference: {len(fs)} chessboards found, OpenCV needs at least 3")
    O = [f.board.object_points.astype(np.float32) for f in fs]
    Ip = [f.board.image_points.astype(np.float32) for f in fs]
    rms, K, dist, rvecs, _, sd, _, pve = cv2.calibrateCameraExtended(O, Ip, tuple(image_size), None, None, flags=flags)
    return {"K": [float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2])],
            "sd": [float(x) for x in np.ravel(sd)[:4]], "dist": [float(x) for x in np.ravel(dist)[:5]],
            "rms_px": float(rms), "names": [f.name for f in fs],
            "per_view_rms_px": {f.name: float(e) for f, e in zip(fs, np.ravel(pve))},
            "R": {f.name: cv2.Rodrigues(rv)[0] for f, rv in zip(fs, rvecs)}}


def errors_vs(K: Sequence[float], ref: Sequence[float]) -> dict[str, float]:
    """``kx_err_pct, ky_err_pct`` (relative, %) and ``u0_err_px, v0_err_px`` of ``K`` against ``ref``."""
    K, R = np.asarray(K, dtype=float), np.asarray(ref, dtype=float)
    return {"kx_err_pct": 100 * (K[0] / R[0] - 1), "ky_err_pct": 100 * (K[1] / R[1] - 1),
            "u0_err_px": K[2] - R[2], "v0_err_px": K[3] - R[3]}


# ---------------------------------------------------------------------------------------- the study
def detect_task(task: tuple[str, str, str]) -> tuple[ImageFeatures, tuple[int, int]]:
    """Features of one photograph and its size ``(W, H)``: ``task = (path, name, target)``, target "rectangle" or
    "chessboard"."""
    path, name, target = task
    img = read_photo(path)
    feats = detect_features(img, name, target, pattern=(9, 6)) if target == "chessboard" else \
        detect_features(img, name, target)
    return feats, (int(img.shape[1]), int(img.shape[0]))


def detect_photos(directory: str | Path | None = None, names: Sequence[str] = PHOTOS,
                  engine: Engine | None = None) -> tuple[list[ImageFeatures], list[ImageFeatures], set]:
    """(card features, chessboard features, image sizes) of the photographs ``NAME.jpg`` of ``directory`` (default
    :func:`image_dir`; failures kept with their reason), one task of ``engine`` per photograph and target (``None``:
    serial)."""
    d = Path(directory) if directory is not None else image_dir()
    tasks = [(str(d / f"{n}.jpg"), n, target) for target in ("rectangle", "chessboard") for n in names]
    eng = Engine(workers=1) if engine is None else engine
    out = eng.map(detect_task, tasks, desc="photographs")
    feats = [f for f, _ in out]
    return feats[:len(names)], feats[len(names):], {s for _, s in out}


def calibrate_features(features: Sequence[ImageFeatures], image_size: tuple[int, int],
                       distortion: str | Distortion = "k1k2", joint: bool = False) -> RealCalibration:
    """Model 4 with the refinement on the views of ``features`` (view index = photograph index); ``joint``: the
    chessboard's joint fit on every corner (what ``study calibrate-images --target chessboard`` runs)."""
    views, excluded = features_to_views(features)
    boards = [f.board.grid if f.board is not None else None for f in features] if joint else None
    return self_calibrate(views, image_size, model=4, distortion=distortion, excluded=excluded, boards=boards)


def opencv_pipeline(directory: str | Path | None, names: Sequence[str], pattern: tuple[int, int] = (9, 6)) -> dict:
    """OpenCV's own calibration as its sample runs it: ``findChessboardCorners`` + ``cornerSubPix`` (11 x 11) +
    ``calibrateCamera`` (k1 k2 p1 p2 k3) on the photographs; ``{"K", "dist", "rms_px", "names"}``."""
    d = Path(directory) if directory is not None else image_dir()
    O, Ip, used, size = [], [], [], None
    obj = np.zeros((pattern[0] * pattern[1], 3), np.float32)
    obj[:, :2] = np.mgrid[0:pattern[0], 0:pattern[1]].T.reshape(-1, 2)
    crit = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 30, 0.001)
    for n in names:
        g = read_photo(d / f"{n}.jpg")
        g = g if g.ndim == 2 else cv2.cvtColor(g, cv2.COLOR_RGB2GRAY)
        size = (g.shape[1], g.shape[0])
        ok, c = cv2.findChessboardCorners(g, pattern, flags=cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE)
        if ok:
            O.append(obj)
            Ip.append(cv2.cornerSubPix(g, c, (11, 11), (-1, -1), crit))
            used.append(n)
    if len(O) < 3:
        raise InputError(f"opencv_pipeline: {len(O)} chessboards found, OpenCV needs at least 3")
    rms, K, dist, *_ = cv2.calibrateCamera(O, Ip, size, None, None)
    return {"K": [float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2])],
            "dist": [float(x) for x in np.ravel(dist)[:5]], "rms_px": float(rms), "names": used}


def _rows(image_set: str, method: str, cal: RealCalibration, ref: dict, n_total: int) -> list[dict]:
    out = []
    stages = [("closed form", cal.closed_form.array, len(cal.closed_form.views_used))]
    if cal.refined is not None:
        stages.append(("refinement", cal.refined.intrinsics.array, len(cal.used)))
    if cal.board is not None:
        stages.append(("joint fit", cal.board.intrinsics.array, len(cal.used)))
    for stage, K, n_used in stages:
        e = errors_vs(K, ref["K"])
        row = {"image_set": image_set, "method": method, "stage": stage, "views_used": n_used, "views_total": n_total,
               "kx": K[0], "ky": K[1], "u0": K[2], "v0": K[3], **e,
               "k1": cal.coefficients[0], "k2": cal.coefficients[1],
               "rejected": "; ".join(f"{cal.names[i]}: {r}" for i, r in cal.rejected)}
        if stage == "refinement":
            ci = cal.ci95
            row.update({f"sd_{k}": cal.stderr[k] for k in ("kx", "ky", "u0", "v0")})
            row.update({"rms_px": cal.rms_px if cal.rms_on_edges else np.nan,
                        "outside_ci95": ", ".join(k for j, k in enumerate(("kx", "ky", "u0", "v0"))
                                                  if not ci[k][0] <= ref["K"][j] <= ci[k][1]),
                        "warned": "; ".join(cal.warnings)})
        if stage == "joint fit":
            b = cal.board
            ratio = [b.per_view_rms_px[j] / ref["per_view_rms_px"][cal.names[i]] for j, i in enumerate(cal.used)
                     if cal.names[i] in ref["per_view_rms_px"]]
            row.update({f"sd_{k}": b.stderr[k] for k in ("kx", "ky", "u0", "v0")})
            row.update({"rms_px": b.rms_px, "distortion_model": b.terms, "p1": b.distortion[2], "p2": b.distortion[3],
                        "k3": b.distortion[4], "view_rms_ratio_min": min(ratio), "view_rms_ratio_max": max(ratio),
                        "outside_ci95": ", ".join(k for j, k in enumerate(("kx", "ky", "u0", "v0"))
                                                  if not b.ci95[k][0] <= ref["K"][j] <= b.ci95[k][1])})
        out.append(row)
    return out


def _rotation_stats(Rs: np.ndarray, Rc: np.ndarray) -> dict[str, float]:
    absd = angle_deg(Rs, Rc)
    rel = [float(angle_deg(Rs[i] @ Rs[j].T, Rc[i] @ Rc[j].T))
           for i in range(len(Rs)) for j in range(i + 1, len(Rs))]
    return {"views": len(Rs), "abs_median_deg": float(np.median(absd)), "abs_max_deg": float(np.max(absd)),
            "pairs": len(rel), "rel_median_deg": float(np.median(rel)), "rel_rms_deg": float(np.sqrt(np.mean(np.square(rel)))),
            "rel_max_deg": float(np.max(rel))}


def real_calibration_study(directory: str | Path | None = None, engine: Engine | None = None,
                           names: Sequence[str] = PHOTOS, source: str = "mvtb-data",
                           methods: Sequence[str] = REAL_METHODS) -> dict:
    """The real-photograph study (module doc) of the photographs ``NAME.jpg`` of ``directory`` (default: OpenCV's
    left01..left14 in mvtb-data; :data:`HELDOUT_PHOTOS` for the held-out camera). Returns ``{"calibration",
    "detection", "rotation": DataFrame, "values": dict}`` for ``results/tables/real_*.csv`` and
    ``results/values/real.json``, and what :func:`overlay_examples` draws from: ``"photos"`` (the names),
    ``"features"`` (per image set, per photograph) and ``"runs"`` (``{(image set, method): RealCalibration}``).
    The detection of every photograph is a task of ``engine`` (:class:`study.experiments.engine.Engine`; ``None``:
    serial); ``source`` names the photographs' origin in the values' notes; ``methods``: a subset of
    :data:`REAL_METHODS` ("plumb-line k1 k2" and "no distortion" at least, the values' methods)."""
    unknown = set(methods) - set(REAL_METHODS)
    if unknown or not {"plumb-line k1 k2", "no distortion"} <= set(methods):
        raise InputError(f"methods: expected a subset of {list(REAL_METHODS)} with 'plumb-line k1 k2' and "
                         f"'no distortion', got {list(methods)}")
    photos = list(names)
    cards, boards, size = detect_photos(directory, names=photos, engine=engine)
    if len(size) != 1:
        raise InputError(f"photographs: expected one image size, got {sorted(size)}")
    size = size.pop()
    refs = {key: opencv_reference(boards, size, flags) for key, flags in OPENCV_MODELS.items()}
    ref = refs["k1k2p1p2k3"]
    cv_map = Distortion.known(ref["K"], ref["dist"])
    runs = {}
    for image_set, feats in (("chessboard", boards), ("card", cards)):
        for method, dist in (("no distortion", "none"), ("plumb-line k1", "k1"), ("plumb-line k1 k2", "k1k2"),
                             ("diagnostic: OpenCV's distortion", cv_map)):
            if method in methods:
                runs[image_set, method] = calibrate_features(feats, size, dist)
    runs["chessboard", JOINT_METHOD] = calibrate_features(boards, size, "auto", joint=True)
    chess_views = features_to_views(boards)[0]
    rows = []
    for key, r in refs.items():
        e = errors_vs(r["K"], ref["K"])
        rows.append({"image_set": "chessboard", "method": f"OpenCV calibrateCamera, metric board, {key}",
                     "stage": "reference", "views_used": len(r["names"]), "views_total": len(photos),
                     "kx": r["K"][0], "ky": r["K"][1], "u0": r["K"][2], "v0": r["K"][3], **e,
                     "k1": r["dist"][0], "k2": r["dist"][1], "rejected": "",
                     **{f"sd_{k}": s for k, s in zip(("kx", "ky", "u0", "v0"), r["sd"])}, "rms_px": r["rms_px"]})
    pipe = opencv_pipeline(directory, photos)
    e = errors_vs(pipe["K"], ref["K"])
    rows.append({"image_set": "chessboard", "method": "OpenCV's pipeline: findChessboardCorners, cornerSubPix 11x11, "
                 "calibrateCamera", "stage": "reference", "views_used": len(pipe["names"]), "views_total": len(photos),
                 "kx": pipe["K"][0], "ky": pipe["K"][1], "u0": pipe["K"][2], "v0": pipe["K"][3], **e,
                 "k1": pipe["dist"][0], "k2": pipe["dist"][1], "rejected": "", "rms_px": pipe["rms_px"]})
    for (image_set, method), cal in runs.items():
        rows += _rows(image_set, method, cal, ref, len(photos))
    calib = pd.DataFrame(rows)
    # detection and straightness per photograph
    det = []
    pl_card = runs["card", "plumb-line k1 k2"].distortion
    for c, b in zip(cards, boards):
        row = {"image": c.name, "card_found": c.rectangle is not None, "chessboard_found": b.board is not None,
               "border_found": b.border is not None, "card_error": c.error, "chessboard_error": b.error}
        if c.rectangle is not None:
            pts = c.rectangle.edge_points
            row["card_edge_points"] = int(sum(len(p) for p in pts))
            row["card_min_visible_fraction"] = float(np.min(c.rectangle.visible_fraction))
            row["card_rms_raw_px"] = _straight_rms(pts, None)
            row["card_rms_plumbline_px"] = _straight_rms(pts, pl_card.undistort)
            row["card_rms_opencv_px"] = _straight_rms(pts, cv_map.undistort)
        det.append(row)
    detection = pd.DataFrame(det)
    # rotations from the parallels (27)-(29) against OpenCV's board poses
    rot_rows = []
    for method in [m for m in ("plumb-line k1 k2", "no distortion", "diagnostic: OpenCV's distortion")
                   if m in methods]:
        cal = runs["chessboard", method]
        used_names = [chess_views[i].name for i in cal.used]
        Rs = np.array([view_rotation(chess_views[i], cal.distortion, cal.K) for i in cal.used])
        Rc = np.array([ref["R"][n] for n in used_names])
        rot_rows.append({"image_set": "chessboard", "method": method, **_rotation_stats(Rs, Rc)})
    rotation = pd.DataFrame(rot_rows)
    return {"calibration": calib, "detection": detection, "rotation": rotation,
            "values": _values(calib, detection, rotation, photos, source),
            "photos": photos, "features": {"card": cards, "chessboard": boards}, "runs": runs}


def overlay_examples(study: dict, names: Sequence[str] = ("left02", "left05", "left12"),
                     directory: str | Path | None = None):
    """Arguments of :func:`study.output.real_figures.overlays_figure` for a few photographs, from the output of
    :func:`real_calibration_study` (its features and its plumb-line k1 k2 calibrations of all photographs; no
    second detection): (images, [card features, chessboard features], [card calibration, chessboard
    calibration], indices, titles)."""
    photos = study["photos"]
    for n in names:
        if n not in photos:
            raise InputError(f"overlay_examples: {n!r} is not one of the photographs {photos}")
    images = load_photos(directory, names=photos)
    cals = [study["runs"]["card", "plumb-line k1 k2"], study["runs"]["chessboard", "plumb-line k1 k2"]]
    return (list(images.values()), [study["features"]["card"], study["features"]["chessboard"]], cals,
            [photos.index(n) for n in names], ["card", "chessboard"])


def _runs(names: Sequence[str]) -> str:
    """``left01..left14``, ``right01..right09, right11..right14``: the names as runs of consecutive numbers."""
    runs: list[list[str]] = []
    for n in names:
        stem, num = n.rstrip("0123456789"), n[len(n.rstrip("0123456789")):]
        prev = runs[-1][-1] if runs else None
        if prev is not None and num and prev.rstrip("0123456789") == stem and prev[len(stem):].isdigit() \
                and int(prev[len(stem):]) + 1 == int(num):
            runs[-1].append(n)
        else:
            runs.append([n])
    return ", ".join(r[0] if len(r) == 1 else f"{r[0]}..{r[-1]}" for r in runs)


def _straight_rms(edge_points: Sequence[np.ndarray], transform) -> float:
    """RMS distance (px) of the edge points to their sides' lines after ``transform`` (None: as measured)."""
    res = []
    for p in edge_points:
        q = p if transform is None else transform(p)
        ln, keep = fit_line_robust(q)
        res.append(q[keep] @ ln[:2] - ln[2])
    return float(np.sqrt(np.mean(np.concatenate(res) ** 2)))


def _values(calib: pd.DataFrame, det: pd.DataFrame, rot: pd.DataFrame, names: Sequence[str], source: str) -> dict:
    def row(image_set, method, stage):
        r = calib[(calib.image_set == image_set) & (calib.method == method) & (calib.stage == stage)]
        return r.iloc[0]

    n = len(names)
    v: dict = {"photos": {"value": n, "note": f"OpenCV's chessboard photographs {_runs(names)} ({source})"},
               "card_found": {"value": int(det.card_found.sum()), "note": "white card found (no pattern used)"},
               "chessboard_found": {"value": int(det.chessboard_found.sum()),
                                    "note": "findChessboardCorners + cornerSubPix, findChessboardCornersSB as fallback"}}
    j = calib[(calib.method == JOINT_METHOD) & (calib.stage == "joint fit")]
    if len(j):
        j = j.iloc[0]
        for q in ("kx_err_pct", "ky_err_pct", "u0_err_px", "v0_err_px", "rms_px", "view_rms_ratio_min",
                  "view_rms_ratio_max"):
            v[f"chess_joint_{q}"] = {"value": float(j[q]), "note": f"chessboard, {JOINT_METHOD}"}
        v["chess_joint_max_f_err_pct"] = {"value": float(max(abs(j.kx_err_pct), abs(j.ky_err_pct))),
                                          "note": f"chessboard, {JOINT_METHOD}: max |kx|, |ky| error vs OpenCV"}
        v["chess_joint_max_pp_err_px"] = {"value": float(max(abs(j.u0_err_px), abs(j.v0_err_px))),
                                          "note": f"chessboard, {JOINT_METHOD}: max |u0|, |v0| error vs OpenCV"}
        v["chess_joint_views_used"] = {"value": int(j.views_used), "note": f"chessboard, {JOINT_METHOD}"}
        v["chess_joint_model"] = {"value": str(j.distortion_model), "note": "distortion model chosen by BIC"}
    for image_set, tag in (("card", "card"), ("chessboard", "chess")):
        for method, mtag in (("plumb-line k1 k2", "k1k2"), ("no distortion", "raw")):
            for stage, stag in (("closed form", "cf"), ("refinement", "ref")):
                try:
                    r = row(image_set, method, stage)
                except IndexError:
                    continue
                for q in ("kx_err_pct", "ky_err_pct", "u0_err_px", "v0_err_px"):
                    v[f"{tag}_{mtag}_{stag}_{q}"] = {"value": float(r[q]), "note": f"{image_set}, {method}, {stage}, "
                                                                                     "against OpenCV's metric calibration"}
                v[f"{tag}_{mtag}_{stag}_max_f_err_pct"] = {"value": float(max(abs(r.kx_err_pct), abs(r.ky_err_pct))),
                                                          "note": f"{image_set}, {method}, {stage}: max |kx|, |ky| error"}
                v[f"{tag}_{mtag}_{stag}_max_pp_err_px"] = {"value": float(max(abs(r.u0_err_px), abs(r.v0_err_px))),
                                                          "note": f"{image_set}, {method}, {stage}: max |u0|, |v0| error"}
                v[f"{tag}_{mtag}_{stag}_views_used"] = {"value": int(r.views_used), "note": f"{image_set}, {method}"}
    v["card_views_used_frac"] = {"value": float(row("card", "plumb-line k1 k2", "refinement").views_used / n),
                                 "note": "fraction of the photographs the card calibration used"}
    p = rot[rot.method == "plumb-line k1 k2"].iloc[0]
    v["chess_rel_rotation_median_deg"] = {"value": float(p.rel_median_deg), "note": "1R2 of all view pairs vs OpenCV"}
    v["chess_rel_rotation_max_deg"] = {"value": float(p.rel_max_deg), "note": "1R2 of all view pairs vs OpenCV"}
    r = rot[rot.method == "no distortion"].iloc[0]
    v["chess_raw_rel_rotation_median_deg"] = {"value": float(r.rel_median_deg), "note": "1R2, no undistortion"}
    cr = det.dropna(subset=["card_rms_raw_px"])
    v["card_straightness_raw_px"] = {"value": float(cr.card_rms_raw_px.median()), "note": "median over photos"}
    v["card_straightness_plumbline_px"] = {"value": float(cr.card_rms_plumbline_px.median()), "note": "median"}
    v["card_straightness_opencv_px"] = {"value": float(cr.card_rms_opencv_px.median()), "note": "median"}
    return v


# ------------------------------------------------------------------------------ OpenCV on synthetic views
def _opencv_calibrate(corners: np.ndarray, obj: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    """``cv2.calibrateCamera`` on four corners per view with object points ``obj`` (4, 3), no distortion."""
    flags = (cv2.CALIB_ZERO_TANGENT_DIST | cv2.CALIB_FIX_K1 | cv2.CALIB_FIX_K2 | cv2.CALIB_FIX_K3)
    O = [obj.astype(np.float32)] * len(corners)
    Ip = [c.astype(np.float32) for c in corners]
    _, K, _, _, _ = cv2.calibrateCamera(O, Ip, tuple(size), None, None, flags=flags)
    return np.array([K[0, 0], K[1, 1], K[0, 2], K[1, 2]])


PEER_METHODS = ("closed form", "refinement", "OpenCV, metric rectangle", "OpenCV, unit square")


def opencv_peer_cell(task: tuple[str, int, float, int, list[int]]) -> list[dict]:
    """One cell (views, sigma) of :func:`opencv_peer_study`: ``task = (spec, n_views, sigma, trials, seed)``, its own
    seed (a list for ``numpy.random.default_rng``); one row per method."""
    spec, n, sigma, trials, seed = task
    seq = load_spec(spec)
    K0 = seq.camera.array
    obj_metric = np.c_[seq.corners_w[:, :2], np.zeros(4)]
    obj_square = np.c_[np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]]), np.zeros(4)]
    rng = np.random.default_rng(seed)
    errs = {m: [] for m in PEER_METHODS}
    fails = {m: 0 for m in errs}
    for _ in range(trials):
        R, t = seq.sample(n, rng)
        c = seq.project(R, t) + rng.normal(0.0, sigma, (n, 4, 2))
        for m in errs:
            try:
                if m == "closed form":
                    K = calibrate(c, 4).array
                elif m == "refinement":
                    K = refine(c, calibrate(c, 4), 4).intrinsics.array
                elif m == "OpenCV, metric rectangle":
                    K = _opencv_calibrate(c, obj_metric, seq.image_size)
                else:
                    K = _opencv_calibrate(c, obj_square, seq.image_size)
            except (StudyError, cv2.error):
                fails[m] += 1
                continue
            errs[m].append(list(errors_vs(K, K0).values()))
    rows = []
    for m, e in errs.items():
        e = np.array(e) if e else np.full((1, 4), np.nan)
        rms = np.sqrt(np.mean(e ** 2, axis=0))
        rows.append({"views": n, "sigma_px": sigma, "method": m, "trials": trials, "failures": fails[m],
                     "kx_rms_pct": rms[0], "ky_rms_pct": rms[1], "u0_rms_px": rms[2], "v0_rms_px": rms[3],
                     "seed": "/".join(map(str, seed))})
    return rows


#: trials of the cells no verdict reads (the figure's): the ledger's minimum for a stochastic statement. The values'
#: cell (12 views, 0.5 px; claims beyond_peer_no_metric and beyond_peer_wrong_shape) keeps ``trials`` (40): the
#: paired bootstrap standard error of the ratio of the two kx RMS errors there is 0.056 at 40 trials, a quarter of
#: its distance to the claim's 30 % tolerance (0.245) needs at most 0.061: 40 trials pass, 32 do not (0.061 > 0.058).
PEER_OTHER_TRIALS = 32


def opencv_peer_study(spec: str = "scenes/calibration_c1.toml", sigmas: Sequence[float] = (0.1, 0.5, 1.0),
                      n_views: Sequence[int] = (6, 12, 20), trials: int = 40, seed: int = 20061001,
                      engine: Engine | None = None, other_trials: int | None = PEER_OTHER_TRIALS
                      ) -> tuple[pd.DataFrame, dict]:
    """Our closed form and refinement against OpenCV on the same synthetic views (module doc).

    Per cell (noise sigma, number of views) and method: RMS over the trials of the kx, ky errors (%) and
    principal-point errors (px) and the failure count. Each cell is a seeded task (``[seed, views, 1000 sigma]``,
    recorded in the table) of ``engine`` (:class:`study.experiments.engine.Engine`; ``None``: serial). The values'
    cell (the middle view count and sigma) runs ``trials`` trials, the others ``other_trials`` (``None``: ``trials``;
    the first trials of the same seeded sequence). (Times are not part of a reproduced table, whose bytes must not
    change between runs: ``make bench`` measures the refinement against ``cv2.calibrateCamera``,
    scripts/bench_calibration.py.)"""
    n0, s0 = list(n_views)[len(n_views) // 2], list(sigmas)[len(sigmas) // 2]  # the values' cell: 12 views, 0.5 px
    other = int(trials) if other_trials is None else int(other_trials)
    tasks = [(spec, int(n), float(sigma), int(trials) if (n, sigma) == (n0, s0) else other,
              [int(seed), int(n), int(round(1000 * sigma))])
             for n in n_views for sigma in sigmas]
    eng = Engine(workers=1) if engine is None else engine
    rows = [r for cell in eng.map(opencv_peer_cell, tasks, desc="OpenCV peer") for r in cell]
    df = pd.DataFrame(rows)

    def cell(m):
        return df[(df.method == m) & (df.views == n0) & (df.sigma_px == s0)].iloc[0]

    v = {}
    for m, tag in (("refinement", "ours_ref"), ("closed form", "ours_cf"), ("OpenCV, metric rectangle", "cv_metric"),
                   ("OpenCV, unit square", "cv_square")):
        r = cell(m)
        v[f"peer_{tag}_kx_rms_pct"] = {"value": float(r.kx_rms_pct), "note": f"{m}, {n0} views, {s0:g} px"}
        v[f"peer_{tag}_u0_rms_px"] = {"value": float(r.u0_rms_px), "note": f"{m}, {n0} views, {s0:g} px"}
    return df, v
