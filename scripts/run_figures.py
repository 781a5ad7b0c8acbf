"""Run several figure scripts in two long-lived worker processes (``make figures``).

Each figure script is a thin ``main()`` that reads cached tables; started one process each, most of their
time is spent importing matplotlib and pandas. This runner imports them once per worker and executes the
scripts with :func:`runpy.run_path`, resetting matplotlib's state before each so a figure's bytes are the
same as from a standalone run. Exit status: the number of scripts that failed (0 = all written).
"""
from __future__ import annotations

import runpy
import sys
from concurrent.futures import ProcessPoolExecutor


def _init() -> None:
    global _BASE
    import matplotlib

    import study.output.figures  # noqa: F401  (sets the Agg backend and the house rcParams)

    _BASE = dict(matplotlib.rcParams)


def _run(script: str) -> tuple[str, str]:
    import matplotlib
    import matplotlib.pyplot as plt

    plt.close("all")
    matplotlib.rcParams.update(_BASE)
    sys.argv = [script]  # the scripts parse their own (empty) command line
    try:
        runpy.run_path(script, run_name="__main__")
    except SystemExit as exc:
        if exc.code not in (None, 0):
            return script, f"exit status {exc.code}"
    except Exception as exc:  # report and go on: make reruns what is missing
        return script, f"{exc.__class__.__name__}: {exc}"
    return script, ""


def main(argv: list[str]) -> int:
    scripts = list(dict.fromkeys(argv))
    if not scripts:
        return 0
    failed = 0
    with ProcessPoolExecutor(max_workers=min(2, len(scripts)), initializer=_init) as pool:
        for script, err in pool.map(_run, scripts):
            print(f"figure: {script}" + (f" FAILED ({err})" if err else ""), flush=True)
            failed += bool(err)
    return failed


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
