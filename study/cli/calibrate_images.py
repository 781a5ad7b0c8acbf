"""``study calibrate-images IMAGE... --target {rectangle,chessboard}``: intrinsics and distortion from photographs.

The paper's self-calibration (Sec. III) on real photographs (:mod:`study.experiments.real`): a rectangle's
four edges (a white sheet, a board or box face; no pattern or size needed) or a chessboard's rows and columns
in every image, radial distortion from the straightness of those edges and lines (plumb-line; OpenCV's
model), the closed form (12)-(21) after undistortion, a robust screen of the views and the maximum-likelihood
refinement, the lens terms estimated jointly with the intrinsics and poses (a chessboard: on every corner, the
distortion model chosen by the Bayesian information criterion, ``distortion_model``; a rectangle: on every edge
point, with jackknife error bars over the views). Prints one JSON object: ``target``, ``model``, ``image_size``,
``kx``, ``ky``, ``u0``, ``v0``, ``K`` (3x3), ``distortion`` (OpenCV's k1, k2, p1, p2, k3 about K) with ``distortion_source``
(how it was obtained) and ``distortion_fit_px`` (how well these terms about K reproduce the estimated map),
``method`` (which estimator gave the answer), ``refinement`` ("converged" or why not), ``images`` (the file names,
by index), ``views_used`` (indices), ``rejected_views`` (``[{"index", "image", "reason"}]``), ``rms_reprojection_px``
on the detected points (``rms_reprojection`` says which), ``stderr`` and ``ci95`` (as ``calibrate``: null per
parameter when held fixed, all null when no maximum-likelihood step ran: ``refinement`` says why), ``noise_px``
with ``noise_source`` and ``noise_dof``, ``closed_form``, ``dropped_lines``, ``distortion_model`` (a chessboard:
the chosen terms, why, every candidate), ``rectangle_aspect`` (a rectangle: the estimated aspect), ``plumb_line``
(the straightness estimate that started the fit: RMS before and after, lines, points, centre), ``t_unit``, with
``--per-view`` ``views`` (per used photograph ``index``, ``image``, ``R``, ``t``, ``rms_px``), with ``--out``
``outputs`` (``dir``, ``files``), and ``warnings`` (sentences: no refinement, photographs not used, lines dropped,
weakly determined parameters, a lens model the answer depends on, views that disagree; empty when none).

With ``--out DIR``: ``camera.yml`` (readable by ``cv2.FileStorage``; the OpenCV calibration sample's keys
``camera_matrix``, ``distortion_coefficients``, ``image_width``, ``image_height``), ``poses.json`` (every used
view's ``R``, ``t``, ``rms_px``), ``overlay_NN_NAME.png`` per image (measured points, fitted lines drawn back
through the distortion or the reprojected corners, rejected views with the reason; a refused run writes these
too, with the refusal) and ``residuals.png`` (per view reprojection RMS and orthogonality residual), written as a
whole (:class:`study.io.OutputFolder`: a rerun replaces the old set, concurrent runs never mix, a folder holding
files this package did not write is refused). Progress goes to stderr (one line per
image) when stderr is a terminal or with ``--progress``. Bad input (an unreadable image, images of different
sizes, too few usable views, malformed options) exits with status 2 and one line naming it.
"""
from __future__ import annotations

import argparse
import sys

from study.cli.args import color_arg, point_arg


def _pattern(text: str) -> tuple[int, int]:
    parts = text.lower().split("x")
    try:
        cols, rows = (int(p) for p in parts)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected COLSxROWS inner corners, e.g. 9x6, got {text!r}") from None
    if cols < 3 or rows < 3 or cols > 1000 or rows > 1000:
        raise argparse.ArgumentTypeError(f"expected COLSxROWS with 3..1000 inner corners each, got {text!r}")
    return cols, rows


EPILOG = """input: photographs of one camera (PNG, JPEG, ...), each showing the target, as many distinct views as
  the model needs (model 4: four, model 3: three, model 1: one)
examples (OpenCV's sample photographs left01.jpg ... left09.jpg, from mvtb-data: a 9x6 chessboard held on a white
  card; the card's edges as the rectangle, with the distortion of the first run's camera.yml):
$ study calibrate-images left0*.jpg --target chessboard --pattern 9x6 --out cam
$ study calibrate-images left0*.jpg --target rectangle --known-distortion cam/camera.yml --per-view
output: {"target", "model", "image_size", "kx", "ky", "u0", "v0", "K", "distortion" (k1, k2, p1, p2, k3),
  "distortion_source", "distortion_fit_px", "method", "refinement", "images", "views_used", "rejected_views"
  [{"index", "image", "reason"}], "rms_reprojection_px", "rms_reprojection", "stderr", "ci95", "noise_px",
  "noise_source", "noise_dof", "closed_form", "dropped_lines", "distortion_model" (chessboard), "rectangle_aspect"
  (rectangle), "plumb_line", "t_unit", "warnings"}; with --per-view "views" [{"index", "image", "R", "t",
  "rms_px"}]; with --out "outputs" {"dir", "files"} and DIR/camera.yml (cv2.FileStorage; study.read_camera_yml),
  poses.json, overlays, residuals.png"""


def _warnings(cal, refine_requested: bool) -> list[str]:
    """Sentences for what a user must know about the answer: no refinement (no error bars), rejected photographs,
    dropped lines, and the refinement's own warnings (weakly determined parameters)."""
    n = len(cal.names)
    warns = []
    if not cal.converged and refine_requested:
        # the note says what failed and that the closed form is reported ("refinement failed (...); ...")
        warns.append(f"{cal.refine_note or 'the refinement failed'}, without standard errors or warnings about "
                     "weakly determined parameters")
    elif not cal.converged:
        warns.append("--no-refine: the closed form is given without standard errors or warnings about weakly "
                     "determined parameters")
    if cal.rejected:
        warns.append(f"{len(cal.rejected)} of {n} photographs not used (see rejected_views); the answer rests on "
                     f"{len(cal.used)}")
    if cal.dropped_lines:
        warns.append(f"{len(cal.dropped_lines)} lines dropped as not straight (see dropped_lines)")
    if cal.refined is not None:
        warns += [w for w in cal.refined.warnings if w not in warns]
    warns += [w for w in cal.warnings if w not in warns]
    return warns


def _uncertainty(cal, model: int) -> dict:
    """``stderr`` and ``ci95`` per parameter (``null`` for a parameter held fixed, model 1's principal point, and
    for all when no maximum-likelihood step ran), with the estimated lens terms' standard errors (a chessboard's joint
    fit), and ``noise_px`` / ``noise_source`` / ``noise_dof``: as ``calibrate``."""
    import math

    names = ("kx", "ky", "u0", "v0")
    fixed = {"u0", "v0"} if model == 1 else set()
    se_all, ci_all = cal.stderr or {}, cal.ci95 or {}

    def ok(k: str) -> bool:
        v = se_all.get(k)
        return k not in fixed and v is not None and math.isfinite(float(v))

    se = {k: float(se_all[k]) if ok(k) else None for k in names}
    ci = {k: [float(x) for x in ci_all[k]] if ok(k) and ci_all.get(k) is not None else None for k in names}
    for k, v in se_all.items():
        if k not in names and v is not None and math.isfinite(float(v)):
            se[k] = float(v)
    ref = cal.refined
    if cal.board is not None:
        noise = {"noise_px": float(cal.board.sigma_px), "noise_source": "estimated from the residuals",
                 "noise_dof": float(cal.board.dof)}  # of the joint fit on every corner
    elif ref is None:
        noise = {"noise_px": None, "noise_source": "unknown (no refinement)", "noise_dof": None}
    else:
        noise = {"noise_px": float(ref.sigma_px) if math.isfinite(float(ref.sigma_px)) else None,
                 "noise_source": "given" if ref.sigma_given else "estimated from the residuals",
                 "noise_dof": float(ref.dof)}
    return {"stderr": se, "ci95": ci, **noise}


def add_arguments(name: str, parser: argparse.ArgumentParser) -> None:
    parser.epilog = EPILOG
    parser.add_argument("images", nargs="+", metavar="IMAGE", help="photographs (PNG, JPEG, ...) of one camera")
    parser.add_argument("--target", choices=("rectangle", "chessboard"), required=True,
                        help="rectangle: a sheet's (board's, box face's) four straight edges, no pattern or size needed; "
                             "chessboard: its inner corners' rows and columns")
    parser.add_argument("--pattern", type=_pattern, default=None, metavar="COLSxROWS",
                        help="chessboard inner corners per row and column (default 9x6, OpenCV's sample board)")
    parser.add_argument("--model", type=int, choices=(1, 3, 4), default=4,
                        help="1: k, known principal point (19); 3: k, u0, v0 (21)+(19); 4: kx, ky, u0, v0 (default)")
    parser.add_argument("--distortion", choices=("auto", "none", "k1", "k1k2", "k1k2p1p2", "k1k2p1p2k3"), default=None,
                        help="lens distortion model. chessboard: estimated jointly with the intrinsics and poses on "
                             "every corner (the plumb-line estimate as the start); auto (default) chooses among none, "
                             "k1, k1k2, k1k2p1p2, k1k2p1p2k3 by the Bayesian information criterion. rectangle: radial "
                             "distortion from the straightness of the edges, none, k1 or k1k2 (default k1k2)")
    parser.add_argument("--square-size", type=float, default=None, metavar="S",
                        help="chessboard: the printed square's size (any unit): the poses' t in that unit "
                             "(default: squares)")
    parser.add_argument("--known-distortion", metavar="CAMERA.yml", default=None,
                        help="use the distortion of an OpenCV calibration file (camera_matrix, distortion_coefficients) "
                             "instead of estimating it; the intrinsics are still self-calibrated")
    parser.add_argument("--principal-point", type=point_arg, default=None, metavar="U0,V0",
                        help="model 1 only: the known principal point (default: the image centre)")
    parser.add_argument("--polarity", choices=("bright", "dark"), default="bright",
                        help="rectangle target: brighter (default) or darker than its surroundings")
    parser.add_argument("--color", type=color_arg, default=None, metavar="R,G,B",
                        help="rectangle target: its colour (floats in [0, 1]) when it differs from the background in colour")
    parser.add_argument("--no-refine", action="store_true", help="report the closed form; no maximum-likelihood refinement")
    parser.add_argument("--out", metavar="DIR", default=None,
                        help="write camera.yml, poses.json (every used view's R, t and rms_px), the overlays and the "
                             "residual plot here (as a whole: a rerun replaces the old set)")
    parser.add_argument("--per-view", action="store_true",
                        help="add 'views': per used photograph its index, image, pose R (3x3) and t (x_c = R x_w + t, "
                             "in t_unit) and reprojection rms_px on its detected points")
    parser.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                        help="one progress line per image on stderr (default: when stderr is a terminal)")


def _check_options(args: argparse.Namespace) -> None:
    from study.errors import InputError

    if args.target == "rectangle" and args.pattern is not None:
        raise InputError("--pattern: only for --target chessboard")
    if args.target == "chessboard" and (args.color is not None or args.polarity != "bright"):
        raise InputError("--color/--polarity: only for --target rectangle")
    if args.principal_point is not None and args.model != 1:
        raise InputError(f"--principal-point: only model 1 takes a known principal point; model {args.model} estimates it")
    if args.known_distortion is not None and args.distortion is not None:
        raise InputError("--known-distortion and --distortion: give one of them")
    if args.target == "rectangle" and args.distortion not in (None, "none", "k1", "k1k2"):
        raise InputError(f"--distortion {args.distortion}: the rectangle target estimates none, k1 or k1k2")
    if args.square_size is not None:
        import math

        if args.target != "chessboard":
            raise InputError("--square-size: only for --target chessboard")
        if not (math.isfinite(args.square_size) and args.square_size > 0):
            raise InputError(f"--square-size: expected a positive number, got {args.square_size!r}")


def _refused_overlays(out_dir, images, names, feats, why: str) -> None:
    """Overlays of a refused run: each image with what its detector found (or why nothing) and the refusal."""
    from study.output.real_figures import caption, overlay
    from study.world.images import write_png

    for i, (img, f) in enumerate(zip(images, feats)):
        rgb = overlay(img, f, None, i)
        seen = f.error or ("chessboard found" if f.board is not None else "rectangle found" if f.rectangle is not None
                           else "nothing found")
        caption(rgb, f"{names[i]}: {seen}. Calibration refused: {why}", (255, 0, 0))
        write_png(out_dir / f"overlay_{i + 1:02d}_{names[i].rsplit('.', 1)[0]}.png", rgb)


def run(args: argparse.Namespace) -> int:
    from study.cli.checks import emit
    from study.errors import InputError
    from study.experiments.real import Distortion, calibrate_images
    from study.io import OutputFolder
    from study.world.photo import read_photo

    _check_options(args)
    folder = OutputFolder(args.out, "calibrate-images") if args.out is not None else None  # checked before the work
    known = None
    if args.known_distortion is not None:
        from study.cli.checks import read_known_camera

        known = Distortion.known(*read_known_camera(args.known_distortion))
    images, names = [], []
    for path in args.images:
        img = read_photo(path)
        if images and img.shape[:2] != images[0].shape[:2]:
            raise InputError(f"{path}: {img.shape[1]}x{img.shape[0]} image, but {args.images[0]} is "
                             f"{images[0].shape[1]}x{images[0].shape[0]}: all photographs must come from one camera setting")
        if min(img.shape[:2]) < 16:
            raise InputError(f"{path}: image too small ({img.shape[1]}x{img.shape[0]})")
        images.append(img)
        names.append(path.replace("\\", "/").rsplit("/", 1)[-1])
    show = args.progress if args.progress is not None else sys.stderr.isatty()

    def progress(line: str) -> None:
        if show:
            sys.stderr.write(f"study calibrate-images: {line}\n")
            sys.stderr.flush()

    pattern = args.pattern or (9, 6)
    color = None if args.color is None else tuple(255.0 * c for c in args.color)
    from study.errors import StudyError

    try:
        res = calibrate_images(images, names, args.target, pattern=pattern, model=args.model,
                               distortion=known if known is not None else args.distortion,
                               principal_point=args.principal_point, refine=not args.no_refine,
                               polarity=args.polarity, color=color, square_size=args.square_size, progress=progress)
    except StudyError as exc:
        feats = getattr(exc, "features", None)
        if folder is not None and feats is not None:  # the user sees what was found and why it was refused
            with folder as out_dir:
                _refused_overlays(out_dir, images, names, feats, str(exc))
        raise
    cal = res.calibration
    K = cal.K
    cf = cal.closed_form
    rms_all = cal.rms_px
    if cal.board is not None:
        dist_note = ({"given": f"given ({args.known_distortion}), held fixed in the joint fit"}.get(cal.distortion.source)
                     or f"estimated jointly with the intrinsics and poses on every corner ({cal.board.terms}; the "
                        "plumb-line estimate as the start)")
    else:
        terms = args.distortion or "k1k2"
        dist_note = {"joint": f"estimated jointly with the intrinsics and poses on every edge point ({terms}; the "
                              "plumb-line estimate from the edges' straightness as the start)",
                     "plumb-line": f"estimated from straightness ({args.distortion or 'k1k2'}; p1, p2 express the offset "
                                   "of the distortion centre from the principal point)",
                     "given": f"given ({args.known_distortion}), re-expressed about K", "none": "none"}[cal.distortion.source]
    out = {
        "target": args.target, "model": args.model, "image_size": list(cal.image_size),
        "kx": float(K[0]), "ky": float(K[1]), "u0": float(K[2]), "v0": float(K[3]),
        "K": [[float(K[0]), 0.0, float(K[2])], [0.0, float(K[1]), float(K[3])], [0.0, 0.0, 1.0]],
        "distortion": [float(x) for x in cal.coefficients], "distortion_source": dist_note,
        "distortion_fit_px": float(cal.coefficient_fit_px),
        "method": ("joint maximum-likelihood fit of the intrinsics, distortion and poses on every chessboard corner, "
                   "from the closed form (Sec. III)" if cal.board is not None else
                   "maximum-likelihood refinement of the closed form (Sec. III), after undistortion"
                   if cal.refined is not None else "closed form (Sec. III), after undistortion"),
        "refinement": "converged" if cal.converged else cal.refine_note,
        "images": list(cal.names),
        "views_used": [int(i) for i in cal.used],
        "rejected_views": [{"index": int(i), "image": cal.names[i], "reason": r} for i, r in cal.rejected],
        "rms_reprojection_px": rms_all,
        "rms_reprojection": cal.rms_kind,
        "t_unit": cal.t_unit,
        **_uncertainty(cal, args.model),
        "closed_form": {"kx": float(cf.kx), "ky": float(cf.ky), "u0": float(cf.u0), "v0": float(cf.v0)},
        "dropped_lines": [{"index": int(i), "image": cal.names[i], "line": int(j), "reason": r}
                          for i, j, r in cal.dropped_lines],
        "warnings": _warnings(cal, not args.no_refine),
    }
    if args.per_view:
        out["views"] = cal.poses()
    if cal.board is not None:
        ch = cal.distortion_choice
        out["distortion_model"] = {
            "chosen": cal.board.terms,
            "why": ch.reason if ch is not None else ("given (--known-distortion)" if known is not None
                                                     else f"--distortion {args.distortion}"),
            "candidates": [] if ch is None else [
                {"terms": c, "bic": f.bic, "rms_px": f.rms_px, "kx": f.intrinsics.kx, "ky": f.intrinsics.ky,
                 "u0": f.intrinsics.u0, "v0": f.intrinsics.v0, "distortion": [float(x) for x in f.distortion]}
                if not isinstance(f, str) else {"terms": c, "failed": f} for c, f in ch.fits.items()]}
    if cal.rectangle_aspect is not None:
        out["rectangle_aspect"] = cal.rectangle_aspect
    if cal.plumb is not None:
        out["plumb_line"] = {"rms_before_px": cal.plumb.rms_before, "rms_after_px": cal.plumb.rms_after,
                             "lines": cal.plumb.n_lines, "points": cal.plumb.n_points,
                             "centre": [float(x) for x in cal.plumb.centre]}
    if folder is not None:
        from study.output.figures import save_figure
        from study.output.real_figures import overlay, residual_figure
        from study.world.images import write_png

        from study.io import write_json
        from study.world.camera_file import write_camera_yml

        with folder as out_dir:  # written as a whole (study.io.OutputFolder): a rerun replaces the old set
            write_camera_yml(out_dir / "camera.yml", K, cal.coefficients, cal.image_size, rms_all)
            write_json(out_dir / "poses.json",
                       {"t_unit": cal.t_unit, "convention": "x_c = R x_w + t", "views": cal.poses(),
                        **({"rectangle_aspect": cal.rectangle_aspect} if cal.rectangle_aspect is not None else {})})
            files = ["camera.yml", "poses.json"]
            for i, (img, f) in enumerate(zip(images, res.features)):
                stem = f"overlay_{i + 1:02d}_{names[i].rsplit('.', 1)[0]}.png"
                write_png(out_dir / stem, overlay(img, f, cal, i))
                files.append(stem)
            save_figure(residual_figure(cal), out_dir / "residuals", formats=("png",))
            files.append("residuals.png")
        out["outputs"] = {"dir": str(folder.given), "files": files}
        progress(f"wrote {len(files)} files to {folder.given}")
    sys.stdout.write(emit(out, "calibrate-images"))
    return 0
