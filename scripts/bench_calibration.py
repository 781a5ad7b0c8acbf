"""Benchmark: calibrations per second on one core, the refinement against OpenCV's calibrateCamera on the same
views in the same run (ratios), and the batched closed forms. Writes results/bench/calibration.csv.

Refinement rows (``--trials`` noise draws of the same 12 views of C1 from scenes/calibration_c1.toml, 0.2 px,
every method started from the model-4 closed form of the draw): ours ``refine`` (b/a unknown, with the view
screening, per-view tests, error bars and warnings), ``refine`` with ``aspect=b/a`` (the unknowns of OpenCV),
``refine_batch`` (all draws in one call), the per-call closed form (the start, not included in the others), and
OpenCV's ``calibrateCamera`` on the same corners with the metric rectangle given (a = 300, b = 200 mm, float64),
the closed-form K as its guess (CALIB_USE_INTRINSIC_GUESS) and CALIB_FIX_K1 | CALIB_FIX_K2 | CALIB_FIX_K3 |
CALIB_ZERO_TANGENT_DIST (no distortion, as ours), under two termination criteria: OpenCV's default
(COUNT + EPS, 30, DBL_EPSILON) and (COUNT + EPS, 30, 1e-6), at which its estimates are unchanged (its best
fair setting). The methods run in ``--rounds`` interleaved rounds in this process with one thread
(cv2.setNumThreads(1); make sets OMP/OPENBLAS/MKL_NUM_THREADS=1); ``ratio_vs_opencv`` is the median over the
rounds of each round's rate over the faster OpenCV setting of that round, ``ratio_vs_opencv_default`` over
OpenCV's default, so that the machine's load cancels. Accuracy of the same estimates: RMS error over the draws
divided by the Cramer-Rao bound of the same views (aspect unknown, or known for OpenCV and ``aspect=b/a``).

View-count rows (``views_*``, ``--scaling-trials`` fresh draws of 6, 12, 24 and 40 views: new poses and noise
per draw, a draw whose closed form puts the principal point outside the image replaced, as OpenCV refuses such
a guess; CPU time, interleaved in ``--scaling-rounds`` rounds): ``refine`` (closed form excluded, as above),
``refine_with_closed_form`` (the closed form of every draw included), ``refine_batch`` and the two OpenCV settings,
with their RMS errors; ``time_model_*`` rows give per method the least-squares ``fixed_ms + per_view_ms * views``
over the view counts: the fixed overhead of a call and the cost of one more view.

Closed-form rows: the batched closed forms of models 4, 3, 1 on ``--cf-trials`` trials of 12 views (best of
``--repeats``). No timing is asserted anywhere: timings depend on the machine; quote the ratios.
"""
from __future__ import annotations

import argparse
import os
import platform
import time

import cv2
import numpy as np
import pandas as pd

from study.errors import DegenerateGeometryError
from study.geometry.calibration import calibrate
from study.geometry.camera import rectangle_corners
from study.geometry.refine import cramer_rao_bound, refine, refine_batch
from study.io import write_csv
from study.world.specs import load_spec

K4 = ("kx", "ky", "u0", "v0")
OPENCV_FLAGS = ("CALIB_USE_INTRINSIC_GUESS | CALIB_FIX_K1 | CALIB_FIX_K2 | CALIB_FIX_K3 | CALIB_ZERO_TANGENT_DIST; "
                "metric corners a = 300, b = 200 mm (float64); closed-form K as the guess")


def _opencv(seq, cs: np.ndarray, starts: np.ndarray, criteria):
    obj = rectangle_corners(seq.a, seq.b).astype(np.float64)
    flags = (cv2.CALIB_USE_INTRINSIC_GUESS | cv2.CALIB_FIX_K1 | cv2.CALIB_FIX_K2 | cv2.CALIB_FIX_K3
             | cv2.CALIB_ZERO_TANGENT_DIST)
    objs = [obj] * cs.shape[1]
    ips = [[v.reshape(4, 1, 2).astype(np.float64) for v in c] for c in cs]
    Ks = [np.array([[k[0], 0, k[2]], [0, k[1], k[3]], [0, 0, 1.0]]) for k in starts]
    kw = {} if criteria is None else {"criteria": criteria}
    size = tuple(int(x) for x in seq.image_size)

    def run() -> np.ndarray:
        out = np.empty((len(cs), 4))
        for i, (ip, K) in enumerate(zip(ips, Ks)):
            M = cv2.calibrateCamera(objs, ip, size, K.copy(), np.zeros(5), flags=flags, **kw)[1]
            out[i] = M[0, 0], M[1, 1], M[0, 2], M[1, 2]
        return out
    return run


def refinement_rows(trials: int, rounds: int) -> list[dict]:
    seq = load_spec("calibration_c1")
    R, t = seq.sample(12)
    c0 = seq.project(R, t)
    cs = c0 + np.random.default_rng([seq.seed, 12, 200]).normal(0.0, 0.2, (trials,) + c0.shape)
    cf = calibrate(cs, 4)
    if not cf.valid.all():
        raise SystemExit("bench_calibration: a closed form failed on the benchmark views")
    singles = [calibrate(c, 4) for c in cs]  # what refine() gets from the CLI
    rho = seq.b / seq.a
    crit = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 30, 1e-6)

    def batch() -> np.ndarray:
        b = refine_batch(cs, cf)
        if not b.ok.all():
            raise SystemExit("bench_calibration: refine_batch failed on a benchmark draw")
        return b.intrinsics

    methods = {
        "refine": (lambda: np.array([refine(c, s).intrinsics.array for c, s in zip(cs, singles)]), False,
                   "ours, b/a unknown, view screening, per-view tests, error bars, warnings"),
        "refine_aspect_known": (lambda: np.array([refine(c, s, aspect=rho).intrinsics.array
                                                  for c, s in zip(cs, singles)]), True,
                                "ours, aspect=b/a (the unknowns of OpenCV)"),
        "refine_batch": (batch, False, f"ours, all {trials} draws in one call"),
        "closed_form_model4_per_call": (lambda: np.array([calibrate(c, 4).array for c in cs]), None,
                                        "the start of every method (not included in their times)"),
        "opencv_calibrateCamera_default": (_opencv(seq, cs, cf.array, None), True,
                                           "criteria default (COUNT + EPS, 30, DBL_EPSILON); " + OPENCV_FLAGS),
        "opencv_calibrateCamera_eps1e-6": (_opencv(seq, cs, cf.array, crit), True,
                                           "criteria (COUNT + EPS, 30, 1e-6); " + OPENCV_FLAGS),
    }
    est = {k: f() for k, (f, _, _) in methods.items()}  # warm-up, and the estimates
    rates: dict[str, list[float]] = {k: [] for k in methods}
    for _ in range(rounds):
        for k, (f, _, _) in methods.items():
            t0 = time.perf_counter()
            f()
            rates[k].append(trials / (time.perf_counter() - t0))
    rate = {k: np.array(v) for k, v in rates.items()}
    default = rate["opencv_calibrateCamera_default"]
    best = np.maximum(default, rate["opencv_calibrateCamera_eps1e-6"])
    bound = {False: cramer_rao_bound(seq.camera, R, t, seq.a, seq.b, 0.2),
             True: cramer_rao_bound(seq.camera, R, t, seq.a, seq.b, 0.2, aspect_known=True)}
    rows = []
    for k, (_, known, note) in methods.items():
        row = {"benchmark": k, "trials": trials, "views_per_trial": 12, "rounds": rounds,
               "calibrations_per_s": float(np.median(rate[k])),
               "ratio_vs_opencv": float(np.median(rate[k] / best)),
               "ratio_vs_opencv_default": float(np.median(rate[k] / default))}
        rms = np.sqrt(np.mean((est[k] - seq.camera.array) ** 2, 0))
        for j, nm in enumerate(K4):
            row[f"rms_over_crb_{nm}"] = float(rms[j] / bound[bool(known)][nm]) if known is not None else np.nan
        row["crb"] = "" if known is None else ("b/a known" if known else "b/a unknown")
        row["settings"] = note
        rows.append(row)
    diff = np.abs(est["refine_aspect_known"] - est["opencv_calibrateCamera_default"])
    se = np.array([bound[True][nm] for nm in K4])
    print("refine(aspect=b/a) vs OpenCV: max difference "
          f"{float(np.max(diff / se)):.2g} Cramer-Rao standard deviations over {trials} draws")
    return rows


SCALING_VIEWS = (6, 12, 24, 40)


def _usable_draws(seq, rng, n: int, trials: int, w: float, h: float) -> np.ndarray:
    """``trials`` fresh draws of ``n`` views (poses and 0.2 px noise) whose closed form is valid with its principal
    point inside the image: OpenCV refuses a guess outside it (about 1 draw in 100 at 6 views), so such a draw is
    replaced by the next one, for every method alike."""
    out = []
    while len(out) < trials:
        R, t = seq.sample(n, rng)
        c = seq.project(R, t) + rng.normal(0.0, 0.2, (n, 4, 2))
        try:
            k = calibrate(c, 4)
        except DegenerateGeometryError:
            continue
        if 0 <= k.u0 < w and 0 <= k.v0 < h:
            out.append(c)
    return np.array(out)


def scaling_rows(trials: int, rounds: int, views=SCALING_VIEWS) -> list[dict]:
    """Where the time goes: ``refine``, ``refine_batch`` and OpenCV on ``trials`` fresh draws (new poses and
    noise per draw, 0.2 px) of each number of views, interleaved in ``rounds`` rounds (median rate per round
    and method); then per method the least-squares line ``ms per calibration = fixed + per_view * n`` over the
    view counts (the fixed overhead of a call and the cost of one more view)."""
    seq = load_spec("calibration_c1")
    rng = np.random.default_rng([seq.seed, 4040])
    crit = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 30, 1e-6)
    rows, times = [], {}
    w, h = (float(x) for x in seq.image_size)
    for n in views:
        cs = _usable_draws(seq, rng, n, trials, w, h)
        cf = calibrate(cs, 4)
        singles = [calibrate(c, 4) for c in cs]

        def per_call(cs=cs, singles=singles) -> np.ndarray:
            return np.array([refine(c, s).intrinsics.array for c, s in zip(cs, singles)])

        def with_start(cs=cs) -> np.ndarray:
            return np.array([refine(c, calibrate(c, 4)).intrinsics.array for c in cs])

        def batch(cs=cs, cf=cf) -> np.ndarray:
            return refine_batch(cs, cf).intrinsics

        methods = {"refine": per_call, "refine_with_closed_form": with_start, "refine_batch": batch,
                   "opencv_calibrateCamera_default": _opencv(seq, cs, cf.array, None),
                   "opencv_calibrateCamera_eps1e-6": _opencv(seq, cs, cf.array, crit)}
        est = {k: f() for k, f in methods.items()}
        rate: dict[str, list[float]] = {k: [] for k in methods}
        for _ in range(rounds):
            for k, f in methods.items():
                t0 = time.process_time()
                f()
                rate[k].append(trials / max(time.process_time() - t0, 1e-9))
        r = {k: np.array(v) for k, v in rate.items()}
        best = np.maximum(r["opencv_calibrateCamera_default"], r["opencv_calibrateCamera_eps1e-6"])
        truth = np.array([seq.camera.array] * trials)
        for k in methods:
            err = np.sqrt(np.mean((est[k] - truth) ** 2, 0))
            ms = 1000.0 / float(np.median(r[k]))
            times.setdefault(k, []).append(ms)
            rows.append({"benchmark": f"views_{k}", "trials": trials, "views_per_trial": n, "rounds": rounds,
                         "calibrations_per_s": float(np.median(r[k])), "ms_per_calibration": ms,
                         "ratio_vs_opencv": float(np.median(r[k] / best)),
                         "ratio_vs_opencv_default": float(np.median(r[k] / r["opencv_calibrateCamera_default"])),
                         **{f"rms_{nm}": float(err[j]) for j, nm in enumerate(K4)},
                         "settings": f"{trials} fresh draws of {n} views (poses and 0.2 px noise), CPU time"})
    A = np.c_[np.ones(len(views)), np.asarray(views, float)]
    for k, ms in times.items():
        (fixed, per_view), *_ = np.linalg.lstsq(A, np.asarray(ms), rcond=None)
        rows.append({"benchmark": f"time_model_{k}", "trials": trials, "rounds": rounds,
                     "views_per_trial": f"{views[0]}-{views[-1]}", "fixed_ms": float(fixed),
                     "per_view_ms": float(per_view),
                     "settings": "least squares ms per calibration = fixed_ms + per_view_ms * views over the "
                                 "views_* rows"})
    return rows


def closed_form_rows(trials: int, repeats: int) -> list[dict]:
    seq = load_spec("calibration_c1")
    rng = np.random.default_rng([seq.seed, 7])
    R, t = seq.sample(12 * 500, rng)
    base = seq.project(R, t).reshape(500, 12, 4, 2)
    uv = np.tile(base, (trials // 500, 1, 1, 1)) + rng.normal(0, 0.2, (trials // 500 * 500, 12, 4, 2))
    rows = []
    for model in (4, 3, 1):
        calibrate(uv[:1000], model, principal_point=(seq.camera.u0, seq.camera.v0))  # warm-up
        best = np.inf
        for _ in range(repeats):
            t0 = time.perf_counter()
            res = calibrate(uv, model, principal_point=(seq.camera.u0, seq.camera.v0))
            best = min(best, time.perf_counter() - t0)
        rows.append({"benchmark": f"closed_form_model{model}_batched", "trials": len(uv), "views_per_trial": 12,
                     "rounds": repeats, "calibrations_per_s": len(uv) / best,
                     "settings": f"best of {repeats}; valid fraction {float(res.valid.mean()):.4g}"})
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=300, help="noise draws of the refinement benchmark")
    ap.add_argument("--rounds", type=int, default=9, help="interleaved rounds of the refinement benchmark")
    ap.add_argument("--scaling-trials", type=int, default=40, help="fresh draws per view count (6, 12, 24, 40)")
    ap.add_argument("--scaling-rounds", type=int, default=5, help="interleaved rounds of the view-count rows")
    ap.add_argument("--cf-trials", type=int, default=100_000, help="trials of the batched closed forms")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--out", default="results/bench/calibration.csv")
    args = ap.parse_args(argv)
    cv2.setNumThreads(1)
    rows = (refinement_rows(args.trials, args.rounds) + scaling_rows(args.scaling_trials, args.scaling_rounds)
            + closed_form_rows(args.cf_trials, args.repeats))
    env = {"threads": os.environ.get("OMP_NUM_THREADS", ""), "opencv": cv2.__version__, "numpy": np.__version__,
           "machine": platform.machine(), "python": platform.python_version()}
    write_csv(args.out, pd.DataFrame([{**r, **env} for r in rows]))
    for r in rows:
        if "fixed_ms" in r:
            print(f"{r['benchmark']}: {r['fixed_ms']:.3f} ms fixed + {r['per_view_ms']:.4f} ms per view")
            continue
        ratio = r.get("ratio_vs_opencv")
        extra = f"  x{ratio:.2f} OpenCV (x{r['ratio_vs_opencv_default']:.2f} its default)" if ratio is not None else ""
        nv = f" ({r['views_per_trial']} views)" if r["benchmark"].startswith("views_") else ""
        print(f"{r['benchmark']}{nv}: {r['calibrations_per_s']:.0f} calibrations/s{extra}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
