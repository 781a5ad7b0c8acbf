"""The refinement's solver (:mod:`study.geometry.refine`): Levenberg-Marquardt on all unknowns jointly, the normal
equations reduced by the Schur complement of the per-view pose blocks, Nielsen's damping, variable projection on
demand; every trial of a batch with its own damping and status (:data:`STATUS`)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from study.geometry.refine.problem import _apply, _cayley, _evaluate, _gram, _Problem, _select, _State

#: Per-trial status codes of :func:`refine_batch` (and of the internal fits).
STATUS = {0: "converged", 1: "iteration limit reached", 2: "ran off: kx or ky left [start / max_change, "
          "start * max_change] (no likelihood maximum near the start)", 3: "invalid start (a point behind the "
          "camera or a non-finite value)", 4: "singular information (intrinsics not observable)",
          5: "too few usable views", 6: "stalled: no step lowers the cost although the gradient does not vanish "
          "(a poor start)"}
_RUNNING, _CONV, _MAXIT, _RANOFF, _BADSTART, _SINGULAR, _FEW, _STALL = -1, 0, 1, 2, 3, 4, 5, 6
_EYE6 = np.eye(6)
_sum, _all = np.add.reduce, np.logical_and.reduce  # ndarray.sum / .all without their Python wrappers
_EYES = {g: np.eye(g) for g in range(1, 12)}


def _eye(g: int) -> np.ndarray:
    e = _EYES.get(g)
    return e if e is not None else np.eye(g)


def _schur(Ga: np.ndarray, lam: np.ndarray | None, off: np.ndarray | None):
    """Eliminate the poses from ``Ga`` (T, n, K + 1, K + 1).

    Returns ``S (T, g, g)`` (Schur complement ``C - sum_i B_i^T D_i^-1 B_i``, the information on the global
    unknowns with the poses free; damped ``S + lam diag(S)`` when ``lam`` is given: Marquardt's damping of the
    reduced problem), ``rhs (T, g)`` (``-bg + sum_i B_i^T D_i^-1 bp_i``), ``X (T, n, 6, g + 1)``
    (``D_i^-1 [B_i | bp_i]``), the per-view parts ``Y (T, n, g + 1, g + 1)`` and ``Cv (T, n, g + 1, g + 1)``
    of the global block; views with ``off`` get ``D = I`` (they have no rows).

    The damping acts on the reduced matrix ``S``, not on the global block ``C`` of the full matrix: a global
    unknown whose information is mostly absorbed by the poses (``S_ii << C_ii``, e.g. ``v0`` when every view
    has the same roll) would otherwise be damped by ``lam C_ii`` and crawl.
    """
    D = Ga[..., :6, :6]
    if off is not None and off.any():
        D = np.where(off[..., None, None], _EYE6, D)
    try:
        X = np.linalg.solve(D, Ga[..., :6, 6:])  # D^-1 [B | bp]
    except np.linalg.LinAlgError:
        D = D + _EYE6 * (1e-12 * np.maximum(np.max(np.abs(D), axis=(-1, -2)), 1e-300))[..., None, None]
        X = np.linalg.solve(D, Ga[..., :6, 6:])
    Y = Ga[..., 6:, :6] @ X  # [B | bp]^T D^-1 [B | bp] per view, (T, n, g + 1, g + 1)
    Cv = Ga[..., 6:, 6:]
    Ys = Y.sum(1)
    Cs = Cv.sum(1)
    g = Cs.shape[-1] - 1
    S = Cs[..., :g, :g] - Ys[..., :g, :g]
    if lam is not None:
        S = S * (1.0 + lam[:, None, None] * _eye(g))
    rhs = Ys[..., :g, g] - Cs[..., :g, g]
    return S, rhs, X, Y, Cv


def _lm_step(Ga, lam, off):
    """Gauss-Newton step of the normal equations ``[[D, B], [B^T, C]] [dp; dg] = -[bp; bg]`` by the Schur
    complement, damped on the reduced system: ``(S + lam diag S) dg = rhs``, ``dp_i = -D_i^-1 (bp_i + B_i dg)``
    (the poses' best linear response to the global step).

    Returns ``dg (T, g)``, ``dp (T, n, 6)``, the decrease of ``sum r^2`` the linear model predicts, ``ok``
    and the Schur pieces ``(S, Y, Cv, damped)``."""
    S, rhs, X, Y, Cv = _schur(Ga, lam, off)
    g = S.shape[-1]
    ok = np.ones(S.shape[0], dtype=bool)
    try:
        dg = np.linalg.solve(S, rhs[..., None])[..., 0]
    except np.linalg.LinAlgError:
        ok = np.abs(np.linalg.det(S)) > 0
        dg = np.linalg.solve(np.where(ok[:, None, None], S, _eye(g)), rhs[..., None])[..., 0]
    dp = -(X[..., :g] @ dg[:, None, :, None])[..., 0] - X[..., g]
    # decrease of sum r^2 the linear model predicts: bp^T D^-1 bp + dg.rhs + lam dg.diag(S).dg
    # (block elimination of 2 d.b + d^T H d; = -d.b for the undamped step)
    pred = Y[..., g, g].sum(1) + (dg * rhs).sum(-1)
    if lam is not None:
        ig = np.arange(g)
        pred = pred + lam / (1.0 + lam) * (S[:, ig, ig] * dg * dg).sum(-1)
    ok &= np.isfinite(pred)
    return dg, dp, pred, ok, (S, Y, Cv, lam is not None)


try:  # numpy's stacked LAPACK solver without np.linalg.solve's wrapper (its checks cost more than a small solve)
    from numpy.linalg import _umath_linalg as _ulinalg

    _gsolve, _gsolve1 = _ulinalg.solve, _ulinalg.solve1
except (ImportError, AttributeError):  # pragma: no cover - another numpy layout: the public function
    _gsolve = _gsolve1 = None


def _lm_step1(Ga: np.ndarray, lam: float | None, off: np.ndarray | None):
    """:func:`_lm_step` for a single problem (``Ga`` (1, n, K + 1, K + 1), ``lam`` a float or None, ``off`` (1, n)
    or None when every view is on): the same arithmetic, with LAPACK's solver called directly; ``pred`` and
    ``ok`` are Python scalars. A singular block (a non-finite solution; the caller holds ``np.errstate(all=
    "ignore")``) goes to :func:`_lm_step`, whose handling of singular blocks it shares."""
    G = Ga[0]
    D = G[:, :6, :6]
    if off is not None:
        D = np.where(off[0, :, None, None], _EYE6, D)
    if _gsolve is None:
        X = np.linalg.solve(D, G[:, :6, 6:])
    else:
        X = _gsolve(D, G[:, :6, 6:], signature="dd->d")
    Y = G[:, 6:, :6] @ X
    Cv = G[:, 6:, 6:]
    Ys = _sum(Y, 0)
    Cs = _sum(Cv, 0)
    g = Cs.shape[-1] - 1
    S = Cs[:g, :g] - Ys[:g, :g]
    if lam is not None:
        S = S * (1.0 + lam * _eye(g))
    rhs = Ys[:g, g] - Cs[:g, g]
    dg = np.linalg.solve(S, rhs) if _gsolve1 is None else _gsolve1(S, rhs, signature="dd->d")
    pred = float(_sum(Y[:, g, g]) + _sum(dg * rhs))
    if lam is not None:
        pred += lam / (1.0 + lam) * float(_sum(S.diagonal() * dg * dg))
    if not (np.isfinite(pred) and _all(np.isfinite(X), None)):  # a singular block: the general step's handling
        dga, dpa, pa, oka, sch = _lm_step(Ga, None if lam is None else np.array([lam]), off)
        return dga, dpa, float(pa[0]), bool(oka[0]), sch
    dp = -(X[..., :g] @ dg[:, None])[..., 0] - X[..., g]
    return dg[None], dp[None], pred, True, (S[None], Y[None], Cv[None], lam is not None)


@dataclass
class _Fit:
    st: _State
    Ja: np.ndarray  # [J | r] at the solution (weighted), (T, n, m, K + 1)
    Ga: np.ndarray  # its per-view Gram blocks
    cost: np.ndarray
    status: np.ndarray
    nfev: np.ndarray
    vw: np.ndarray
    cost0: np.ndarray | None = None
    schur: tuple | None = None  # (S, Y, Cv) of the undamped Schur complement at the last step, if undamped

    @property
    def r(self) -> np.ndarray:
        return self.Ja[..., -1]


def _polish(pb: _Problem, st: _State, vw: np.ndarray, Ja: np.ndarray, Ga: np.ndarray, okv: np.ndarray,
            snew, which: np.ndarray, iters: int = 30):
    """Re-optimize the poses at fixed global unknowns (per-view Gauss-Newton, batched; a view keeps its
    previous pose when a step does not lower its own cost) for the trials ``which``. Returns the polished
    ``st, Ja, Ga, okv, snew`` and the number of evaluations."""
    nev = 0
    off = vw == 0
    for _ in range(iters):
        D = Ga[..., :6, :6] * (1.0 + 1e-10 * _EYE6)
        D = np.where(off[..., None, None], _EYE6, D)
        try:
            dp = -np.linalg.solve(D, Ga[..., :6, -1:])[..., 0]
        except np.linalg.LinAlgError:
            break
        dp = np.where((which[:, None] & okv & np.all(np.isfinite(dp), -1))[..., None], dp, 0.0)
        cand = _apply(pb, st, np.zeros((len(which), pb.g)), dp, snew)
        Ja2, ok2, snew2 = _evaluate(pb, cand, vw)
        Ga2 = _gram(Ja2)
        nev += 1
        pc, pc2 = Ga[..., -1, -1], Ga2[..., -1, -1]
        bv = ok2 & (pc2 < pc) & which[:, None]
        if not bv.any():
            break
        m2 = bv[..., None, None]
        st = _State(st.kin, st.rho, st.dist, st.lines, np.where(m2, cand.R, st.R), np.where(bv[..., None], cand.t, st.t),
                    st.s)
        Ja = np.where(m2, Ja2, Ja)
        Ga = np.where(m2, Ga2, Ga)
        okv = np.where(bv, ok2, okv)
        if snew is not None:
            snew = np.where(bv[..., None], snew2, snew)
        if np.all(pc - np.where(bv, pc2, pc) <= 1e-12 * (pc.sum(1, keepdims=True) + 1e-300)):
            break
    return st, Ja, Ga, okv, snew, nev


_EYE6D = 1.0 + 1e-10 * _EYE6


def _polish_some(pb: _Problem, st: _State, vw: np.ndarray, Ja: np.ndarray, Ga: np.ndarray, okv: np.ndarray,
                 snew, which: np.ndarray):
    """:func:`_polish` of the trials ``which`` on those trials only (the others are not evaluated; the same
    steps: the polish of a trial depends only on the trials polished with it, all of ``which``)."""
    if pb.edges or which.all():
        return _polish(pb, st, vw, Ja, Ga, okv, snew, which)
    ix = np.flatnonzero(which)
    sub = _Problem(c=pb.c[ix], model=pb.model, dfree=pb.dfree, dist_on=pb.dist_on, rho_free=pb.rho_free,
                   reference=pb.reference)
    s2, Ja2, Ga2, ok2, _, nev = _polish(sub, _State(st.kin[ix], st.rho[ix], st.dist[ix], st.lines[ix], st.R[ix],
                                                    st.t[ix]), vw[ix], Ja[ix], Ga[ix], okv[ix], None,
                                        np.ones(len(ix), dtype=bool))
    R, t = st.R.copy(), st.t.copy()
    R[ix], t[ix] = s2.R, s2.t
    Ja, Ga, okv = Ja.copy(), Ga.copy(), okv.copy()
    Ja[ix], Ga[ix], okv[ix] = Ja2, Ga2, ok2
    return _State(st.kin, st.rho, st.dist, st.lines, R, t, st.s), Ja, Ga, okv, snew, nev


def _polish1(pb: _Problem, st: _State, vw: np.ndarray, Ja: np.ndarray, Ga: np.ndarray, okv: np.ndarray,
             vflags: tuple[bool, bool], iters: int = 30):
    """:func:`_polish` of a single problem without edge points (the same steps and acceptance; only the poses
    change, LAPACK's solver called directly; the caller holds ``np.errstate(all="ignore")``). A non-finite step
    goes to :func:`_polish`, which handles it."""
    nev = 0
    off = vw == 0
    offany = not vflags[1]
    okall = bool(okv.all())
    for it in range(iters):
        D = Ga[..., :6, :6] * _EYE6D
        if offany:
            D = np.where(off[..., None, None], _EYE6, D)
        dp = -(np.linalg.solve(D, Ga[..., :6, -1:]) if _gsolve is None else _gsolve(D, Ga[..., :6, -1:],
                                                                                    signature="dd->d"))[..., 0]
        if not np.isfinite(dp).all():
            st, Ja, Ga, okv, _, nv = _polish(pb, st, vw, Ja, Ga, okv, None, np.ones(1, dtype=bool), iters - it)
            return st, Ja, Ga, okv, None, nev + nv
        if not okall:
            dp = np.where(okv[..., None], dp, 0.0)
        cand = _State(st.kin, st.rho, st.dist, st.lines, _cayley(dp[..., :3]) @ st.R, st.t + dp[..., 3:], None)
        Ja2, ok2, _ = _evaluate(pb, cand, vw, vflags)
        Ga2 = _gram(Ja2)
        nev += 1
        pc, pc2 = Ga[..., -1, -1], Ga2[..., -1, -1]
        bv = ok2 & (pc2 < pc)
        if not bv.any():
            break
        if bv.all():
            st, Ja, Ga, okv, okall = cand, Ja2, Ga2, ok2, bool(ok2.all())
        else:
            m2 = bv[..., None, None]
            st = _State(st.kin, st.rho, st.dist, st.lines, np.where(m2, cand.R, st.R),
                        np.where(bv[..., None], cand.t, st.t), None)
            Ja = np.where(m2, Ja2, Ja)
            Ga = np.where(m2, Ga2, Ga)
            okv = np.where(bv, ok2, okv)
            okall = bool(okv.all())
        if np.all(pc - np.where(bv, pc2, pc) <= 1e-12 * (pc.sum(1, keepdims=True) + 1e-300)):
            break
    return st, Ja, Ga, okv, None, nev


def _lm(pb: _Problem, st: _State, vw: np.ndarray, k0: np.ndarray, max_iter: int = 100, ftol: float = 1e-6,
        max_change: float = 10.0, _init: dict | None = None) -> _Fit:
    """Levenberg-Marquardt over all trials at once (each with its own damping and status).

    A candidate step is accepted when it lowers the cost, keeps every point in front of the camera and
    keeps kx, ky within a factor ``max_change`` of the start ``k0`` (T, 4). A trial has converged when the
    predicted decrease of its next (nearly undamped, damping <= 1e-6) step is below ``ftol`` times the cost:
    that step is then applied without a further evaluation (Gauss-Newton converges quadratically here, so
    the step lands within ~1e-5 standard errors of the optimum at ftol = 1e-6) and the residuals are updated
    to first order, ``r + J d``. A trial whose steps are refused until the damping exceeds 1e12 stops: "ran off" when a
    refused step would have lowered the cost but left the kx, ky bounds; else converged when the undamped
    step predicts a decrease below ``ftol`` of the cost (a minimum to rounding precision), and "stalled"
    otherwise (status 6: no step lowers the cost although the gradient does not vanish, e.g. every pose step
    from a poor start crosses a corner behind the camera; such a start once came back "converged" at
    73 px RMS).

    Single problems (T = 1) go to :func:`_lm1` (the same algorithm with scalar bookkeeping). Once fewer than a
    quarter of 8 or more trials are running, the loop continues on those only; the last running trial continues
    in :func:`_lm1` (its state handed over; the same steps).

    Variable projection on demand: the joint step crawls along the curved valley between the
    magnifications and the views' distances when the start is poor. After the first refused step, a trial
    switches to variable projection: every candidate's poses are re-optimized at its global unknowns
    (:func:`_polish`) before its cost is compared, so the global step is the Gauss-Newton step of the
    reduced problem (its Jacobian is the Schur-complement / Kaufman projection the step already uses).
    """
    Tn = st.kin.shape[0]
    if Tn == 1 and _init is None:
        return _lm1(pb, st, vw, k0, max_iter, ftol, max_change)
    lo, hi = k0[:, :2] / max_change, k0[:, :2] * max_change
    off = vw == 0
    if _init is None:
        Ja, okv, snew = _evaluate(pb, st, vw)
        ok = okv.all(1)
        Ga = _gram(Ja)
        cost = np.where(ok, Ga[..., -1, -1].sum(1), np.inf)
        cost0 = cost.copy()
        status = np.where(ok, _RUNNING, _BADSTART)
        nfev = np.ones(Tn, dtype=int)
        lam = np.full(Tn, 1e-8)
        nu = np.full(Tn, 2.0)
        hit = np.zeros(Tn, dtype=bool)
        vp = np.zeros(Tn, dtype=bool)
    else:  # continuing a compacted subset of trials (see below)
        Ja, okv, snew, Ga, cost, cost0, status, nfev, lam, nu, hit, vp = (
            _init[k] for k in ("Ja", "okv", "snew", "Ga", "cost", "cost0", "status", "nfev", "lam", "nu", "hit", "vp"))
    floor = 1e-24 * Ja.shape[1] * Ja.shape[2]
    single = Tn == 1
    schur = None
    for it in range(max_iter):
        act = status == _RUNNING
        if not act.any():
            break
        na = int(act.sum())
        if Tn > 1 and na == 1 and not pb.edges:
            # one trial left: continue it with the scalar bookkeeping of _lm1 (the same steps), then merge back
            ix = np.flatnonzero(act)
            sub = _Problem(c=pb.c[ix], model=pb.model, dfree=pb.dfree, dist_on=pb.dist_on, rho_free=pb.rho_free,
                           reference=pb.reference)
            init = {"Ja": Ja[ix], "okv": okv[ix], "Ga": Ga[ix], "cost": cost[ix], "cost0": cost0[ix],
                    "nfev": nfev[ix], "lam": lam[ix], "nu": nu[ix], "hit": hit[ix], "vp": vp[ix]}
            sf = _lm1(sub, _State(st.kin[ix], st.rho[ix], st.dist[ix], st.lines[ix], st.R[ix], st.t[ix]), vw[ix],
                      k0[ix], max_iter - it, ftol, max_change, init)
            return _merge(st, Ja, Ga, cost, status, nfev, vw, cost0, ix, sf)
        if Tn >= 8 and na <= Tn // 4 and not pb.edges:
            # few trials left: continue on the compacted subset (the others are done), then merge back
            ix = np.flatnonzero(act)
            sub = _Problem(c=pb.c[ix], model=pb.model, dfree=pb.dfree, dist_on=pb.dist_on, rho_free=pb.rho_free,
                           reference=pb.reference)
            init = {"Ja": Ja[ix], "okv": okv[ix], "snew": None, "Ga": Ga[ix], "cost": cost[ix], "cost0": cost0[ix],
                    "status": status[ix], "nfev": nfev[ix], "lam": lam[ix], "nu": nu[ix], "hit": hit[ix], "vp": vp[ix]}
            sf = _lm(sub, _State(st.kin[ix], st.rho[ix], st.dist[ix], st.lines[ix], st.R[ix], st.t[ix]), vw[ix], k0[ix],
                     max_iter - it, ftol, max_change, init)
            return _merge(st, Ja, Ga, cost, status, nfev, vw, cost0, ix, sf)
        small = lam <= 1e-6
        dg, dp, pred, sok, schur = _lm_step(Ga, None if small[act].all() else lam, off)
        conv = act & sok & small & (pred <= ftol * cost + floor)
        if conv.any():  # apply the last step blindly, residuals to first order
            m = conv
            dgm = np.where(m[:, None], dg, 0.0)
            dpm = np.where(m[:, None, None], dp, 0.0)
            fin = _apply(pb, st, dgm, dpm, snew)
            d = np.concatenate([dpm, np.broadcast_to(dgm[:, None, :], dp.shape[:2] + dg.shape[-1:])], -1)
            Ja = Ja.copy()
            Ja[..., -1] += (Ja[..., :-1] @ d[..., None])[..., 0]
            cost = np.where(m, np.einsum("tnm,tnm->t", Ja[..., -1], Ja[..., -1]), cost)
            st = fin if single else _select(m, fin, st)
            status[conv] = _CONV
            act &= ~conv
            if not act.any():
                break
        if not single:
            dg = np.where(act[:, None], dg, 0.0)
            dp = np.where(act[:, None, None], dp, 0.0)
        cand = _apply(pb, st, dg, dp, snew)
        Ja2, okv2, snew2 = _evaluate(pb, cand, vw)
        Ga2 = _gram(Ja2)
        nfev += act
        cost_prev = cost
        if (vp & act).any():
            cand, Ja2, Ga2, okv2, snew2, nev = _polish_some(pb, cand, vw, Ja2, Ga2, okv2, snew2, vp & act)
            nfev += nev * (vp & act)
        ok2 = okv2.all(1)
        c2 = np.where(ok2, Ga2[..., -1, -1].sum(1), np.inf)
        inb = np.all((cand.kin[:, :2] > lo) & (cand.kin[:, :2] < hi), -1)
        hit |= act & ~inb & ok2 & (c2 < cost)
        better = act & sok & ok2 & inb & (c2 < cost)
        if single:
            if better[0]:
                st, Ja, Ga, cost, snew, okv = cand, Ja2, Ga2, c2, snew2, okv2
        elif better.any():
            st = _select(better, cand, st)
            bm = better[:, None, None, None]
            Ja = np.where(bm, Ja2, Ja)
            Ga = np.where(bm, Ga2, Ga)
            cost = np.where(better, c2, cost)
            okv = np.where(better[:, None], okv2, okv)
            if snew is not None:
                snew = np.where(bm[..., 0], snew2, snew)
        # Nielsen's damping update from the gain ratio (actual / predicted decrease)
        rho_g = np.where(better & (pred > 0), (cost_prev - np.where(better, c2, 0.0)) / np.where(pred > 0, pred, 1.0), 0.0)
        shrink = np.maximum(1.0 / 3.0, 1.0 - (2.0 * np.clip(rho_g, 0.0, 1.0) - 1.0) ** 3)
        lam = np.where(better, np.maximum(lam * shrink, 1e-15), np.clip(lam * nu, 1e-4, 1e16))
        nu = np.where(better, 2.0, np.minimum(nu * 2.0, 1e3))
        # first refused step of a trial: switch it to variable projection (polish its current poses now)
        sw = act & ~better & ~vp & ok2
        if sw.any():
            vp |= sw
            st, Ja, Ga, okv, snew, nev = _polish_some(pb, st, vw, Ja, Ga, okv, snew, sw)
            nfev += nev * sw
            cost = np.where(sw, Ga[..., -1, -1].sum(1), cost)
            lam = np.where(sw, lam * 0.1, lam)
        stall = act & (lam > 1e12)
        if stall.any():
            # no step lowers the cost: a minimum to rounding precision if the undamped step predicts no decrease
            _, _, pu, su, _ = _lm_step(Ga, None, off)
            flat = su & (pu <= ftol * cost + floor)
            status[stall] = np.where(hit[stall], _RANOFF, np.where(flat[stall], _CONV, _STALL))
    status[status == _RUNNING] = _MAXIT
    if snew is not None:
        st.s = snew
    sch = schur[:3] if (schur is not None and not schur[3] and np.all(status == _CONV)) else None
    return _Fit(st, Ja, Ga, cost, status, nfev, vw, cost0, sch)


def _merge(st: _State, Ja, Ga, cost, status, nfev, vw, cost0, ix: np.ndarray, sf: _Fit) -> _Fit:
    """The fit of all trials from theirs and that of the subset ``ix`` continued on its own (``sf``)."""
    st = _State(st.kin.copy(), st.rho.copy(), st.dist.copy(), st.lines.copy(), st.R.copy(), st.t.copy())
    st.kin[ix], st.rho[ix], st.dist[ix], st.lines[ix], st.R[ix], st.t[ix] = (
        sf.st.kin, sf.st.rho, sf.st.dist, sf.st.lines, sf.st.R, sf.st.t)
    Ja, Ga, cost, status, nfev = Ja.copy(), Ga.copy(), cost.copy(), status.copy(), nfev.copy()
    Ja[ix], Ga[ix], cost[ix], status[ix], nfev[ix] = sf.Ja, sf.Ga, sf.cost, sf.status, sf.nfev
    return _Fit(st, Ja, Ga, cost, status, nfev, vw, cost0, None)


def _lm1(pb: _Problem, st: _State, vw: np.ndarray, k0: np.ndarray, max_iter: int = 100, ftol: float = 1e-6,
         max_change: float = 10.0, _init: dict | None = None) -> _Fit:
    """:func:`_lm` for a single problem (T = 1), with the bookkeeping in Python scalars (the same algorithm:
    acceptance, Nielsen's damping, the blind last step, variable projection on demand, statuses).

    ``_init``: the state of one trial of :func:`_lm`'s loop (the last one running), continued here with the
    loop's own last step (its residuals updated to first order, as :func:`_lm` does)."""
    lo0, hi0 = k0[0, 0] / max_change, k0[0, 0] * max_change
    lo1, hi1 = k0[0, 1] / max_change, k0[0, 1] * max_change
    with np.errstate(all="ignore"):  # singular blocks are detected by their non-finite results
        return _lm1_loop(pb, st, vw, max_iter, ftol, lo0, hi0, lo1, hi1, _init)


def _lm1_loop(pb, st, vw, max_iter, ftol, lo0, hi0, lo1, hi1, init=None) -> _Fit:
    off = vw == 0
    offs = off if off.any() else None
    vflags = (bool((vw == 1.0).all()), offs is None)
    if init is None:
        Ja, okv, snew = _evaluate(pb, st, vw, vflags)
        if pb.edges:
            for _ in range(2):
                st.s = snew
                Ja, okv, snew = _evaluate(pb, st, vw)
        Ga = _gram(Ja)
        ok = bool(_all(okv, None))
        cost = float(_sum(Ga[0, :, -1, -1])) if ok else np.inf
        cost0 = cost
        status = _RUNNING if ok else _BADSTART
        nfev = 1
        lam, nu = 1e-8, 2.0
        hit = vp = False
    else:
        Ja, okv, Ga, snew = init["Ja"], init["okv"], init["Ga"], None
        cost, cost0, nfev = float(init["cost"][0]), init["cost0"][0], int(init["nfev"][0])
        lam, nu, hit, vp = float(init["lam"][0]), float(init["nu"][0]), bool(init["hit"][0]), bool(init["vp"][0])
        status = _RUNNING
    floor = 1e-24 * Ja.shape[1] * Ja.shape[2]
    schur = None
    it = 0
    while status == _RUNNING and it < max_iter:
        it += 1
        small = lam <= 1e-6
        dg, dp, pred, sok, schur = _lm_step1(Ga, None if small else lam, offs)
        if sok and small and pred <= ftol * cost + floor:  # the last step, applied blindly
            # the residuals stay those before the step (they change by <= ftol of the cost); the cost is
            # lowered by the predicted decrease
            st = _apply(pb, st, dg, dp, snew)
            if init is None:
                cost = max(cost - pred, 0.0)
            else:  # as _lm: the residuals to first order, r + J d
                d = np.concatenate([dp, np.broadcast_to(dg[:, None, :], dp.shape[:2] + dg.shape[-1:])], -1)
                Ja = Ja.copy()
                Ja[..., -1] += (Ja[..., :-1] @ d[..., None])[..., 0]
                cost = float(np.einsum("tnm,tnm->t", Ja[..., -1], Ja[..., -1])[0])
            status = _CONV
            break
        cand = _apply(pb, st, dg, dp, snew)
        Ja2, okv2, snew2 = _evaluate(pb, cand, vw, vflags)
        Ga2 = _gram(Ja2)
        nfev += 1
        if vp:
            cand, Ja2, Ga2, okv2, snew2, nev = (
                _polish(pb, cand, vw, Ja2, Ga2, okv2, snew2, np.ones(1, dtype=bool)) if pb.edges
                else _polish1(pb, cand, vw, Ja2, Ga2, okv2, vflags))
            nfev += nev
        ok2 = bool(_all(okv2, None))
        c2 = float(_sum(Ga2[0, :, -1, -1])) if ok2 else np.inf
        kx, ky = cand.kin[0, 0], cand.kin[0, 1]
        inb = lo0 < kx < hi0 and lo1 < ky < hi1
        if not inb and ok2 and c2 < cost:
            hit = True
        if sok and ok2 and inb and c2 < cost:
            rg = (cost - c2) / pred if pred > 0 else 0.0
            lam = max(lam * max(1.0 / 3.0, 1.0 - (2.0 * min(max(rg, 0.0), 1.0) - 1.0) ** 3), 1e-15)
            nu = 2.0
            st, Ja, Ga, cost, snew, okv = cand, Ja2, Ga2, c2, snew2, okv2
        else:
            lam = min(max(lam * nu, 1e-4), 1e16)
            nu = min(nu * 2.0, 1e3)
            if not vp and ok2:  # first refused step: switch to variable projection, polish the poses now
                vp = True
                st, Ja, Ga, okv, snew, nev = (_polish(pb, st, vw, Ja, Ga, okv, snew, np.ones(1, dtype=bool)) if pb.edges
                                              else _polish1(pb, st, vw, Ja, Ga, okv, vflags))
                nfev += nev
                cost = float(_sum(Ga[0, :, -1, -1]))
                lam *= 0.1
        if lam > 1e12:  # no step lowers the cost: a minimum if the undamped step predicts no decrease
            _, _, pu, su, _ = _lm_step1(Ga, None, offs)
            status = _RANOFF if hit else (_CONV if su and pu <= ftol * cost + floor else _STALL)
    if status == _RUNNING:
        status = _MAXIT
    if snew is not None:
        st.s = snew
    sch = schur[:3] if (schur is not None and not schur[3] and status == _CONV) else None
    return _Fit(st, Ja, Ga, np.array([cost]), np.array([status]), np.array([nfev]), vw, np.array([cost0]), sch)
