"""``study render-views SPEC.json --out DIR`` and ``study detect-rectangle IMAGE.png``.

render-views reads ``{"image_size": [W, H], "camera": {"kx", "ky", "u0", "v0"}, "rectangle": {"a", "b"},
"poses": [{"R": 3x3, "t": [x, y, z]}, ...]}`` (``x_c = R x_w + t``, paper camera frame, rectangle corners
P1..P4 = [a,b,0], [-a,b,0], [-a,-b,0], [a,-b,0] in the world plane z = 0), writes ``DIR/view_000.png``, ...
and ``DIR/truth.json``. detect-rectangle prints ``{"corners": [[u, v] x 4]}`` in the order P1..P4.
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
        parser.add_argument("--no-cache", action="store_true", help="render even if the spec is cached")
    else:
        parser.add_argument("image", metavar="IMAGE.png", help="an RGB image")
        parser.add_argument("--color", type=_color, default=None, metavar="R,G,B",
                            help="the rectangle's colour (floats in [0, 1]); default: the largest bright quad")
        parser.add_argument("--no-marker", action="store_true",
                            help="the rectangle has no P1 marker: start at the corner with the smallest u + v")


def run(args: argparse.Namespace) -> int:
    if args.command == "render-views":
        from study.io import read_json
        from study.render import CACHE_DIR, render_views

        spec = read_json(args.spec)
        try:
            render_views(spec, args.out, cache_dir=None if args.no_cache else CACHE_DIR)
        except InputError as exc:
            msg = str(exc)
            raise InputError(msg if msg.startswith(args.spec) else f"{args.spec}: {msg}") from None
        return 0
    from study.features import detect_rectangle
    from study.render import read_png

    img = read_png(args.image)
    corners = detect_rectangle(img, args.color, marker=not args.no_marker, name=args.image)
    print(json.dumps({"corners": [[round(float(u), 4), round(float(v), 4)] for u, v in corners]}))
    return 0
