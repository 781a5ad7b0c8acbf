"""The calibrated-error-bar study (study.experiments.coverage), in a reduced run through the same code: every
kind and estimate present, no answer more than 50 % off without a warning, seeded (the same run twice is the same
table), and the kinds the closed forms cannot determine refused."""
import numpy as np

from study.experiments.coverage import (BAND, CAL_ESTIMATES, CAL_KINDS, MIN_CASES, TARGET, calibration_case,
                                       coverage_study, criterion, figure_rows, pooled_coverage_se)

SMALL = {"calibration": 3, "refine": 1, "pose": 3, "lines": 30, "plane": 3, "minimal": 3, "images": 8,
         "image_sets": 3}


def test_reduced_coverage_run():
    df, vals = coverage_study(counts=SMALL)
    kinds = set(df[df.estimate == "closed_form_4"].kind)
    assert kinds == set(CAL_KINDS) | {"all"} and set(CAL_ESTIMATES) <= set(df.estimate)
    assert vals["off50_unwarned_total"]["value"] == 0 and vals["pp300_unwarned_total"]["value"] == 0
    assert np.all(df.covered <= df.with_interval) and np.all(df.answered + df.refused == df.cases)
    assert set(df[df.estimate == "plane_pose_normal"].kind) == {"general", "short_baseline", "all"}
    assert "short_baseline" in set(df[df.estimate == "line_pose_direction"].kind)
    imgs = df[df.estimate == "calibrate_images"]
    assert set(imgs.parameter) == {"kx", "ky", "u0", "v0"} and (imgs.cases == SMALL["image_sets"]).all()
    assert (imgs.se_source == "pooled sets (Hoeffding)").all()
    assert set(df.criterion) <= {"band", "warned", "refused", "kinds", "few", "fails"}
    fig = figure_rows(df)
    assert vals["figure_rows_failing"]["value"] == int(fig.criterion.isin(["few", "fails"]).sum())
    assert {("plane_pose_normal", "short_baseline"), ("closed_form_4", "minimal")} <= set(zip(fig.estimate, fig.kind))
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

    small = {"calibration": 1, "refine": 1, "pose": 2, "lines": 10, "plane": 2, "minimal": 1, "images": 7,
             "image_sets": 2}
    out = []
    for workers in (1, 2):
        with Engine(workers=workers, progress=False) as eng:
            df, _ = coverage_study(counts=small, engine=eng)
        out.append(df.to_csv(index=False, float_format="%.6g").encode())
    assert out[0] == out[1] and out[0].count(b"\n") > 20


def test_criterion_rule():
    """The band needs 2 binomial standard errors within 3 % (n >= 212); outside it, a row passes only when every
    answer outside its interval is warned."""
    assert MIN_CASES == 212 and 2 * (TARGET * (1 - TARGET) / MIN_CASES) ** 0.5 <= BAND
    se = lambda n: (TARGET * (1 - TARGET) / n) ** 0.5  # noqa: E731
    assert criterion(0.95, se(300), 300, 15) == "band"
    assert criterion(0.95, se(100), 100, 5) == "few"  # in the band, too few to tell
    assert criterion(0.90, se(300), 300, 30) == "fails"
    assert criterion(0.90, se(300), 300, 0) == "warned"
    assert criterion(0.97, se(300), 300, 0) == "band"
    assert criterion(float("nan"), float("nan"), 0, 0) == "refused"


def test_pooled_coverage_se_against_monte_carlo():
    """Sets of 6 drawn from one pool of 100 photographs share them: the standard error of their coverage against
    its spread over 300 independent pools (the truth here), where a bad photograph spoils every set that holds it,
    and where no photograph matters (then it is the binomial one)."""
    P, S, k = 100, 200, 6
    for p_bad, lo, hi in ((0.01, 0.7, 1.3), (0.0, 0.8, 1.25)):
        est, ses = [], []
        for rep in range(300):
            rng = np.random.default_rng([11, rep])
            bad = rng.random(P) < p_bad
            sets = [np.sort(rng.choice(P, k, replace=False)) for _ in range(S)]
            hits = [[bool(not bad[s].any() and rng.random() > 0.03)] * 4 for s in sets]
            est.append(np.mean([h[0] for h in hits]))
            ses.append(pooled_coverage_se(sets, hits, P)[0])
        assert lo <= np.median(ses) / np.std(est) <= hi, (p_bad, np.median(ses), np.std(est))
