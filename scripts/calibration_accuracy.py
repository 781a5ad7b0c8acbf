"""Calibration-accuracy study (Sec. III): tables results/tables/calibration_accuracy.csv and
calibration_tilt.csv, and the value ids of results/values/calibration.json.

Sweep: sigma in {0, 0.05, 0.1, 0.2, 0.5, 1.0} px x n_views in {4, 5, 6, 8, 10, 12, 16, 20}; closed forms
(model 4 on C1; models 1 and 3 on C1 and on C1 with square pixels) and the Cramer-Rao bound on all
--trials trials of every cell; the ML refinement (the slow part) on the first --refine-trials trials of
the cells n_views = 12 (every sigma), n_views = 20 (sigma 0.2, 0.5, 1) and sigma = 0.5 (n_views 4, 6, 8).
Tilt sweep: n_views = 12, sigma = 0.2, tilt bins of 5-10 ... 60-70 degrees.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

from study.calibration import calibrate
from study.calibration_study import (COLUMNS, bound_rows, closed_form_rows, make_cell, refine_rows,
                                     view_tilts_deg, with_tilt)
from study.camera import look_at, project_world, rectangle_corners
from study.errors import DegenerateGeometryError
from study.io import write_csv
from study.refine import cramer_rao_bound, refine
from study.scenes import load_spec
from study.values import write_values

SIGMAS = (0.0, 0.05, 0.1, 0.2, 0.5, 1.0)
N_VIEWS = (4, 5, 6, 8, 10, 12, 16, 20)
#: cells (n_views, sigma) where the ML refinement runs (on the first --refine-trials trials): all of them
REFINE_CELLS = {(n, s) for n in N_VIEWS for s in SIGMAS}
#: 6 significant digits: Monte-Carlo statistics need no more, and ill-posed cells (4 views, 0.5 px) differ
#: between runs at the 1e-7 level (numpy's SIMD sums round differently with memory alignment)
FMT = "%.6g"
TILT_SIGMA = 0.2  # in the regime where the refinement reaches the bound (see the sigma sweep)
TILTS = ((5.0, 10.0), (10.0, 20.0), (20.0, 30.0), (30.0, 40.0), (40.0, 50.0), (50.0, 60.0), (60.0, 70.0))


def accuracy_table(c1, c1sq, trials: int, refine_trials: int) -> pd.DataFrame:
    rows = []
    for n in N_VIEWS:
        for s in SIGMAS:
            cell = make_cell(c1, n, s, trials)
            rows += closed_form_rows(cell, (4, 3, 1))
            rows += bound_rows(cell, (4,))
            if (n, s) in REFINE_CELLS:
                rows += refine_rows(cell, refine_trials)
            sq = make_cell(c1sq, n, s, trials)
            rows += closed_form_rows(sq, (4, 3, 1))
            rows += bound_rows(sq, (4, 3, 1))
        print(f"  calibration accuracy: {n} views done ({len(N_VIEWS)} view counts)", flush=True)
    return pd.DataFrame(rows, columns=COLUMNS)


def tilt_table(c1, trials: int, refine_trials: int, n: int = 12, sigma: float = TILT_SIGMA) -> pd.DataFrame:
    rows = []
    for code, tilt in enumerate(TILTS, start=1):
        seq = with_tilt(c1, tilt)
        cell = make_cell(seq, n, sigma, trials, tilt_code=code)
        tilt_s = f"{tilt[0]:g}-{tilt[1]:g}"
        measured = view_tilts_deg(cell.R)
        extra = f"measured tilt {measured.min():.1f}-{measured.max():.1f} deg"
        for r in closed_form_rows(cell, (4,)) + bound_rows(cell, (4,)) + refine_rows(cell, refine_trials):
            r["tilt_deg"] = tilt_s
            r["note"] = (r["note"] + "; " if r["note"] else "") + extra
            rows.append(r)
        print(f"  calibration tilt: {tilt_s} deg done", flush=True)
    return pd.DataFrame(rows, columns=COLUMNS)


def one_trial(seq, sigma: float = 0.2, n: int = 20) -> tuple[np.ndarray, np.ndarray, np.ndarray, str]:
    """Closed-form and refined model-4 estimates from the spec's own 20 views, seeded noise, and the
    Cramer-Rao standard deviations of kx, ky, u0, v0 for these very views at ``sigma``."""
    R, t = seq.sample(n)
    seed = [seq.seed, 1]
    uv = seq.project(R, t) + np.random.default_rng(seed).normal(0.0, sigma, (n, 4, 2))
    cf = calibrate(uv, 4)
    ml = refine(uv, cf)
    b = cramer_rao_bound(seq.camera, R, t, seq.a, seq.b, sigma, model=4)
    sd = np.array([float(b[k]) for k in ("kx", "ky", "u0", "v0")])
    note = f"{n} views of scenes/{seq.name}.toml (seed {seq.seed}), sigma {sigma} px, noise seed {seed}"
    return cf.array, ml.intrinsics.array, sd, note


def minimal_views(seq, seqsq) -> dict:
    """The conclusion's minimal view counts, verified: the minimum recovers noise-free intrinsics, one fewer fails."""
    out = {}
    rng = np.random.default_rng([seq.seed, 99])
    for model, need, s in ((1, 1, seqsq), (3, 3, seqsq), (4, 4, seq)):
        worst = 0.0
        for _ in range(50):
            R, t = s.sample(need, rng)
            uv = s.project(R, t)
            K = s.camera
            res = calibrate(uv, model, principal_point=(K.u0, K.v0) if model == 1 else None)
            worst = max(worst, float(np.max(np.abs(res.array / K.array - 1))))
            if need > 1:
                try:
                    calibrate(uv[:-1], model)
                    raise AssertionError(f"model {model} solved from {need - 1} views")
                except DegenerateGeometryError:
                    pass
        out[f"min_views_model{model}"] = {
            "value": need, "note": f"verified on 50 seeded noise-free poses: {need} view(s) recover the intrinsics "
            f"to a max relative error {worst:.1e}; {need - 1} view(s) are refused" if need > 1 else
            f"verified on 50 seeded noise-free poses: 1 view recovers k (principal point known) to a max "
            f"relative error {worst:.1e}"}
        out[f"_worst{model}"] = worst
    out["min_equations_eq17"] = {"value": 3, "note": "4 views give 3 independent differences (17) for u0, h2, h3 and "
                                 "recover model 4 exactly (see min_views_model4); 3 views (2 equations) are refused"}
    return out


def degenerate_check(seq) -> dict:
    K, a, b = seq.camera, seq.a, seq.b
    good_R, good_t = seq.sample(4)
    good = seq.project(good_R, good_t)
    bad = []
    for eye in ([0.0, -1500.0, 2500.0], [1500.0, 0.0, 2500.0], [0.0, 0.0, 3000.0]):
        R, t = look_at(eye, [0.0, 0.0, 0.0], (0.0, 1.0, 0.0))
        bad.append(project_world(rectangle_corners(a, b), R, t, K))
    res = calibrate(np.concatenate([good, np.stack(bad)]), 4)
    ok = [i for i, _ in res.rejected_views] == [4, 5, 6] and bool(np.allclose(res.array, K.array, rtol=1e-9))
    return {"degenerate_view_rejected": {"value": ok, "note": "views with n_z = 0, o_z = 0 and a fronto-parallel view "
                                         "added to 4 good ones are rejected (|Fp - 1| < eps, (18)) and the 4 good "
                                         "views still give the exact intrinsics"}}


def noise_free_sweep(c1, c1sq, trials: int) -> tuple[float, float, float]:
    """Max relative error, max error / (cond eps), and the cond of the worst trial, over the sigma = 0 cells."""
    worst, ratio, cond = 0.0, 0.0, 1.0
    for n in N_VIEWS:
        for seq, model in ((c1, 4), (c1sq, 3), (c1sq, 1)):
            cell = make_cell(seq, n, 0.0, trials)
            K = seq.camera
            res = calibrate(cell.uv, model, principal_point=(K.u0, K.v0) if model == 1 else None)
            err = np.max(np.abs(res.array / K.array - 1), -1)
            i = int(np.argmax(err))
            if err[i] > worst:
                worst, cond = float(err[i]), float(np.asarray(res.cond)[i])
            ratio = max(ratio, float(np.max(err / (np.asarray(res.cond) * np.finfo(float).eps))))
    return worst, ratio, cond


def headline(df: pd.DataFrame) -> dict:
    out = {}
    c1 = df[df.camera == "calibration_c1"]
    for n, s in ((12, 0.5), (20, 0.2)):
        tag = f"n{n}_s{str(s).replace('.', '')}"
        for meth, m, key in (("closed_form", 4, "cf4"), ("ml_refined", 4, "ml4"), ("crb", 4, "crb4")):
            r = c1[(c1.method == meth) & (c1.model == m) & (c1.n_views == n) & (c1.sigma_px == s)].iloc[0]
            for col, nm in (("rms_rel_kx", "rms_rel_kx"), ("rms_v0_px", "rms_v0_px"), ("rms_u0_px", "rms_u0_px")):
                out[f"{key}_{nm}_{tag}"] = {"value": float(r[col]), "note": f"C1, {meth} model {m}, {n} views, "
                                            f"sigma {s} px, RMS over {int(r.valid)} trials"}
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=1000, help="trials per cell for closed forms and bound (>= 200)")
    ap.add_argument("--refine-trials", type=int, default=200, help="trials per refined cell")
    ap.add_argument("--tilt-refine-trials", type=int, default=200, help="trials per refined cell of the tilt sweep")
    ap.add_argument("--out", default="results/tables")
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    c1 = load_spec("scenes/calibration_c1.toml")
    c2 = load_spec("scenes/calibration_c2.toml")
    c1sq = load_spec("scenes/calibration_c1_square.toml")
    out = Path(args.out)
    acc = accuracy_table(c1, c1sq, args.trials, args.refine_trials)
    write_csv(out / "calibration_accuracy.csv", acc, float_format=FMT)
    tilt = tilt_table(c1, args.trials, args.tilt_refine_trials)
    write_csv(out / "calibration_tilt.csv", tilt, float_format=FMT)
    vals: dict = {}
    est_rows = []
    for tag, seq in (("c1", c1), ("c2", c2)):
        cf, ml, sd, note = one_trial(seq)
        for j, k in enumerate(("kx", "ky", "u0", "v0")):
            vals[f"{tag}_{k}"] = {"value": float(cf[j]), "note": "closed form model 4, " + note}
            vals[f"{tag}_{k}_refined"] = {"value": float(ml[j]), "note": "ML refinement, " + note}
            vals[f"{tag}_{k}_crb_sd"] = {"value": float(sd[j]), "note": "Cramer-Rao standard deviation (px) for "
                                         "the same views and noise, " + note}
        est_rows += [{"camera": seq.name, "method": m, **dict(zip(("kx", "ky", "u0", "v0"), e)),
                      **{f"true_{k}": v for k, v in seq.camera.as_dict().items()}, "note": note}
                     for m, e in (("closed_form", cf), ("ml_refined", ml))]
    write_csv(out / "calibration_single_trial.csv", pd.DataFrame(est_rows), float_format=FMT)
    mv = minimal_views(c1, c1sq)
    worst = max(mv.pop("_worst1"), mv.pop("_worst3"), mv.pop("_worst4"))
    nf_max, nf_ratio, nf_cond = noise_free_sweep(c1, c1sq, args.trials)
    vals.update(mv)
    vals.update(degenerate_check(c1))
    vals["noise_free_max_rel_error"] = {
        "value": max(worst, nf_max),
        "note": f"largest relative error of kx, ky, u0, v0 of the noise-free closed forms (model 4 on C1, models 3 and 1 "
                f"on square-pixel C1) over the sigma = 0 cells ({args.trials} trials x {len(N_VIEWS)} view counts) and the "
                f"minimal-view checks; the worst trial is a 4-view set whose stacked system (17) has condition number "
                f"{nf_cond:.1e}: the error is rounding amplified by the conditioning"}
    vals["noise_free_max_error_over_cond_eps"] = {
        "value": nf_ratio, "note": "max over the same trials of relative error / (condition number of (17)/(21) x 2.2e-16): "
                                   "the noise-free closed forms are exact to rounding times conditioning"}
    vals.update(headline(acc))
    write_values("calibration", vals)
    print(f"calibration_accuracy: {len(acc)} + {len(tilt)} rows in {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
