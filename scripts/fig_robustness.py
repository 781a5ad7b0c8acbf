"""Robustness figure: final position and orientation errors of both methods against pixel noise,
intrinsic and extrinsic calibration error (median and 10-90 % band over the seeds of each cell)."""
import argparse


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--table", default="results/tables/robustness.csv")
    p.add_argument("--out", default="results/figures/robustness")
    a = p.parse_args()
    import matplotlib.pyplot as plt
    import pandas as pd

    from study.experiment_figures import METHOD_LABEL
    from study.figures import save_figure

    df = pd.read_csv(a.table)
    df = df[df.experiment == 2]
    axes_ = [("noise", "pixel noise sigma (px)"), ("intrinsic", "intrinsic error (relative)"),
             ("extrinsic", "extrinsic error (deg; baseline: + 5 mm/deg;\npose-based: C1 misaligned from W_r)")]
    fig, axs = plt.subplots(2, 3, figsize=(10.0, 5.6))
    for j, (axis, xl) in enumerate(axes_):
        for m, c in (("pose_based", "C0"), ("position_based", "C1")):
            d = df[(df.axis == axis) & (df.method == m)].sort_values("level")
            for i, (q, unit) in enumerate((("pos", "mm"), ("ori", "deg"))):
                ax = axs[i, j]
                ax.plot(d.level, d[f"{q}_median_{unit}"], "o-", color=c, label=METHOD_LABEL[m])
                ax.fill_between(d.level, d[f"{q}_p10_{unit}"], d[f"{q}_p90_{unit}"], color=c, alpha=0.2)
                ax.set_yscale("log")
        axs[1, j].set_xlabel(xl, fontsize=8)
    axs[0, 0].set_ylabel("final position error (mm)")
    axs[1, 0].set_ylabel("final orientation error (deg)")
    axs[0, 0].legend(fontsize=7)
    n = int(df.seeds.iloc[0])
    fig.suptitle(f"Experiment 2 geometry, analytic observer, {n} seeds per point (median, 10-90 % band)", fontsize=9)
    fig.tight_layout()
    save_figure(fig, a.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
