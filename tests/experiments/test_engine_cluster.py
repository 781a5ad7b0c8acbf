"""Scale-out through ``STUDY_SCHEDULER`` (study.experiments.engine): a dask cluster started from the command line
on this machine's loopback (``dask scheduler`` and two ``dask worker`` processes, the scheduler's port chosen free
by the system and read from its scheduler file) runs a study's sweep, and the table has the bytes of the serial run.

The independent truth is the serial, in-process run of the same study; the workers' own task counters show that the
sweep ran on them. The cluster is torn down after the test, also when it fails.
"""
from __future__ import annotations

import io
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from study.experiments.calibration import ROLLS, roll_table
from study.experiments.engine import ENV_SCHEDULER, Engine
from study.world.specs import load_spec

DASK = Path(sys.executable).with_name("dask")
START_TIMEOUT_S = 120.0  # a bound on a busy machine, not a wait: the test polls the cluster's state


def _stop(procs: list[subprocess.Popen]) -> None:
    for p in procs:
        if p.poll() is None:
            p.terminate()
    for p in procs:
        try:
            p.wait(timeout=20)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


@pytest.fixture
def loopback_cluster(tmp_path):
    """``(address, client)`` of a scheduler and two single-threaded worker processes on 127.0.0.1."""
    if not DASK.is_file():
        pytest.skip(f"no dask command next to {sys.executable}")
    from distributed import Client

    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
    env.pop(ENV_SCHEDULER, None)
    sched_file = tmp_path / "scheduler.json"
    logs = []
    procs: list[subprocess.Popen] = []

    def start(name: str, args: list[str]) -> None:
        log = open(tmp_path / f"{name}.log", "wb")
        logs.append(log)
        procs.append(subprocess.Popen([str(DASK), *args], stdout=log, stderr=subprocess.STDOUT, env=env,
                                      cwd=tmp_path))

    client = None
    try:
        start("scheduler", ["scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                            "--scheduler-file", str(sched_file)])
        deadline = time.monotonic() + START_TIMEOUT_S
        address = None
        while address is None:  # the scheduler writes its file once it listens
            if procs[0].poll() is not None:
                raise AssertionError("dask scheduler exited: " + (tmp_path / "scheduler.log").read_text()[-2000:])
            if time.monotonic() > deadline:
                raise AssertionError("dask scheduler did not start: " + (tmp_path / "scheduler.log").read_text()[-2000:])
            try:
                address = json.loads(sched_file.read_text())["address"]
            except (FileNotFoundError, json.JSONDecodeError, KeyError):
                time.sleep(0.1)
        assert address.startswith("tcp://127.0.0.1:")
        for i in range(2):
            start(f"worker{i}", ["worker", address, "--host", "127.0.0.1", "--nthreads", "1", "--nworkers", "1",
                                 "--no-nanny", "--no-dashboard", "--local-directory", str(tmp_path / f"w{i}"),
                                 "--name", f"w{i}"])
        client = Client(address, set_as_default=False, timeout=START_TIMEOUT_S)
        client.wait_for_workers(2, timeout=START_TIMEOUT_S)  # by the scheduler's state, not by a sleep
        yield address, client
    finally:
        if client is not None:
            client.close()
        _stop(procs[1:])
        _stop(procs[:1])
        for log in logs:
            log.close()


def test_a_sweep_through_study_scheduler_gives_the_serial_bytes(loopback_cluster, monkeypatch):
    """The calibration roll study (one task per roll range, results/tables/calibration_roll.csv) on the cluster
    named by ``STUDY_SCHEDULER`` and serially in this process: the CSV bytes are identical, and every task ran
    on the cluster's two workers."""
    address, client = loopback_cluster
    seq = load_spec("scenes/calibration_c1.toml")
    monkeypatch.delenv(ENV_SCHEDULER, raising=False)
    serial = roll_table(seq, engine=Engine(workers=1, progress=False)).to_csv(index=False, float_format="%.6g")

    before = sum(client.run(lambda dask_worker: dask_worker.state.executed_count).values())
    monkeypatch.setenv(ENV_SCHEDULER, address)
    with Engine(progress=False) as eng:  # the address from the environment, as make reproduce passes it
        assert eng.distributed and eng.scheduler == address
        assert eng.describe() == f"dask scheduler {address}"
        cluster = roll_table(seq, engine=eng).to_csv(index=False, float_format="%.6g")
    ran = client.run(lambda dask_worker: dask_worker.state.executed_count)
    assert len(ran) == 2
    assert sum(ran.values()) - before == len(ROLLS)  # one dask task per roll range (chunksize 1), all on the workers
    assert cluster.encode() == serial.encode()
    table = pd.read_csv(io.StringIO(cluster))
    assert sorted(set(table.roll_range_deg)) == sorted(ROLLS) and len(table) >= len(ROLLS)
