# Intrinsic self-calibration (Sec. III), issue 2: accuracy study tables, figures, values, benchmark.
#   results/tables/calibration_accuracy.csv  sigma x n_views sweep (closed forms, ML refinement, CRB)
#   results/tables/calibration_tilt.csv      error against the views' tilt
#   results/tables/calibration_roll.csv      error against the views' roll spread (why the specs use all rolls)
#   results/tables/calibration_single_trial.csv, results/values/calibration.json  (c1_*, c2_*, min_views_*, ...)
#   results/figures/calibration_{noise,views,tilt}.{png,pdf}
#   results/bench/calibration.csv            closed-form calibrations per second (make bench)
# `make calibration-reference` regenerates the committed CI reference results/reference/calibration.json.
CAL_LIB := study/calibration.py study/refine.py study/calibration_study.py study/scenes.py study/values.py $(CORE)
CAL_SPECS := scenes/calibration_c1.toml scenes/calibration_c2.toml scenes/calibration_c1_square.toml
CAL_TABLES := results/tables/calibration_accuracy.csv results/tables/calibration_tilt.csv \
	results/tables/calibration_single_trial.csv results/values/calibration.json
CAL_FIGS := results/figures/calibration_noise.png results/figures/calibration_views.png \
	results/figures/calibration_tilt.png

RESULTS += $(CAL_TABLES) results/tables/calibration_roll.csv
FIGURES += $(CAL_FIGS) results/figures/calibration_roll.png
BENCH += results/bench/calibration.csv

$(CAL_TABLES) &: scripts/calibration_accuracy.py $(CAL_LIB) $(CAL_SPECS)
	@echo "study: calibration accuracy (about 1.5 min)"
	@nice $(PY) scripts/calibration_accuracy.py

$(CAL_FIGS) &: scripts/fig_calibration.py $(FIG) results/tables/calibration_accuracy.csv results/tables/calibration_tilt.csv
	@echo "figures: calibration"
	@$(PY) scripts/fig_calibration.py

results/tables/calibration_roll.csv: scripts/calibration_roll.py $(CAL_LIB) scenes/calibration_c1.toml
	@echo "study: calibration error against the views' roll spread"
	@nice $(PY) scripts/calibration_roll.py

results/figures/calibration_roll.png: scripts/fig_calibration_roll.py $(FIG) results/tables/calibration_roll.csv
	@echo "figures: calibration roll"
	@$(PY) scripts/fig_calibration_roll.py

results/bench/calibration.csv: scripts/bench_calibration.py study/calibration.py $(CORE) scenes/calibration_c1.toml
	@echo "bench: calibration"
	@OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1 nice $(PY) scripts/bench_calibration.py

.PHONY: calibration-reference
calibration-reference: setup
	$(PY) scripts/reference_calibration.py
