#!/usr/bin/env python3
"""Fig. 4 (pose-detection sketch map): one side of the rig's rectangle seen by C1 and C2 through different
points, scenes/pose_two_cameras.toml."""
from __future__ import annotations

import argparse


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--spec", default="scenes/pose_two_cameras.toml")
    ap.add_argument("--out", default="results/figures/fig4_pose_sketch")
    args = ap.parse_args(argv)
    from study.figures import save_figure
    from study.schematics import fig4_pose_sketch, rig_from_toml

    cams, corners, info = rig_from_toml(args.spec)
    # the line L_k: the rectangle's side P2 -> P1 (a line parallel to the world X axis)
    fig = fig4_pose_sketch(cams, corners[1], corners[0],
                           title=f"line direction from two cameras without point matching ({args.spec})")
    save_figure(fig, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
