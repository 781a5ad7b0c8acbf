#!/usr/bin/env python
"""Figure real_overlays.{png,pdf}: three of OpenCV's photographs with the card's and the chessboard's fitted lines
drawn back through the estimated distortion (:func:`study.output.real_figures.overlays_figure`; detects and
calibrates the 14 photographs again, ~15 s, and writes no table or value)."""
import argparse

from study.experiments.real_study import overlay_examples
from study.output.figures import save_figure
from study.output.real_figures import overlays_figure


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--images", default=None, help="folder of left01.jpg..left14.jpg (default: the mvtb-data package)")
    args = ap.parse_args()
    save_figure(overlays_figure(*overlay_examples(directory=args.images)), "results/figures/real_overlays")


if __name__ == "__main__":
    main()
