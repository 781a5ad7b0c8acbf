"""``study render-views SPEC.json --out DIR`` and ``study detect-rectangle IMAGE...``.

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

detect-rectangle reads images (8- or 16-bit, grey or colour) and prints one object ``{"image_size", "views":
[{"index", "image", "corners": [[u, v] x 4]}], "rejected_views", "warnings"}`` (corners in the order P1..P4), which
``study calibrate -`` reads: ``study detect-rectangle views/*.png | study calibrate - --model 4``. An image without a
rectangle is a rejected view with the reason (with one image, or none found in any, exit 2). With ``--photo`` it reads photographs (PNG or JPEG; a white sheet, a board or a box
face; clutter, uneven light, a covered corner or a side cut by the image border) with the real-photograph
detector of ``calibrate-images`` (:func:`study.world.photo.detect_photo_rectangle`): every side is fitted to
sub-pixel edge points along its visible straight part, the corners are the intersections of the fitted lines (in
the image or not), ordered by the stated convention (P1 the corner with the smallest u + v, P1..P4
counter-clockwise on screen), and every view adds ``in_image``, ``line_rms_px`` and
``visible_fraction`` per side (P1P2, P2P3, P3P4, P4P1), with warnings for a corner outside the image or a side
mostly covered.
"""
from __future__ import annotations

import argparse

from study.cli.args import color_arg
from study.errors import InputError

EPILOGS = {
    "render-views": """input: {"image_size": [W, H], "camera": {"kx", "ky", "u0", "v0"}, "rectangle": {"a": mm, "b": mm},
  "poses": [{"R": 3x3, "t": [x, y, z]}, ...]}   (x_c = R x_w + t; "-" reads stdin)
example (four views of a 600 x 400 mm rectangle 4 m in front of the paper's camera C1, tilted and turned):
$ study render-views - --out views <<'EOF'
{"image_size": [768, 576], "camera": {"kx": 2499.9, "ky": 2364.1, "u0": 367.4, "v0": 285.2},
 "rectangle": {"a": 300, "b": 200}, "poses": [
  {"R": [[0.6, -0.8, 0], [-0.64, -0.48, 0.6], [-0.48, -0.36, -0.8]], "t": [0, 0, 4000]},
  {"R": [[0.8, -0.6, 0], [-0.48, -0.64, -0.6], [0.36, 0.48, -0.8]], "t": [0, 0, 4000]},
  {"R": [[0.8, 0.6, 0], [0.36, -0.48, 0.8], [0.48, -0.64, -0.6]], "t": [0, 0, 4000]},
  {"R": [[-0.6, -0.8, 0], [-0.64, 0.48, 0.6], [-0.48, 0.36, -0.8]], "t": [0, 0, 4000]}]}
EOF
$ study calibrate views/truth.json --model 4
output: DIR/view_000.png ..., DIR/truth.json (calibrate reads it: the exact corners); stdout {"out",
  "views": [{"index", "image", "front_facing"}], "files", "warnings"}""",
    "detect-rectangle": """input: image files (PNG, 8- or 16-bit, grey or colour), each with one bright rectangle and its P1 marker
  ("-": one image on stdin); with --photo: photographs (PNG or JPEG) of a sheet, board or box face, no marker
output: one object {"image_size", "views": [{"index", "image", "corners": [[u, v] x 4] (P1..P4)}],
  "rejected_views": [{"index", "image", "reason"}], "warnings"}: calibrate reads it; with --photo every view adds
  "in_image", "line_rms_px", "visible_fraction" (per side P1P2, P2P3, P3P4, P4P1)
examples (the views of render-views' example; OpenCV's sample photograph left01.jpg, from mvtb-data):
$ study detect-rectangle views/view_*.png | study calibrate - --model 4
$ study detect-rectangle --photo left01.jpg""",
}


def add_arguments(name: str, parser: argparse.ArgumentParser) -> None:
    parser.epilog = EPILOGS[name]
    if name == "render-views":
        parser.add_argument("spec", metavar="SPEC.json", help="image size, camera, rectangle and poses ('-': stdin)")
        parser.add_argument("--out", required=True, metavar="DIR", help="output folder")
        parser.add_argument("--cache-dir", metavar="DIR", default=None,
                            help="opt-in render cache: reuse (and store) the renders of an identical spec in DIR")
        parser.add_argument("--no-cache", action="store_true", help="do not use a render cache (the default)")
    else:
        parser.add_argument("images", nargs="+", metavar="IMAGE",
                            help="images (PNG; 8- or 16-bit, grey or colour; '-': one image on stdin)")
        parser.add_argument("--color", type=color_arg, default=None, metavar="R,G,B",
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
        summary = {"out": str(out.given),
                   "views": [{"index": i, "image": w["file"], "front_facing": f} for i, (w, f) in enumerate(zip(truth["views"], front))],
                   "files": [w["file"] for w in truth["views"]] + ["truth.json"], "warnings": warns}
        sys.stdout.write(emit(summary, name))
        return 0
    return _detect(args)


def _detect(args: argparse.Namespace) -> int:
    """detect-rectangle IMAGE... (module doc): one JSON object whose ``views`` list ``calibrate`` reads."""
    import math
    import sys

    import numpy as np

    from study.cli.checks import emit
    from study.errors import FeatureError
    from study.io import shown

    if args.photo:
        if args.no_marker:
            raise InputError("--no-marker: photographs have no P1 marker; --photo orders the corners by its own convention")
        if args.dark and args.color is not None:
            raise InputError("--dark: not with --color (a coloured face is found by its colour, not its brightness)")
    elif args.dark:
        raise InputError("--dark: only with --photo")
    views, rejected, warns, sizes = [], [], [], []
    for k, path in enumerate(args.images):
        name = shown(path)
        image = path.replace("\\", "/").rsplit("/", 1)[-1] if path != "-" else "-"
        try:
            view, size, w = (_detect_photo if args.photo else _detect_render)(args, path, name)
            if not all(math.isfinite(float(x)) for x in np.ravel(view["corners"])):
                raise FeatureError(f"{name}: the detected corners are not finite")
        except FeatureError as exc:  # nothing (usable) found in this image: one of many is a rejected view
            if len(args.images) == 1:
                raise
            rejected.append({"index": k, "image": image, "reason": str(exc)})
            continue
        views.append({"index": k, "image": image, **view})
        sizes.append(size)
        warns += [f"view {k} ({image}): {x}" for x in w]
    if not views:
        raise FeatureError(f"no rectangle found in any of the {len(args.images)} images: "
                           + "; ".join(f"{r['image']}: {r['reason']}" for r in rejected[:3]))
    out: dict = {}
    if len(set(sizes)) == 1:
        out["image_size"] = list(sizes[0])
    else:
        warns.append(f"the images differ in size ({', '.join(sorted({f'{w}x{h}' for w, h in sizes}))}): no image_size "
                     "is given, and calibrate needs one camera setting")
    if rejected:
        warns.append(f"{len(rejected)} of {len(args.images)} images without a rectangle (see rejected_views)")
    out.update({"views": views, "rejected_views": rejected, "warnings": warns})
    sys.stdout.write(emit(out, "detect-rectangle"))
    return 0


def _detect_render(args: argparse.Namespace, path: str, name: str):
    """A rendered image: corners ordered by the P1 marker (warnings: a rival region nearly as large)."""
    from study.world.features import detect_quad_edges
    from study.world.images import read_png

    img = read_png(path)
    det = detect_quad_edges(img, args.color, marker=not args.no_marker, name=name)
    return ({"corners": [[round(float(u), 4), round(float(v), 4)] for u, v in det["corners"]]},
            (int(img.shape[1]), int(img.shape[0])), list(det["warnings"]))


def _detect_photo(args: argparse.Namespace, path: str, name: str):
    """detect-rectangle --photo (module doc): one photograph."""
    from study.world.photo import detect_photo_rectangles, read_photo, rival_rectangles

    img = read_photo(path, name)
    color = None if args.color is None else [255.0 * c for c in args.color]
    dets = detect_photo_rectangles(img, polarity="dark" if args.dark else "bright", color=color, name=name)
    det = dets[0]
    sides = ("P1P2", "P2P3", "P3P4", "P4P1")
    warns = [f"P{i + 1} lies outside the image: it is the intersection of the fitted sides"
             for i in range(4) if not det.in_image[i]]
    warns += [f"side {sides[i]}: only {100 * f:.0f} % of its length inside the image gave edge points (covered or "
              "weak); its line rests on that part"
              for i, f in enumerate(det.visible_fraction) if f < 0.5]
    cen = det.corners.mean(0)
    warns += [f"another quadrilateral of nearly the same size near ({r.corners.mean(0)[0]:.0f}, "
              f"{r.corners.mean(0)[1]:.0f}) px: took the one near ({cen[0]:.0f}, {cen[1]:.0f}) px; give --color or "
              "crop the photograph if that is the wrong one" for r in rival_rectangles(dets)[:3]]
    view = {"corners": [[round(float(u), 4), round(float(v), 4)] for u, v in det.corners],
            "in_image": [bool(x) for x in det.in_image],
            "line_rms_px": [round(float(x), 4) for x in det.line_rms],
            "visible_fraction": [round(float(x), 3) for x in det.visible_fraction]}
    return view, (int(det.image_size[0]), int(det.image_size[1])), warns
