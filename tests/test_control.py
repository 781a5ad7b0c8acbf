"""Control law of Sec. V against closed forms and ground truth: (37)-(39), (41), (42), (43)-(44), (45)-(47),
(71)-(72), the step limit, and the position-based baseline's triangulation."""
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from study import control as ctl
from study.geometry.camera import C1, C2, look_at, project_world
from study.errors import DegenerateGeometryError, InputError
from study.world.robot import SimulatedRobot, pose_matrix
from study.geometry.cross_ratio import cross_ratio_distance, cross_ratio_solve, image_distances
from study.geometry.so3 import axis_angle, rot

R_1R = np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])


def _rand_rot(rng, n=None):
    return Rotation.random(n, random_state=rng).as_matrix()


def test_axis_angle_round_trip_batched():
    rng = np.random.default_rng(0)
    R = _rand_rot(rng, 50)
    f, th = axis_angle(R)
    assert np.allclose(np.linalg.norm(f, axis=-1), 1.0)
    assert np.all((th >= 0) & (th <= np.pi))
    assert np.allclose(rot(f, th), R, atol=1e-12)
    f0, th0 = axis_angle(np.eye(3))
    assert th0 == 0.0 and np.allclose(rot(f0, th0), np.eye(3))


def test_pose_error_full_step_reaches_desired_pose_and_keeps_position():
    """(37) with k_theta = 1 and (41) executed by the robot: orientation = (1R_r)^-1 1R_ed, position fixed."""
    rng = np.random.default_rng(1)
    for _ in range(10):
        R_em, R_target = _rand_rot(rng), _rand_rot(rng)
        T = rng.uniform(-800, 800, 3)
        robot = SimulatedRobot(pose_matrix(R_em, T))
        R_1ed = R_1R @ R_target  # the desired pose seen from C1
        R_rea = ctl.pose_error(R_1R, R_1ed, robot.measured()[:3, :3])
        R_ec = ctl.step_rotation(R_rea, 1.0)
        H = robot.apply(ctl.command(R_ec, ctl.offset_compensation(R_ec, T), np.zeros(3)))
        assert np.allclose(H[:3, :3], R_target, atol=1e-9)
        assert np.allclose(H[:3, 3], T, atol=1e-9)


def test_step_rotation_takes_k_theta_of_the_angle():
    R = rot(np.array([0.0, 0.6, 0.8]), np.radians(40.0))
    f, th = axis_angle(ctl.step_rotation(R, 0.4))
    assert np.degrees(th) == pytest.approx(16.0, abs=1e-9)
    assert f == pytest.approx([0.0, 0.6, 0.8], abs=1e-12)


def test_offset_compensation_with_approach_step():
    """(41) + (47): the new position is the old one plus rT_e2 whatever the rotation."""
    rng = np.random.default_rng(2)
    R_ec = _rand_rot(rng)
    T = np.array([300.0, 900.0, 400.0])
    T_e2 = np.array([3.0, -4.0, 12.0])
    robot = SimulatedRobot(pose_matrix(_rand_rot(rng), T))
    H = robot.apply(ctl.command(R_ec, ctl.offset_compensation(R_ec, T), T_e2))
    assert np.allclose(H[:3, 3], T + T_e2, atol=1e-9)
    # the printed (41), -rR_ec rT_em, would move the end effector to rT_e2 itself
    H2 = SimulatedRobot(pose_matrix(np.eye(3), T)).apply(ctl.command(R_ec, -R_ec @ T, T_e2))
    assert np.linalg.norm(H2[:3, 3] - T) > 100


def _collinear_setup(rng, K, R, t, start, direction, d1, d2, x):
    pts = np.array([start, start + d1 * direction, start + (d1 + d2) * direction, start + (d1 + d2 + x) * direction])
    uv = project_world(pts, R, t, K)
    return image_distances(uv[0], uv[1], uv[2], uv[3])


@pytest.mark.parametrize("K", [C1, C2])
def test_cross_ratio_recovers_exact_distance_under_perspective(K):
    rng = np.random.default_rng(3)
    R, t = look_at([200.0, -1500.0, 600.0], [0.0, 0.0, 0.0])
    for _ in range(20):
        start = rng.uniform(-300, 300, 3)
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        d1, d2, x = rng.uniform(5, 40), rng.uniform(5, 40), rng.uniform(10, 500)
        r1, r2, rde = _collinear_setup(rng, K, R, t, start, u, d1, d2, x)
        d = cross_ratio_distance(d1, d2, r1, r2, rde)
        assert d == pytest.approx(x, rel=1e-7)
        # the ratio of image distances alone (an affine assumption) is measurably off under perspective
        assert abs(rde / r2 * d2 - x) > 1e-6 * x


def test_cross_ratio_batched_and_invalid_cases():
    d, ok = cross_ratio_solve([10, 10, 10], [10, 0, 10], [5, 5, 0], [5, 5, 5], [50, 50, 50])
    assert ok.tolist() == [True, False, False] and d[1] == 0.0 and d[2] == 0.0
    # equal image and space steps with no perspective: a ratio of lengths
    assert d[0] == pytest.approx(100.0)
    with pytest.raises(DegenerateGeometryError, match="cannot be estimated"):
        cross_ratio_distance(10.0, 10.0, 5.0, 0.0, 40.0)
    with pytest.raises(InputError, match="non-negative"):
        cross_ratio_solve(10.0, -1.0, 5.0, 5.0, 40.0)


def test_fuse_distances_fall_backs():
    assert ctl.fuse_distances(100.0, True, 120.0, True, False) == pytest.approx(110.0)
    assert ctl.fuse_distances(100.0, True, 0.0, False, False) == 100.0
    assert ctl.fuse_distances(0.0, False, 120.0, True, False) == 120.0
    assert ctl.fuse_distances(0.0, False, 0.0, False, True) == 0.0
    assert ctl.fuse_distances(0.0, False, 0.0, False, False) is None


def test_low_pass_converges_to_a_constant_input():
    y = None
    for _ in range(60):
        y = ctl.low_pass(y, 10.0 if y is not None else 0.0, 0.5)
    assert y == pytest.approx(10.0, abs=1e-12)
    with pytest.raises(InputError, match="alpha"):
        ctl.low_pass(None, 1.0, 1.0)


def test_position_error_and_pid_with_the_corrected_derivative_row():
    u = np.array([0.6, 0.0, 0.8])
    e = ctl.position_error(50.0, R_1R, u)
    assert e == pytest.approx(50.0 * R_1R.T @ u)
    hist = np.array([[1.0, 2.0, 3.0], [1.5, 4.0, 3.0]])
    T = ctl.pid_step(hist, [0.3, 0.5, 0.5], np.zeros(3), [0.0, 1.0, 1.0])
    # derivative of y uses e_y^i - e_y^{i-1} = 2 (the printed e_z^{i-1} would give 1); z is constant
    assert T == pytest.approx([0.3 * 1.5, 0.5 * 4.0 + 2.0, 0.5 * 3.0])
    Ti = ctl.pid_step(hist, np.zeros(3), [0.1, 0.1, 0.1])
    assert Ti == pytest.approx([0.25, 0.6, 0.6])


def test_constant_step_and_step_limit():
    T = ctl.constant_step(R_1R, np.array([0.0, 0.0, 2.0]), 25.0)
    assert T == pytest.approx([0.0, 25.0, 0.0])  # C1's optical axis is robot +y
    big = ctl.limit_step(np.array([30.0, 40.0, 0.0]), 25.0)
    assert np.linalg.norm(big) == pytest.approx(25.0) and big == pytest.approx([15.0, 20.0, 0.0])
    small = np.array([1.0, -2.0, 3.0])
    assert ctl.limit_step(small, 25.0) == pytest.approx(small)
    with pytest.raises(InputError, match="step length"):
        ctl.constant_step(R_1R, [1.0, 0, 0], -1.0)


def test_direction_alignment_and_experiment2_pose_error():
    rng = np.random.default_rng(4)
    for _ in range(10):
        a_em_r, a_r_r = rng.normal(size=3), rng.normal(size=3)
        a_em_r /= np.linalg.norm(a_em_r)
        a_r_r /= np.linalg.norm(a_r_r)
        f, th = ctl.direction_alignment(a_em_r, a_r_r)
        assert rot(f, th) @ a_em_r == pytest.approx(a_r_r, abs=1e-12)
        # (72) applied to (37): the error in W_r turns the tool axis (known in W_r) onto the desired one
        R_rea = ctl.alignment_pose_error(R_1R, R_1R @ a_em_r, R_1R @ a_r_r)
        assert R_rea @ a_em_r == pytest.approx(a_r_r, abs=1e-12)
    with pytest.raises(DegenerateGeometryError, match="opposite"):
        ctl.direction_alignment([0.0, 0, 1], [0.0, 0, -1])


def test_rotation_from_edges_recovers_the_object_pose():
    rng = np.random.default_rng(5)
    R = _rand_rot(rng)
    got = ctl.rotation_from_edges(np.stack([R[:, 0], R[:, 0]]), np.stack([R[:, 1], R[:, 1]]))
    assert got == pytest.approx(R, abs=1e-12)
    # a slightly non-orthogonal measurement returns a proper rotation close to the truth
    y = R[:, 1] + 0.01 * R[:, 0]
    got = ctl.rotation_from_edges(R[:, 0][None], (y / np.linalg.norm(y))[None])
    assert np.linalg.det(got) == pytest.approx(1.0) and np.abs(got - R).max() < 0.01
    with pytest.raises(DegenerateGeometryError, match="parallel"):
        ctl.rotation_from_edges(R[:, 0][None], R[:, 0][None])


def test_desired_pose_points_the_tool_against_the_normal():
    rng = np.random.default_rng(6)
    R_1o = _rand_rot(rng)
    R_1ed = ctl.desired_pose(R_1o)
    assert R_1ed[:, 2] == pytest.approx(-R_1o[:, 2]) and R_1ed[:, 0] == pytest.approx(R_1o[:, 0])
    assert np.linalg.det(R_1ed) == pytest.approx(1.0)


def test_triangulation_recovers_points_and_rejects_parallel_rays():
    rng = np.random.default_rng(7)
    R1, t1 = look_at([0.0, -1000.0, 380.0], [0.0, 1000.0, 330.0])
    R2, t2 = look_at([1250.0, -500.0, 800.0], [0.0, 950.0, 330.0])
    X = rng.uniform([-200, 700, 100], [200, 1100, 500], (6, 3))
    uv1, uv2 = project_world(X, R1, t1, C1), project_world(X, R2, t2, C2)
    got = ctl.triangulate(uv1, uv2, C1.array, C2.array, R1, t1, R2, t2)
    assert got == pytest.approx(X, abs=1e-6)
    with pytest.raises(DegenerateGeometryError, match="parallel"):
        ctl.triangulate(uv1, uv1, C1.array, C1.array, R1, t1, R1, t1 + np.array([1e-3, 0, 0]))


def test_position_based_step_moves_toward_target_within_the_limit():
    tip, base = np.array([0.0, 600.0, 400.0]), np.array([0.0, 400.0, 400.0])
    target, normal = np.array([0.0, 1000.0, 400.0]), np.array([0.0, -1.0, 0.0])
    H, info = ctl.position_based_step(tip, base, target, normal, tip, 0.4, np.array([0.3, 0.5, 0.5]), 25.0)
    assert info["theta"] == pytest.approx(0.0, abs=1e-12) and info["distance"] == pytest.approx(400.0)
    new = SimulatedRobot(pose_matrix(np.eye(3), tip)).apply(H)
    assert new[:3, 3] - tip == pytest.approx([0.0, 25.0, 0.0])


def test_bad_inputs_raise_clear_errors():
    with pytest.raises(InputError, match="k_theta"):
        ctl.step_rotation(np.eye(3), 1.5)
    with pytest.raises(DegenerateGeometryError, match="zero-length"):
        rot([0.0, 0.0, 0.0], 1.0)
    with pytest.raises(InputError, match="step limit"):
        ctl.limit_step([1.0, 0, 0], 0.0)
    with pytest.raises(InputError, match="errors"):
        ctl.pid_step(np.zeros((0, 3)), np.ones(3))
    with pytest.raises(InputError, match="Kp"):
        ctl.pid_step(np.ones((1, 3)), np.ones(2))
    with pytest.raises(InputError, match="rR_em"):
        ctl.pose_error(np.eye(3), np.eye(3), np.full((3, 3), np.nan))
    with pytest.raises(InputError, match="proper rotation"):
        SimulatedRobot(np.diag([1.0, 1.0, -1.0, 1.0]))
    with pytest.raises(InputError, match="exec_noise_mm"):
        SimulatedRobot(np.eye(4), exec_noise_mm=-1.0)


def test_robot_execution_noise_is_seeded():
    H0 = pose_matrix(np.eye(3), np.array([0.0, 500.0, 300.0]))
    step = ctl.command(np.eye(3), np.zeros(3), np.array([10.0, 0, 0]))
    a = SimulatedRobot(H0, seed=3, exec_noise_mm=0.1).apply(step)
    b = SimulatedRobot(H0, seed=3, exec_noise_mm=0.1).apply(step)
    c = SimulatedRobot(H0, seed=4, exec_noise_mm=0.1).apply(step)
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    assert np.linalg.norm(a[:3, 3] - np.array([10.0, 500.0, 300.0])) < 1.0


def test_low_pass_with_motion_has_no_lag_on_a_steady_approach():
    """A target approached at 10 mm per step with exact distance samples: the plain filter lags by
    alpha/(1-alpha) steps (10 mm at alpha = 0.5), the motion-compensated one tracks exactly."""
    plain = moved = None
    for k in range(30):
        d = 400.0 - 10.0 * k
        plain = ctl.low_pass(plain, d, 0.5)
        moved = ctl.low_pass(moved, d, 0.5, moved=10.0 if k else 0.0)
    assert plain - d == pytest.approx(10.0, abs=1e-6)
    assert moved == pytest.approx(d, abs=1e-9)
    with pytest.raises(InputError, match="moved"):
        ctl.low_pass(1.0, 1.0, 0.5, moved=-1.0)


def test_scale_distance_is_the_affine_limit_of_the_cross_ratio():
    """Far from the camera relative to the moves, (43) and the scale fall-back agree with the truth."""
    R, t = look_at([0.0, -1.0e6, 0.0], [0.0, 0.0, 0.0])  # nearly affine: 1 km away
    u = np.array([0.6, 0.0, 0.8])
    r1, r2, rde = _collinear_setup(None, C1, R, t, np.zeros(3), u, 20.0, 15.0, 60.0)
    assert ctl.scale_distance(rde, r2, 15.0) == pytest.approx(60.0, rel=1e-4)
    assert cross_ratio_distance(20.0, 15.0, r1, r2, rde) == pytest.approx(60.0, rel=1e-4)
    with pytest.raises(InputError, match="r_e > 0"):
        ctl.scale_distance(5.0, 0.0, 1.0)
