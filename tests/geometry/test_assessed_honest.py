"""Honest answers II (issue 18): minimal sets, distinct poses at any view count, linear memory, the noise floor, plane
points with a degenerate segment. Every input is generated here from a seeded scene with a known truth."""
from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

from study.errors import DegenerateGeometryError
from study.experiments.coverage import sample_views
from study.geometry.assessed import (DEFAULT_MINIMAL_NOISE_PX, ENOUGH_POSES, NOISE_FLOOR_PX, assess_calibration,
                                     assess_plane_pose)
from study.geometry.calibration import find_duplicates
from study.geometry.camera import C1, C2, look_at, project_world, rectangle_corners
from study.geometry.so3 import angle_between_deg, exp
from study.geometry.uncertainty import distinct_pose_groups

A, B = 150.0, 100.0
TRUTH = np.array([C1.kx, C1.ky, C1.u0, C1.v0])


def _views(n, seed, sigma=0.2, tilt=(25.0, 55.0)):
    rng = np.random.default_rng(seed)
    R, t = sample_views(rng, n, C1, A, B, (2500.0, 4000.0), tilt, (15.0, 75.0), (-180.0, 180.0))
    return project_world(rectangle_corners(A, B), R, t, C1) + rng.normal(0.0, sigma, (n, 4, 2)), R, t


def test_minimal_set_without_noise_gets_error_bars_from_the_assumed_noise():
    # item 3: exactly the 4 views model 4 needs, nearly fronto-parallel, at the assumed 0.5 px: refused or warned,
    # never answered far off with only "no error bars"
    answered = refused = 0
    for seed in range(40):
        uv, _, _ = _views(4, seed, sigma=DEFAULT_MINIMAL_NOISE_PX, tilt=(3.0, 15.0))
        try:
            a = assess_calibration(uv, 4, image_size=(768, 576))
        except DegenerateGeometryError:
            refused += 1
            continue
        answered += 1
        assert a.noise_source == "assumed" and a.noise_px == DEFAULT_MINIMAL_NOISE_PX
        assert np.all(np.isfinite(a.stderr))
        # the same as giving that noise
        g = assess_calibration(uv, 4, image_size=(768, 576), noise_px=DEFAULT_MINIMAL_NOISE_PX)
        assert np.allclose(a.stderr, g.stderr)
        inside = (a.ci95[:, 0] <= TRUTH) & (TRUTH <= a.ci95[:, 1])
        other = [w for w in a.warnings if "assumed" not in w]
        assert inside.all() or other  # an answer outside its interval carries a warning
        if abs(a.values[0] / C1.kx - 1) > 0.5:
            assert other
    assert refused > 0 and answered + refused == 40


def test_distinct_poses_do_not_depend_on_the_number_of_views():
    # item 6: 3,000 random, distinct, good views are answered (were "only 2 distinct poses")
    uv, _, _ = _views(3000, 1)
    a = assess_calibration(uv, 4, image_size=(768, 576))
    assert not any("distinct poses" in w for w in a.warnings)
    assert np.all(np.abs(a.values[:2] / TRUTH[:2] - 1) < 0.02)
    assert distinct_pose_groups(uv, C1, 0.2, enough=ENOUGH_POSES).max() + 1 == ENOUGH_POSES
    # three poses repeated with a tiny jitter count as three whatever their number
    rng = np.random.default_rng(2)
    _, R0, t0 = _views(3, 3)
    for n in (12, 600, 3000):
        idx = np.arange(n) % 3
        R = np.stack([exp(rng.normal(0.0, np.radians(0.05), 3)) @ R0[i] for i in idx])
        uv = project_world(rectangle_corners(A, B), R, t0[idx] + rng.normal(0, 1.0, (n, 3)), C1)
        uv = uv + rng.normal(0, 0.05, uv.shape)
        g = distinct_pose_groups(uv, C1, 0.05, enough=ENOUGH_POSES)
        assert g.max() + 1 == 3 and np.array_equal(g, idx)


def test_calibration_memory_is_linear_in_the_views():
    # item 8: an (n, n, 8) array of 2,000 views alone is 256 MB; the whole assessment must stay far below
    uv, _, _ = _views(2000, 4)
    tracemalloc.start()
    try:
        a = assess_calibration(uv, 4, image_size=(768, 576))
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 64e6
    assert len(a.views_used) > 1800


def test_find_duplicates_many_views_agrees_with_all_pairs():
    uv, _, _ = _views(300, 5)
    rng = np.random.default_rng(6)
    src = rng.integers(0, 300, 40)
    c = np.concatenate([uv, uv[src] + rng.uniform(-0.4, 0.4, (40, 4, 2))])
    got = find_duplicates(c, 0.5)
    # all pairs by brute force (the independent truth)
    flat = c.reshape(len(c), 8)
    want = np.full(len(c), -1)
    for i in range(len(c)):
        for j in range(i):
            if np.max(np.abs(flat[i] - flat[j])) <= 0.5:
                want[i] = j
                break
    assert np.array_equal(got, want) and np.sum(got >= 0) >= 40


def test_refined_noise_estimate_is_floored():
    # item 11: exact views give residuals of 1e-14 px; the reported noise is the documented floor
    uv, _, _ = _views(8, 7, sigma=0.0)
    a = assess_calibration(uv, 4, image_size=(768, 576), refine=True)
    assert a.noise_px == NOISE_FLOOR_PX and a.noise_floored and a.noise_raw_px < 1e-6
    assert np.all(a.stderr > 0) and np.allclose(a.values, TRUTH, rtol=1e-6)
    c = assess_calibration(uv, 4, image_size=(768, 576))
    assert c.noise_px == NOISE_FLOOR_PX and c.noise_floored


def _plane(seed, k, baseline=600.0):
    rng = np.random.default_rng(seed)
    ctr = np.array([0.0, 0.0, 2000.0])
    R2, t2 = look_at([baseline, -50.0, 100.0], ctr, up=(0.0, -1.0, 0.0))
    nrm = np.array([0.3, -0.2, -1.0])
    nrm /= np.linalg.norm(nrm)
    u = np.cross(nrm, [1.0, 0, 0])
    u /= np.linalg.norm(u)
    v = np.cross(nrm, u)
    X = ctr + rng.uniform(-200, 200, (k, 1)) * u + rng.uniform(-150, 150, (k, 1)) * v
    p1 = project_world(X, np.eye(3), np.zeros(3), C1)
    p2 = project_world(X, R2, t2, C2)
    n = nrm if np.cross(X[1] - X[0], X[2] - X[0]) @ nrm > 0 else -nrm
    return p1, p2, R2.T, n


def test_plane_points_with_one_degenerate_pair_are_answered_from_the_rest():
    # item 7: 300 good points, one of them a copy of point 0 in both images (its segment has no direction)
    p1, p2, R12, n = _plane(8, 300)
    p1[17], p2[17] = p1[0], p2[0]
    a = assess_plane_pose(p1, p2, C1, C2, R12, noise_px=0.2)
    why = dict(a.dropped)
    assert "coincide" in why[17] and 17 not in a.used and len(a.used) + len(a.dropped) == 299
    # the others left out lie within the 0.5 deg of an epipolar plane through point 0 (the --min-plane-angle rule)
    assert all("interpretation planes" in r for i, r in a.dropped if i != 17) and len(a.used) > 280
    assert any("point 17" in w for w in a.warnings)
    assert float(angle_between_deg(a.normal, n)) < 1e-6
    # too few usable segments: refused with the reason
    with pytest.raises(DegenerateGeometryError, match="only 1 of the 2 segments"):
        assess_plane_pose(p1[[0, 1, 17]], p2[[0, 1, 17]], C1, C2, R12)


def _plane_mc(kind_params, cases, seed, sigma=None):
    """assess_plane_pose over generated point sets (study.experiments.coverage.plane_points): per answer the error,
    the bound and whether it was warned; the number refused."""
    from study.experiments.coverage import SIGMAS, plane_points
    from study.errors import StudyError
    out, refused = [], 0
    for case in range(cases):
        rng = np.random.default_rng([seed, case])
        p1, p2, R12, n = plane_points(rng, **kind_params)
        s = float(rng.choice(SIGMAS)) if sigma is None else sigma
        try:
            a = assess_plane_pose(p1 + rng.normal(0, s, p1.shape), p2 + rng.normal(0, s, p2.shape), C1, C2, R12,
                                  noise_px=s)
        except StudyError:
            refused += 1
            continue
        out.append((float(angle_between_deg(a.normal, n)), a.bound95_deg, bool(a.warnings)))
    return np.array(out), refused


def test_plane_bound_holds_by_monte_carlo():
    # item 1: the 95 % bound holds the error in 95 % of generated well-posed sets ...
    from study.experiments.coverage import PLANE_KINDS
    r, _ = _plane_mc(PLANE_KINDS["general"], 300, 11)
    assert 0.92 <= np.mean(r[:, 0] <= r[:, 1]) <= 0.985 and len(r) > 270
    # ... and, near the singular regime (the typical case: 10 points, a 21 mm baseline, 0.1 px), no answer is
    # far off without a warning, and the bound still holds the errors of the answers given
    near = {"baseline": (21.0, 21.0), "points": (10, 10), "patch": (50.0, 300.0)}
    r, refused = _plane_mc(near, 200, 12, sigma=0.1)
    assert refused > 0 and len(r) > 40
    assert not np.any((r[:, 0] > 20.0) & ~r[:, 2].astype(bool))
    assert not np.any((r[:, 0] > 2 * r[:, 1]) & ~r[:, 2].astype(bool))
    assert np.mean(r[:, 0] <= r[:, 1]) >= 0.85


def test_line_pose_refuses_the_near_singular_regime():
    # item 2: a 1-20 mm baseline, interpretation planes within a few degrees: where the first order fails the lines
    # are refused, the others answered with a bound that holds; none is far off without a warning
    from study.experiments.coverage import SIGMAS, free_rig
    from study.geometry.assessed import LINE_MIN_SNR, assess_line_pose
    from study.geometry.camera import project_world
    errs, refused, singular = [], 0, 0
    rng = np.random.default_rng(13)
    for _ in range(400):
        c = rng.uniform([-150, -100, 1800], [150, 100, 2200])
        R2, t2 = free_rig(rng, (1.0, 20.0), c)
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        X = np.stack([c - 100 * d, c + 100 * d])
        p1 = project_world(X, np.eye(3), np.zeros(3), C1)
        p2 = project_world(X, R2, t2, C2)
        s = float(rng.choice(SIGMAS))
        a = assess_line_pose((p1 + rng.normal(0, s, p1.shape))[None], (p2 + rng.normal(0, s, p2.shape))[None], C1, C2,
                             R2.T, noise_px=s, min_plane_angle_deg=0.0)
        if a.status[0] != "ok":
            refused += 1
            singular += "nearly singular" in a.status[0]
            continue
        errs.append((float(angle_between_deg(a.directions[0], d)), a.bound95_deg[0], bool(a.warnings[0])))
    e = np.array(errs)
    assert refused > 100 and singular > 50 and len(e) > 30
    assert not np.any((e[:, 0] > 20.0) & ~e[:, 2].astype(bool))
    assert np.mean(e[:, 0] <= e[:, 1]) >= 0.88
    assert LINE_MIN_SNR == 5.0


def test_cuboid_pose_is_refused_where_the_edges_do_not_determine_it():
    """A cuboid's rotation is refused, not answered with a warning, when its 95 % bound exceeds
    ROTATION_REFUSE_DEG (as camera-pose's); at a small noise it is answered and holds the truth."""
    from study.errors import DegenerateGeometryError
    from study.geometry.assessed import ROTATION_REFUSE_DEG, assess_cuboid_pose
    from study.geometry.camera import Intrinsics, project

    K = Intrinsics(2499.9, 2364.1, 367.4, 285.2)
    O = np.array([-100.0, 50.0, 3000.0])
    axes = np.array([[0.8, 0.0, 0.6], [0.0, 1.0, 0.0], [-0.6, 0.0, 0.8]])
    ends = np.stack([np.stack([O, O + 300 * a]) for a in axes])
    e1, e2 = project(ends, K), project(ends - [400.0, 300.0, 0], K)
    ans = assess_cuboid_pose(e1, e2, K, K, np.eye(3), noise_px=0.1)
    assert np.allclose(ans.R, axes.T, atol=1e-6) and ans.bound95_deg < ROTATION_REFUSE_DEG
    with pytest.raises(DegenerateGeometryError, match="not determined"):
        assess_cuboid_pose(e1, e2, K, K, np.eye(3), noise_px=200.0)
