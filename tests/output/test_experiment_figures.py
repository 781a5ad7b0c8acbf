"""Figs. 7 and 8 as the report names them, whole control steps on their axes, and Fig. 8(c)'s true distance
visible under the estimates (from the committed trajectory tables)."""
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def figures():
    from study.experiments.visual_control import load_experiment
    from study.output.experiment_figures import fig7_figures, fig8_figures
    from study.output.figures import plt

    figs = {}
    figs.update(fig7_figures(pd.read_csv(ROOT / "results/tables/exp1_trajectory.csv"), load_experiment(1)))
    figs.update(fig8_figures(pd.read_csv(ROOT / "results/tables/exp2_trajectory.csv"), load_experiment(2)))
    yield figs
    for f in figs.values():
        plt.close(f)


def test_the_stems_are_the_reports_panel_names(figures):
    from study.output.report import panel_name

    assert sorted(figures) == ["fig7a_trajectory", "fig7b_euler", "fig7c_direction", "fig7d_distances",
                               "fig8a_trajectories", "fig8b_tool_directions", "fig8c_distances"]
    assert [panel_name(int(s[3]), s) for s in sorted(figures)] == [
        "Fig. 7(a)", "Fig. 7(b)", "Fig. 7(c)", "Fig. 7(d)", "Fig. 8(a)", "Fig. 8(b)", "Fig. 8(c)"]
    assert panel_name(6, "fig6_scenes") == "Fig. 6"
    for stem, fig in figures.items():  # each panel's own title says which panel it is
        titles = [ax.get_title() for ax in fig.axes] + [fig._suptitle.get_text() if fig._suptitle else ""]
        assert any(t.startswith(panel_name(int(stem[3]), stem)) for t in titles), stem


def test_control_steps_are_whole_numbers(figures):
    for stem, fig in figures.items():
        fig.canvas.draw()
        steps = [ax for ax in fig.axes if ax.get_xlabel() == "control step" or
                 any(a is ax for g in [ax.get_shared_x_axes().get_siblings(ax)] for a in g
                     if a.get_xlabel() == "control step")]
        assert steps, stem
        for ax in steps:
            ticks = [t for t in ax.get_xticks() if ax.get_xlim()[0] <= t <= ax.get_xlim()[1]]
            assert ticks and np.allclose(ticks, np.round(ticks)), (stem, ticks)


def test_fig8c_true_distance_is_drawn_under_and_wider_than_the_estimates(figures):
    ax = figures["fig8c_distances"].axes[0]
    true = [ln for ln in ax.get_lines() if ln.get_label().endswith(": true")]
    est = [ln for ln in ax.get_lines() if not ln.get_label().endswith(": true")]
    assert len(true) == 2 and len(est) == 2
    assert min(t.get_linewidth() for t in true) > 3 * max(e.get_linewidth() for e in est)
    assert max(t.get_zorder() for t in true) < min(e.get_zorder() for e in est)
