#!/usr/bin/env python
"""Line-direction error (deg) of Sec. IV-B against pixel noise and the interpretation-plane angle.

Writes results/tables/pose_line_direction_noise.csv, results/tables/pose_line_direction_plane_angle.csv
and pose values (results/values/pose.json); scripts/fig_pose_line_direction.py draws the figure from them.
"""
import argparse

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default="scenes/pose_two_cameras.toml")
    ap.add_argument("--trials", type=int, default=100)
    ap.add_argument("--lines", type=int, default=None, help="number of sampled lines (default: the spec's)")
    args = ap.parse_args()

    from study.camera import angle_between_deg
    from study.io import write_csv
    from study.errors import DegenerateGeometryError
    from study.pose import MIN_PLANE_ANGLE_DEG, line_direction
    from study.pose_study import line_direction_study, load_rig, sample_lines
    from study.values import write_values

    rig = load_rig(args.spec)
    sigmas = [0.1, 0.2, 0.5, 1.0, 2.0]
    by_noise, by_angle = line_direction_study(rig, sigmas, args.trials, args.lines, MIN_PLANE_ANGLE_DEG)
    by_noise.insert(0, "seed", rig.seed)
    by_angle.insert(0, "seed", rig.seed)
    write_csv("results/tables/pose_line_direction_noise.csv", by_noise)
    write_csv("results/tables/pose_line_direction_plane_angle.csv", by_angle)

    # noise-free exactness over all sampled lines, and the degenerate case of Sec. VII-B
    ls = sample_lines(rig, args.lines)
    ok = ls.plane_angle > MIN_PLANE_ANGLE_DEG
    L = line_direction(ls.points1[ok], ls.points2[ok], rig.K1, rig.K2, rig.R_12)
    exact = float(np.max(angle_between_deg(L, ls.L_true[ok])))
    flat = ls.plane_angle <= MIN_PLANE_ANGLE_DEG
    try:
        line_direction(ls.points1[flat][:1], ls.points2[flat][:1], rig.K1, rig.K2, rig.R_12)
        detected = False
    except DegenerateGeometryError:
        detected = bool(flat.any())

    # Sec. IV-B2 counts: a plane from three points (two independent vectors), a cuboid from three edges
    from study.errors import StudyError
    from study.pose import cuboid_rotation, plane_normal_from_points
    from study.scenes import rotation_about
    Rp = rotation_about(np.array([1.0, 0.0, 0.0]), np.radians(35.0)) @ rotation_about(np.array([0.0, 1.0, 0.0]), np.radians(-25.0))
    P = np.array([[0, 0, 0], [150, 0, 0], [20, 110, 0]], float) @ Rp.T + rig.target
    q1, _ = rig.view(P, 1)
    q2, _ = rig.view(P, 2)
    try:
        plane_normal_from_points(q1[:2], q2[:2], rig.K1, rig.K2, rig.R_12)
        min_pts = 2
    except StudyError:
        n_true = Rp[:, 2] * np.sign(Rp[:, 2] @ np.cross(P[1] - P[0], P[2] - P[0]))
        n_est = plane_normal_from_points(q1, q2, rig.K1, rig.K2, rig.R_12) @ rig.R1   # camera 1 -> rig
        min_pts = 3 if angle_between_deg(n_est, n_true) < 1e-6 else -1
    seg = [(0, 1), (0, 2), (1, 2)]
    D = line_direction(np.stack([q1[list(ij)] for ij in seg]), np.stack([q2[list(ij)] for ij in seg]),
                       rig.K1, rig.K2, rig.R_12)
    sv = np.linalg.svd(D, compute_uv=False)
    n_indep = int((sv > 1e-9 * sv[0]).sum())
    E = cuboid_rotation(*(Rp @ rig.R1.T).T)
    cub = 3 if np.allclose(E, Rp @ rig.R1.T, atol=1e-12) else -1

    r05 = by_noise.set_index("sigma_px").loc[0.5]
    write_values("pose", {
        "plane_min_points": {"value": min_pts, "note": "plane_normal_from_points rejects two points and gives the "
                             "exact normal from three (noise-free, unmatched line points, C1/C2 rig)"},
        "plane_independent_vectors": {"value": n_indep, "note": "numerical rank of the three measured directions "
                                      "P0P1, P0P2, P1P2 of three plane points"},
        "cuboid_edges": {"value": cub, "note": "cuboid_rotation uses three edge directions and returns R exactly "
                         "from noise-free ones (two perpendicular edges would fix R too, d3 = d1 x d2; the third is "
                         "redundancy for the orthogonalization)"},
        "line_direction_noise_free_error_deg": {"value": exact, "note": f"max over {int(ok.sum())} random lines "
                                                "seen by C1 and C2 from unmatched points (plane angle > "
                                                f"{MIN_PLANE_ANGLE_DEG} deg)"},
        "degenerate_line_detected": {"value": detected, "note": "a line whose interpretation planes are within "
                                     f"{MIN_PLANE_ANGLE_DEG} deg raises DegenerateGeometryError (Sec. VII-B)"},
        "line_direction_median_deg_sigma0p5": {"value": float(r05["median_deg"]), "note": "median line-direction "
                                               "error at 0.5 px noise, lines with plane angle > 0.5 deg"},
        "line_direction_rms_deg_sigma0p5": {"value": float(r05["rms_deg"]), "note": "RMS of the same (heavy tail "
                                            "from small plane angles)"},
        "degenerate_fraction": {"value": float(flat.mean()), "note": "fraction of random lines of the rig whose "
                                f"interpretation planes are within {MIN_PLANE_ANGLE_DEG} deg"},
    })


if __name__ == "__main__":
    main()
