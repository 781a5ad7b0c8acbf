#!/usr/bin/env python
"""Image noise and blur sweeps: how corner error in rendered images turns into calibration error.

Renders camera C1's calibration views (scenes/calibration_c1.toml) once, degrades them with Gaussian blur
(sigma px) then Gaussian noise (sigma grey levels, seeded), detects the corners and self-calibrates model 4.
Writes results/tables/render_noise_sweep.csv and render values; scripts/fig_render_noise_sweep.py draws the
figure from the table.
"""
import argparse
import os


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default="scenes/calibration_c1.toml")
    ap.add_argument("--noise", default="0,5,10,20,40", help="noise sigmas, grey levels of 255")
    ap.add_argument("--blur", default="0,1,2", help="blur sigmas, px")
    ap.add_argument("--draws", type=int, default=2, help="noise draws per condition")
    ap.add_argument("--seed", type=int, default=20060505)
    args = ap.parse_args()
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

    import numpy as np
    import pandas as pd

    from study.camera import project_world, rectangle_corners
    from study.errors import StudyError
    from study.io import write_csv
    from study.render import Renderer, degrade
    from study.render_study import (calib_errors, calibrate_model, calibration_views, detect_all,
                                    noise_sweep_summary, render_quads)
    from study.values import write_values

    seq, R, t = calibration_views("C1", spec=args.spec)
    K = seq.camera
    truth = project_world(rectangle_corners(seq.a, seq.b), R, t, K)
    with Renderer(seq.image_size) as r:
        clean = render_quads(r, K, R, t, seq.a, seq.b)
    noises = [float(x) for x in args.noise.split(",")]
    blurs = [float(x) for x in args.blur.split(",")]
    rows = []
    for bi, blur in enumerate(blurs):
        for ni, noise in enumerate(noises):
            for draw in range(args.draws if noise > 0 else 1):
                seed = args.seed + 1000 * bi + 100 * ni + draw
                imgs = [degrade(im, noise, blur, seed + 7919 * i) for i, im in enumerate(clean)]
                det, ok = detect_all(imgs)
                e = (det - truth)[ok]
                row = {"blur_px": blur, "noise_grey": noise, "draw": draw, "seed": seed, "views": len(ok),
                       "detected": int(ok.sum()),
                       "corner_rms_px": float(np.sqrt(np.mean(np.sum(e ** 2, axis=-1)))) if ok.any() else np.nan,
                       "corner_bias_u_px": float(e[..., 0].mean()) if ok.any() else np.nan,
                       "corner_bias_v_px": float(e[..., 1].mean()) if ok.any() else np.nan}
                try:
                    res = calibrate_model(det[ok], 4, K)
                    row.update({k: float(v) for k, v in calib_errors(res, K).items()})
                except StudyError as exc:
                    row["calibration_error"] = str(exc)[:80]
                rows.append(row)
    df = pd.DataFrame(rows)
    write_csv("results/tables/render_noise_sweep.csv", df)

    g = noise_sweep_summary(df)
    worst = g.iloc[-1]
    write_values("render", {
        "sweep_corner_rms_px_worst": {"value": round(float(worst.rms), 4),
                                      "note": f"corner RMS at blur {worst.blur_px:g} px, noise {worst.noise_grey:g} grey levels"},
        "sweep_k_err_pct_worst": {"value": round(float(max(worst.k, worst.ky)), 4),
                                  "note": "model-4 kx/ky RMS error (%) at the worst sweep condition"},
        "sweep_detect_rate_min": {"value": round(float(g.det.min() / len(R)), 4),
                                  "note": "lowest fraction of views detected across the sweep"},
    })


if __name__ == "__main__":
    main()
