# Procedural scenes, headless rendering and feature extraction: the chain on real images (issue 4).
# Whole fragment (clean run): ~75 s on the 2-core machine (noise sweep ~50 s, corners ~10 s, bench ~15 s).
# Study scripts write the tables and results/values/render.json; scripts/fig_render_*.py draw the figures from
# the tables alone (study/render_figures.py, ~1.2 s each) and write no values. render_examples is the one figure
# that renders (two scenes in two cameras, ~2.6 s, < 3 s): it has no table and writes no values either.
RENDER_CORE := $(CORE) study/render.py study/features.py study/scenes.py study/render_study.py
RENDER_CHAIN := $(RENDER_CORE) study/calibration.py study/pose.py
RENDER_SCENES := scenes/calibration_c1.toml scenes/render_rig.toml
RENDER_FIG := $(FIG) study/render_figures.py study/render_study.py $(CORE)

RENDER_TABLES := results/tables/render_corners.csv results/tables/render_calibration.csv \
	results/tables/render_rotation.csv results/tables/render_noise_sweep.csv
RESULTS += $(RENDER_TABLES)
FIGURES += results/figures/render_corners.png results/figures/render_calibration.png \
	results/figures/render_noise_sweep.png results/figures/render_examples.png
BENCH += results/bench/render.csv

results/tables/render_corners.csv: scripts/render_corners.py $(RENDER_CORE) $(RENDER_SCENES)
	@echo "study: render corner accuracy"
	@nice $(PY) scripts/render_corners.py

results/figures/render_corners.png: scripts/fig_render_corners.py $(RENDER_FIG) results/tables/render_corners.csv
	@echo "figure: render corner accuracy"
	@$(PY) scripts/fig_render_corners.py

results/tables/render_calibration.csv results/tables/render_rotation.csv &: scripts/render_calibration.py results/tables/render_corners.csv $(RENDER_CHAIN) scenes/render_rig.toml
	@echo "study: calibration and 1R2 from rendered views"
	@nice $(PY) scripts/render_calibration.py

results/figures/render_calibration.png: scripts/fig_render_calibration.py $(RENDER_FIG) results/tables/render_calibration.csv results/tables/render_rotation.csv
	@echo "figure: calibration and 1R2 from rendered views"
	@$(PY) scripts/fig_render_calibration.py

results/tables/render_noise_sweep.csv: scripts/render_noise_sweep.py $(RENDER_CHAIN) scenes/calibration_c1.toml
	@echo "study: render noise and blur sweep"
	@nice $(PY) scripts/render_noise_sweep.py

results/figures/render_noise_sweep.png: scripts/fig_render_noise_sweep.py $(RENDER_FIG) results/tables/render_noise_sweep.csv
	@echo "figure: render noise and blur sweep"
	@$(PY) scripts/fig_render_noise_sweep.py

# renders (no cached table to draw from); ~2.6 s
results/figures/render_examples.png: scripts/render_examples.py $(RENDER_CORE) scenes/render_rig.toml $(FIG)
	@echo "figure: render examples"
	@nice $(PY) scripts/render_examples.py

results/reference/render.json: scripts/reference_render.py $(RENDER_CHAIN) $(RENDER_SCENES)
	@echo "reference: render"
	@nice $(PY) scripts/reference_render.py

results/bench/render.csv: scripts/bench_render.py $(RENDER_CORE) scenes/calibration_c1.toml
	@echo "bench: render"
	@nice $(PY) scripts/bench_render.py
