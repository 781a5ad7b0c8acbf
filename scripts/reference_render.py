#!/usr/bin/env python
"""CI accuracy reference of the render area: a reduced seeded run -> results/reference/render.json."""
import argparse
import os


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calib-spec", default="scenes/calibration_c1.toml")
    ap.add_argument("--rig-spec", default="scenes/render_rig.toml")
    args = ap.parse_args()
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
    from study.io import write_json
    from study.experiments.render import REFERENCE, reference_metrics

    metrics, tol = reference_metrics(args.calib_spec, args.rig_spec)
    write_json("results/reference/render.json", {
        "metrics": metrics, "tolerances": tol,
        "seeds": {"calib_spec": args.calib_spec, "rig_spec": args.rig_spec, **REFERENCE},
        "note": "study.experiments.render.reference_metrics: 8 clean + 8 blurred/noisy renders of C1's calibration views, "
                "8 square-pixel renders (model 1), 4 rig placements (1R2); tolerances cover Mesa anti-aliasing "
                "and BLAS differences, a half-pixel or ordering error moves the corner metrics by >= 0.5 px",
    })


if __name__ == "__main__":
    main()
