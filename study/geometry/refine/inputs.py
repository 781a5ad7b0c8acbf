"""Input checks of the refinement (:mod:`study.geometry.refine`): corners, starts, the known aspect, the choice of
distortion, and the edge points (:class:`ViewEdges`)."""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Hashable, Mapping, Sequence

import numpy as np

from study.errors import InputError
from study.geometry.calibration import CalibrationResult, check_corners
from study.geometry.camera import Intrinsics, as_k
from study.geometry.distortion import as_coefficients
from study.geometry.refine.problem import _DIST_FREE, _SIDES


# --------------------------------------------------------------------------------------------- inputs
@dataclass
class ViewEdges:
    """Sub-pixel edge points of one view, in observed (distorted) pixel coordinates ``(m, 2)``.

    ``sides``: points on the four sides ``(P1P2, P2P3, P3P4, P4P1)``, each an array ``(m, 2)`` or ``None``.
    ``x_lines``: extra straight lines of the plane parallel to the X sides (P1P2, P3P4; world ``y = c``),
    ``{line_id: (m, 2)}``; ``y_lines``: parallel to the Y sides (P2P3, P4P1; world ``x = c``). The offsets
    ``c`` are unknown and estimated; the same ``line_id`` in several views is the same physical line (one
    shared offset), ids of ``x_lines`` and ``y_lines`` are separate name spaces. ``refine(edge_points=...)``
    also accepts, per view, a mapping with these keys, a sequence of four side arrays, or ``None``.
    """

    sides: Sequence[np.ndarray | None] = (None, None, None, None)
    x_lines: Mapping[Hashable, np.ndarray] = field(default_factory=dict)
    y_lines: Mapping[Hashable, np.ndarray] = field(default_factory=dict)


def _check_corners(corners: object, ndim: int) -> np.ndarray:
    """:func:`~study.geometry.calibration.check_corners` with exactly ``ndim`` dimensions."""
    c = check_corners(corners)
    if c.ndim != ndim:
        shape = "(n, 4, 2)" if ndim == 3 else "(trials, n, 4, 2)"
        raise InputError(f"corners: expected shape {shape}, got {list(c.shape)}")
    return c


def _as_k4(initial: object, name: str = "initial") -> np.ndarray:
    """One camera ``[kx, ky, u0, v0]`` (4,) from a (single) calibration result, Intrinsics or numbers."""
    if isinstance(initial, CalibrationResult):
        if initial.valid is not None:
            raise InputError(f"{name}: a batched calibration result holds many cameras (refine_batch takes it)")
        k = np.array([initial.kx, initial.ky, initial.u0, initial.v0], dtype=float)
        if not (np.isfinite(k).all() and k[0] > 0 and k[1] > 0):
            raise InputError(f"{name}: the closed form holds no valid camera (kx, ky must be positive)")
        return k
    k = as_k(initial, name)
    if k.shape != (4,):
        raise InputError(f"{name}: expected one camera [kx, ky, u0, v0], got shape {list(k.shape)}")
    return k


def _batch_starts(initial: object, trials: int) -> tuple[np.ndarray, np.ndarray]:
    """Per-trial starts ``(T, 4)`` and ``bad (T,)`` (no valid start: status 3) from a batched calibration
    result (its invalid trials are bad starts) or an array ``(T, 4)`` / ``(4,)``; only a wrong shape raises."""
    if isinstance(initial, CalibrationResult):
        k = np.asarray(initial.array, dtype=float)
        valid = np.ones(k.shape[:-1], dtype=bool) if initial.valid is None else np.asarray(initial.valid, bool)
    elif isinstance(initial, Intrinsics):
        k, valid = initial.array, np.ones((), dtype=bool)
    else:
        try:
            k = np.asarray(initial, dtype=float)
        except (TypeError, ValueError):
            raise InputError(f"initial: expected [kx, ky, u0, v0] per trial, got {initial!r}") from None
        valid = np.ones(k.shape[:-1], dtype=bool)
    if k.shape not in ((4,), (trials, 4)):
        raise InputError(f"initial: expected shape ({trials}, 4) or (4,) [kx, ky, u0, v0], got {list(k.shape)}")
    k = np.broadcast_to(k, (trials, 4)).astype(float)
    bad = ~np.broadcast_to(valid, (trials,)) | ~np.all(np.isfinite(k), -1) | np.any(~(k[:, :2] > 0), -1)
    return np.where(bad[:, None], np.array([1.0, 1.0, 0.0, 0.0]), k), bad


def _check_aspect(aspect: object) -> float | None:
    if aspect is None:
        return None
    try:
        a = float(aspect)
    except (TypeError, ValueError):
        raise InputError(f"aspect: expected the known b / a (a positive number) or None, got {aspect!r}") from None
    if not (np.isfinite(a) and a > 0):
        raise InputError(f"aspect: expected the known b / a (a positive number) or None, got {aspect!r}")
    return a


def _distortion_spec(distortion: object) -> tuple[tuple[int, ...], np.ndarray]:
    """(free coefficient indices, start / fixed values (5,)) from "none" | "k1" | "k1k2" | coefficients."""
    if isinstance(distortion, str):
        if distortion not in _DIST_FREE:
            raise InputError(f"distortion: expected 'none', 'k1', 'k1k2' or fixed coefficients [k1, k2, p1, p2, k3], "
                             f"got {distortion!r}")
        return _DIST_FREE[distortion], np.zeros(5)
    return (), as_coefficients(distortion, "distortion")


# ------------------------------------------------------------------------------------- edge points
def _edge_arrays(pts: object, name: str) -> np.ndarray | None:
    if pts is None:
        return None
    try:
        a = np.asarray(pts, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected an array of edge points (m, 2)") from None
    if a.size == 0:
        return None
    if a.ndim != 2 or a.shape[1] != 2:
        raise InputError(f"{name}: expected shape (m, 2), got {list(a.shape)}")
    if not np.all(np.isfinite(a)):
        raise InputError(f"{name}: contains a non-finite number")
    return a


def _parse_edges(edge_points: object, n: int):
    """Per input view a list of ``(points (m, 2), y_fixed, base, rho_coef, line_key | None)`` groups, and the
    sorted line keys ``("x" | "y", id)``."""
    if edge_points is None:
        return None, []
    if isinstance(edge_points, (ViewEdges, Mapping)) or not isinstance(edge_points, Sequence):
        raise InputError("edge_points: expected a sequence with one entry per view (ViewEdges, a mapping with "
                         "'sides', 'x_lines', 'y_lines', four side arrays, or None)")
    if len(edge_points) != n:
        raise InputError(f"edge_points: expected {n} entries (one per view), got {len(edge_points)}")
    groups: list[list] = []
    keys: set = set()
    for i, ev in enumerate(edge_points):
        gi: list = []
        nm = f"edge_points[{i}]"
        if ev is None:
            groups.append(gi)
            continue
        if isinstance(ev, Mapping):
            unknown = set(ev) - {"sides", "x_lines", "y_lines"}
            if unknown:
                raise InputError(f"{nm}: unknown keys {sorted(map(str, unknown))} (expected sides, x_lines, y_lines)")
            ev = ViewEdges(sides=ev.get("sides") or (None,) * 4, x_lines=ev.get("x_lines") or {},
                           y_lines=ev.get("y_lines") or {})
        elif not isinstance(ev, ViewEdges):
            ev = ViewEdges(sides=ev)
        sides = list(ev.sides) if ev.sides is not None else [None] * 4
        if len(sides) != 4:
            raise InputError(f"{nm}.sides: expected 4 entries (P1P2, P2P3, P3P4, P4P1), got {len(sides)}")
        for k, (pts, (yfix, base, rc)) in enumerate(zip(sides, _SIDES)):
            a = _edge_arrays(pts, f"{nm}.sides[{k}]")
            if a is not None:
                gi.append((a, yfix, base, rc, None))
        for axis, lines, yfix in (("x", ev.x_lines, True), ("y", ev.y_lines, False)):
            if not isinstance(lines, Mapping):
                raise InputError(f"{nm}.{axis}_lines: expected a mapping {{line_id: points (m, 2)}}")
            for lid, pts in lines.items():
                a = _edge_arrays(pts, f"{nm}.{axis}_lines[{lid!r}]")
                if a is not None:
                    gi.append((a, yfix, 0.0, 0.0, (axis, lid)))
                    keys.add((axis, lid))
        groups.append(gi)
    try:
        lk = sorted(keys, key=lambda k: (k[0], str(type(k[1])), k[1]))
    except TypeError:
        lk = sorted(keys, key=lambda k: (k[0], repr(k[1])))
    return groups, lk
