"""The Cramer-Rao bound on the global unknowns of the refinement (:mod:`study.geometry.refine`)."""
from __future__ import annotations

import numpy as np

from study.errors import DegenerateGeometryError, InputError
from study.geometry.calibration import check_model
from study.geometry.camera import Intrinsics
from study.geometry.distortion import as_coefficients
from study.geometry.refine.covariance import _covariance, _information, _named_sd
from study.geometry.refine.inputs import _as_k4, _distortion_spec
from study.geometry.refine.problem import _SIDES, _evaluate, _gram, _Problem, _State


# --------------------------------------------------------------------------------- Cramer-Rao bound
def cramer_rao_bound(K: Intrinsics | np.ndarray, R: np.ndarray, t: np.ndarray, a: float, b: float,
                     sigma_px: float, model: int = 4, distortion: np.ndarray | None = None,
                     estimate_distortion: str = "none", edge_samples: int = 0,
                     edge_sigma_px: float | None = None, aspect_known: bool = False) -> dict[str, np.ndarray]:
    """First-order Cramer-Rao bound on the global unknowns of :func:`refine` (standard deviations).

    Parameters
    ----------
    K : Intrinsics or (4,) array
        The true camera.
    R, t : (..., n, 3, 3) and (..., n, 3) arrays
        True poses ``x_c = R x_w + t`` (2) of the rectangle in n views; leading dimensions are batched.
    a, b : float
        The rectangle's half-sides (mm).
    sigma_px : float
        i.i.d. Gaussian corner noise per coordinate (px).
    model : {1, 3, 4}
        The intrinsics estimated, as in :func:`refine`.
    distortion : array of up to 5 numbers, optional
        The true coefficients ``[k1, k2, p1, p2, k3]`` (default none).
    estimate_distortion : {"none", "k1", "k1k2"}
        Which coefficients are unknown, as in :func:`refine`.
    edge_samples : int
        Per view and side, that many edge points equally spaced inside the side (at ``-1 + 2 (j + 1) /
        (m + 1)`` of its length), each with normal noise ``edge_sigma_px``.
    edge_sigma_px : float, optional
        Their noise (default ``sigma_px``).
    aspect_known : bool
        The bound when ``b / a`` is known (as for ``cv2.calibrateCamera`` with metric corners).

    Returns
    -------
    dict
        ``"kx", "ky", "u0", "v0", "aspect"`` (and ``"k1"``, ``"k2"`` when estimated): standard deviations of
        shape ``(...)`` (floats without leading dimensions; 0 for what is fixed), and ``"cov"`` (..., g, g).

    Raises
    ------
    InputError
        Malformed input, or a point behind the camera.
    DegenerateGeometryError
        The information is singular (intrinsics not observable from these views).

    Notes
    -----
    The unknowns are those of :func:`refine` (the rectangle's size is not known), so this is the limit of any
    unbiased estimator from the same observations. ``sigma^2 S^-1`` with ``S`` the Schur complement of the
    block-diagonal pose part of ``J^T J``, with the Jacobian of the refinement at the truth.

    References
    ----------
    Kay, *Fundamentals of Statistical Signal Processing: Estimation Theory*, 1993, ch. 3 (the bound);
    Xu, Li, Shen, Tan, IEEE TSMC-B 36(5), 2006, eqs. (1)-(3) (the measurement model).

    Examples
    --------
    >>> from study import Intrinsics, cramer_rao_bound, synthetic_views
    >>> v = synthetic_views(Intrinsics(2499.9, 2364.1, 367.4, 285.2), n=12, seed=1)
    >>> crb = cramer_rao_bound(v.camera, v.R, v.t, v.a, v.b, sigma_px=0.2)   # standard deviations (px)
    >>> bool(0 < crb["kx"] < 0.01 * 2499.9), bool(0 < crb["u0"] < 20)
    (True, True)
    """
    model = check_model(model)
    k4 = _as_k4(K, "K")
    R = np.asarray(R, dtype=float)
    t = np.asarray(t, dtype=float)
    if R.ndim < 3 or R.shape[-2:] != (3, 3) or t.shape != R.shape[:-1]:
        raise InputError(f"R, t: expected shapes (..., n, 3, 3) and (..., n, 3), got {list(R.shape)}, {list(t.shape)}")
    if not (np.all(np.isfinite(R)) and np.all(np.isfinite(t))):
        raise InputError("R, t: contain a non-finite number")
    if not (np.isfinite(a) and np.isfinite(b) and a > 0 and b > 0):
        raise InputError(f"a, b: expected positive half-sides, got {a!r}, {b!r}")
    if not (np.isfinite(sigma_px) and sigma_px >= 0):
        raise InputError(f"sigma_px: expected a non-negative number, got {sigma_px!r}")
    dfree, _ = _distortion_spec(estimate_distortion)
    dist = as_coefficients(distortion)
    n = R.shape[-3]
    if n < {4: 4, 3: 3, 1: 1}[model]:
        raise DegenerateGeometryError(f"R: {n} views cannot determine model {model}")
    lead = R.shape[:-3]
    Tn = int(np.prod(lead)) if lead else 1
    Rf = R.reshape(Tn, n, 3, 3)
    tf = t.reshape(Tn, n, 3) / a
    rho = b / a
    pb = _Problem(c=np.zeros((Tn, n, 4, 2)), model=model, dfree=dfree, dist_on=bool(dfree) or bool(np.any(dist)),
                  rho_free=not aspect_known)
    st = _State(np.broadcast_to(k4, (Tn, 4)).astype(float).copy(), np.full(Tn, rho), np.broadcast_to(dist, (Tn, 5)).copy(),
                np.zeros((Tn, 0)), Rf, tf)
    m = int(edge_samples)
    if m > 0:
        ratio = (edge_sigma_px / sigma_px) if (edge_sigma_px is not None and sigma_px > 0) else 1.0
        sv = -1.0 + 2.0 * (np.arange(m) + 1) / (m + 1)
        yfix = np.concatenate([np.full(m, sd[0]) for sd in _SIDES])
        base = np.concatenate([np.full(m, sd[1]) for sd in _SIDES])
        rc = np.concatenate([np.full(m, sd[2]) for sd in _SIDES])
        s = np.concatenate([sv, sv * rho, sv, sv * rho])  # free coordinate along each side (y scaled by rho)
        me = 4 * m
        pb.e_obs = np.zeros((n, me, 2))
        pb.e_yfix = np.broadcast_to(yfix, (n, me)).astype(bool)
        pb.e_base = np.broadcast_to(base, (n, me)).copy()
        pb.e_rc = np.broadcast_to(rc, (n, me)).copy()
        pb.e_line = np.full((n, me), -1)
        pb.e_w = np.full((n, me), 1.0 / ratio)
        pb.e_onehot = np.zeros((n, me, 0))
        st.s = np.broadcast_to(s, (Tn, n, me)).copy()
    vw = np.ones((Tn, n))
    Ja, ok, _ = _evaluate(pb, st, vw)
    if not np.all(ok):
        raise InputError("R, t: a rectangle point lies behind the camera")
    S, _, C = _information(_gram(Ja), vw)
    cov, iok, why, _, _ = _covariance(S, C)
    if not np.all(iok):
        bad = int(np.flatnonzero(~iok)[0])
        where = f"; trial {list(np.unravel_index(bad, lead))}" if lead else ""
        raise DegenerateGeometryError(f"geometry: the Fisher information is singular (intrinsics not observable "
                                      f"from these views: {why}{where})")
    cov = cov * sigma_px ** 2
    d = np.sqrt(np.clip(np.einsum("tii->ti", cov), 0.0, None)).reshape(lead + (-1,))
    cov = cov.reshape(lead + cov.shape[-2:])
    res = _named_sd(d, model, dfree, pb.rho_free)
    if not lead:
        res = {k: float(v) for k, v in res.items()}
    res["cov"] = cov
    return res
