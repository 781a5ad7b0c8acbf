#!/usr/bin/env python3
"""Fig. 3 (camera frames assignment), redrawn from the two-camera rig scenes/render_rig.toml with its first
sampled rectangle placement."""
from __future__ import annotations

import argparse


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--spec", default="scenes/render_rig.toml")
    ap.add_argument("--out", default="results/figures/fig3_camera_frames")
    args = ap.parse_args(argv)
    from study.output.figures import save_figure
    from study.world.specs import load_spec
    from study.output.schematics import fig3_camera_frames, rig_cameras

    rig = load_spec(args.spec)
    rect = rig.sample_placements(1)[0]
    fig = fig3_camera_frames(rig_cameras(rig), rect.corners_w,
                             title=f"camera frames of {args.spec} (seed {rig.seed}), first rectangle placement")
    save_figure(fig, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
