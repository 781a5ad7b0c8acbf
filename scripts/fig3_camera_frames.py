#!/usr/bin/env python3
"""Fig. 3 (camera frames assignment), redrawn from the two-camera rig scenes/pose_two_cameras.toml."""
from __future__ import annotations

import argparse


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--spec", default="scenes/pose_two_cameras.toml")
    ap.add_argument("--out", default="results/figures/fig3_camera_frames")
    args = ap.parse_args(argv)
    from study.figures import save_figure
    from study.schematics import fig3_camera_frames, rig_from_toml

    cams, corners, info = rig_from_toml(args.spec)
    fig = fig3_camera_frames(cams, corners, title=f"camera frames of {args.spec} (seed {info['seed']}); "
                             f"rectangle tilted {info['tilt_deg']:.0f}° from C1's axis")
    save_figure(fig, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
