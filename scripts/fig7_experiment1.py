"""Fig. 7 (a)-(d) of Experiment 1: trajectory, Euler angles desired and reached, estimated direction
components, distances in Cartesian and image space."""
import argparse


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--table", default="results/tables/exp1_trajectory.csv")
    p.add_argument("--out-dir", default="results/figures")
    a = p.parse_args()
    import matplotlib.pyplot as plt
    import numpy as np
    import pandas as pd

    from study.experiment_figures import trajectory_3d, unwrap_deg
    from study.experiments import load_experiment
    from study.figures import save_figure

    df = pd.read_csv(a.table)
    spec = load_experiment(1)
    target = spec.scene.object_center
    # (a) trajectory
    fig = plt.figure(figsize=(5.2, 4.4))
    ax = fig.add_subplot(projection="3d")
    const = df[df.phase == "constant"]
    trajectory_3d(ax, df, target, "tool end point", color="C0")
    ax.plot(const.x_mm, const.y_mm, const.z_mm, "o", ms=4, mfc="none", color="C3", label="constant steps (42)")
    ax.legend(fontsize=7)
    ax.set_title(f"Fig. 7(a) trajectory in W_r ({len(df) - 1} steps; * = object centre)", fontsize=8)
    save_figure(fig, f"{a.out_dir}/fig7a_trajectory")
    # (b) Euler angles
    fig, axes = plt.subplots(3, 1, figsize=(5.2, 5.0), sharex=True)
    for ax, k in zip(axes, ("roll", "pitch", "yaw")):
        reached = unwrap_deg(df[f"{k}_deg"])
        des = unwrap_deg(df[f"desired_{k}_deg"])
        est = unwrap_deg(df[f"est_desired_{k}_deg"])
        # keep the three on the same branch as the reached angle
        des += 360.0 * np.round((reached[-1] - des[-1]) / 360.0)
        est += 360.0 * np.round((reached[-1] - est[-1]) / 360.0)
        ax.plot(df.step, reached, ".-", label="reached (true)")
        ax.plot(df.step, est, "--", label="desired, estimated 1R_r^-1 1R_ed")
        ax.plot(df.step, des, ":", color="k", label="desired, true")
        ax.set_ylabel(f"{k} (deg)")
    axes[0].legend(fontsize=7)
    axes[-1].set_xlabel("control step")
    axes[0].set_title("Fig. 7(b) Euler angles of the end effector in W_r (R = Rz Ry Rx)", fontsize=8)
    save_figure(fig, f"{a.out_dir}/fig7b_euler")
    # (c) estimated direction components
    fig, ax = plt.subplots(figsize=(5.2, 3.4))
    for i, k in enumerate("xyz"):
        ax.plot(df.step, df[f"est_dir_{k}"], ".-", color=f"C{i}", label=f"estimated {k}")
        ax.plot(df.step, df[f"true_dir_{k}"], ":", color=f"C{i}", label=f"true {k}")
    ax.set_xlabel("control step")
    ax.set_ylabel("component of (1R_r)^-1 1P'_oe")
    ax.legend(fontsize=7, ncol=3)
    ax.set_title("Fig. 7(c) direction from the end effector to the object, in W_r", fontsize=8)
    save_figure(fig, f"{a.out_dir}/fig7c_direction")
    # (d) distances
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(5.2, 5.0), sharex=True)
    ax1.plot(df.step, df.true_distance_mm, "k-", label="true")
    ax1.plot(df.step, df.est_distance_mm, "o-", ms=3, label="cross ratio (43), filtered")
    ax1.plot(df.step, df.raw_distance_mm, "x", ms=4, label="cross ratio, fused raw")
    ax1.set_ylabel("tool-object distance (mm)")
    ax1.legend(fontsize=7)
    ax2.plot(df.step, df.image_distance_c1_px, ".-", label="camera C1 (r_de1)")
    ax2.plot(df.step, df.image_distance_c2_px, ".-", label="camera C2 (r_de2)")
    ax2.set_ylabel("image distance (px)")
    ax2.set_xlabel("control step")
    ax2.legend(fontsize=7)
    ax1.set_title("Fig. 7(d) distances in Cartesian and image space", fontsize=8)
    save_figure(fig, f"{a.out_dir}/fig7d_distances")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
