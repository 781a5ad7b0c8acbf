"""``study calibrate VIEWS.json --model {1,3,4} [--principal-point U0,V0] [--refine [--distortion {none,k1,k1k2}]]``
(Sec. III).

Reads ``{"image_size": [W, H], "views": [{"corners": [[u1,v1],[u2,v2],[u3,v3],[u4,v4]]}, ...]}`` (corners in
the order P1..P4 of Fig. 1) and prints one JSON object: ``model``, ``kx``, ``ky``, ``u0``, ``v0``,
``views_used``, ``rejected_views`` (``[{"index", "reason"}]``), ``principal_point`` (how it was obtained)
and, with ``--refine``, the maximum-likelihood values with ``stderr``, ``rms_reprojection_px``, ``distortion``
(OpenCV's order k1, k2, p1, p2, k3; estimated with ``--distortion``), the refinement's ``warnings`` and
``refinement_rejected_views`` and the closed form under ``closed_form``. Bad input exits with status 2 and one line on stderr: among it a view
whose corners are not a convex quadrilateral in the order P1..P4, a non-integer ``image_size`` and, when
``image_size`` is given, a corner more than 100 image sizes outside the image (a corner outside the image is
valid: it is the intersection of two edges, exact when the sheet runs out of the frame or a hand covers it).
"""
from __future__ import annotations

import argparse
import sys


def add_arguments(name: str, parser: argparse.ArgumentParser) -> None:
    parser.add_argument("views", metavar="VIEWS.json", help="image size and rectangle corners P1..P4 per view")
    parser.add_argument("--model", type=int, choices=(1, 3, 4), required=True,
                        help="1: k with known principal point (19); 3: k, u0, v0 (21)+(19); 4: kx, ky, u0, v0 (16)-(17)+(15)")
    parser.add_argument("--principal-point", metavar="U0,V0", default=None,
                        help="model 1 only: the known principal point (default: the image centre ((W-1)/2, (H-1)/2))")
    parser.add_argument("--refine", action="store_true",
                        help="maximum-likelihood refinement of the closed form, with standard errors")
    parser.add_argument("--distortion", choices=("none", "k1", "k1k2"), default="none",
                        help="with --refine: radial lens distortion estimated jointly (OpenCV's k1, or k1 and k2)")


def _parse_pp(text: str):
    from study.errors import InputError

    parts = text.split(",")
    try:
        vals = [float(p) for p in parts]
    except ValueError:
        vals = []
    import math

    if len(vals) != 2 or not all(math.isfinite(v) for v in vals):
        raise InputError(f"--principal-point: expected two finite numbers U0,V0, got {text!r}")
    return vals


def _read_views(path: str):
    import numpy as np

    from study.cli.checks import check_near_image, check_quad, image_size
    from study.errors import InputError
    from study.io import as_points, field, read_json

    doc = read_json(path)
    if not isinstance(doc, dict):
        raise InputError(f"{path}: expected a JSON object with 'views'")
    views = field(doc, "views", path)
    if not isinstance(views, list) or not views:
        raise InputError(f"{path}: 'views' must be a non-empty list")
    corners = np.stack([as_points(field(v, "corners", f"{path}: views[{i}]"), f"{path}: views[{i}].corners", (4, 2))
                        for i, v in enumerate(views)])
    for i, c in enumerate(corners):
        check_quad(c, f"{path}: views[{i}].corners")
    size = None
    if "image_size" in doc:
        if not np.all(as_points(doc["image_size"], f"{path}: image_size", (2,)) > 0):
            raise InputError(f"{path}: image_size must be two positive numbers [W, H]")
        W, H = image_size(doc["image_size"], f"{path}: image_size")
        for i, c in enumerate(corners):
            check_near_image(c, (W, H), f"{path}: views[{i}].corners")
        size = [float(W), float(H)]
    return corners, size


def _named(fn, path: str):
    """Run ``fn``; a StudyError from the estimators ("corners: ...") is prefixed with the input file."""
    from study.errors import StudyError
    try:
        return fn()
    except StudyError as exc:
        msg = str(exc)
        raise type(exc)(msg if msg.startswith(path) else f"{path}: {msg}") from None


def run(args: argparse.Namespace) -> int:
    from study.geometry.calibration import calibrate
    from study.cli.checks import emit
    from study.errors import InputError

    corners, size = _read_views(args.views)
    out: dict = {"model": args.model}
    pp = None
    if args.principal_point is not None:
        if args.model != 1:
            raise InputError(f"--principal-point: only model 1 takes a known principal point; model {args.model} estimates it")
        pp = _parse_pp(args.principal_point)
        pp_note = "given (--principal-point)"
    elif args.model == 1:
        if size is None:
            raise InputError(f"{args.views}: model 1 needs 'image_size' (for the image centre) or --principal-point")
        pp = [(size[0] - 1) / 2.0, (size[1] - 1) / 2.0]
        pp_note = "image centre ((W-1)/2, (H-1)/2), assumed (no --principal-point)"
    else:
        pp_note = "estimated"
    res = _named(lambda: calibrate(corners, args.model, principal_point=pp, image_size=size), args.views)
    closed = {"kx": res.kx, "ky": res.ky, "u0": res.u0, "v0": res.v0}
    out.update(closed)
    out["principal_point"] = pp_note
    out["views_used"] = res.views_used
    out["rejected_views"] = [{"index": i, "reason": r} for i, r in res.rejected_views]
    out["method"] = "closed form (Sec. III)"
    if args.distortion != "none" and not args.refine:
        raise InputError("--distortion: the distortion is estimated by the refinement; add --refine")
    if args.refine:
        from study.geometry.refine import refine

        ref = _named(lambda: refine(corners, res, model=args.model, distortion=args.distortion), args.views)
        out.update(ref.intrinsics.as_dict())
        out["method"] = "maximum-likelihood refinement of the closed form"
        out["views_refined"] = ref.views_used  # also views the closed form rejected for parallel sides
        out["refinement_rejected_views"] = [{"index": i, "reason": r} for i, r in ref.rejected_views]
        out["warnings"] = ref.warnings
        out["distortion"] = [float(x) for x in ref.distortion]
        out["stderr"] = {k: ref.stderr[k] for k in ("kx", "ky", "u0", "v0", "k1", "k2") if k in ref.stderr}
        out["rms_reprojection_px"] = ref.rms_reprojection_px
        out["initial_rms_reprojection_px"] = ref.initial_rms_px
        out["aspect_ratio"] = ref.aspect
        out["closed_form"] = closed
    sys.stdout.write(emit(out, args.views))
    return 0
