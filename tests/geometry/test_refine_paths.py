"""The refinement's fast paths against its general ones (study.geometry.refine).

The corner-only Jacobian (``_evaluate_corners``: whole blocks, one concatenation) against the general evaluation
(``_evaluate_general``, column by column, which also serves edge points and distortion); the single-problem
Levenberg-Marquardt (``_lm1``: scalar bookkeeping, LAPACK called directly, the corner Jacobian) against the
vectorized loop of ``refine_batch`` on the general evaluation (``_Problem(reference=True)``); refine_batch's
tail (its last running trial continued by the single-problem loop, few running trials compacted) against
``refine`` trial by trial; and the fast path's accuracy against the Cramer-Rao bound and the ground truth.
The two paths compute the same model with the same steps, so they agree to rounding (1e-9 relative is
10^6 times the double precision and 10^-4 of the refinement's own stopping error, ~1e-5 standard errors).
"""
from __future__ import annotations

import numpy as np
import pytest

from study.geometry.calibration import calibrate
from study.geometry.camera import C1, IMAGE_SIZE, project_world, rectangle_corners
from study.geometry.refine import cramer_rao_bound, refine, refine_batch
from study.geometry.refine.problem import (_evaluate_corners, _evaluate_general, _initial_poses, _Problem,
                                           _State)
from study.geometry.refine.solver import _CONV, _lm, _lm1
from study.world.sampling import sample_rectangle_views
from study.world.specs import load_spec

A, B = 300.0, 200.0
K4 = ("kx", "ky", "u0", "v0")
SPEC = load_spec("calibration_c1")
RTOL = 1e-9


def _draw(seed: int, n: int, sigma: float = 0.3, trials: int | None = None):
    rng = np.random.default_rng([seed, n])
    R, t = sample_rectangle_views(rng, n, C1, IMAGE_SIZE, A, B, SPEC.views)
    c0 = project_world(rectangle_corners(A, B), R, t, C1)
    shape = c0.shape if trials is None else (trials,) + c0.shape
    return R, t, c0 + rng.normal(0, sigma, shape)


def _start(c: np.ndarray, model: int, rho_free: bool, k4: np.ndarray):
    """The problem and start state as refine builds them (poses from the homographies, the median aspect)."""
    k0 = k4[None].copy()
    if model != 4:
        k0[:, :2] = 0.5 * (k0[:, 0] + k0[:, 1])
    R0, t0, rhos, _ = _initial_poses(c[None], k0)
    rho = np.array([np.median(rhos[0]) if rho_free else B / A])
    return k0, _State(k0.copy(), rho, np.zeros((1, 5)), np.zeros((1, 0)), R0, t0)


@pytest.mark.parametrize("model", [4, 3, 1])
@pytest.mark.parametrize("rho_free", [True, False])
def test_corner_jacobian_equals_the_general_evaluation(model, rho_free):
    """Jacobian, residuals and feasibility of both evaluations on 3 trials of 7 views, with unit, fractional and
    zero view weights and a view moved behind the camera."""
    rng = np.random.default_rng([5, model, rho_free])
    cs = np.stack([_draw(s, 7)[2] for s in (1, 2, 3)])
    k4 = calibrate(cs, 4).array
    R0, t0, rhos, _ = _initial_poses(cs, k4)
    t0 = t0.copy()
    t0[1, 2, 2] = -t0[1, 2, 2]  # trial 1, view 2 behind the camera
    st = _State(k4 * [1.01, 0.99, 1.0, 1.0], rhos.mean(1), np.zeros((3, 5)), np.zeros((3, 0)), R0, t0)
    pb = _Problem(c=cs, model=model, dfree=(), dist_on=False, rho_free=rho_free)
    for vw in (np.ones((3, 7)), rng.uniform(0.2, 1.0, (3, 7)) * (rng.uniform(size=(3, 7)) > 0.2)):
        Ja, ok, _ = _evaluate_corners(pb, st, vw)
        Jg, okg, _ = _evaluate_general(pb, st, vw)
        assert Ja.shape == Jg.shape == (3, 7, 8, 7 + pb.g)
        assert np.array_equal(ok, okg) and ok[1, 2] == (vw[1, 2] == 0)
        fin = np.isfinite(Jg)
        assert np.array_equal(np.isfinite(Ja), fin)
        assert np.max(np.abs(Ja[fin] - Jg[fin])) <= 1e-13 * np.max(np.abs(Jg[fin]))


CASES = [(seed, n, model, rho_free) for seed, n in ((11, 6), (12, 8), (13, 12), (14, 24), (15, 40))
         for model, rho_free in ((4, True), (4, False), (3, True), (1, True))]


@pytest.mark.parametrize("seed,n,model,rho_free", CASES)
def test_single_problem_path_equals_the_vectorized_general_path(seed, n, model, rho_free):
    """_lm1 (the path of refine) against _lm's vectorized loop on the general evaluation (two trials: the problem
    and a second draw, so that the loop runs vectorized), from the closed form and from a start 15 % off in kx
    (more steps, refused ones, the pose polish of variable projection)."""
    _, _, c = _draw(seed, n)
    _, _, c2 = _draw(seed + 100, n)
    for scale in (1.0, 1.15):
        k4 = calibrate(c, 4).array * [scale, 1.0, 1.0, 1.0]
        k2 = calibrate(c2, 4).array
        k0, st = _start(c, model, rho_free, k4)
        k02, st2 = _start(c2, model, rho_free, k2)
        fast = _lm1(_Problem(c=c[None], model=model, dfree=(), dist_on=False, rho_free=rho_free), st.copy(),
                    np.ones((1, n)), k0)
        both = _State(*(np.concatenate([a, b]) for a, b in zip(
            (st.kin, st.rho, st.dist, st.lines, st.R, st.t), (st2.kin, st2.rho, st2.dist, st2.lines, st2.R, st2.t))))
        ref = _lm(_Problem(c=np.stack([c, c2]), model=model, dfree=(), dist_on=False, rho_free=rho_free,
                           reference=True), both, np.ones((2, n)), np.concatenate([k0, k02]))
        assert fast.status[0] == ref.status[0] == _CONV
        assert fast.nfev[0] == ref.nfev[0]
        for a, b in ((fast.st.kin[0], ref.st.kin[0]), (fast.st.rho, ref.st.rho[:1]), (fast.st.R[0], ref.st.R[0]),
                     (fast.st.t[0], ref.st.t[0]), (fast.cost, ref.cost[:1])):
            assert np.max(np.abs(a - b)) <= RTOL * np.max(np.abs(b)), (a, b)


def test_refine_batch_tail_equals_refine_trial_by_trial():
    """20 trials of 6 views, three of them started 2.5x off in kx (many more steps: the batch compacts the running
    trials and continues the last one with the single-problem loop): every trial as refine alone."""
    _, _, cs = _draw(21, 6, trials=20)
    starts = calibrate(cs, 4).array
    starts[[3, 9, 16], 0] *= 2.5
    b = refine_batch(cs, starts)
    assert b.ok.all() and b.nfev[[3, 9, 16]].min() > b.nfev[[0, 1, 2]].max()
    for i in range(20):
        one = refine(cs[i], starts[i], reject_outliers=False)
        assert np.max(np.abs(b.intrinsics[i] - one.intrinsics.array)) <= RTOL * one.intrinsics.kx
        assert b.aspect[i] == pytest.approx(one.aspect, rel=RTOL)
        se = np.array([one.stderr[k] for k in K4])
        assert np.allclose(b.stderr[i, :4], se, rtol=1e-7)
        assert b.nfev[i] == one.nfev


@pytest.mark.parametrize("n", [6, 40])
def test_fast_path_is_unbiased_at_the_cramer_rao_bound(n):
    """64 noise draws (recorded seeds) of one set of n views at 0.2 px through refine (the single-problem path):
    RMS error / CRB within 0.3 of 1 (the sd of an RMS over 64 draws is 1/sqrt(128) = 0.09: 3.4 sd) and the mean
    error within 4 standard errors of the mean of the truth."""
    R, t, cs = _draw(31, n, sigma=0.2, trials=64)
    crb = cramer_rao_bound(C1, R, t, A, B, 0.2)
    bound = np.array([crb[k] for k in K4])
    cf = calibrate(cs, 4)
    err = np.array([refine(c, k).intrinsics.array for c, k in zip(cs, cf.array)]) - C1.array
    rms = np.sqrt(np.mean(err ** 2, 0))
    assert np.all(np.abs(rms / bound - 1) < 0.3), rms / bound
    assert np.all(np.abs(err.mean(0)) < 4 * bound / np.sqrt(64)), err.mean(0) / bound
