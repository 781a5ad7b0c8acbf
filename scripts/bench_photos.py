"""Benchmark: study calibrate-images on OpenCV's 14 chessboard photographs against OpenCV's own pipeline
(findChessboardCorners + cornerSubPix + calibrateCamera) on the same files, interleaved, one thread
(:func:`study.experiments.benchmarks.photo_benchmark`): results/bench/photos.csv (CPU s and the ratio to OpenCV)."""
from __future__ import annotations

import argparse

from study.experiments.benchmarks import photo_benchmark
from study.io import write_csv


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--passes", type=int, default=5, help="timed in-process passes per method")
    ap.add_argument("--process-passes", type=int, default=3, help="timed whole-process passes per method")
    ap.add_argument("--out", default="results/bench/photos.csv")
    args = ap.parse_args(argv)
    df = photo_benchmark(args.passes, args.process_passes)
    write_csv(args.out, df)
    print(df[["method", "cpu_s_best", "cpu_s_median", "speed_vs_opencv", "kx"]].to_string(index=False))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
