#!/usr/bin/env python3
"""Facts of the Experiment 1/2 runs read off their trajectory tables and specs, as results/values/derived.json
(study/derived.py): the claims about step sizes, constant steps, the first distance estimate, Ki/Kd."""
from __future__ import annotations

import argparse
import sys


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--tables", default="results/tables")
    args = ap.parse_args(argv)
    import tomllib
    from pathlib import Path

    import numpy as np
    import pandas as pd

    from study.derived import trajectory_facts
    from study.errors import StudyError
    from study.values import write_values

    vals: dict = {}
    try:
        for n in (1, 2):
            path = Path(args.tables) / f"exp{n}_trajectory.csv"
            if not path.exists():
                continue
            df = pd.read_csv(path)
            for method in sorted(df["method"].unique()):
                f = trajectory_facts(df, method, str(path))
                src = f"from {path} ({method})"
                vals[f"exp{n}_{method}_max_step_mm"] = {"value": f["max_step_mm"], "note": f"largest step_mm, {src}"}
                if method == "pose_based":  # the constant start (42) and the cross ratio (43) are the pose-based scheme's
                    vals[f"exp{n}_{method}_constant_steps"] = {"value": f["constant_steps"],
                                                               "note": f"rows of phase 'constant', {src}"}
                    vals[f"exp{n}_{method}_moves_before_distance"] = {
                        "value": f["moves_before_distance"], "note": f"moves before the first cross-ratio distance (43), {src}"}
                vals[f"exp{n}_{method}_distance_end_more_precise"] = {
                    "value": f["end_more_precise"],
                    "note": f"median |estimated - true| distance: {f['distance_abs_err_end_mm']:.3g} mm over the last third of "
                            f"the steps vs {f['distance_abs_err_early_mm']:.3g} mm before, {src}"}
        for n in (1, 2):
            spec = Path(f"scenes/experiment{n}.toml")
            ctl = tomllib.loads(spec.read_text(encoding="utf-8")).get("control", {})
            if "Ki" in ctl and "Kd" in ctl:
                vals[f"exp{n}_Ki_Kd"] = {"value": [float(np.max(np.abs(ctl["Ki"]))), float(np.max(np.abs(ctl["Kd"])))],
                                         "note": f"largest |Ki|, |Kd| of {spec} [control]"}
    except StudyError as exc:
        sys.stderr.write(f"report_derived: error: {str(exc).splitlines()[0]}\n")
        return 2
    write_values("derived", vals)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
