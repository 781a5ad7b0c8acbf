#!/usr/bin/env python3
"""Fig. 5 (configuration of the visual control), redrawn from scenes/experiment1.toml."""
from __future__ import annotations

import argparse


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--spec", default="scenes/experiment1.toml")
    ap.add_argument("--out", default="results/figures/fig5_configuration")
    args = ap.parse_args(argv)
    from study.figures import save_figure
    from study.schematics import experiment_from_toml, fig5_configuration

    s = experiment_from_toml(args.spec)
    fig = fig5_configuration(s["cameras"], s["object"], s["tool"], s["ee_position"], s["ee_R"],
                             title=f"Experiment 1 set-up ({args.spec}, seed {s['seed']}): start pose")
    save_figure(fig, args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
