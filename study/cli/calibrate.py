"""``study calibrate VIEWS.json --model {1,3,4} [--principal-point U0,V0] [--noise-px S] [--refine
[--distortion {none,k1,k1k2}]]`` (Sec. III).

Input (``-`` reads standard input)::

    {"image_size": [W, H],                       optional (model 1's default principal point, corner checks)
     "views": [{"corners": [[u1, v1], [u2, v2], [u3, v3], [u4, v4]]}, ...]}     corners P1..P4 of Fig. 1

Model 4 needs at least 4 views; 5 or more give error bars. ``render-views``' ``truth.json`` and the output of
``detect-rectangle IMAGE...`` are read as they are (their views' corners; the other keys they carry, the truth
among them, are read past and not used), so ``study detect-rectangle views/*.png | study calibrate - --model 4``
works; a view's ``image`` (or truth.json's ``file``) is echoed in the per-view output. Examples: ``--help``.

Output: one JSON object: ``model``, ``kx``, ``ky``, ``u0``, ``v0``, ``K`` (3x3), ``stderr`` and ``ci95`` (95 %
intervals) per parameter (``null`` for a parameter held fixed: model 1's principal point), ``principal_point`` (how
it was obtained) and ``principal_point_fixed`` (bool), ``noise_px`` with ``noise_source`` (given; estimated from
the residuals, floored at 0.01 px; or assumed, 0.5 px, for a minimal set without residuals) and ``noise_dof``, ``views_used`` (closed form), ``rejected_views`` ``[{"index", "reason"}]`` (views
used by no estimate: copies, views too small, views without a determined vanishing point, ...; with ``image``
when the input names the view's file), with ``--per-view`` ``views``: for each view with a pose, its ``index``
(``image``), ``rms_px`` (corner reprojection error), ``R`` and ``t`` (``x_c = R x_w + t``; t in units of the
rectangle's half-side a, since no metric size is known), ``rectangle_aspect`` (b / a), ``method`` and ``warnings`` (a list of sentences, empty when none). With ``--refine``
the values are the maximum-likelihood ones, ``views_refined`` lists the views of the refinement (never a rejected
view), ``closed_form`` holds the closed form with its own ``stderr`` / ``ci95``, and ``rms_reprojection_px``,
``initial_rms_reprojection_px``, ``rectangle_aspect_stderr``, ``distortion`` (OpenCV's order k1, k2, p1, p2, k3;
estimated with ``--distortion``, its standard errors under ``stderr``) and ``refinement_rejected_views`` (views the
refinement's residual test dropped, with the reason) are added.

Bad input exits with status 2 and one line on stderr: among it a view whose corners are not a convex quadrilateral
in the order P1..P4, a non-integer ``image_size`` and, when ``image_size`` is given, a corner more than 100 image
sizes outside the image (a corner outside the image is valid: the intersection of two edges stays exact when the
sheet runs out of the frame or a hand covers it); so do views that do not determine the intrinsics (too few usable views, too few distinct poses, a 95 % interval of kx
or ky reaching 0).
"""
from __future__ import annotations

import argparse
import sys

EPILOG = """input: {"image_size": [W, H], "views": [{"corners": [[u1,v1],[u2,v2],[u3,v3],[u4,v4]]}, ...]}
  corners P1..P4 of Fig. 1: P1 = [a, b, 0], P2 = [-a, b, 0], P3 = [-a, -b, 0], P4 = [a, -b, 0] (counter-clockwise
  on screen seen from the front); image_size is optional; "-" reads standard input. render-views' truth.json and
  detect-rectangle's output are read as they are: their views' corners (the truth they carry is not used).
examples (six views of a 640x480 camera with kx = ky = 800, u0 = 320, v0 = 240; the views of render-views'
  example, detected):
$ study calibrate - --model 4 <<'EOF'
{"image_size": [640, 480], "views": [
 {"corners": [[431.1, 363.0], [500.6, 72.6], [313.9, 88.0], [215.6, 341.6]]},
 {"corners": [[53.8, 300.0], [396.4, 328.5], [558.8, 165.5], [199.3, 52.4]]},
 {"corners": [[419.5, 407.2], [305.8, 124.1], [137.7, 164.4], [257.6, 407.2]]},
 {"corners": [[208.4, 377.2], [343.5, 179.8], [258.6, 32.2], [80.8, 219.4]]},
 {"corners": [[446.3, 65.1], [95.1, 87.3], [98.9, 271.0], [391.6, 227.9]]},
 {"corners": [[376.2, 27.3], [72.1, 185.9], [191.0, 317.1], [453.6, 192.3]]}]}
EOF
$ study detect-rectangle views/view_*.png | study calibrate - --model 4 --per-view --json-indent 2
output: {"model", "kx", "ky", "u0", "v0", "K", "stderr", "ci95", "noise_px", "noise_source", "views_used",
  "rejected_views": [{"index", "image", "reason"}], "rectangle_aspect", "warnings", ...}; with --per-view
  "views": [{"index", "image", "rms_px", "R", "t"}] (schema: study/schemas/output.schema.json)"""


def add_arguments(name: str, parser: argparse.ArgumentParser) -> None:
    parser.epilog = EPILOG
    parser.add_argument("views", metavar="VIEWS.json", help="image size and rectangle corners P1..P4 per view ('-': stdin)")
    parser.add_argument("--model", type=int, choices=(1, 3, 4), required=True,
                        help="1: k with known principal point (19); 3: k, u0, v0 (21)+(19); 4: kx, ky, u0, v0 (16)-(17)+(15)")
    parser.add_argument("--principal-point", metavar="U0,V0", default=None,
                        help="model 1 only: the known principal point (default: the image centre ((W-1)/2, (H-1)/2))")
    parser.add_argument("--noise-px", type=float, default=None, metavar="S",
                        help="corner noise per coordinate (px) for the error bars (default: estimated from the residuals; "
                        "0.5 px assumed for a minimal set)")
    parser.add_argument("--refine", action="store_true",
                        help="maximum-likelihood refinement of the closed form, with standard errors")
    parser.add_argument("--distortion", choices=("none", "k1", "k1k2"), default="none",
                        help="with --refine: radial lens distortion estimated jointly (OpenCV's k1, or k1 and k2)")
    parser.add_argument("--per-view", action="store_true",
                        help="add 'views': per view its index (and image), corner reprojection rms_px, pose R and t")


def _parse_pp(text: str):
    from study.cli.args import finite_numbers
    from study.errors import InputError

    vals = finite_numbers(text, 2)
    if vals is None:
        raise InputError(f"--principal-point: expected two finite numbers U0,V0, got {text!r}")
    return list(vals)


#: Keys of a view that ``calibrate`` reads past: what ``render-views``' truth.json and ``detect-rectangle`` write
#: beside the corners (the truth is not used: the answer rests on the corners alone).
VIEW_KEYS = ("corners", "index", "image", "file", "R", "t", "in_image", "front_facing", "line_rms_px",
             "visible_fraction")
#: Top-level keys read past likewise (truth.json's camera and rectangle, detect-rectangle's rejected views).
DOC_KEYS = ("image_size", "views", "camera", "rectangle", "corners_w", "marker", "convention", "rejected_views",
            "warnings")


def _read_views(path: str):
    """(corners (n, 4, 2), image size or None, the image name of each view or None)."""
    import numpy as np

    from study.cli.checks import check_near_image, check_quad, known_keys
    from study.errors import InputError
    from study.io import as_points, field, image_size_of, read_json, shown

    doc = read_json(path)
    name = shown(path)
    if not isinstance(doc, dict):
        raise InputError(f"{name}: expected a JSON object with 'views'")
    views = field(doc, "views", name)
    known_keys(doc, DOC_KEYS, name)
    if not isinstance(views, list) or not views:
        raise InputError(f"{name}: 'views' must be a non-empty list")
    corners = np.stack([as_points(field(v, "corners", f"{name}: views[{i}]"), f"{name}: views[{i}].corners", (4, 2))
                        for i, v in enumerate(views)])
    for i, v in enumerate(views):
        known_keys(v, VIEW_KEYS, f"{name}: views[{i}]")
    images = []
    for i, v in enumerate(views):
        img = v.get("image", v.get("file"))
        if img is not None and not isinstance(img, str):
            raise InputError(f"{name}: views[{i}].image: expected a file name, got {img!r}")
        images.append(img)
    for i, c in enumerate(corners):
        check_quad(c, f"{name}: views[{i}].corners")
    size = None
    if "image_size" in doc:
        W, H = image_size_of(doc["image_size"], f"{name}: image_size")
        for i, c in enumerate(corners):
            check_near_image(c, (W, H), f"{name}: views[{i}].corners")
        size = [float(W), float(H)]
    return corners, size, images


def _named(fn, path: str):
    """Run ``fn``; a StudyError from the estimators ("corners: ...") is prefixed with the input file."""
    from study.errors import StudyError
    from study.io import shown

    name = shown(path)
    try:
        return fn()
    except StudyError as exc:
        msg = str(exc)
        raise type(exc)(msg if msg.startswith(name) else f"{name}: {msg}") from None


def _intervals(values, stderr, ci, fixed) -> tuple[dict, dict]:
    import math

    se, c95 = {}, {}
    for j, nm in enumerate(("kx", "ky", "u0", "v0")):
        ok = not fixed[j] and math.isfinite(float(stderr[j]))
        se[nm] = float(stderr[j]) if ok else None
        c95[nm] = [float(ci[j][0]), float(ci[j][1])] if ok else None
    return se, c95


def _noise_source(a) -> str:
    """``noise_source`` in words: given, estimated from the residuals (and floored), assumed or unknown."""
    from study.geometry.assessed import NOISE_FLOOR_PX

    if a.noise_source == "estimated":
        if a.noise_floored:
            return (f"estimated from the residuals ({a.noise_raw_px:.2g} px), floored at {NOISE_FLOOR_PX:g} px (the "
                    "error bars use the floor)")
        return "estimated from the residuals"
    if a.noise_source == "assumed":
        return (f"assumed ({a.noise_px:g} px): the views leave no residuals to estimate it (a minimal set); give "
                "--noise-px")
    return a.noise_source


def run(args: argparse.Namespace) -> int:
    import math

    import numpy as np

    from study.cli.checks import emit
    from study.errors import InputError
    from study.geometry.assessed import assess_calibration
    from study.io import shown

    corners, size, images = _read_views(args.views)

    def view(i: int, **fields) -> dict:
        return {"index": int(i), **({"image": images[i]} if images[i] is not None else {}), **fields}

    if args.noise_px is not None and not (math.isfinite(args.noise_px) and args.noise_px >= 0):
        raise InputError(f"--noise-px: expected a non-negative number of pixels, got {args.noise_px}")
    pp = None
    if args.principal_point is not None:
        if args.model != 1:
            raise InputError(f"--principal-point: only model 1 takes a known principal point; model {args.model} estimates it")
        pp = _parse_pp(args.principal_point)
        pp_note = "given (--principal-point)"
    elif args.model == 1:
        if size is None:
            raise InputError(f"{shown(args.views)}: model 1 needs 'image_size' (for the image centre) or --principal-point")
        pp_note = "image centre ((W-1)/2, (H-1)/2), assumed (no --principal-point)"
    else:
        pp_note = "estimated"
    if args.distortion != "none" and not args.refine:
        raise InputError("--distortion: the distortion is estimated by the refinement; add --refine")
    a = _named(lambda: assess_calibration(corners, args.model, principal_point=pp, image_size=size,
                                          noise_px=args.noise_px, refine=args.refine, distortion=args.distortion),
               args.views)
    kx, ky, u0, v0 = (float(x) for x in a.values)
    se, ci = _intervals(a.values, a.stderr, a.ci95, a.fixed)
    out: dict = {"model": args.model, "kx": kx, "ky": ky, "u0": u0, "v0": v0,
                 "K": [[kx, 0.0, u0], [0.0, ky, v0], [0.0, 0.0, 1.0]], "stderr": se, "ci95": ci,
                 "principal_point": pp_note, "principal_point_fixed": bool(args.model == 1),
                 "noise_px": a.noise_px if math.isfinite(a.noise_px) else None,
                 "noise_source": _noise_source(a),
                 "noise_dof": a.noise_dof if math.isfinite(a.noise_dof) else None,
                 "views_used": a.views_used,
                 "rejected_views": [view(i, reason=r) for i, r in a.rejected_views]}
    if a.closed_form_excluded:
        out["closed_form_excluded"] = [view(i, reason=r) for i, r in a.closed_form_excluded]
    out["method"] = "closed form (Sec. III)"
    if a.refined is not None:
        ref = a.refined
        out["method"] = "maximum-likelihood refinement of the closed form"
        out["views_refined"] = a.views_refined
        out["rms_reprojection_px"] = ref.rms_reprojection_px
        out["initial_rms_reprojection_px"] = ref.initial_rms_px
        cfu = a.closed_form_uncertainty
        cse, cci = _intervals(cfu.values, cfu.stderr, cfu.ci95, cfu.fixed)
        out["closed_form"] = {"kx": float(cfu.values[0]), "ky": float(cfu.values[1]), "u0": float(cfu.values[2]),
                              "v0": float(cfu.values[3]), "stderr": cse, "ci95": cci}
        out["refinement_rejected_views"] = [view(i, reason=r) for i, r in a.refinement_rejected_views]
        out["distortion"] = [float(x) for x in (a.distortion if a.distortion is not None else np.zeros(5))]
        for k in ("k1", "k2"):
            if k in ref.stderr:
                out["stderr"][k] = float(ref.stderr[k])
    out["rectangle_aspect"] = float(a.aspect)
    if math.isfinite(a.aspect_stderr):
        out["rectangle_aspect_stderr"] = float(a.aspect_stderr)
    if args.per_view:
        out["t_unit"] = "half-side a of the rectangle (up to scale)"
        out["views"] = [view(i, rms_px=float(a.per_view_rms_px[k]), R=np.asarray(a.R[k]).tolist(),
                             t=np.asarray(a.t[k]).tolist()) for k, i in enumerate(a.pose_views)]
    out["warnings"] = a.warnings
    sys.stdout.write(emit(out, shown(args.views)))
    return 0
