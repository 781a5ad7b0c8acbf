"""Benchmark: the rectangle detector against two OpenCV pipelines on the same 128 rendered 768x576 views, same
run (:func:`study.experiments.benchmarks.detection_benchmark`): results/bench/detection.csv (frames/s, corner
accuracy, and the ratios to the package's detector)."""
from __future__ import annotations

import argparse

from study.experiments.benchmarks import detection_benchmark
from study.io import write_csv


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--passes", type=int, default=5, help="timed passes over the images per detector")
    ap.add_argument("--out", default="results/bench/detection.csv")
    args = ap.parse_args(argv)
    df = detection_benchmark(args.passes)
    write_csv(args.out, df)
    print(df[["detector", "detected", "corner_rms_px", "fps_cpu_best", "speed_vs_study", "rms_vs_study"]].to_string(index=False))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
