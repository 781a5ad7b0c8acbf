"""``study render-views SPEC.json --out DIR`` and ``study detect-rectangle IMAGE.png``.

render-views reads ``{"image_size": [W, H], "camera": {"kx", "ky", "u0", "v0"}, "rectangle": {"a", "b"},
"poses": [{"R": 3x3, "t": [x, y, z]}, ...]}`` (``x_c = R x_w + t``, paper camera frame, rectangle corners
P1..P4 = [a,b,0], [-a,b,0], [-a,-b,0], [a,-b,0] in the world plane z = 0), writes ``DIR/view_000.png``, ...
and ``DIR/truth.json``; a pose that puts a corner outside the image, or shows the rectangle edge-on (image
area below 1 px^2), is bad input (exit 2), as is an ``--out`` that is a file or cannot be created.
detect-rectangle prints ``{"corners": [[u, v] x 4]}`` in the order P1..P4.
"""
from __future__ import annotations

import argparse
import json

from study.errors import InputError


def _color(text: str) -> tuple[float, float, float]:
    try:
        c = tuple(float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected r,g,b floats in [0, 1], got {text!r}") from None
    if len(c) != 3 or not all(0.0 <= x <= 1.0 for x in c):
        raise argparse.ArgumentTypeError(f"expected r,g,b floats in [0, 1], got {text!r}")
    return c


def add_arguments(name: str, parser: argparse.ArgumentParser) -> None:
    if name == "render-views":
        parser.add_argument("spec", metavar="SPEC.json", help="image size, camera, rectangle and poses")
        parser.add_argument("--out", required=True, metavar="DIR", help="output folder")
        parser.add_argument("--cache-dir", metavar="DIR", default=None,
                            help="opt-in render cache: reuse (and store) the renders of an identical spec in DIR")
        parser.add_argument("--no-cache", action="store_true", help="do not use a render cache (the default)")
    else:
        parser.add_argument("image", metavar="IMAGE.png", help="an RGB image")
        parser.add_argument("--color", type=_color, default=None, metavar="R,G,B",
                            help="the rectangle's colour (floats in [0, 1]); default: the largest bright quad")
        parser.add_argument("--no-marker", action="store_true",
                            help="the rectangle has no P1 marker: start at the corner with the smallest u + v")


#: Smallest image area (px^2) of a rendered rectangle: below it the view is edge-on or too far away.
MIN_AREA_PX2 = 1.0


def _check_views(spec) -> None:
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


def run(args: argparse.Namespace) -> int:
    if args.command == "render-views":
        from study.cli.checks import output_dir
        from study.io import read_json
        from study.world.views import render_views

        spec = read_json(args.spec)
        try:
            _check_views(spec)
        except InputError as exc:
            msg = str(exc)
            raise InputError(msg if msg.startswith(args.spec) else f"{args.spec}: {msg}") from None
        out = output_dir(args.out)
        try:
            render_views(spec, out, cache_dir=None if args.no_cache or not args.cache_dir else output_dir(args.cache_dir, "--cache-dir"))
        except InputError as exc:
            msg = str(exc)
            raise InputError(msg if msg.startswith(args.spec) else f"{args.spec}: {msg}") from None
        return 0
    import math

    import numpy as np

    from study.errors import FeatureError
    from study.world.features import detect_rectangle
    from study.world.images import read_png

    img = read_png(args.image)
    corners = detect_rectangle(img, args.color, marker=not args.no_marker, name=args.image)
    if not all(math.isfinite(float(x)) for x in np.ravel(corners)):
        raise FeatureError(f"{args.image}: the detected corners are not finite")
    print(json.dumps({"corners": [[round(float(u), 4), round(float(v), 4)] for u, v in corners]}))
    return 0
