"""Maximum-likelihood refinement of the closed-form intrinsics, lens distortion, view screening, and the
Cramer-Rao bound (beyond the paper).

Measurement model
-----------------
The paper's (1)-(3) with OpenCV's lens distortion (:mod:`study.geometry.distortion`) between the normalized and the pixel
coordinates: a world point ``X = [x_w / a, y_w / a, 0]`` of the rectangle's plane (lengths in units of the
half-width ``a``; the rectangle's metric size is not known) is seen in view ``i`` at

    x_c = R_i X + t_i,  (x, y) = (x_c / z_c, y_c / z_c),  (x_d, y_d) = dist(x, y; k1, k2, p1, p2, k3),
    u = kx x_d + u0,  v = ky y_d + v0,

with the corners ``P1..P4 = [1, rho, 0], [-1, rho, 0], [-1, -rho, 0], [1, -rho, 0]`` (Fig. 1), ``rho = b / a``
one unknown shared by all views. Two kinds of observation, each with i.i.d. Gaussian image noise:

* corners: ``(u, v)`` of P1..P4 in every view, two residuals each;
* edge points (optional, plumb-line information): sub-pixel points on the imaged sides P1P2, P2P3, P3P4,
  P4P1 or on extra straight lines of the plane parallel to the X sides (``y_w = c``) or to the Y sides
  (``x_w = c``) at unknown offsets ``c`` (chessboard lines). The residual of an edge point ``e`` is its signed
  distance to the imaged (distorted) line, ``nu^T (pi(X(s*)) - e)`` with ``pi(X(s*))`` the curve point
  nearest to ``e`` and ``nu`` the curve's unit normal there. The position ``s*`` along the line is a
  nuisance value kept up to date by a Gauss-Newton step along the curve at every evaluation; because
  ``nu`` is orthogonal to the curve's tangent, the residual and its Jacobian do not depend on ``s*`` to
  first order, so it needs no column of its own (the ML estimate of the orthogonal-distance model).

Unknowns: the intrinsics of ``model`` (4: kx, ky, u0, v0; 3: k, u0, v0; 1: k with the principal point fixed),
``rho``, the distortion coefficients chosen (none, k1, or k1 and k2; the others fixed, zero by default),
one offset per extra line, and per view a rotation (updated as ``R <- cayley(w) R``, an exact rotation for any
``w`` that agrees with ``exp([w]x) R`` to second order) and ``t`` (units of ``a``).

Solver
------
Levenberg-Marquardt (Marquardt's diagonal scaling) on all unknowns jointly, with the analytic Jacobian

    d x_c / d w = -[R X]x,  d x_c / d t = I,  d x_c / d rho = R[:, 1] t_j (corner j),
    d (u, v) / d x_c = diag(kx, ky) A(x, y) [[1/z, 0, -x/z], [0, 1/z, -y/z]],  A = d(x_d, y_d)/d(x, y),

and the block structure: each view's 6 pose parameters touch only its own residuals, so the normal
equations ``[[D, B], [B^T, C]]`` (``D`` block-diagonal 6 x 6) are reduced by the Schur complement
``S = C - sum_i B_i^T D_i^-1 B_i`` to the few global unknowns; the pose steps follow by back-substitution.
Every operation is vectorized over views and over independent trials (:func:`refine_batch`). A single problem
(:func:`refine`) runs the same steps with its bookkeeping in Python scalars and LAPACK's solvers called directly
(its cost is almost all the fixed cost of numpy calls on small arrays, so each call saved counts), and with
corners only the Jacobian is assembled from whole blocks, ``M [-[R X]x | R[:, 1] T_j]`` with ``M = d (u, v) / d x_c``,
in one concatenation; the column-by-column evaluation serves edge points and distortion. A batch continues its
last running trial with the single-problem loop and compacts few running trials, so that a hard draw does not
drag the whole batch through its extra steps. The tests hold every fast path to the general one (1e-9 relative).

Screening and error bars (:func:`refine`)
-----------------------------------------
Before the fit: views whose corners are no convex quadrilateral, whose extent ``sqrt(area)`` is below
``max(min_extent_px, 20 sigma)`` and exact or near-duplicate views (RMS corner difference below the
duplicate tolerance: the same pose twice adds no geometry, and counting it twice would shrink the error
bars by sqrt(2)) are rejected with a reason. After the fit, each view's residual is tested against the
others (deletion F test of its residual sum of squares on its own degrees of freedom against the other
views' pooled variance, Bonferroni level ``alpha / n``; relative, so that a misstated ``sigma_px`` cannot
reject good views: it gets a warning); when a view fails, or the fit runs off,
a robust fit (iteratively reweighted per view, Cauchy weights) from the start finds the views that
disagree, they are rejected and the fit repeated. Standard errors are ``sqrt(diag(s^2 S^-1))`` with ``s^2``
the residual variance (or ``sigma_px^2``); 95 % intervals use Student's t on the residual degrees of
freedom. Weakly determined parameters are named in ``warnings``.

Modules
-------
:mod:`~study.geometry.refine.problem` (the measurement model, the start, the residuals and their Jacobian),
:mod:`~study.geometry.refine.inputs` (input checks, edge points), :mod:`~study.geometry.refine.solver`
(Levenberg-Marquardt with the Schur complement), :mod:`~study.geometry.refine.covariance` (information and
covariance), :mod:`~study.geometry.refine.screening` (view screening, warnings), :mod:`~study.geometry.refine.fit`
(:func:`refine`, :func:`refine_batch`) and :mod:`~study.geometry.refine.bound` (:func:`cramer_rao_bound`).
"""
from __future__ import annotations

from study.geometry.refine.bound import cramer_rao_bound
from study.geometry.refine.covariance import INFO_COND_MAX, INFO_RETAINED_MIN
from study.geometry.refine.fit import BatchRefinementResult, RefinementResult, refine, refine_batch
from study.geometry.refine.inputs import ViewEdges
from study.geometry.refine.screening import RESIDUAL_FLOOR_PX
from study.geometry.refine.solver import STATUS

__all__ = ["ViewEdges", "RefinementResult", "BatchRefinementResult", "refine", "refine_batch",
           "cramer_rao_bound", "STATUS", "INFO_COND_MAX", "INFO_RETAINED_MIN", "RESIDUAL_FLOOR_PX"]
