#!/usr/bin/env python3
"""Fig. 1 (parallels and their imaging lines), redrawn from scenes/calibration_c1.toml."""
from __future__ import annotations

import argparse


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--spec", default="scenes/calibration_c1.toml")
    ap.add_argument("--out", default="results/figures/fig1_parallels")
    args = ap.parse_args(argv)
    from study.output.figures import save_figure
    from study.world.specs import load_spec
    from study.geometry.camera import Camera
    from study.output.schematics import fig1_parallels, pick_readable_view

    seq = load_spec(args.spec)
    R, t = seq.sample()
    i = pick_readable_view(seq.camera, R, t, seq.corners_w, seq.image_size)
    cam = Camera("C1", seq.camera, R[i], t[i], seq.image_size)
    fig = fig1_parallels(cam, seq.corners_w, title=f"{args.spec} (seed {seq.seed}), view {i} of {len(R)}: "
                         f"a = {seq.a:g} mm, b = {seq.b:g} mm, camera C1")
    save_figure(fig, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
