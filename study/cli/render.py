"""``study render-views SPEC.json --out DIR`` and ``study detect-rectangle IMAGE.png``.

render-views reads ``{"image_size": [W, H], "camera": {"kx", "ky", "u0", "v0"}, "rectangle": {"a", "b"},
"poses": [{"R": 3x3, "t": [x, y, z]}, ...]}`` (``x_c = R x_w + t``, paper camera frame, rectangle corners
P1..P4 = [a,b,0], [-a,b,0], [-a,-b,0], [a,-b,0] in the world plane z = 0; ``-`` reads standard input; unknown keys
are refused), writes ``DIR/view_000.png``, ... and ``DIR/truth.json`` and prints a JSON summary ``{"out", "views",
"files", "front_facing", "warnings"}``. The views are rendered into a temporary folder renamed onto ``DIR`` at the
end (:class:`study.io.OutputFolder`): an interrupted run leaves nothing, and ``DIR`` then holds exactly the new set
(a symbolic link is followed). A pose that puts a corner outside the image, shows the rectangle edge-on (image area
below 1 px^2), or lies outside the renderer's clip planes is bad input (exit 2), as is an ``--out`` that is empty, a
file, the current folder, a folder holding files this package did not write, or cannot be created; a pose that
shows the rectangle's back (no P1 marker visible) is flagged ``front_facing: false`` in ``truth.json`` and warned
about.

detect-rectangle reads an image (8- or 16-bit, grey or colour) and prints ``{"corners": [[u, v] x 4], "warnings":
[]}`` in the order P1..P4. With ``--photo`` it reads a photograph (PNG or JPEG; a white sheet, a board or a box
face; clutter, uneven light, a covered corner or a side cut by the image border) with the real-photograph
detector of ``calibrate-images`` (:func:`study.world.photo.detect_photo_rectangle`): every side is fitted to
sub-pixel edge points along its visible straight part, the corners are the intersections of the fitted lines (in
the image or not), ordered by the stated convention (P1 the corner with the smallest u + v, P1..P4
counter-clockwise on screen), and the output adds ``image_size``, ``in_image``, ``line_rms_px`` and
``visible_fraction`` per side (P1P2, P2P3, P3P4, P4P1), with warnings for a corner outside the image or a side
mostly covered.
"""
from __future__ import annotations

import argparse
import json

from study.errors import InputError

EPILOGS = {
    "render-views": """input: {"image_size": [W, H], "camera": {"kx", "ky", "u0", "v0"}, "rectangle": {"a": mm, "b": mm},
  "poses": [{"R": 3x3, "t": [x, y, z]}, ...]}   (x_c = R x_w + t; "-" reads stdin)
example: {"image_size": [768, 576], "camera": {"kx": 2499.9, "ky": 2364.1, "u0": 367.4, "v0": 285.2},
  "rectangle": {"a": 300, "b": 200}, "poses": [{"R": [[1,0,0],[0,-1,0],[0,0,-1]], "t": [0, 0, 4000]}]}
output: DIR/view_000.png ..., DIR/truth.json; stdout {"out", "views", "files", "front_facing", "warnings"}""",
    "detect-rectangle": """input: an image file (PNG, 8- or 16-bit, grey or colour) with one bright rectangle and its P1 marker;
  with --photo: a photograph (PNG or JPEG) of a sheet, board or box face, no marker needed
output: {"corners": [[u, v] x 4] (P1..P4), "warnings": []}; with --photo also "image_size", "in_image",
  "line_rms_px", "visible_fraction" (per side P1P2, P2P3, P3P4, P4P1)
example: study detect-rectangle --photo left01.jpg""",
}


def _color(text: str) -> tuple[float, float, float]:
    try:
        c = tuple(float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected r,g,b floats in [0, 1], got {text!r}") from None
    if len(c) != 3 or not all(0.0 <= x <= 1.0 for x in c):
        raise argparse.ArgumentTypeError(f"expected r,g,b floats in [0, 1], got {text!r}")
    return c


def add_arguments(name: str, parser: argparse.ArgumentParser) -> None:
    parser.epilog = EPILOGS[name]
    if name == "render-views":
        parser.add_argument("spec", metavar="SPEC.json", help="image size, camera, rectangle and poses ('-': stdin)")
        parser.add_argument("--out", required=True, metavar="DIR", help="output folder")
        parser.add_argument("--cache-dir", metavar="DIR", default=None,
                            help="opt-in render cache: reuse (and store) the renders of an identical spec in DIR")
        parser.add_argument("--no-cache", action="store_true", help="do not use a render cache (the default)")
    else:
        parser.add_argument("image", metavar="IMAGE.png", help="an image (8- or 16-bit, grey or colour)")
        parser.add_argument("--color", type=_color, default=None, metavar="R,G,B",
                            help="the rectangle's colour (floats in [0, 1]); default: the largest bright quad")
        parser.add_argument("--no-marker", action="store_true",
                            help="the rectangle has no P1 marker: start at the corner with the smallest u + v")
        parser.add_argument("--photo", action="store_true",
                            help="a photograph (PNG or JPEG): the real-photograph detector of calibrate-images")
        parser.add_argument("--dark", action="store_true",
                            help="with --photo: the rectangle is darker than its surroundings (grey images)")


#: Smallest image area (px^2) of a rendered rectangle: below it the view is edge-on or too far away.
MIN_AREA_PX2 = 1.0


def _check_views(spec) -> dict:
    """Every pose must show the whole rectangle, not edge-on: its truth corners are then observable."""
    import numpy as np

    from study.geometry.camera import project_world, rectangle_corners
    from study.cli.checks import check_in_image
    from study.world.views import parse_views_spec

    v = parse_views_spec(spec)
    uv = project_world(rectangle_corners(v["a"], v["b"]), v["R"], v["t"], v["K"])  # (n, 4, 2)
    for i, c in enumerate(uv):
        check_in_image(c, v["image_size"], f"spec.poses[{i}]: rectangle corner")
        x, y = c[:, 0], c[:, 1]
        area = 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))
        if not area >= MIN_AREA_PX2:
            raise InputError(f"spec.poses[{i}]: the rectangle's image has an area of {area:.3g} px^2 "
                             f"(< {MIN_AREA_PX2:g}): seen edge-on or too far away")
    return v


def run(args: argparse.Namespace) -> int:
    import sys

    from study.cli.checks import emit
    from study.io import shown

    if args.command == "render-views":
        from study.cli.checks import output_dir
        from study.cli.main import guard_sigint
        from study.io import OutputFolder, read_json
        from study.world.views import render_views

        name = shown(args.spec)
        spec = read_json(args.spec)

        def prefixed(exc: InputError) -> InputError:
            msg = str(exc)
            return InputError(msg if msg.startswith(name) else f"{name}: {msg}")

        try:
            v = _check_views(spec)
        except InputError as exc:
            raise prefixed(exc) from None
        out = OutputFolder(args.out, "render-views")
        cache = None if args.no_cache or not args.cache_dir else output_dir(args.cache_dir, "--cache-dir")
        try:
            truth = render_views(spec, out, cache_dir=cache, after_renderer=guard_sigint)
        except InputError as exc:
            raise prefixed(exc) from None
        front = [bool(w.get("front_facing", True)) for w in truth["views"]]
        warns = [f"view {i} ({w['file']}) shows the rectangle's back: no P1 marker is visible (front_facing false "
                 "in truth.json)" for i, w in enumerate(truth["views"]) if not w.get("front_facing", True)]
        summary = {"out": str(out.given), "views": len(truth["views"]), "files": [w["file"] for w in truth["views"]] + ["truth.json"],
                   "front_facing": front, "warnings": warns}
        sys.stdout.write(emit(summary, name))
        return 0
    import math

    import numpy as np

    from study.errors import FeatureError
    from study.world.features import detect_rectangle
    from study.world.images import read_png

    name = shown(args.image)
    if args.photo:
        return _detect_photo(args, name)
    if args.dark:
        raise InputError("--dark: only with --photo")
    img = read_png(args.image)
    corners = detect_rectangle(img, args.color, marker=not args.no_marker, name=name)
    if not all(math.isfinite(float(x)) for x in np.ravel(corners)):
        raise FeatureError(f"{name}: the detected corners are not finite")
    print(json.dumps({"corners": [[round(float(u), 4), round(float(v), 4)] for u, v in corners], "warnings": []}))
    return 0


def _detect_photo(args: argparse.Namespace, name: str) -> int:
    """detect-rectangle --photo (module doc)."""
    import sys

    from study.cli.checks import emit
    from study.world.photo import detect_photo_rectangle, read_photo

    if args.no_marker:
        raise InputError("--no-marker: photographs have no P1 marker; --photo orders the corners by its own convention")
    if args.dark and args.color is not None:
        raise InputError("--dark: not with --color (a coloured face is found by its colour, not its brightness)")
    img = read_photo(args.image, name)
    color = None if args.color is None else [255.0 * c for c in args.color]
    det = detect_photo_rectangle(img, polarity="dark" if args.dark else "bright", color=color, name=name)
    sides = ("P1P2", "P2P3", "P3P4", "P4P1")
    warns = [f"P{i + 1} lies outside the image: it is the intersection of the fitted sides"
             for i in range(4) if not det.in_image[i]]
    warns += [f"side {sides[i]}: only {100 * f:.0f} % of its length inside the image gave edge points (covered or "
              "weak); its line rests on that part"
              for i, f in enumerate(det.visible_fraction) if f < 0.5]
    sys.stdout.write(emit({"image_size": [int(det.image_size[0]), int(det.image_size[1])],
                           "corners": [[round(float(u), 4), round(float(v), 4)] for u, v in det.corners],
                           "in_image": [bool(x) for x in det.in_image],
                           "line_rms_px": [round(float(x), 4) for x in det.line_rms],
                           "visible_fraction": [round(float(x), 3) for x in det.visible_fraction],
                           "warnings": warns}, name))
    return 0
