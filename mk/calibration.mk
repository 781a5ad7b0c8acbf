# Intrinsic self-calibration (Sec. III): accuracy study tables, figures, values, benchmark.
#   results/tables/calibration_accuracy.csv  sigma x n_views sweep (closed forms, ML refinement, CRB)
#   results/tables/calibration_tilt.csv      error against the views' tilt
#   results/tables/calibration_roll.csv      error against the views' roll spread (why the specs use all rolls)
#   results/tables/calibration_single_trial.csv, results/values/calibration.json  (c1_*, c2_*, min_views_*, ...)
#   results/figures/calibration_{noise,views,tilt,roll}.{png,pdf}
#   results/bench/calibration.csv            refinement vs OpenCV calibrateCamera (ratios, accuracy / CRB), closed forms (make bench)
# `make calibration-reference` regenerates the committed CI reference results/reference/calibration.json.
CAL_TABLES := results/tables/calibration_accuracy.csv results/tables/calibration_tilt.csv \
	results/tables/calibration_single_trial.csv results/values/calibration.json
CAL_FIGS := results/figures/calibration_noise.png results/figures/calibration_views.png \
	results/figures/calibration_tilt.png

RESULTS += $(CAL_TABLES) results/tables/calibration_roll.csv
FIGURES += $(CAL_FIGS) results/figures/calibration_roll.png
BENCH += results/bench/calibration.csv

$(CAL_TABLES) &: $(call py,scripts/calibration_accuracy.py)
	@echo "study: calibration accuracy (about 1.5 min)"
	@nice $(RUN_PY) scripts/calibration_accuracy.py

$(CAL_FIGS) &: $(call py,scripts/fig_calibration.py) results/tables/calibration_accuracy.csv results/tables/calibration_tilt.csv
	@echo "figures: calibration"
	@$(RUN_PY) scripts/fig_calibration.py

results/tables/calibration_roll.csv: $(call py,scripts/calibration_roll.py)
	@echo "study: calibration error against the views' roll spread"
	@nice $(RUN_PY) scripts/calibration_roll.py

results/figures/calibration_roll.png: $(call py,scripts/fig_calibration_roll.py) results/tables/calibration_roll.csv
	@echo "figures: calibration roll"
	@$(RUN_PY) scripts/fig_calibration_roll.py

results/bench/calibration.csv: $(call py,scripts/bench_calibration.py)
	@echo "bench: calibration"
	@OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1 nice $(PY) scripts/bench_calibration.py

results/reference/calibration.json: $(call py,scripts/reference_calibration.py)
	@echo "reference: calibration"
	@$(RUN_PY) scripts/reference_calibration.py

.PHONY: calibration-reference
calibration-reference: setup results/reference/calibration.json
