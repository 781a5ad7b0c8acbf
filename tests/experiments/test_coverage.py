"""The calibrated-error-bar study (study.experiments.coverage), in a reduced run through the same code: every
kind and estimate present, no answer more than 50 % off without a warning, seeded (the same run twice is the same
table), and the kinds the closed forms cannot determine refused."""
import numpy as np

from study.experiments.coverage import CAL_ESTIMATES, CAL_KINDS, calibration_case, coverage_study

SMALL = {"calibration": 3, "refine": 1, "pose": 3, "lines": 30, "plane": 3, "minimal": 3, "images": 1}


def test_reduced_coverage_run():
    df, vals = coverage_study(counts=SMALL)
    kinds = set(df[df.estimate == "closed_form_4"].kind)
    assert kinds == set(CAL_KINDS) | {"all"} and set(CAL_ESTIMATES) <= set(df.estimate)
    assert vals["off50_unwarned_total"]["value"] == 0 and vals["pp300_unwarned_total"]["value"] == 0
    assert np.all(df.covered <= df.with_interval) and np.all(df.answered + df.refused == df.cases)
    assert set(df[df.estimate == "plane_pose_normal"].kind) == {"general", "short_baseline", "all"}
    assert "short_baseline" in set(df[df.estimate == "line_pose_direction"].kind)
    assert set(df[df.estimate == "calibrate_images"].parameter) == {"kx", "ky", "u0", "v0"}
    assert not len(df[(df.estimate == "closed_form_4_noise_given") & (df.kind == "minimal")])
    assert np.all(df.outside_unwarned <= df.with_interval - df.covered)
    tiny = df[(df.estimate == "closed_form_4") & (df.kind == "tiny")]
    assert (tiny.refused == tiny.cases).all()
    again = calibration_case("copies", 2)
    assert np.array_equal(again["corners"], calibration_case("copies", 2)["corners"])
    assert again["seed"].startswith("20060511/1/")


def test_same_table_on_one_and_two_workers():
    """The study's cases run as seeded tasks on the sweep engine: serially and on a local cluster of 2 workers the
    table is the same, byte for byte."""
    from study.experiments.engine import Engine

    small = {"calibration": 1, "refine": 1, "pose": 2, "lines": 10, "plane": 2, "minimal": 1, "images": 0}
    out = []
    for workers in (1, 2):
        with Engine(workers=workers, progress=False) as eng:
            df, _ = coverage_study(counts=small, engine=eng)
        out.append(df.to_csv(index=False, float_format="%.6g").encode())
    assert out[0] == out[1] and out[0].count(b"\n") > 20
