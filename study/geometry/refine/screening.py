"""Screening of the views of :func:`~study.geometry.refine.refine`: exact and near-duplicate views, the per-view
residual test (deletion F test), the robust fit (one Cauchy weight per view) that finds the views that disagree,
and the warnings in words on weakly determined parameters."""
from __future__ import annotations

import numpy as np
from scipy import special

from study.geometry.refine.problem import _DIST_NAMES, _Problem, _State
from study.geometry.refine.solver import _CONV, _Fit, _lm, _MAXIT

#: RMS residual (px) below which a view is never rejected by the per-view test: rounding level (noise-free
#: input leaves 1e-13 to 1e-12 px, whose ratios between views are meaningless), far below any detector's noise.
RESIDUAL_FLOOR_PX = 1e-6


# ---------------------------------------------------------------------------------------- screening
def _duplicates(c: np.ndarray, idx: list[int], tol: float) -> list[tuple[int, str]]:
    """Views (among ``idx``) whose corners equal (exactly, or within ``tol`` px RMS) those of an earlier one."""
    out = []
    if len(idx) < 2:
        return out
    f = c[idx].reshape(len(idx), 8)
    if len(idx) <= 400:
        d2 = np.sum((f[:, None, :] - f[None, :, :]) ** 2, -1)
        close = d2 <= 8.0 * tol * tol
        if np.count_nonzero(close) == len(idx):  # only the diagonal
            return out
        d = np.sqrt(d2 / 8.0)
        pairs = np.argwhere(np.triu(close, 1))
    else:  # pragma: no cover - large inputs
        from scipy.spatial import cKDTree

        pairs = np.array(sorted(cKDTree(f).query_pairs(tol * np.sqrt(8.0))), dtype=int).reshape(-1, 2)
        d = None
    gone: set[int] = set()
    for a, b in pairs:
        if a in gone or b in gone:
            continue
        dab = float(np.sqrt(np.mean((f[a] - f[b]) ** 2))) if d is None else float(d[a, b])
        if dab == 0.0:
            why = f"exact duplicate of view {idx[a]} (identical corners)"
        else:
            why = (f"near-duplicate of view {idx[a]} (RMS corner difference {dab:.3g} px <= {tol:.3g} px: the same pose, "
                   "no new geometry; counting it twice would shrink the error bars)")
        out.append((idx[b], why))
        gone.add(b)
    return out


def _view_stats(fit: _Fit, pb: _Problem, Sinv: np.ndarray | None, Si: np.ndarray):
    """Per-view residual sum of squares, degrees of freedom ``m_i - 6 - tr(S^-1 S_i)`` (the view's rows minus
    its share of the hat matrix's trace) and p-value of the residual test (deletion F test of the view's
    ``rss_i / nu_i`` against the other views' pooled variance); trial 0.

    The test is relative to the other views, also when ``sigma_px`` is given: a chi-square test against a
    stated sigma that is too small rejected good views one after the other (7 of 12 views at 0.3 px noise
    with ``sigma_px = 0.05``); a misstated sigma is reported by a warning instead.

    ``rss_i`` is that of the last evaluated point (before the final, blind step: it differs by less than
    ``ftol`` of the cost)."""
    vw = fit.vw[0]
    on = vw > 0
    rss = fit.Ga[0, :, -1, -1]
    if not on.all() or not (vw == 1.0).all():
        rss = np.where(on, rss / np.where(on, vw * vw, 1.0), 0.0)
    m = 8.0 if not pb.edges else 8.0 + np.sum(pb.e_w > 0, -1)
    lev = 0.0 if Sinv is None else np.einsum("ij,nij->n", Sinv[0], Si[0])
    dof = np.where(on, np.maximum(m - 6.0 - lev, 0.0), 0.0)
    p = np.ones(len(vw))
    rest = dof.sum() - dof
    use = on & (dof > 0.05) & (rest > 0.5)
    den = (rss.sum() - rss) / np.where(rest > 0, rest, 1.0)
    F = (rss / np.where(dof > 0, dof, 1.0)) / np.where(den > 0, den, 1e-300)
    p[use] = special.fdtrc(dof[use], rest[use], F[use])
    return rss, dof, p


def _robust_fit(pb: _Problem, st0: _State, vw0: np.ndarray, k0, max_iter, max_change, rounds: int = 8):
    """Iteratively reweighted fit with one Cauchy weight per view, ``w_i = 1 / (1 + z_i / 9)``,
    ``z_i = rss_i / (nu_i s^2)``, ``nu_i = m_i - 6``, ``s^2`` the median of ``rss_i / nu_i`` over the views
    divided by the median of chi2(nu)/nu (robust, and independent of a stated sigma_px). Returns the fit and
    the weights."""
    m = np.full(vw0.shape[1], 8.0) + (np.sum(pb.e_w > 0, -1) if pb.edges else 0.0)
    nu = np.maximum(m - 6.0, 1.0)
    on = vw0[0] > 0
    w = on.astype(float)
    st = st0.copy()
    fit = None
    for _ in range(rounds):
        fit = _lm(pb, st, np.sqrt(w)[None], k0, max_iter, 1e-6, max_change)
        if fit.status[0] not in (_CONV, _MAXIT):
            return fit, w
        st = fit.st
        r = fit.r[0] / np.where(w > 0, np.sqrt(w), 1.0)[:, None]
        z = np.sum(r * r, -1) / nu
        nmed = float(np.median(nu[on]))
        s2 = max(float(np.median(z[on])) / (special.chdtri(nmed, 0.5) / nmed), 1e-300)
        wn = np.where(on, 1.0 / (1.0 + z / (9.0 * s2)), 0.0)
        if np.max(np.abs(wn - w)) < 0.01:
            w = wn
            break
        w = wn
    return fit, w


def _causes(R: np.ndarray, ext: np.ndarray, kx: float, n: int) -> list[str]:
    """Words for why the views determine the intrinsics weakly."""
    out = []
    tilt = np.degrees(np.arccos(np.clip(np.abs(R[:, 2, 2]), 0.0, 1.0)))
    if np.max(tilt) < 15.0:
        out.append(f"views nearly fronto-parallel (largest tilt {np.max(tilt):.1f} deg)")
    roll = np.degrees(np.arctan2(R[:, 1, 0], R[:, 0, 0])) % 180.0
    spread = np.max(np.abs(((roll[:, None] - roll[None, :]) + 90.0) % 180.0 - 90.0)) if n > 1 else 0.0
    if spread < 10.0:
        out.append(f"all views have nearly the same roll (within {spread:.1f} deg)")
    med = float(np.sort(ext)[len(ext) // 2])
    ang = np.degrees(med / kx)
    if ang < 3.0:
        out.append(f"the rectangle spans only {ang:.2g} deg of the field of view (median extent {med:.0f} px)")
    if n < 6:
        out.append(f"only {n} views")
    return out


def _warnings(pb, st, alive, stderr, dfree, c_used, ext_used, s2, cond, edges, model, sig, s2_hat, dof_tot):
    kin = st.kin[0]
    warns: list[str] = []
    causes = None

    def cause():
        nonlocal causes
        if causes is None:
            cs = _causes(st.R[0][alive], ext_used, kin[0], int(alive.sum()))
            causes = "; ".join(cs) if cs else "no single cause found: these views and this noise determine it weakly"
        return causes

    for k in ("kx", "ky") if model == 4 else ("kx",):
        rel = stderr[k] / kin[0 if k == "kx" else 1]
        if rel > 0.05:
            warns.append(f"{cause()}: {k if model == 4 else 'k'} is determined only to +- {100 * rel:.0f} %")
    if model != 1:
        for k in ("u0", "v0"):
            if stderr[k] > 0.01 * kin[0]:
                warns.append(f"{cause()}: {k} is determined only to +- {stderr[k]:.3g} px")
    if pb.rho_free and stderr["aspect"] > 0.05 * st.rho[0]:
        warns.append(f"{cause()}: the aspect b/a is determined only to +- {100 * stderr['aspect'] / st.rho[0]:.0f} %")
    if dfree:
        rmax = float(np.max(np.hypot((c_used[..., 0] - kin[2]) / kin[0], (c_used[..., 1] - kin[3]) / kin[1])))
        for i in dfree:
            nm = _DIST_NAMES[i]
            disp = kin[0] * rmax ** (2 * i + 3) * stderr[nm]  # k1 moves a point by kx r^3 k1, k2 by kx r^5 k2
            if disp > max(0.1, np.sqrt(s2)):  # the distortion uncertainty exceeds the noise
                extra = "corners only: add edge points (straight sides) to determine it" if not edges else cause()
                warns.append(f"{nm} is weakly determined: +- {stderr[nm]:.3g} ({disp:.2g} px at the outermost corner; "
                             f"{extra})")
    if cond > 1e7:
        warns.append(f"the information matrix is near-singular (scaled condition number {cond:.2g})")
    if sig is not None and dof_tot >= 5:
        ratio = np.sqrt(s2_hat) / sig
        if ratio > np.sqrt(special.chdtri(dof_tot, 0.001) / dof_tot):
            warns.append(f"the residuals ({np.sqrt(s2_hat):.3g} px) are {ratio:.2g} times sigma_px = {sig:g}: the noise "
                         "is larger than stated or the model does not fit (distortion? not a rectangle?)")
    return warns
