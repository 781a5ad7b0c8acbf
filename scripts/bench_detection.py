"""Benchmark: the rectangle detector against two OpenCV pipelines on the same images, same run
(:mod:`study.experiments.benchmarks`): results/bench/detection.csv on the 128 rendered 768x576 views of
render_corners (:func:`~study.experiments.benchmarks.detection_benchmark`), and results/bench/detection_sizes.csv on
the paper's calibration geometry (C1) with the rectangle at four sizes, 55-120, 140-300, 280-600 and 320-690 px across
(:func:`~study.experiments.benchmarks.size_benchmark`): frames/s, corner accuracy, and the ratios to the package's
detector."""
from __future__ import annotations

import argparse

from study.experiments.benchmarks import detection_benchmark, size_benchmark
from study.io import write_csv

COLUMNS = ["detector", "detected", "corner_rms_px", "fps_cpu_best", "speed_vs_study", "rms_vs_study"]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--passes", type=int, default=5, help="timed passes over the images per detector")
    ap.add_argument("--out", default="results/bench/detection.csv")
    ap.add_argument("--sizes-out", default="results/bench/detection_sizes.csv")
    args = ap.parse_args(argv)
    df = detection_benchmark(args.passes)
    write_csv(args.out, df)
    print(df[COLUMNS].to_string(index=False))
    sizes = size_benchmark(args.passes)
    write_csv(args.sizes_out, sizes)
    print(sizes[["rectangle_scale", "width_px_min", "width_px_max"] + COLUMNS].to_string(index=False))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
