"""The ledger's own checks (study/experiments/claims_*.py) against independent truths: known intrinsics, exact
geometry, closed forms."""
import numpy as np
import pytest

from study.experiments import claims_calibration as cc
from study.experiments import claims_control as ctl
from study.experiments import claims_pose as cp
from study.experiments.visual_control import along_edges, along_lines, load_experiment
from study.geometry.camera import C1, C2, Intrinsics
from study.geometry.pose import line_direction
from study.world.specs import load_spec

SEQ = load_spec("scenes/calibration_c1.toml")
SQ = load_spec("scenes/calibration_c1_square.toml")


def test_guard_free_solution_needs_exactly_the_papers_view_counts():
    R, t = SEQ.sample(5, np.random.default_rng(3))
    uv = SEQ.project(R, t)
    r, p, est = cc.solve_views(uv[:4], 4)
    assert (r, p) == (3, 3) and est == pytest.approx(C1.array, rel=1e-9)  # the truth of the simulated camera
    r, p, est = cc.solve_views(uv[:3], 4)
    assert r == 2 and est is None  # three views leave (17) rank deficient
    uvs = SQ.project(*SQ.sample(3, np.random.default_rng(4)))
    assert cc.solve_views(uvs, 3)[2] == pytest.approx(SQ.camera.array, rel=1e-9)
    assert cc.solve_views(uvs[:2], 3)[2] is None
    one = cc.solve_views(uvs[:1], 1, (SQ.camera.u0, SQ.camera.v0))[2]
    assert one == pytest.approx(SQ.camera.array, rel=1e-9)
    df, vals = cc.minimal_views(SEQ, SQ, trials=3, max_views=5)
    assert [vals[f"min_views_model{m}"]["value"] for m in (1, 3, 4)] == [1, 3, 4]
    assert vals["min_equations_eq17"]["value"] == 3
    assert vals["model1_one_view_max_rel_error"]["value"] < 1e-9


def test_three_equations_17_from_disjoint_view_pairs_resolve_u0_h2_h3():
    """(17) is a difference of one expression between two views: equations from a cycle of pairs are dependent
    (rank 2 from (0,1), (1,2), (0,2)), from disjoint pairs independent; three of them give the truth."""
    ph, pv = cc._vps(SEQ.project(*SEQ.sample(6, np.random.default_rng(5))))
    cycle, _ = cc.stacked_model4(ph, pv, np.array([(0, 1), (1, 2), (0, 2)]))
    assert cc._rank(cycle) == 2
    A, b = cc.stacked_model4(ph, pv, np.array([(0, 1), (2, 3), (4, 5)]))
    h2 = (C1.kx / C1.ky) ** 2
    assert cc._rank(A) == 3 and cc._lstsq(A, b) == pytest.approx([C1.u0, C1.v0 * h2, h2], rel=1e-9)
    rows, vals = cc.min_equations_eq17(SEQ, poses=3)
    assert vals["min_equations_eq17"]["value"] == 3 and [r["full_rank_trials"] for r in rows[:3]] == [0, 0, 3]


def test_one_view_of_a_box_calibrates_model_3_and_unknown_sizes_change_nothing():
    uv, _, _, _ = cc.box_faces_truth(SQ.camera)
    assert uv.shape == (3, 4, 2)
    df, vals = cc.box_one_view(SQ.camera, render=False)
    assert vals["box_one_view_max_rel_error"]["value"] < 1e-9 and abs(df.k_rel_err.iloc[0]) < 1e-9
    assert "two of the faces: rank 1" in vals["box_one_view_max_rel_error"]["note"]
    assert cc.metric_free(SEQ, trials=3)["metric_free_max_rel_error"]["value"] < 1e-9
    assert cc.perpendicular_groups(SEQ)["perpendicular_group_vp_third"]["value"] < 1e-12


def test_lines_per_group_and_the_unmatched_plane_and_cuboid_chain():
    from study.experiments.pose import load_rig

    rig = load_rig()
    df, vals = cp.lines_per_group(rig, rectangles=5)
    assert vals["min_lines_per_group"]["value"] == 2 and df.full_rank.iloc[0] == 0
    v = cp.plane_and_cuboid_chain(rig)
    assert v["plane_chain_min_points"]["value"] == 3 and v["plane_chain_independent_vectors"]["value"] == 2
    assert v["plane_chain_normal_error_deg"]["value"] < 1e-6
    assert v["cuboid_chain_error_deg"]["value"] < 1e-6


def test_case_1_is_exact_and_case_2_exceeds_the_first_order_maximum():
    v = cp.worked_example_exact()
    assert v["eq58_exact_dL"]["value"] == pytest.approx([0.001, 0.001], rel=1e-9)  # e_uv / k exactly (a shear)
    mx = v["eq59_exact_max_dL"]["value"]
    assert mx[0] >= 0.3064 and mx[1] >= 0.1053  # the exact maximum is at least the first-order Case 2 value


def test_printed_41_sends_the_tool_to_the_base():
    spec = load_experiment(1)
    v = cp.offset_compensation_printed(spec)["eq41_printed_drift_mm"]["value"]
    assert v == pytest.approx(np.linalg.norm(spec.start_H[:3, 3]), abs=1e-3)  # new position 0: moved by |T_em|


def test_correspondence_errors_move_points_along_their_own_lines():
    rng = np.random.default_rng(0)
    seg = np.array([[[100.0, 200.0], [300.0, 260.0]], [[50.0, 50.0], [60.0, 400.0]]])
    moved = along_lines(seg, 3.0, rng)
    for s, m in zip(seg, moved):
        d = s[1] - s[0]
        for p in m:  # still on the line through the segment
            e = p - s[0]
            assert abs(d[0] * e[1] - d[1] * e[0]) / np.linalg.norm(d) < 1e-9
    quad = np.array([[0.0, 0.0], [100.0, 0.0], [100.0, 50.0], [0.0, 50.0]])
    q = along_edges(quad, 2.0, rng)
    # corner i slides along the edge to corner i + 1: P1 on y = 0, P2 on x = 100, P3 on y = 50, P4 on x = 0
    assert q[0, 1] == 0.0 and q[1, 0] == 100.0 and q[2, 1] == 50.0 and q[3, 0] == 0.0 and not np.allclose(q, quad)
    # line directions from such points are unchanged (the interpretation plane is the same)
    K1, K2 = C1, C2
    R12 = np.eye(3)
    p1 = np.array([[[300.0, 200.0], [420.0, 330.0]]])
    p2 = np.array([[[280.0, 210.0], [400.0, 350.0]]])
    assert np.allclose(line_direction(p1, along_lines(p2, 5.0, rng), K1, K2, R12), line_direction(p1, p2, K1, K2, R12))


def test_run_metrics_of_a_hand_made_run():
    rows = []
    for i, (d, raw, step) in enumerate(((100.0, np.nan, 25.0), (75.0, np.nan, 25.0), (50.0, 60.0, 25.0),
                                         (25.0, 20.0, 30.0), (0.5, 0.6, 0.0))):
        rows.append({"true_distance_mm": d, "raw_distance_mm": raw, "step_mm": step, "x_mm": 0.0,
                     "y_mm": 100.0 - d, "z_mm": 3.0 if i == 2 else 0.0, "est_dir_x": 0.0, "est_dir_y": 1.0,
                     "est_dir_z": 0.0, "true_dir_x": 0.0, "true_dir_y": 1.0, "true_dir_z": 0.0})
    m = ctl.run_metrics(rows, {"converged": True, "steps": 4, "final_position_error_mm": 0.5,
                               "final_orientation_error_deg": 0.2, "R_12_error_deg": 0.1})
    assert m["accepted"] and m["direction_rms_deg"] == pytest.approx(0.0, abs=1e-6)
    assert m["raw_distance_rel_median"] == pytest.approx(0.2)  # |60-50|/50, |20-25|/25
    assert m["step_past_target"]  # 30 mm commanded with 25 mm left
    assert m["path_deviation_mm"] == pytest.approx(3.0, abs=1e-9)


# ------------------------------------------------------------------ issue 15: the evidence behind the verdicts
def test_binomial_tools_against_closed_forms_and_tables():
    # equal fractions of 50 runs: pooled p = (25 + 25 + 1) / 102 = 1/2, SE = sqrt(1/4 * 2/50) = 0.1
    assert ctl.binomial_diff_se(0.5, 0.5, 50, 50) == pytest.approx(0.1)
    # 40/50 against 50/50: p = 91/102
    p = 91 / 102
    assert ctl.binomial_diff_se(0.8, 1.0, 50, 50) == pytest.approx(np.sqrt(p * (1 - p) * 0.04))
    assert ctl.binomial_diff_se(1.0, 1.0, 32, 32) > 0  # never zero, so a tolerance never collapses
    # one-sided 5 % sign test critical values (tables: n = 10 -> 9, n = 20 -> 15, n = 32 -> 22)
    assert [ctl.sign_test_critical(n) for n in (10, 20, 32)] == [9, 15, 22]
    assert ctl.early_end(np.array([1.0, 2, 3, 4, 5, 6])) == (2.5, 5.5)


def test_run_metrics_distance_errors_filter_and_orientation_increase():
    true = np.array([100.0, 80.0, 60.0, 40.0, 20.0, 10.0, 4.0])
    raw = true * np.array([np.nan, np.nan, 1.2, 0.9, 1.1, 1.2, 2.0])   # rel 0.2, 0.1, 0.1, 0.2 (4 mm left out)
    est = true * np.array([np.nan, np.nan, 1.1, 0.95, 1.05, 1.02, 1.5])  # rel 0.1, 0.05, 0.05, 0.02
    ori = [5.0, 3.0, 3.4, 2.0, 1.0, 1.3, 0.2]
    rows = [{"true_distance_mm": d, "raw_distance_mm": r, "est_distance_mm": e, "step_mm": 10.0, "x_mm": 0.0,
             "y_mm": 100.0 - d, "z_mm": 0.0, "est_dir_x": 0.0, "est_dir_y": 1.0, "est_dir_z": 0.0, "true_dir_x": 0.0,
             "true_dir_y": 1.0, "true_dir_z": 0.0, "orientation_error_deg": o}
            for d, r, e, o in zip(true, raw, est, ori)]
    m = ctl.run_metrics(rows, {"converged": True, "steps": 6, "final_position_error_mm": 0.5,
                               "final_orientation_error_deg": 0.2})
    assert m["raw_distance_rel_median"] == pytest.approx(0.15)
    assert m["filtered_distance_rel_median"] == pytest.approx(0.05)
    assert m["filtered_over_raw"] == pytest.approx(0.05 / 0.15)
    # early = first ceil(2*4/3) = 3 steps (0.1, 0.05, 0.05) -> 0.05, end = last (0.02)
    assert m["distance_rel_err_early"] == pytest.approx(0.05) and m["distance_rel_err_end"] == pytest.approx(0.02)
    assert m["distance_end_early_ratio"] == pytest.approx(0.4)
    assert m["max_orientation_increase_deg"] == pytest.approx(0.4)


def test_calibration_distribution_is_exact_without_noise_and_records_its_seeds():
    from study.experiments.claims_evidence import calibration_distribution, paper_kx_ky

    cams = {"c1": SEQ, "c2": load_spec("scenes/calibration_c2.toml")}
    df, summ, v = calibration_distribution(cams, trials=20, sigma=0.0)
    for tag, seq in cams.items():
        for p, truth in seq.camera.as_dict().items():
            assert v[f"{tag}_{p}_cf_median"]["value"] == pytest.approx(truth, abs=0.01)
            assert v[f"{tag}_{p}_cf_sd"]["value"] < 1e-3
        assert v[f"{tag}_cf_rms_u0_px"]["value"] < 1e-3
    assert len(df) == 40 and df.seed.nunique() == 2 and df.valid.all()
    assert len(summ) == 16 and np.allclose(summ["median"], summ["truth"], atol=0.01)  # closed form and ML
    assert set(summ.method) == {"closed_form", "ml_refined"} and df.ml_converged.all()
    # with noise the spread is real and the estimates are those of the calibration study's own cell
    _, sn, vn = calibration_distribution({"c1": SEQ}, trials=50, sigma=0.2)
    assert 5.0 < vn["c1_u0_cf_sd"]["value"] < 40.0
    # the refinement is the more precise (it reaches the Cramer-Rao bound, the closed form does not)
    assert vn["c1_u0_ml_sd"]["value"] < vn["c1_u0_cf_sd"]["value"]
    # the bias in standard errors is (median - truth) / SE, with the SE of the order statistics
    row = sn[(sn.method == "ml_refined") & (sn.parameter == "kx")].iloc[0]
    assert row.bias_z == pytest.approx((row["median"] - C1.kx) / row.median_se)
    assert vn["c1_kx_ml_bias_z"]["value"] == pytest.approx(row.bias_z, abs=0.01)
    # the paper's own printed values: kx1/ky1 = 2499.9/2364.1
    assert paper_kx_ky(cams)["kx_over_ky_max_dev"]["value"] == pytest.approx(2499.9 / 2364.1 - 1, abs=1e-5)


def test_eq59_range_over_the_admissible_k_and_the_main_error_sources():
    from study.experiments.pose import load_rig
    from study.experiments.sensitivity import worked_examples
    from study.geometry.cross_ratio import cross_ratio_distance

    _, _, v = worked_examples(load_rig("scenes/pose_two_cameras.toml"))
    # (59) is linear in 1/k: the range's ends are in the ratio of the largest to the smallest admissible k
    assert v["dLx_k_hi"]["value"] / v["dLx_k_lo"]["value"] == pytest.approx(C1.kx / C2.ky)
    assert v["dLy_k_lo"]["value"] / v["dLy_k_hi"]["value"] == pytest.approx(C1.kx / C2.ky)
    assert v["eq59_k_digits_choice"]["value"] == "kx1" and v["dLx_k_lo"]["value"] == pytest.approx(0.3064, abs=5e-5)
    assert v["example_points"]["value"] == [52, 247, 221, 194, 400, 242, 566, 186]
    # VI-B's main sources: the share of r, r' in the variance, from finite differences of (43) itself
    h, base = 1e-5, dict(d_em_prev=25.0, d_em=25.0, r_prev=5.0, r=5.0, r_de=50.0)
    g = {}
    for k in ("r_prev", "r", "r_de"):
        up, dn = dict(base), dict(base)
        up[k] += h
        dn[k] -= h
        g[k] = (cross_ratio_distance(**up) - cross_ratio_distance(**dn)) / (2 * h)
    share = (g["r_prev"] ** 2 + g["r"] ** 2) / sum(x ** 2 for x in g.values())
    assert v["vib_r_error_share"]["value"] == pytest.approx(share, abs=1e-4)


def test_parallelism_screen_keeps_the_views_of_smallest_fp_and_is_exact_without_noise():
    from study.experiments.claims_evidence import parallelism_screen
    from study.experiments.calibration import make_cell, with_tilt
    from study.geometry.calibration import parallelism_index

    df, summ, v = parallelism_screen(SEQ, trials=30, sigma=0.0)
    assert list(summ.views) == ["fp_screen", "random", "all"] and (summ.rms_rel_kx < 1e-6).all()
    for k in ("abs_rel_kx_fp_screen", "abs_rel_kx_random", "abs_rel_kx_all"):
        assert df[k].max() < 1e-6  # any subset of noise-free views recovers kx exactly
    assert (df.fp_max_kept <= df.fp_max_dropped).all()
    # the kept threshold is the 8th smallest F_p of the trial's own views (recomputed from the same cell)
    cell = make_cell(with_tilt(SEQ, (3.0, 60.0)), 12, 0.0, 30, tilt_code=7001)
    fp = np.sort(parallelism_index(cell.uv).max(-1), 1)
    assert np.allclose(df.fp_max_kept, fp[:, 7])
    assert v["fp_screen_critical_frac"]["value"] == pytest.approx(ctl.sign_test_critical(30) / 30, abs=1e-4)


def test_control_values_on_a_hand_made_table_of_runs():
    """The distribution values of the claims (issue 15) from a table of runs whose answers are known."""
    import pandas as pd

    cells = [("nominal", 1, "pose_based"), ("nominal_0px", 1, "pose_based"), ("nominal", 2, "pose_based"),
             ("nominal", 2, "position_based"), ("literal_stop", 1, "pose_based"), ("literal_stop", 2, "pose_based"),
             ("no_step_limit", 1, "pose_based"), ("no_step_limit", 2, "pose_based"), ("nominal_0px", 2, "pose_based"),
             *[(f"object_size_x{f:g}{s}", 2, "pose_based") for s in ("", "_0px") for f in ctl.SIZE_FACTORS],
             *[(f"match_error_{m:g}px", 2, meth) for m in ctl.MATCH_ERRORS_PX for meth in ("pose_based", "position_based")],
             *[(f"gain_x{f:g}", 1, "pose_based") for f in ctl.GAIN_FACTORS], ("true_intrinsics", 1, "pose_based"),
             ("misaligned_1deg", 1, "pose_based"), ("misaligned_1deg", 2, "pose_based")]
    rows = []
    for cell, exp, meth in cells:
        for s in range(10):
            noisy = not cell.endswith("0px")
            rows.append({"cell": cell, "experiment": exp, "method": meth, "seed": 100 + s, "noise_px": 0.15 if noisy else 0.0,
                         "failed": False, "accepted": not (meth == "pose_based" and exp == 2 and s < 2),
                         "converged": True, "steps": 20, "final_position_error_mm": 0.1 * (s + 1),
                         "final_orientation_error_deg": 0.05 * (s + 1), "direction_rms_deg": 0.3 if noisy else 0.0,
                         "raw_distance_rel_median": (0.05 + 0.002 * s) if noisy else 0.04,
                         "filtered_over_raw": 0.5 if s < 7 else 2.0, "distance_end_early_ratio": 0.5 if s < 3 else 1.5,
                         "filtered_distance_rel_median": 0.03, "distance_rel_err_early": 0.04, "distance_rel_err_end": 0.05,
                         "max_orientation_increase_deg": 0.01 * s, "step_past_target": False, "max_step_mm": 25.0,
                         "path_deviation_mm": 1.0, "path_deviation_rel": 0.01, "R12_error_deg": 0.1 * s})
    v = ctl.control_values(pd.DataFrame(rows))
    # final errors 0.1 .. 1.0 mm: median 0.55, percentiles by linear interpolation
    assert v["exp2_position_based_pos_median"]["value"] == pytest.approx(0.55)
    assert v["exp2_position_based_pos_p90"]["value"] == pytest.approx(0.91)
    assert v["exp2_pose_based_accept_frac"]["value"] == 0.8 and v["exp2_position_based_accept_frac"]["value"] == 1.0
    p = (8 + 10 + 1) / 22
    assert v["exp2_similar_accept_diff_se"]["value"] == pytest.approx(np.sqrt(p * (1 - p) * 0.2), abs=1e-4)
    # paired by seed: (0.05 + 0.002 s) - 0.04, median over s = 0..9 -> 0.019
    assert v["exp1_raw_distance_noise_part"]["value"] == pytest.approx(0.019)
    assert v["exp2_filter_better_frac"]["value"] == 0.7 and v["exp2_distance_end_better_frac"]["value"] == 0.3
    assert v["exp2_sign_test_critical_frac"]["value"] == pytest.approx(ctl.sign_test_critical(10) / 10)
    assert v["exp2_R12_error_deg_median"]["value"] == pytest.approx(0.45)
    assert v["exp1_max_orientation_increase_p90_deg"]["value"] == pytest.approx(0.081)
    assert v["exp2_cross_ratio_over_stereo_median"]["value"] == pytest.approx(1.0)
    s = ctl.control_summary(pd.DataFrame(rows))
    row = s[(s.cell == "nominal") & (s.experiment == 2) & (s.method == "pose_based")].iloc[0]
    assert row.filter_better_frac == 0.7 and row.end_better_frac == 0.3


def test_median_standard_error_matches_the_normal_theory():
    """The order-statistic standard error of the median is, for a normal sample, sqrt(pi / 2) sd / sqrt(n)."""
    from study.experiments.claims_evidence import median_se

    x = np.random.default_rng(11).normal(0.0, 2.0, 4000)
    assert median_se(x) == pytest.approx(np.sqrt(np.pi / 2) * 2.0 / np.sqrt(4000), rel=0.15)


def test_correlated_band_is_the_measured_plane_angle_noise_and_scales_with_it():
    """The band of 'linearly correlated' is 1.96 sd of the measured interpretation-plane angle: linear in the
    feature noise (first order), and the lines it selects are those whose direction is lost at that noise."""
    from study.experiments.pose import load_rig

    rig = load_rig("scenes/pose_two_cameras.toml")
    b2, sd2 = cp.correlated_band_deg(rig, sigma=0.2, samples=1500, draws=32)
    b1, _ = cp.correlated_band_deg(rig, sigma=0.1, samples=1500, draws=32)
    assert b2 == pytest.approx(cp.BAND_Z * sd2) and b1 == pytest.approx(b2 / 2, rel=0.1)
    df, v = cp.moving_camera_cure(rig, trials=30, samples=3000, band_deg=b2)
    assert len(df) > 0 and (df.plane_angle_deg < b2).all()
    assert v["correlated_lines_median_err_deg"]["value"] > 5.0  # lost at 0.2 px, with no plane-angle check


def test_box_views_are_seeded_and_show_three_faces():
    poses = cc.box_view_poses(5, 8)
    again = cc.box_view_poses(5, 8)
    assert all(a[0] == b[0] and np.array_equal(a[1], b[1]) for a, b in zip(poses, again))
    assert any(a[0] != b[0] for a, b in zip(poses, cc.box_view_poses(6, 8)))
    for yaw, eye in poses:
        uv, _, _, _ = cc.box_faces_truth(SQ.camera, yaw, eye)
        assert uv.shape == (3, 4, 2)  # top and two sides
        r, p, est = cc.solve_views(uv, 3)
        assert est == pytest.approx(SQ.camera.array, rel=1e-9)
