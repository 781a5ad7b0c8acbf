"""Checks of Sec. IV-VII's geometric statements (:func:`study.experiments.claims_pose.pose_claims`): lines per group,
plane and cuboid through the two-camera chain, Case 2 in the special case 1R2 = I, the exact (58)/(59), the cure of
correlated (32)/(34) by moving a camera, (41) as printed.

Writes results/tables/claims_{lines_per_group,moving_camera}.csv and values of area ``claims``.
"""
from __future__ import annotations

import argparse
from pathlib import Path

from study.experiments.claims_pose import pose_claims
from study.experiments.pose import load_rig
from study.experiments.visual_control import load_experiment
from study.io import write_csv
from study.output.values import write_values


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default="scenes/pose_two_cameras.toml")
    ap.add_argument("--out", default="results/tables")
    args = ap.parse_args(argv)
    tables, vals = pose_claims(load_rig(args.spec), load_experiment(1))
    for name, df in tables.items():
        write_csv(Path(args.out) / f"{name}.csv", df, float_format="%.6g")
    write_values("claims", vals)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
