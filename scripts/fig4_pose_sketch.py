#!/usr/bin/env python3
"""Fig. 4 (pose-detection sketch map): a side of the rig's rectangle seen by C1 and C2 through different
points (scenes/render_rig.toml, first sampled placement)."""
from __future__ import annotations

import argparse


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--spec", default="scenes/render_rig.toml")
    ap.add_argument("--out", default="results/figures/fig4_pose_sketch")
    args = ap.parse_args(argv)
    from study.output.figures import save_figure
    from study.world.specs import load_spec
    from study.output.schematics import fig4_pose_sketch, rig_cameras

    rig = load_spec(args.spec)
    c = rig.sample_placements(1)[0].corners_w
    # the line L_k: the rectangle's side P2 -> P1 (parallel to the rectangle's X axis)
    fig = fig4_pose_sketch(rig_cameras(rig), c[1], c[0],
                           title=f"line direction from two cameras without point matching ({args.spec})")
    save_figure(fig, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
