"""The ``render-views`` spec: a rectangle (P1 marked) rendered in given poses, with its ground truth.

A spec ``{"image_size": [W, H], "camera": {kx, ky, u0, v0}, "rectangle": {a, b}, "poses": [{R, t}, ...]}``
(``x_c = R x_w + t``, paper camera frame) becomes ``view_000.png ...`` and ``truth.json``. An optional render
cache (opt-in: :func:`render_views` ``cache_dir``) keyed by the spec's hash turns a repeated spec into a copy.

Unknown keys are refused (a misspelt ``colour`` would otherwise be ignored); a pose whose rectangle lies nearer than
the renderer's near clip plane or beyond its far clip plane (it would render nothing while the truth says it is in
the image) is refused; a pose that shows the rectangle's back (its P1 marker is on the front face only) is flagged
``"front_facing": false`` in ``truth.json`` and warned about. The views are rendered into a temporary folder beside
``out_dir`` and renamed into place at the end (:class:`study.io.OutputFolder`): an interrupted run leaves nothing,
and ``out_dir`` then holds exactly the new set (an ``out_dir`` holding anything this package did not write is
refused, not replaced).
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
from study.io import OutputFolder, as_points, field, image_size_of, read_json, write_json
from study.world.images import write_png
from study.world.primitives import Quad, _rotation
from study.world.render import ZFAR_MM, ZNEAR_MM, Renderer

#: The keys of a ``render-views`` spec and of its parts.
SPEC_KEYS = ("image_size", "camera", "rectangle", "poses")
POSE_KEYS = ("R", "t")

RENDER_VERSION = "render-1"  # bump when a change alters rendered pixels (invalidates the cache)


def parse_views_spec(spec: Any, name: str = "spec") -> dict:
    """Validate the ``render-views`` spec: image_size, camera, rectangle {a, b}, poses [{R, t}]."""
    if not isinstance(spec, dict):
        raise InputError(f"{name}: expected a JSON object")
    _known(spec, SPEC_KEYS, name)
    size = list(image_size_of(field(spec, "image_size", name), f"{name}.image_size"))
    if not all(8 <= x <= 8192 for x in size):
        raise InputError(f"{name}.image_size: expected 8..8192 pixels per side, got {size}")
    cam = field(spec, "camera", name)
    if isinstance(cam, dict):
        _known(cam, ("kx", "ky", "u0", "v0"), f"{name}.camera")
    K = Intrinsics.from_mapping(cam, f"{name}.camera")
    rect = field(spec, "rectangle", name)
    if isinstance(rect, dict):
        _known(rect, ("a", "b"), f"{name}.rectangle")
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
        if isinstance(p, dict):
            _known(p, POSE_KEYS, nm)
        R = _rotation(as_points(field(p, "R", nm), f"{nm}.R", (3, 3)), f"{nm}.R")
        t = as_points(field(p, "t", nm), f"{nm}.t", (3,))
        z = world_to_camera(corners, R, t)[:, 2]
        if np.any(z <= ZNEAR_MM):
            raise InputError(f"{nm}: a rectangle corner is behind the camera (or nearer than {ZNEAR_MM:g} mm, the "
                             "renderer's near clip plane)")
        if np.any(z >= 0.999 * ZFAR_MM):
            raise InputError(f"{nm}: a rectangle corner is {float(np.max(z)) / 1000:.3g} m away, beyond the renderer's "
                             f"far clip plane ({ZFAR_MM / 1000:g} m): it would render nothing")
        Rs.append(R)
        ts.append(t)
    return {"image_size": tuple(size), "K": K, "a": ab[0], "b": ab[1], "R": np.array(Rs), "t": np.array(ts)}


def _known(obj: dict, known: tuple[str, ...], name: str) -> None:
    unknown = sorted(str(k) for k in obj if k not in known)
    if unknown:
        raise InputError(f"{name}: unknown key{'s' if len(unknown) > 1 else ''} {', '.join(map(repr, unknown))} "
                         f"(known: {', '.join(known)})")


def front_facing(R: np.ndarray, t: np.ndarray, a: float, b: float) -> bool:
    """True when the camera sees the rectangle's front (the +z side of its plane, where the P1 marker is):
    the plane's normal ``R[:, 2]`` points toward the camera, ``(R e_z) . (R P + t) < 0`` at the centre."""
    return bool(np.dot(np.asarray(R)[:, 2], np.asarray(t)) < 0)


def spec_hash(spec: Any) -> str:
    """Cache key of a spec: SHA-256 of its canonical JSON and :data:`RENDER_VERSION`."""
    text = json.dumps(spec, sort_keys=True, separators=(",", ":"), default=float)
    return hashlib.sha256(f"{RENDER_VERSION}\n{text}".encode()).hexdigest()[:24]


def render_views(spec: dict, out_dir: "str | os.PathLike | OutputFolder", cache_dir: str | os.PathLike | None = None,
                 renderer: Renderer | None = None, after_renderer=None) -> dict:
    """Render ``spec``'s rectangle (P1..P4 = [a,b,0], [-a,b,0], [-a,-b,0], [a,-b,0], white, P1 marked) in
    every pose to ``out_dir/view_000.png ...`` and write ``out_dir/truth.json``; returns the truth.

    ``out_dir`` is written as a whole (:class:`study.io.OutputFolder`, which may be given, already checked): a
    temporary folder beside it renamed onto it at the end; a folder holding anything this package did not write is
    refused. With ``cache_dir`` (opt-in; nothing is cached by default), renders are cached in
    ``cache_dir/<spec_hash>/``: a repeated spec is then a file copy. ``after_renderer`` is called once the renderer
    exists (the CLI re-installs its signal handlers there: OpenGL libraries may replace them).
    """
    v = parse_views_spec(spec)
    folder = out_dir if isinstance(out_dir, OutputFolder) else OutputFolder(out_dir, "render-views")
    names = [f"view_{i:03d}.png" for i in range(len(v["R"]))]
    with folder as tmp:
        return _render_into(v, spec, tmp, names, cache_dir, renderer, after_renderer)


def _render_into(v: dict, spec: dict, out: Path, names: list[str], cache_dir, renderer, after_renderer) -> dict:
    n = len(names)
    cdir = Path(cache_dir) / spec_hash(spec) if cache_dir is not None else None
    if cdir is not None and (cdir / "truth.json").exists() and all((cdir / f).exists() for f in names):
        for f in names + ["truth.json"]:
            shutil.copyfile(cdir / f, out / f)
        return read_json(out / "truth.json")
    quad = Quad(rectangle_corners(v["a"], v["b"]), color=(1.0, 1.0, 1.0), marker=True)
    own = renderer is None
    r = Renderer(v["image_size"]) if own else renderer
    if after_renderer is not None:
        after_renderer()
    if tuple(r.image_size) != tuple(v["image_size"]):
        raise InputError(f"renderer image size {r.image_size} differs from the spec's {v['image_size']}")
    views = []
    try:
        for i in range(n):
            fr = r.render([quad], v["K"], v["R"][i], v["t"][i])
            write_png(out / names[i], fr.rgb)
            pt = fr.truth["primitives"][0]
            views.append({"file": names[i], "R": v["R"][i].tolist(), "t": v["t"][i].tolist(),
                          "corners": pt["corners_uv"], "in_image": pt["in_image"],
                          "front_facing": front_facing(v["R"][i], v["t"][i], v["a"], v["b"])})
    finally:
        if own:
            r.close()
    truth = {"image_size": list(v["image_size"]), "camera": v["K"].as_dict(),
             "rectangle": {"a": v["a"], "b": v["b"]}, "corners_w": quad.corners_w.tolist(),
             "marker": {"corner": "P1", "color": list(quad.marker_color),
                        "note": "on the front face only: a view with front_facing false shows no marker"},
             "convention": "x_c = R x_w + t, paper camera frame (y down); pixel centres at integers",
             "views": views}
    write_json(out / "truth.json", truth)
    if cdir is not None:
        cdir.mkdir(parents=True, exist_ok=True)
        for f in names + ["truth.json"]:
            shutil.copyfile(out / f, cdir / f)
    return truth
