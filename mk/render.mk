# Procedural scenes, headless rendering and feature extraction: the chain on rendered images.
# Whole fragment (clean run): ~75 s on the 2-core machine (noise sweep ~50 s, corners ~10 s, bench ~15 s).
# Study scripts write the tables and results/values/render.json; scripts/fig_render_*.py draw the figures from
# the tables alone (study/output/render_figures.py, ~1.2 s each) and write no values. render_examples is the one figure
# that renders (two scenes in two cameras, ~2.6 s, < 3 s): it has no table and writes no values either.

RENDER_TABLES := results/tables/render_corners.csv results/tables/render_calibration.csv \
	results/tables/render_rotation.csv results/tables/render_noise_sweep.csv
RESULTS += $(RENDER_TABLES)
FIGURES += results/figures/render_corners.png results/figures/render_calibration.png \
	results/figures/render_noise_sweep.png results/figures/render_examples.png
BENCH += results/bench/render.csv

results/tables/render_corners.csv: $(call py,scripts/render_corners.py)
	@echo "study: render corner accuracy"
	@nice $(RUN_PY) scripts/render_corners.py

results/figures/render_corners.png: $(call py,scripts/fig_render_corners.py) results/tables/render_corners.csv
	@echo "figure: render corner accuracy"
	@$(RUN_PY) scripts/fig_render_corners.py

results/tables/render_calibration.csv results/tables/render_rotation.csv &: $(call py,scripts/render_calibration.py) results/tables/render_corners.csv
	@echo "study: calibration and 1R2 from rendered views"
	@nice $(RUN_PY) scripts/render_calibration.py

results/figures/render_calibration.png: $(call py,scripts/fig_render_calibration.py) results/tables/render_calibration.csv results/tables/render_rotation.csv
	@echo "figure: calibration and 1R2 from rendered views"
	@$(RUN_PY) scripts/fig_render_calibration.py

results/tables/render_noise_sweep.csv: $(call py,scripts/render_noise_sweep.py)
	@echo "study: render noise and blur sweep"
	@nice $(RUN_PY) scripts/render_noise_sweep.py

results/figures/render_noise_sweep.png: $(call py,scripts/fig_render_noise_sweep.py) results/tables/render_noise_sweep.csv
	@echo "figure: render noise and blur sweep"
	@$(RUN_PY) scripts/fig_render_noise_sweep.py

# renders (no cached table to draw from); ~2.6 s
results/figures/render_examples.png: $(call py,scripts/render_examples.py)
	@echo "figure: render examples"
	@nice $(RUN_PY) scripts/render_examples.py

results/reference/render.json: $(call py,scripts/reference_render.py)
	@echo "reference: render"
	@nice $(RUN_PY) scripts/reference_render.py

results/bench/render.csv: $(call py,scripts/bench_render.py)
	@echo "bench: render"
	@nice $(PY) scripts/bench_render.py
