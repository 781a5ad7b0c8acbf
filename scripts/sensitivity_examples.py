"""The worked examples of Sec. VI recomputed (:func:`study.experiments.sensitivity.worked_examples`): VI-A
(a1..dL12z), Case 1 (58) and VI-B (the five-times gain).

Writes results/tables/sensitivity_line_example.csv (quantity, paper, reproduced, note),
results/tables/sensitivity_examples_other.csv and sensitivity values (results/values/sensitivity.json).
"""
import argparse

from study.experiments.pose import load_rig
from study.experiments.sensitivity import worked_examples
from study.io import write_csv
from study.output.values import write_values


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default="scenes/pose_two_cameras.toml")
    args = ap.parse_args()
    line, other, values = worked_examples(load_rig(args.spec))
    write_csv("results/tables/sensitivity_line_example.csv", line)
    write_csv("results/tables/sensitivity_examples_other.csv", other)
    write_values("sensitivity", values)


if __name__ == "__main__":
    main()
