"""Fig. 9: rendered end-stage scenes of Experiment 2 with the pose-based and the position-based method."""
import argparse
import os


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--table", default="results/tables/exp2_trajectory.csv")
    p.add_argument("--out", default="results/figures/fig9_end_scenes")
    a = p.parse_args()
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
    import pandas as pd

    from study.experiment_figures import METHOD_LABEL, pose_at, render_scene, scenes_figure
    from study.experiments import load_experiment
    from study.figures import save_figure

    df = pd.read_csv(a.table)
    spec = load_experiment(2)
    imgs, titles = [], []
    for tag, m in (("(a)", "pose_based"), ("(b)", "position_based")):
        d = df[df.method == m].reset_index(drop=True)
        imgs.append(render_scene(spec, pose_at(d, len(d) - 1)))
        titles.append(f"{tag} {METHOD_LABEL[m]}, step {int(d.step.iloc[-1])}")
    save_figure(scenes_figure(imgs, titles), a.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
