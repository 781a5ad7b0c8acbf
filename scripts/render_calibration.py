#!/usr/bin/env python
"""Self-calibration (models 1, 3, 4) and the relative rotation 1R2 from rendered views (issue 4).

Reads the detected and true corners of results/tables/render_corners.csv; calibrates from the rendered
corners and from the analytic corners plus Gaussian noise whose sigma per coordinate matches the measured
corner error of that set (`--trials` draws); estimates 1R2 of scenes/render_rig.toml from each rectangle
placement, with the true and with the self-calibrated (model 4, from the rendered calibration views)
intrinsics. Writes results/tables/render_calibration.csv, results/tables/render_rotation.csv and render
values; scripts/fig_render_calibration.py draws the figure from the two tables.
"""
import argparse


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--corners", default="results/tables/render_corners.csv")
    ap.add_argument("--rig-spec", default="scenes/render_rig.toml")
    ap.add_argument("--trials", type=int, default=500)
    ap.add_argument("--seed", type=int, default=20060504)
    args = ap.parse_args()

    import numpy as np
    import pandas as pd

    from study.io import write_csv
    from study.render_study import (calib_errors, calibrate_model, corners_from_table, matching_noise,
                                    relative_rotation_errors)
    from study.scenes import load_spec
    from study.values import write_values

    df = pd.read_csv(args.corners)
    rows, values, selfcal = [], {}, {}
    for cam in ("C1", "C2"):
        for model in (4, 3, 1):
            label = f"calib_{cam}" if model == 4 else f"calib_{cam}_square"
            det, tru, ok, K = corners_from_table(df, label)
            d = (det - tru)[ok]
            sigma = float(np.sqrt(np.mean(d ** 2)))  # per coordinate
            rend = calibrate_model(det[ok], model, K)
            if model == 4:
                selfcal[cam] = rend.intrinsics
            er = {k: float(v) for k, v in calib_errors(rend, K).items()}
            rows.append({"camera": cam, "model": model, "source": "rendered", "stat": "value", "views": int(ok.sum()),
                         "sigma_px": sigma, **er})
            seed = args.seed + 10 * model + (0 if cam == "C1" else 1)
            mc = calibrate_model(matching_noise(tru[ok], sigma, args.trials, seed), model, K)
            em = {k: np.asarray(v)[mc.valid] for k, v in calib_errors(mc, K).items()}
            for stat, f in (("rms", lambda x: np.sqrt(np.mean(x ** 2))), ("p50_abs", lambda x: np.median(np.abs(x))),
                            ("p95_abs", lambda x: np.percentile(np.abs(x), 95))):
                rows.append({"camera": cam, "model": model, "source": "analytic+noise", "stat": stat,
                             "views": int(ok.sum()), "sigma_px": sigma, "seed": seed, "valid": int(mc.valid.sum()),
                             **{k: float(f(v)) for k, v in em.items()}})
            # where the rendered error falls in the matching-noise distribution (two-sided, per parameter)
            keys = ("kx_err_pct", "ky_err_pct") + (("u0_err_px", "v0_err_px") if model != 1 else ())
            pct = {k: float(np.mean(np.abs(em[k]) <= abs(er[k])) * 100) for k in keys}
            rows.append({"camera": cam, "model": model, "source": "rendered", "stat": "percentile_in_noise",
                         "views": int(ok.sum()), "sigma_px": sigma, **pct})
            kerr = max(abs(er["kx_err_pct"]), abs(er["ky_err_pct"]))
            values[f"calib_{cam}_m{model}_k_err_pct"] = {
                "value": round(kerr, 4),
                "note": f"camera {cam}, model {model}: largest |kx|,|ky| relative error (%) from rendered views"}
            values[f"calib_{cam}_m{model}_k_err_pct_noise_rms"] = {
                "value": round(float(max(rows[-4]["kx_err_pct"], rows[-4]["ky_err_pct"])), 4),
                "note": f"camera {cam}, model {model}: RMS of kx/ky error (%) with analytic corners + matching noise"}
            if model != 1:
                values[f"calib_{cam}_m{model}_pp_err_px"] = {
                    "value": round(float(np.hypot(er["u0_err_px"], er["v0_err_px"])), 3),
                    "note": f"camera {cam}, model {model}: principal-point error (px) from rendered views"}
    cal = pd.DataFrame(rows)
    write_csv("results/tables/render_calibration.csv", cal)

    # relative rotation of the rig's two cameras
    rig = load_spec(args.rig_spec)
    (d1, t1), (d2, t2) = [corners_from_table(df, f"rig_{c.name}")[:2] for c in rig.cameras[:2]]
    ok = ~(np.isnan(d1).any(axis=(1, 2)) | np.isnan(d2).any(axis=(1, 2)))
    ok &= corners_from_table(df, f"rig_{rig.cameras[0].name}")[2] & corners_from_table(df, f"rig_{rig.cameras[1].name}")[2]
    sig = float(np.sqrt(np.mean(np.concatenate([(d1 - t1)[ok], (d2 - t2)[ok]]) ** 2)))
    e_true = relative_rotation_errors(rig, None, corners=(d1[ok], d2[ok]))
    e_exact = relative_rotation_errors(rig, None, corners=(t1[ok], t2[ok]))
    K_sc = (selfcal[rig.cameras[0].name], selfcal[rig.cameras[1].name])  # rig cameras are C1, C2
    e_sc = relative_rotation_errors(rig, None, K_used=K_sc, corners=(d1[ok], d2[ok]))
    rng_seed = args.seed + 99
    n1 = matching_noise(t1[ok], sig, args.trials, rng_seed)
    n2 = matching_noise(t2[ok], sig, args.trials, rng_seed + 1)
    e_mc = relative_rotation_errors(rig, None, corners=(n1, n2))
    rot = pd.DataFrame({"placement": np.flatnonzero(ok), "err_deg_rendered": e_true, "err_deg_rendered_selfcal": e_sc,
                        "err_deg_analytic": e_exact, "err_deg_noise_median": np.median(e_mc, axis=0),
                        "err_deg_noise_p95": np.percentile(e_mc, 95, axis=0)})
    rot.insert(0, "sigma_px", sig)
    write_csv("results/tables/render_rotation.csv", rot)
    values.update({
        "rot12_err_deg_rendered_median": {"value": round(float(np.median(e_true)), 5),
                                          "note": "1R2 error (deg) per rendered placement, true intrinsics: median"},
        "rot12_err_deg_rendered_max": {"value": round(float(np.max(e_true)), 5), "note": "... : largest"},
        "rot12_err_deg_selfcal_median": {"value": round(float(np.median(e_sc)), 5),
                                         "note": "1R2 error (deg), rendered placements, model-4 intrinsics self-calibrated from renders: median"},
        "rot12_err_deg_noise_median": {"value": round(float(np.median(e_mc)), 5),
                                       "note": "1R2 error (deg), analytic corners + matching noise: median over placements and trials"},
        "rot12_placements": {"value": int(ok.sum()), "note": "rectangle placements seen by both rig cameras"},
    })
    write_values("render", values)


if __name__ == "__main__":
    main()
