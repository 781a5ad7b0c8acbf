#!/usr/bin/env python3
"""Fig. 2 (world frame of two groups of parallels), redrawn with the rectangle placed by the two-camera rig
scenes/render_rig.toml (its first sampled placement; the world frame W is the rectangle's own frame)."""
from __future__ import annotations

import argparse


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--spec", default="scenes/render_rig.toml")
    ap.add_argument("--out", default="results/figures/fig2_world_frame")
    args = ap.parse_args(argv)
    from study.output.figures import save_figure
    from study.world.specs import load_spec
    from study.output.schematics import fig2_world_frame

    rig = load_spec(args.spec)
    rect = rig.sample_placements(1)[0]
    from study.geometry.camera import rectangle_corners

    fig = fig2_world_frame(rectangle_corners(rect.a, rect.b),
                           title=f"world frame W of two groups of parallels ({args.spec}: a = {rect.a:g} mm, "
                                 f"b = {rect.b:g} mm)")
    save_figure(fig, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
