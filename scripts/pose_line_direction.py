#!/usr/bin/env python
"""Line-direction error (deg) of Sec. IV-B against pixel noise and the interpretation-plane angle.

Writes results/tables/pose_line_direction_noise.csv, results/tables/pose_line_direction_plane_angle.csv,
results/figures/pose_line_direction.{png,pdf} and pose values (results/values/pose.json).
"""
import argparse

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default="scenes/pose_two_cameras.toml")
    ap.add_argument("--trials", type=int, default=100)
    ap.add_argument("--lines", type=int, default=None, help="number of sampled lines (default: the spec's)")
    args = ap.parse_args()

    import matplotlib.pyplot as plt

    from study.camera import angle_between_deg
    from study.figures import save_figure
    from study.io import write_csv
    from study.pose import MIN_PLANE_ANGLE_DEG, DegenerateGeometryError, line_direction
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

    r05 = by_noise.set_index("sigma_px").loc[0.5]
    write_values("pose", {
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

    fig, ax = plt.subplots(1, 2, figsize=(10, 3.8), constrained_layout=True)
    ax[0].loglog(by_noise.sigma_px, by_noise.median_deg, "o-", label="median (MC)")
    ax[0].loglog(by_noise.sigma_px, by_noise.rms_deg, "s-", label="RMS (MC)")
    ax[0].loglog(by_noise.sigma_px, by_noise.predicted_rms_deg, "k--", label="RMS, first order (51)+(57)")
    ax[0].set_xlabel("pixel noise sigma (px)")
    ax[0].set_ylabel("line-direction error (deg)")
    ax[0].set_title(f"{int(by_noise.n_lines[0])} lines, plane angle > {MIN_PLANE_ANGLE_DEG} deg")
    ax[0].legend(fontsize=7)
    for s, g in by_angle.groupby("sigma_px"):
        mid = np.sqrt(np.maximum(g.plane_angle_lo_deg, 0.25) * g.plane_angle_hi_deg)
        line, = ax[1].loglog(mid, g.median_deg, "o-", label=f"{s:g} px")
        ax[1].loglog(mid, g.predicted_rms_deg, "--", color=line.get_color(), lw=0.8)
    ax[1].axvline(MIN_PLANE_ANGLE_DEG, color="grey", lw=0.8)
    ax[1].set_xlabel("angle between the interpretation planes (deg)")
    ax[1].set_ylabel("median error (deg); dashed: first-order RMS")
    ax[1].legend(fontsize=7, title="sigma")
    save_figure(fig, "results/figures/pose_line_direction")


if __name__ == "__main__":
    main()
