"""study.output.values: concurrent writers of one area keep each other's ids (make -j runs them together)."""
import json
import multiprocessing as mp

from study.output.values import read_values, write_values


def _writer(args):
    directory, w = args
    for i in range(15):
        write_values("area", {f"w{w}_{i}": {"value": i, "note": f"writer {w}"}}, directory=directory)


def test_concurrent_writers_lose_nothing(tmp_path):
    with mp.get_context("fork").Pool(4) as pool:
        pool.map(_writer, [(tmp_path, w) for w in range(4)])
    got = json.loads((tmp_path / "area.json").read_text())
    assert sorted(got) == sorted(f"w{w}_{i}" for w in range(4) for i in range(15))
    assert list(got) == sorted(got)  # sorted ids: the bytes do not depend on the writers' order
    assert read_values(tmp_path)["area:w3_14"] == {"value": 14, "note": "writer 3"}
