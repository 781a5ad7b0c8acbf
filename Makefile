# Reproduction of Xu, Li, Shen, Tan (TSMC-B 2006) in simulation.
#   make reproduce   set up (venv, system libraries) and regenerate everything under results/ and paper/
#   make test        set up and run the test suite (the CI command)
#   make bench       benchmark tables under results/bench/
#   make figures     redraw figures from the cached tables
#   make references  regenerate the CI accuracy references under results/reference/
# Results are file targets: only what changed since the last run (a script, a module it imports, a scene
# spec it names) is rerun. Each study adds its targets in mk/*.mk; a rule's module prerequisites come from
# the script's import closure, generated into mk/deps.mk by mk/deps.py ($(call py,scripts/NAME.py) is the
# script and every study module and scene spec it depends on).
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
export PYOPENGL_PLATFORM ?= egl
export MPLBACKEND := Agg
export PYTHONHASHSEED := 0

RESULTS :=
FIGURES :=
BENCH :=

.PHONY: reproduce test bench figures setup sysdeps results report references clean-results
.DEFAULT_GOAL := reproduce

$(STAMP): pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	@$(PY) -m pip install -q --disable-pip-version-check -e '.[test]' 2>&1 | grep -Ev '^(WARNING|  )' || true
	@$(PY) -c "import study, pyrender, pandas" && touch $@

sysdeps:
	@bash scripts/check_sysdeps.sh

setup: sysdeps $(STAMP)

# the generated module dependencies: rebuilt (and make restarted) whenever a Python file changes
PY_SOURCES := $(sort $(wildcard study/*.py study/*/*.py scripts/*.py))
mk/deps.mk: mk/deps.py $(PY_SOURCES)
	@$(PYTHON) mk/deps.py $@
include mk/deps.mk
py = $(1) $(DEPS_$(1))

include $(filter-out mk/deps.mk,$(sort $(wildcard mk/*.mk)))

results: setup $(RESULTS) $(FIGURES)

# make reproduce, in three steps (each a no-op for what is up to date):
# 1. the studies: every table, values file and CI reference, JOBS at a time (default: one per core). Scripts of
#    one area share results/values/AREA.json under a lock (study.output.values). The Monte-Carlo sweeps run
#    on SWEEP_WORKERS worker processes each (study.experiments.engine; STUDY_SCHEDULER for a dask cluster).
#    Default: STUDY_WORKERS if set, else 1 (in-process): make's JOBS already fill the cores, more workers only
#    oversubscribe them, and a task costs ~30 % more CPU in a dask worker than in-process (README, "Speed and
#    scale"; on the 2-core machine: 137 s with 1, 180 s with 2). With more cores than studies, raise it.
# 2. the figures, in two worker processes that import matplotlib once (make figures);
# 3. the report, and a last make pass that only confirms that nothing is left.
# The bytes do not depend on JOBS, SWEEP_WORKERS or the scheduler.
JOBS ?= $(shell nproc 2>/dev/null || echo 2)
SWEEP_WORKERS ?= $(or $(STUDY_WORKERS),1)
# the two longest studies first, so that they start at once and the short ones fill the other job slots
LONG_STUDIES := results/tables/calibration_accuracy.csv results/tables/robustness.csv
STUDIES = $(LONG_STUDIES) $(filter-out $(FIGURES) $(LONG_STUDIES),$(RESULTS)) $(wildcard results/reference/*.json)

reproduce: setup
	@start=$$(date +%s); \
	STUDY_WORKERS=$(SWEEP_WORKERS) $(MAKE) --no-print-directory -j$(JOBS) --output-sync=line studies && \
	$(MAKE) --no-print-directory figures && \
	$(MAKE) --no-print-directory results report && \
	echo "reproduce: done in $$(( $$(date +%s) - start )) s"

.PHONY: studies
studies: $(STUDIES)

# Tables first (a no-op when they are cached). Then the figure scripts make finds out of date run in two worker
# processes that import matplotlib once (scripts/run_figures.py; no figure script writes values or any other
# shared file); the last make call only confirms that nothing is left.
figures: setup
	@$(MAKE) -s --no-print-directory $(filter results/tables/%,$(RESULTS))
	@$(PY) scripts/run_figures.py $$($(MAKE) -n --no-print-directory $(FIGURES) 2>/dev/null | grep -o 'scripts/[A-Za-z0-9_]*\.py')
	@set -o pipefail; $(MAKE) --no-print-directory $(FIGURES) | { grep -v ' is up to date\.$$' || true; }

test: setup
	$(PY) -m pytest -q

bench: setup $(BENCH)

# Regenerate the committed CI accuracy references (results/reference/*.json) after an intended change of
# results; tests/test_reference_*.py compare a reduced rerun with them.
references: setup
	@for s in scripts/reference_*.py; do echo "reference: $$s"; $(PY) $$s || exit 1; done

clean-results:
	rm -rf results/tables results/figures results/bench results/cache
