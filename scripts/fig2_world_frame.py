#!/usr/bin/env python3
"""Fig. 2 (world frame of two groups of parallels), redrawn with the rectangle of scenes/pose_two_cameras.toml."""
from __future__ import annotations

import argparse


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--spec", default="scenes/pose_two_cameras.toml")
    ap.add_argument("--out", default="results/figures/fig2_world_frame")
    args = ap.parse_args(argv)
    from study.camera import rectangle_corners
    from study.figures import save_figure
    from study.schematics import fig2_world_frame, rig_from_toml

    _, _, info = rig_from_toml(args.spec)
    fig = fig2_world_frame(rectangle_corners(info["a"], info["b"]),
                           title=f"world frame W of two groups of parallels ({args.spec}: a = {info['a']:g} mm, "
                                 f"b = {info['b']:g} mm)")
    save_figure(fig, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
