"""Image noise and blur sweeps (:func:`study.experiments.render.noise_sweep`): how corner error in rendered
images turns into calibration error. Writes results/tables/render_noise_sweep.csv and render values;
scripts/fig_render_noise_sweep.py draws the figure from the table."""
import argparse

from study.experiments.render import noise_sweep
from study.io import write_csv
from study.output.values import write_values


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default="scenes/calibration_c1.toml")
    ap.add_argument("--noise", default="0,5,10,20,40", help="noise sigmas, grey levels of 255")
    ap.add_argument("--blur", default="0,1,2", help="blur sigmas, px")
    ap.add_argument("--draws", type=int, default=2, help="noise draws per condition")
    ap.add_argument("--seed", type=int, default=20060505)
    args = ap.parse_args()
    df, values = noise_sweep(args.spec, [float(x) for x in args.noise.split(",")],
                             [float(x) for x in args.blur.split(",")], args.draws, args.seed)
    write_csv("results/tables/render_noise_sweep.csv", df)
    write_values("render", values)


if __name__ == "__main__":
    main()
