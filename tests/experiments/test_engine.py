"""The sweep engine (study.experiments.engine): results in task order, the same bytes with 1 and 2 workers."""
import io

import numpy as np
import pandas as pd
import pytest

from study.errors import InputError
from study.experiments.engine import ENV_SCHEDULER, ENV_WORKERS, Engine, chunked, default_workers


def _draw(task):
    """A seeded task: the result depends on the task alone."""
    k, seed = task
    return k, float(np.random.default_rng(seed).normal(size=5).sum())


def test_serial_map_is_the_list_comprehension():
    tasks = [(k, 100 + k) for k in range(7)]
    with Engine(workers=1) as eng:
        assert not eng.distributed
        assert eng.map(_draw, tasks) == [_draw(t) for t in tasks]
        assert eng.map(_draw, []) == []


def test_chunks_are_consecutive_and_cover_the_tasks():
    for n, k, m in ((0, 4, 8), (1, 4, 8), (10, 4, 8), (100, 16, 3), (7, 100, 64)):
        ch = chunked(list(range(n)), k, m)
        assert [x for c in ch for x in c] == list(range(n))
        assert all(1 <= len(c) <= m for c in ch)


def test_worker_count_from_the_environment(monkeypatch):
    monkeypatch.setenv(ENV_WORKERS, "3")
    monkeypatch.delenv(ENV_SCHEDULER, raising=False)
    assert default_workers() == 3 and Engine().workers == 3
    monkeypatch.setenv(ENV_WORKERS, "two")
    with pytest.raises(InputError, match=ENV_WORKERS):
        default_workers()
    with pytest.raises(InputError, match="workers"):
        Engine(workers=0)
    monkeypatch.setenv(ENV_SCHEDULER, "tcp://example.invalid:8786")
    eng = Engine(workers=1)
    assert eng.distributed and eng.scheduler == "tcp://example.invalid:8786"  # an existing cluster wins


def test_robustness_sweep_same_bytes_with_one_and_two_workers():
    """A reduced robustness sweep (3 cells x 3 seeds, both experiments) on 1 worker (serial, in-process)
    and on a local cluster of 2: the CSV bytes are identical."""
    from study.experiments.robustness import cells_of, run_cells
    from study.experiments.visual_control import load_experiment

    cells = cells_of(load_experiment(2), {"noise": (0.2,), "extrinsic": (1.0,)}, ("pose_based", "position_based"))[:3]
    cells += cells_of(load_experiment(1), {"noise": (0.2,)}, ("pose_based",))
    out = []
    for workers in (1, 2):
        with Engine(workers=workers, progress=False) as eng:
            rows = run_cells(cells, 3, 5000, eng)
        buf = io.StringIO()
        pd.DataFrame(rows).to_csv(buf, index=False)
        out.append(buf.getvalue().encode())
    assert out[0] == out[1]
    assert out[0].count(b"\n") == 1 + len(cells)


def test_robustness_script_runs_a_subset_of_cells(tmp_path):
    """scripts/robustness.py --experiment/--axis/--level (the documented 10,000-seed sweep, here 3 seeds): exactly
    the selected cells, the rows the library computes for them, no values written; no match and --seeds 0 exit 2."""
    import subprocess
    import sys
    from pathlib import Path

    from study.experiments.robustness import run_cells, study_cells

    root = Path(__file__).resolve().parents[2]
    out = tmp_path / "sweep.csv"
    cmd = [sys.executable, str(root / "scripts/robustness.py"), "--experiment", "2", "--axis", "noise",
           "--level", "0.2", "--seeds", "3", "--workers", "1", "--values", "", "--out", str(out)]
    r = subprocess.run(cmd, capture_output=True, text=True, cwd=root, timeout=300)
    assert r.returncode == 0, r.stderr
    got = pd.read_csv(out)
    assert list(got.method) == ["pose_based", "position_based"] and set(got.level) == {0.2}
    cells = [c for c in study_cells() if c[0].number == 2 and c[1] == "noise" and c[2] == 0.2]
    want = pd.DataFrame(run_cells(cells, 3, 5000, None))
    assert np.allclose(got.accept_frac, want.accept_frac) and np.allclose(got.pos_median_mm, want.pos_median_mm)
    for bad in (["--level", "0.3", "--out", str(tmp_path / "x.csv")], ["--seeds", "0", "--out", str(tmp_path / "x.csv")],
                ["--level", "0.2"]):  # a subset without --out would replace the study's table
        r = subprocess.run(cmd[:2] + ["--experiment", "2", "--values", ""] + bad,
                           capture_output=True, text=True, cwd=root, timeout=300)
        assert r.returncode == 2 and "Traceback" not in r.stderr and not (tmp_path / "x.csv").exists(), r.stderr
