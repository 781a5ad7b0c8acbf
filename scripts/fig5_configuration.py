#!/usr/bin/env python3
"""Fig. 5 (configuration of the visual control), redrawn from scenes/experiment1.toml."""
from __future__ import annotations

import argparse


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--spec", default="scenes/experiment1.toml")
    ap.add_argument("--out", default="results/figures/fig5_configuration")
    args = ap.parse_args(argv)
    from study.world.specs import load_spec
    from study.output.figures import save_figure
    from study.output.schematics import experiment_cameras, fig5_configuration

    spec = load_spec(args.spec)
    sc, H = spec.scene, spec.start_H
    tool = sc.tool_corners(H) if sc.tool_kind == "rectangle" else None
    fig = fig5_configuration(experiment_cameras(spec), sc.object_corners, tool, H[:3, 3], H[:3, :3],
                             bar=None if tool is not None else sc.bar_ends(H),
                             title=f"Experiment {spec.number} set-up ({args.spec}, seed {spec.seed}): start pose")
    save_figure(fig, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
