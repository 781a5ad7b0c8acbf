"""Fig. 8 (a)-(c) of Experiment 2: trajectories of both methods, tool directions in the robot frame,
estimated distances."""
import argparse


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--table", default="results/tables/exp2_trajectory.csv")
    p.add_argument("--out-dir", default="results/figures")
    a = p.parse_args()
    import matplotlib.pyplot as plt
    import pandas as pd

    from study.experiment_figures import METHOD_LABEL, trajectory_3d
    from study.experiments import load_experiment
    from study.figures import save_figure

    df = pd.read_csv(a.table)
    spec = load_experiment(2)
    target = spec.scene.object_center
    methods = [("pose_based", "C0"), ("position_based", "C1")]
    fig = plt.figure(figsize=(5.2, 4.4))
    ax = fig.add_subplot(projection="3d")
    for m, c in methods:
        trajectory_3d(ax, df[df.method == m], target, METHOD_LABEL[m], color=c)
    ax.legend(fontsize=7)
    ax.set_title("Fig. 8(a) trajectories of the tool tip in W_r (* = object centre)", fontsize=8)
    save_figure(fig, f"{a.out_dir}/fig8a_trajectories")
    fig, axes = plt.subplots(3, 1, figsize=(5.2, 5.0), sharex=True)
    des = spec.scene.desired_R[:, 2]
    for i, (ax, k) in enumerate(zip(axes, "xyz")):
        for m, c in methods:
            d = df[df.method == m]
            ax.plot(d.step, d[f"tool_dir_{k}"], ".-", color=c, label=METHOD_LABEL[m])
        ax.axhline(des[i], color="k", ls=":", label="desired (-normal)")
        ax.set_ylabel(f"a_{k}")
    axes[0].legend(fontsize=7)
    axes[-1].set_xlabel("control step")
    axes[0].set_title("Fig. 8(b) tool direction (true) in the robot frame", fontsize=8)
    save_figure(fig, f"{a.out_dir}/fig8b_tool_directions")
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(5.2, 5.0), sharex=True)
    for m, c in methods:
        d = df[df.method == m]
        lab = "cross ratio, filtered" if m == "pose_based" else "stereo triangulation"
        ax1.plot(d.step, d.est_distance_mm, "o-", ms=3, color=c, label=f"{METHOD_LABEL[m]}: {lab}")
        ax1.plot(d.step, d.true_distance_mm, ":", color=c, label=f"{METHOD_LABEL[m]}: true")
        ax2.semilogy(d.step, (d.est_distance_mm - d.true_distance_mm).abs().clip(lower=1e-3), ".-", color=c,
                     label=METHOD_LABEL[m])
    ax1.set_ylabel("distance (mm)")
    ax1.legend(fontsize=6)
    ax2.set_ylabel("|estimated - true| (mm)")
    ax2.set_xlabel("control step")
    ax2.legend(fontsize=7)
    ax1.set_title("Fig. 8(c) estimated tool-object distances", fontsize=8)
    save_figure(fig, f"{a.out_dir}/fig8c_distances")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
