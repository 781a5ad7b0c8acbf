"""Example renders of scenes/render_rig.toml in cameras C1 and C2 with the detected features overlaid
(:func:`study.output.render_figures.examples_figure`): results/figures/render_examples.{png,pdf}."""
import argparse

from study.output.figures import save_figure
from study.output.render_figures import examples_figure
from study.world.specs import load_spec


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rig-spec", default="scenes/render_rig.toml")
    args = ap.parse_args()
    save_figure(examples_figure(load_spec(args.rig_spec)), "results/figures/render_examples")


if __name__ == "__main__":
    main()
