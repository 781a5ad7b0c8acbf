#!/usr/bin/env python
"""CI accuracy reference of the pose/sensitivity area: a reduced seeded run -> results/reference/pose.json."""
import argparse


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default="scenes/pose_two_cameras.toml")
    args = ap.parse_args()
    from study.io import write_json
    from study.experiments.pose import REFERENCE_SIZES, SEED_OFFSETS, load_rig, reference_metrics

    metrics, tol = reference_metrics(args.spec)
    rig = load_rig(args.spec)
    write_json("results/reference/pose.json", {
        "metrics": metrics, "tolerances": tol,
        "seeds": {"spec": args.spec, "seed": rig.seed, "offsets": SEED_OFFSETS, "sizes": REFERENCE_SIZES},
        "note": "study.experiments.pose.reference_metrics: reduced line-direction, relative-rotation and cross-ratio "
                "Monte Carlo (fixed seeds) and the Sec. VI-A example; MC stats to rel 1e-6 (BLAS-level "
                "differences only), closed forms to abs 1e-9",
    })


if __name__ == "__main__":
    main()
