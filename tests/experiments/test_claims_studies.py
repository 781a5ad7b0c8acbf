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
