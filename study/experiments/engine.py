"""Sweeps as deterministic maps of seeded tasks, on dask.distributed or serially in this process.

A Monte-Carlo study is a list of *tasks* (small picklable values: a cell's parameters and its seed or seeds)
and a *task function*, a module-level function of one task whose result depends on the task alone (every
random draw comes from a seed carried by the task). :meth:`Engine.map` returns ``[fn(t) for t in tasks]`` in
task order, whatever the number of workers, so a table built from the results has the same bytes on one
core, on two, or on a cluster:

.. code-block:: python

    from study.experiments.engine import Engine

    def one_run(task):                     # module level: the workers import it by name
        cell, seed = task
        return simulate(cell, np.random.default_rng(seed))

    with Engine(workers=None) as eng:      # None: STUDY_WORKERS, else one worker per core of this machine
        rows = eng.map(one_run, [(c, s) for c in cells for s in seeds], desc="my sweep")

Where the work runs:

* ``workers=1`` (or a single chunk of work): serially in this process; dask is not even imported. This is
  the path of the tests and of machines with one core.
* ``workers=n > 1``: a :class:`distributed.LocalCluster` of ``n`` single-threaded worker processes (dask's
  nanny sets ``OMP_NUM_THREADS=1``, so a worker's BLAS is single-threaded too), started on the first map that
  needs it and closed with the engine.
* ``scheduler="tcp://host:8786"`` (or the environment variable :data:`ENV_SCHEDULER`, ``STUDY_SCHEDULER``):
  an existing dask cluster (``dask scheduler`` / ``dask worker ADDRESS`` on machines that have this package
  installed, same versions); ``workers`` is then ignored.

Consecutive tasks are grouped into chunks (about 8 per worker, at most ``max_chunk`` tasks each) so that a
dask task is long enough to pay for its scheduling; chunking does not change any result. A progress bar
(tqdm, on stderr) counts finished tasks when stderr is a terminal (``progress=True`` forces it).

Scripts get ``--workers N`` and ``--scheduler ADDRESS`` from :func:`add_engine_arguments` and build the
engine with :func:`engine_from_args`. The local workers are spawned processes that import the main script
as a module: its work must sit under ``if __name__ == "__main__":`` (as every ``scripts/*.py`` does).

To move a sweep onto the engine: make its unit of work a module-level function of one picklable task that
carries its own seed(s) (a cell of a table, or one seeded run), build the task list in the table's row order,
call ``engine.map`` once for all of them (better balance than one map per cell), and assemble the table from
the results in that order; give the study function an ``engine: Engine | None = None`` parameter (``None``:
serial) and its script :func:`add_engine_arguments`. :mod:`study.experiments.calibration` (one task per cell)
and :mod:`study.experiments.robustness` (one task per run) are the two patterns. Environment: :data:`ENV_WORKERS` (``STUDY_WORKERS``) sets the default
worker count (``make reproduce`` runs its studies concurrently and gives each a share of the cores).
"""
from __future__ import annotations

import argparse
import logging
import math
import os
import sys
from typing import Any, Callable, Iterable, Sequence

from study.errors import InputError

ENV_SCHEDULER = "STUDY_SCHEDULER"
ENV_WORKERS = "STUDY_WORKERS"


def machine_cores() -> int:
    """Cores this process may run on (the affinity mask where the OS has one)."""
    try:
        return max(len(os.sched_getaffinity(0)), 1)
    except AttributeError:  # pragma: no cover (macOS, Windows)
        return max(os.cpu_count() or 1, 1)


def default_workers() -> int:
    """``STUDY_WORKERS`` if set (a positive integer), else :func:`machine_cores`."""
    env = os.environ.get(ENV_WORKERS, "").strip()
    if not env:
        return machine_cores()
    if not env.isdigit() or int(env) < 1:
        raise InputError(f"{ENV_WORKERS}={env!r}: expected a positive integer (number of worker processes)")
    return int(env)


def _run_chunk(fn: Callable[[Any], Any], chunk: Sequence[Any]) -> list:
    return [fn(t) for t in chunk]


def chunked(tasks: Sequence[Any], n_chunks: int, max_chunk: int) -> list[list[Any]]:
    """``tasks`` cut into consecutive chunks: about ``n_chunks`` of them, none longer than ``max_chunk``."""
    n = len(tasks)
    if n == 0:
        return []
    size = max(1, min(max_chunk, math.ceil(n / max(n_chunks, 1))))
    return [list(tasks[i:i + size]) for i in range(0, n, size)]


class Engine:
    """A deterministic map of seeded tasks (module doc). Use as a context manager, or call :meth:`close`.

    Parameters
    ----------
    workers : int, optional
        Worker processes of the local cluster; 1 runs serially in this process. Default
        :func:`default_workers`.
    scheduler : str, optional
        Address of an existing dask scheduler (default: ``$STUDY_SCHEDULER``, else a local cluster).
    progress : bool, optional
        Show a progress bar on stderr; default: when stderr is a terminal.
    max_chunk : int
        Most tasks per dask task.
    """

    def __init__(self, workers: int | None = None, scheduler: str | None = None, progress: bool | None = None,
                 max_chunk: int = 64) -> None:
        if workers is not None and (not isinstance(workers, int) or workers < 1):
            raise InputError(f"workers: expected a positive integer, got {workers!r}")
        self.scheduler = scheduler or os.environ.get(ENV_SCHEDULER, "").strip() or None
        self.workers = default_workers() if workers is None else workers
        self.progress = progress
        self.max_chunk = max_chunk
        self._client = None
        self._cluster = None

    # ------------------------------------------------------------------------------------------ lifecycle
    def __enter__(self) -> "Engine":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Close the client and the local cluster, if they were started."""
        if self._client is not None:
            self._client.close()
            self._client = None
        if self._cluster is not None:
            self._cluster.close()
            self._cluster = None

    @property
    def distributed(self) -> bool:
        """Whether maps run on dask (a scheduler address, or more than one worker)."""
        return self.scheduler is not None or self.workers > 1

    def describe(self) -> str:
        """One line for logs: where the tasks run."""
        if self.scheduler is not None:
            return f"dask scheduler {self.scheduler}"
        return f"{self.workers} local worker process{'es' if self.workers > 1 else ''}" if self.workers > 1 \
            else "serial, in-process"

    def _get_client(self):
        if self._client is None:
            from distributed import Client, LocalCluster

            if self.scheduler is not None:
                self._client = Client(self.scheduler, set_as_default=False)
            else:
                # no dashboard; the scheduler's small HTTP server (health routes) on a free port, not 8787
                self._cluster = LocalCluster(n_workers=self.workers, threads_per_worker=1, processes=True,
                                             dashboard_address=None, silence_logs=logging.ERROR,
                                             scheduler_kwargs={"dashboard": False, "dashboard_address": ":0"})
                self._client = Client(self._cluster, set_as_default=False)
        return self._client

    def _n_slots(self) -> int:
        if self.scheduler is None:
            return self.workers
        info = self._get_client().scheduler_info()
        return max(sum(w.get("nthreads", 1) for w in info.get("workers", {}).values()), 1)

    # ------------------------------------------------------------------------------------------------ map
    def map(self, fn: Callable[[Any], Any], tasks: Iterable[Any], desc: str | None = None,
            chunksize: int | None = None) -> list:
        """``[fn(t) for t in tasks]``, in task order, computed serially or on the cluster (module doc).

        ``fn`` must be importable by name (a module-level function or a :func:`functools.partial` of one)
        and its result must depend on the task alone. An exception raised by ``fn`` is raised here.
        ``chunksize``: tasks per dask task (default: about 8 chunks per worker, at most ``max_chunk``); 1 for
        tasks of a second or more, so that the last ones spread over the workers.
        """
        tasks = list(tasks)
        show = sys.stderr.isatty() if self.progress is None else self.progress
        bar = None
        if show and tasks:
            from tqdm import tqdm

            bar = tqdm(total=len(tasks), desc=desc, file=sys.stderr, unit="task", leave=False,
                       mininterval=0.5, dynamic_ncols=True)
        try:
            if not self.distributed or len(tasks) <= 1:
                out = []
                for t in tasks:
                    out.append(fn(t))
                    if bar is not None:
                        bar.update(1)
                return out
            client = self._get_client()
            chunks = (chunked(tasks, 8 * self._n_slots(), self.max_chunk) if chunksize is None
                      else chunked(tasks, len(tasks), chunksize))
            futures = client.map(_run_chunk, [fn] * len(chunks), chunks, pure=False)
            if bar is not None:
                from distributed import as_completed

                sizes = {f.key: len(c) for f, c in zip(futures, chunks)}
                for f in as_completed(futures):
                    bar.update(sizes[f.key])
            results = client.gather(futures)
            return [r for chunk in results for r in chunk]
        finally:
            if bar is not None:
                bar.close()


def add_engine_arguments(parser: argparse.ArgumentParser) -> None:
    """``--workers N`` and ``--scheduler ADDRESS`` (see the module doc)."""
    g = parser.add_argument_group("sweep engine (dask.distributed)")
    g.add_argument("--workers", type=int, default=None, metavar="N",
                   help=f"worker processes of the local cluster; 1 = serial in this process "
                        f"(default: ${ENV_WORKERS}, else one per core)")
    g.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help=f"address of an existing dask scheduler, e.g. tcp://host:8786 (default: ${ENV_SCHEDULER}, "
                        f"else a local cluster)")


def engine_from_args(args: argparse.Namespace) -> Engine:
    """The :class:`Engine` of ``--workers`` / ``--scheduler`` (:func:`add_engine_arguments`)."""
    if args.workers is not None and args.workers < 1:
        raise InputError(f"--workers: expected a positive integer, got {args.workers}")
    return Engine(workers=args.workers, scheduler=args.scheduler)


__all__ = ["ENV_SCHEDULER", "ENV_WORKERS", "Engine", "add_engine_arguments", "chunked", "default_workers",
           "engine_from_args", "machine_cores"]
