#!/usr/bin/env python
"""Corners detected in clean 768x576 renders against the analytic projection (issue 4).

Renders the calibration views of scenes/calibration_c1.toml for C1, C2 and their square-pixel variants
(the model-1/3 truths) and the rectangle placements of scenes/render_rig.toml in both rig cameras; writes
every detected and true corner to results/tables/render_corners.csv and render values (corner RMS, max,
bias); scripts/fig_render_corners.py draws the error distribution from the table.
"""
import argparse
import os


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calib-spec", default="scenes/calibration_c1.toml")
    ap.add_argument("--rig-spec", default="scenes/render_rig.toml")
    args = ap.parse_args()
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

    import numpy as np
    import pandas as pd

    from study.camera import project_world, rectangle_corners
    from study.io import write_csv
    from study.render import Renderer
    from study.render_study import calibration_views, corner_table, detect_all, render_quads, rig_corners, square_pixel
    from study.scenes import load_spec
    from study.values import write_values

    rows = []
    with Renderer() as r:
        for cam in ("C1", "C2"):
            seq, R, t = calibration_views(cam, spec=args.calib_spec)
            for label, K in ((f"calib_{cam}", seq.camera), (f"calib_{cam}_square", square_pixel(seq.camera))):
                truth = project_world(rectangle_corners(seq.a, seq.b), R, t, K)
                det, ok = detect_all(render_quads(r, K, R, t, seq.a, seq.b))
                rows.append(corner_table(label, K, det, truth, ok))
        rig = load_spec(args.rig_spec)
        rects = rig.sample_placements()
        (d1, d2), (t1, t2), ok = rig_corners(rig, rects, r)
        for j, (d, tr) in enumerate(((d1, t1), (d2, t2))):
            rows.append(corner_table(f"rig_{rig.cameras[j].name}", rig.cameras[j].K, d, tr, ~np.isnan(d).any(axis=(1, 2))))
    df = pd.concat(rows, ignore_index=True)
    write_csv("results/tables/render_corners.csv", df)

    good = df[df.detected]
    e = np.hypot(good.du, good.dv)
    rms = float(np.sqrt(np.mean(e ** 2)))

    write_values("render", {
        "corner_rms_px": {"value": round(rms, 4), "note": "RMS corner error, clean 768x576 renders vs analytic projection"},
        "corner_max_px": {"value": round(float(e.max()), 4), "note": "largest corner error, clean renders"},
        "corner_bias_px": {"value": [round(float(good.du.mean()), 4), round(float(good.dv.mean()), 4)],
                           "note": "mean (du, dv): a half-pixel convention error would show as ~0.5"},
        "corner_views": {"value": int(len(df) // 4), "note": "rendered views in the corner-accuracy table"},
        "corner_views_failed": {"value": int((~df.detected).sum() // 4), "note": "views whose rectangle was not detected"},
    })


if __name__ == "__main__":
    main()
