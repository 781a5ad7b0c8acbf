"""The ``render-views`` spec: a rectangle (P1 marked) rendered in given poses, with its ground truth.

A spec ``{"image_size": [W, H], "camera": {kx, ky, u0, v0}, "rectangle": {a, b}, "poses": [{R, t}, ...]}``
(``x_c = R x_w + t``, paper camera frame) becomes ``view_000.png ...`` and ``truth.json``. An optional render
cache (opt-in: :func:`render_views` ``cache_dir``) keyed by the spec's hash turns a repeated spec into a copy.
"""
from __future__ import annotations

import hashlib
import json
import os
import shutil
from pathlib import Path
from typing import Any

import numpy as np

from study.errors import InputError
from study.geometry.camera import Intrinsics, rectangle_corners, world_to_camera
from study.io import as_points, field, read_json, write_json
from study.world.images import write_png
from study.world.primitives import Quad, _rotation
from study.world.render import ZNEAR_MM, Renderer

RENDER_VERSION = "render-1"  # bump when a change alters rendered pixels (invalidates the cache)


def parse_views_spec(spec: Any, name: str = "spec") -> dict:
    """Validate the ``render-views`` spec: image_size, camera, rectangle {a, b}, poses [{R, t}]."""
    if not isinstance(spec, dict):
        raise InputError(f"{name}: expected a JSON object")
    size = field(spec, "image_size", name)
    if (not isinstance(size, list) or len(size) != 2
            or not all(isinstance(x, int) and not isinstance(x, bool) for x in size)):
        raise InputError(f"{name}.image_size: expected [W, H] integers, got {size!r}")
    if not all(8 <= x <= 8192 for x in size):
        raise InputError(f"{name}.image_size: expected 8..8192 pixels per side, got {size}")
    K = Intrinsics.from_mapping(field(spec, "camera", name), f"{name}.camera")
    rect = field(spec, "rectangle", name)
    ab = []
    for k in ("a", "b"):
        v = field(rect, k, f"{name}.rectangle")
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (np.isfinite(v) and v > 0):
            raise InputError(f"{name}.rectangle.{k}: expected a positive number, got {v!r}")
        ab.append(float(v))
    poses = field(spec, "poses", name)
    if not isinstance(poses, list) or not poses:
        raise InputError(f"{name}.poses: expected a non-empty list of {{R, t}}")
    corners = rectangle_corners(*ab)
    Rs, ts = [], []
    for i, p in enumerate(poses):
        nm = f"{name}.poses[{i}]"
        R = _rotation(as_points(field(p, "R", nm), f"{nm}.R", (3, 3)), f"{nm}.R")
        t = as_points(field(p, "t", nm), f"{nm}.t", (3,))
        if np.any(world_to_camera(corners, R, t)[:, 2] <= ZNEAR_MM):
            raise InputError(f"{nm}: a rectangle corner is behind the camera (or nearer than {ZNEAR_MM:g} mm)")
        Rs.append(R)
        ts.append(t)
    return {"image_size": tuple(size), "K": K, "a": ab[0], "b": ab[1], "R": np.array(Rs), "t": np.array(ts)}


def spec_hash(spec: Any) -> str:
    """Cache key of a spec: SHA-256 of its canonical JSON and :data:`RENDER_VERSION`."""
    text = json.dumps(spec, sort_keys=True, separators=(",", ":"), default=float)
    return hashlib.sha256(f"{RENDER_VERSION}\n{text}".encode()).hexdigest()[:24]


def render_views(spec: dict, out_dir: str | os.PathLike, cache_dir: str | os.PathLike | None = None,
                 renderer: Renderer | None = None) -> dict:
    """Render ``spec``'s rectangle (P1..P4 = [a,b,0], [-a,b,0], [-a,-b,0], [a,-b,0], white, P1 marked) in
    every pose to ``out_dir/view_000.png ...`` and write ``out_dir/truth.json``; returns the truth.

    With ``cache_dir`` (opt-in; nothing is cached by default), renders are cached in ``cache_dir/<spec_hash>/``:
    a repeated spec is then a file copy.
    """
    v = parse_views_spec(spec)
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: exists and is not a directory")
    n = len(v["R"])
    names = [f"view_{i:03d}.png" for i in range(n)]
    cdir = Path(cache_dir) / spec_hash(spec) if cache_dir is not None else None
    if cdir is not None and (cdir / "truth.json").exists() and all((cdir / f).exists() for f in names):
        out.mkdir(parents=True, exist_ok=True)
        for f in names + ["truth.json"]:
            shutil.copyfile(cdir / f, out / f)
        return read_json(out / "truth.json")
    quad = Quad(rectangle_corners(v["a"], v["b"]), color=(1.0, 1.0, 1.0), marker=True)
    own = renderer is None
    r = Renderer(v["image_size"]) if own else renderer
    if tuple(r.image_size) != tuple(v["image_size"]):
        raise InputError(f"renderer image size {r.image_size} differs from the spec's {v['image_size']}")
    views = []
    try:
        for i in range(n):
            fr = r.render([quad], v["K"], v["R"][i], v["t"][i])
            write_png(out / names[i], fr.rgb)
            pt = fr.truth["primitives"][0]
            views.append({"file": names[i], "R": v["R"][i].tolist(), "t": v["t"][i].tolist(),
                          "corners": pt["corners_uv"], "in_image": pt["in_image"]})
    finally:
        if own:
            r.close()
    truth = {"image_size": list(v["image_size"]), "camera": v["K"].as_dict(),
             "rectangle": {"a": v["a"], "b": v["b"]}, "corners_w": quad.corners_w.tolist(),
             "marker": {"corner": "P1", "color": list(quad.marker_color)},
             "convention": "x_c = R x_w + t, paper camera frame (y down); pixel centres at integers",
             "views": views}
    write_json(out / "truth.json", truth)
    if cdir is not None:
        cdir.mkdir(parents=True, exist_ok=True)
        for f in names + ["truth.json"]:
            shutil.copyfile(out / f, cdir / f)
    return truth
