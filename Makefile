# Reproduction of Xu, Li, Shen, Tan (TSMC-B 2006) in simulation.
#   make reproduce   set up (venv, system libraries) and regenerate everything under results/ and paper/
#   make test        set up and run the test suite (the CI command)
#   make bench       benchmark tables under results/bench/
#   make figures     redraw figures from the cached tables
# Results are file targets: only what changed since the last run (a script, a module it uses, a scene
# spec) is rerun. Each study adds its targets in mk/*.mk.
SHELL := /bin/bash
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
export PYOPENGL_PLATFORM ?= egl
export MPLBACKEND := Agg
export PYTHONHASHSEED := 0

CORE := study/__init__.py study/errors.py study/camera.py study/io.py
FIG := study/figures.py
RESULTS :=
FIGURES :=
BENCH :=

.PHONY: reproduce test bench figures setup sysdeps results report clean-results
.DEFAULT_GOAL := reproduce

$(STAMP): pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	@$(PY) -m pip install -q --disable-pip-version-check -e '.[test]' 2>&1 | grep -Ev '^(WARNING|  )' || true
	@$(PY) -c "import study, pyrender, pandas" && touch $@

sysdeps:
	@bash scripts/check_sysdeps.sh

setup: sysdeps $(STAMP)

include $(sort $(wildcard mk/*.mk))

results: setup $(RESULTS) $(FIGURES)

reproduce: setup
	@start=$$(date +%s); \
	$(MAKE) --no-print-directory results report && \
	echo "reproduce: done in $$(( $$(date +%s) - start )) s"

figures: setup $(FIGURES)

test: setup
	$(PY) -m pytest -q

bench: setup $(BENCH)

clean-results:
	rm -rf results/tables results/figures results/bench results/cache
