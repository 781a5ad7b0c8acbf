"""Fig. 6: rendered scenes of Experiment 1 at the start and at the end (both cameras), from the logged poses."""
import argparse
import os


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--table", default="results/tables/exp1_trajectory.csv")
    p.add_argument("--out", default="results/figures/fig6_scenes")
    a = p.parse_args()
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
    import pandas as pd

    from study.experiment_figures import pose_at, render_scene, scenes_figure
    from study.experiments import load_experiment
    from study.figures import save_figure

    df = pd.read_csv(a.table)
    spec = load_experiment(1)
    imgs = [render_scene(spec, pose_at(df, 0)), render_scene(spec, pose_at(df, len(df) - 1))]
    fig = scenes_figure(imgs, ["(a) start", f"(b) end, step {int(df.step.iloc[-1])}"])
    save_figure(fig, a.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
