"""The studies' shortcuts give the bits of the direct computation (issue 20: `make reproduce` faster, byte-identical),
and the robustness sweep's per-cell Monte-Carlo sizes are a prefix of the same seeded runs."""
from __future__ import annotations

import numpy as np
import pytest

from study.experiments.calibration import cell_bound, make_cell
from study.geometry.refine import cramer_rao_bound
from study.world.specs import load_spec


@pytest.mark.parametrize("model", [4, 3, 1])
@pytest.mark.parametrize("sigma", [0.0, 0.2, 0.5])
def test_cell_bound_is_the_bound_of_the_cell(model, sigma):
    # truth: cramer_rao_bound called on the cell's own poses at the cell's sigma (what the study did before)
    seq = load_spec("scenes/calibration_c1_square.toml" if model != 4 else "scenes/calibration_c1.toml")
    cell = make_cell(seq, 6, sigma, 12)
    got = cell_bound(cell, model)
    want = cramer_rao_bound(seq.camera, cell.R, cell.t, seq.a, seq.b, sigma, model=model)
    for k in ("kx", "ky", "u0", "v0"):
        assert np.array_equal(got[k], want[k]), k


def test_make_cell_shares_the_poses_of_one_geometry():
    seq = load_spec("scenes/calibration_c1.toml")
    a, b = make_cell(seq, 5, 0.1, 7), make_cell(seq, 5, 0.5, 7)
    assert a.R is b.R and not a.R.flags.writeable  # drawn once, never modified by a consumer
    # the poses are those the sampler draws from the cell's seed (the table's seeds did not move)
    R, t = seq.sample(35, np.random.default_rng([seq.seed, 5, 0]))
    assert np.array_equal(a.R.reshape(-1, 3, 3), R) and np.array_equal(a.t.reshape(-1, 3), t)
    noise = np.random.default_rng([seq.seed, 5, 0, 500]).normal(0.0, 0.5, b.uv.shape)
    assert np.array_equal(b.uv, seq.project(R, t).reshape(b.uv.shape) + noise)


def test_robustness_cell_sizes_are_prefixes_of_the_same_runs():
    from study.experiments.robustness import JUDGED_CELLS, MIN_SEEDS, cell_seeds, run_cells, study_cells

    cells = [c for c in study_cells() if c[0].number == 2 and c[1] == "noise" and c[2] == 0.1]
    mixed = run_cells(cells, [2, 3], 5000)
    assert [r["seeds"] for r in mixed] == [2, 3]
    assert mixed[0] == run_cells(cells[:1], 2, 5000)[0]
    assert mixed[1] == run_cells(cells[1:], 3, 5000)[0]
    sizes = {(c[0].number, c[1], c[2]): cell_seeds(c) for c in study_cells()}
    assert min(sizes.values()) == MIN_SEEDS >= 32  # the ledger's evidence rule
    assert {k for k, n in sizes.items() if n > MIN_SEEDS} == set(JUDGED_CELLS)
