"""The information matrix of the refinement's global unknowns (:mod:`study.geometry.refine`; the poses eliminated
by the Schur complement), its inverse with the tests of numerical singularity, and the unknowns' names."""
from __future__ import annotations

import numpy as np

from study.geometry.refine.problem import _DIST_NAMES, _INTR_NAMES, _NQ
from study.geometry.refine.solver import _eye, _schur

try:  # LAPACK's symmetric eigensolver without np.linalg.eigh's wrapper (as np.linalg.eigh(UPLO="L") calls it)
    from numpy.linalg._umath_linalg import eigh_lo as _eigh
except ImportError:  # pragma: no cover - another numpy layout
    _eigh = None

#: Largest accepted condition number of the unit-diagonal information matrix of the global unknowns
#: (poses eliminated). Exactly unobservable geometry gives ~1e16 or an indefinite matrix.
INFO_COND_MAX = 1e10
#: Smallest accepted fraction ``S_ii / C_ii`` of a global unknown's information that survives the
#: elimination of the poses (exactly unobservable parameters keep only rounding error, 1e-16 to 1e-12).
INFO_RETAINED_MIN = 1e-10


# ------------------------------------------------------------------------------ information matrix
def _information(Ga: np.ndarray, vw: np.ndarray, schur: tuple | None = None):
    """Schur complement ``S (T, g, g)`` (information on the global unknowns, poses eliminated), the
    per-view parts ``S_i (T, n, g, g)`` (``S = sum_i S_i``) and the information with the poses held fixed
    ``C (T, g, g)``, from the Gram blocks ``Ga`` of :func:`_gram` (or the undamped ``schur`` pieces of the
    last Levenberg-Marquardt step)."""
    if schur is not None:
        _, Y, Cv = schur
    else:
        _, _, _, Y, Cv = _schur(Ga, None, vw == 0)
    g = Y.shape[-1] - 1
    Si = Cv[..., :g, :g] - Y[..., :g, :g]
    return Si.sum(1), Si, Cv[..., :g, :g].sum(1)


def _covariance(S: np.ndarray, C: np.ndarray):
    """``S^-1`` (T, g, g) and ``ok`` (T,), the reason text of the first singular trial (or ''), the scaled
    condition numbers and the retained fractions ``S_ii / C_ii``.

    Singular means numerically singular, not only exactly: ``S`` scaled to unit diagonal (which removes the
    units of kx, u0, rho, ...) must have a condition number below :data:`INFO_COND_MAX`, and each ``S_ii``
    must keep more than :data:`INFO_RETAINED_MIN` of the information ``C_ii`` the parameter has with the
    poses held fixed (else ``S_ii`` is the rounding error of ``C_ii - B D^-1 B^T``, which the scaling would
    hide). The inverse is taken from the eigen-decomposition of the scaled matrix."""
    if S.shape[0] == 1:
        return _covariance1(S, C)
    g = S.shape[-1]
    ig = np.arange(g)
    d = S[..., ig, ig]
    dC = C[..., ig, ig]
    ret = d / np.where(dC > 0, dC, np.inf)
    ok = np.isfinite(S).all((-2, -1)) & (ret > INFO_RETAINED_MIN).all(-1)
    sd = np.sqrt(np.where(ok[..., None], d, 1.0))
    ss = sd[..., :, None] * sd[..., None, :]
    Sn = S / ss
    Sn = np.where(ok[..., None, None], 0.5 * (Sn + np.swapaxes(Sn, -1, -2)), _eye(g))
    ev, V = np.linalg.eigh(Sn)
    pos = ev[..., 0] > 0
    cond = np.where(pos, ev[..., -1] / np.where(pos, ev[..., 0], 1.0), np.inf)
    ok &= pos & (cond < INFO_COND_MAX)
    why = ""
    if not ok.all():
        bad = int(np.flatnonzero(~ok)[0])
        if not np.min(ret[bad]) > INFO_RETAINED_MIN:
            why = f"a parameter keeps {float(np.min(ret[bad])):.2g} of its information once the poses are free"
        elif not ev[bad, 0] > 0:
            why = "the information matrix is not positive definite"
        else:
            why = f"scaled condition number {float(cond[bad]):.3g} >= {INFO_COND_MAX:g}"
    ie = 1.0 / np.where(ev > 0, ev, 1.0)
    cov = ((V * ie[..., None, :]) @ np.swapaxes(V, -1, -2)) / ss
    return cov, ok, why, cond, ret


def _covariance1(S: np.ndarray, C: np.ndarray):
    """:func:`_covariance` of a single problem (``S``, ``C`` (1, g, g)): the same arithmetic on the 2-D matrices,
    the tests in Python scalars, LAPACK's symmetric eigensolver called directly."""
    S0 = S[0]
    d = S0.diagonal()
    dC = C[0].diagonal()
    ret = d / np.where(dC > 0, dC, np.inf)
    ok = bool(np.isfinite(S0).all()) and bool(ret.min() > INFO_RETAINED_MIN)
    sd = np.sqrt(d) if ok else np.ones(len(d))
    ss = sd[:, None] * sd[None, :]
    if ok:
        Sn = S0 / ss
        Sn = 0.5 * (Sn + Sn.T)
    else:
        Sn = _eye(len(d))
    ev, V = np.linalg.eigh(Sn) if _eigh is None else _eigh(Sn, signature="d->dd")
    pos = bool(ev[0] > 0)
    cond = float(ev[-1] / ev[0]) if pos else np.inf
    why = ""
    if not ok:
        rmin = float(np.min(ret))
        why = (f"a parameter keeps {rmin:.2g} of its information once the poses are free" if not rmin > INFO_RETAINED_MIN
               else "the information matrix is not positive definite" if not pos
               else f"scaled condition number {cond:.3g} >= {INFO_COND_MAX:g}")
    elif not pos:
        ok, why = False, "the information matrix is not positive definite"
    elif not cond < INFO_COND_MAX:
        ok, why = False, f"scaled condition number {cond:.3g} >= {INFO_COND_MAX:g}"
    ie = 1.0 / np.where(ev > 0, ev, 1.0)
    cov = ((V * ie) @ V.T) / ss
    return cov[None], np.array([ok]), why, np.array([cond]), ret[None]


def _param_names(model: int, dfree, line_keys=(), rho_free: bool = True) -> tuple[str, ...]:
    return _INTR_NAMES[model] + (("aspect",) if rho_free else ()) + tuple(_DIST_NAMES[i] for i in dfree) + tuple(
        f"line_{a}_{i}" for a, i in line_keys)


def _named_sd(sd: np.ndarray, model: int, dfree, rho_free: bool) -> dict:
    """Standard deviations (..., g) -> ``{"kx", "ky", "u0", "v0", "aspect", "k1", "k2"}`` (0 where fixed)."""
    z = np.zeros(sd.shape[:-1])
    if model == 4:
        out = {"kx": sd[..., 0], "ky": sd[..., 1], "u0": sd[..., 2], "v0": sd[..., 3]}
    elif model == 3:
        out = {"kx": sd[..., 0], "ky": sd[..., 0], "u0": sd[..., 1], "v0": sd[..., 2]}
    else:
        out = {"kx": sd[..., 0], "ky": sd[..., 0], "u0": z, "v0": z}
    q = _NQ[model]
    out["aspect"] = sd[..., q] if rho_free else z
    for j, i in enumerate(dfree):
        out[_DIST_NAMES[i]] = sd[..., q + rho_free + j]
    return out
