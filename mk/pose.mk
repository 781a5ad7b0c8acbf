# Pose detection (Sec. IV) and sensitivity analysis (Sec. VI). Whole fragment: ~15 s.
# Study scripts write the tables and results/values/{pose,sensitivity}.json; scripts/fig_*.py draw the figures
# from the tables alone (study/output/pose_figures.py, ~1.5 s each) and write no values.

POSE_TABLES := results/tables/pose_line_direction_noise.csv results/tables/pose_line_direction_plane_angle.csv \
	results/tables/pose_relative_rotation.csv results/tables/sensitivity_line_example.csv \
	results/tables/sensitivity_examples_other.csv \
	results/tables/sensitivity_linearization_line.csv results/tables/sensitivity_linearization_cross_ratio.csv
RESULTS += $(POSE_TABLES)
FIGURES += results/figures/pose_line_direction.png results/figures/pose_relative_rotation.png \
	results/figures/sensitivity_linearization.png
BENCH += results/bench/pose.csv

results/tables/pose_line_direction_noise.csv results/tables/pose_line_direction_plane_angle.csv &: $(call py,scripts/pose_line_direction.py)
	@echo "study: pose line direction"
	@nice $(RUN_PY) scripts/pose_line_direction.py

results/figures/pose_line_direction.png: $(call py,scripts/fig_pose_line_direction.py) results/tables/pose_line_direction_noise.csv results/tables/pose_line_direction_plane_angle.csv
	@echo "figure: pose line direction"
	@$(RUN_PY) scripts/fig_pose_line_direction.py

results/tables/pose_relative_rotation.csv: $(call py,scripts/pose_relative_rotation.py)
	@echo "study: pose relative rotation"
	@nice $(RUN_PY) scripts/pose_relative_rotation.py

results/figures/pose_relative_rotation.png: $(call py,scripts/fig_pose_relative_rotation.py) results/tables/pose_relative_rotation.csv
	@echo "figure: pose relative rotation"
	@$(RUN_PY) scripts/fig_pose_relative_rotation.py

results/tables/sensitivity_line_example.csv results/tables/sensitivity_examples_other.csv &: $(call py,scripts/sensitivity_examples.py)
	@echo "study: sensitivity worked examples"
	@$(RUN_PY) scripts/sensitivity_examples.py

results/tables/sensitivity_linearization_line.csv results/tables/sensitivity_linearization_cross_ratio.csv &: $(call py,scripts/sensitivity_linearization.py)
	@echo "study: sensitivity linearization check"
	@nice $(RUN_PY) scripts/sensitivity_linearization.py

results/figures/sensitivity_linearization.png: $(call py,scripts/fig_sensitivity_linearization.py) results/tables/sensitivity_linearization_line.csv results/tables/sensitivity_linearization_cross_ratio.csv
	@echo "figure: sensitivity linearization check"
	@$(RUN_PY) scripts/fig_sensitivity_linearization.py

results/reference/pose.json: $(call py,scripts/reference_pose.py)
	@echo "reference: pose"
	@$(RUN_PY) scripts/reference_pose.py

results/bench/pose.csv: $(call py,scripts/bench_pose.py)
	@echo "bench: pose"
	@nice $(PY) scripts/bench_pose.py
