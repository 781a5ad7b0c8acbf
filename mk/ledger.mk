# The ledger's own checks of the paper's statements (issue 9): study/experiments/claims_*.py, values of area
# `claims` (results/values/claims.json), read by paper/claims.toml. Whole fragment: ~45 s on the 2-core machine
# (claims_control ~40 s: 22 cells x 32 analytic runs; claims_calibration ~3 s with one rendered box view;
# claims_pose ~2 s).
LEDGER_TABLES := results/tables/claims_minimal_views.csv results/tables/claims_parallelism.csv \
	results/tables/claims_box_one_view.csv results/tables/claims_lines_per_group.csv \
	results/tables/claims_moving_camera.csv results/tables/claims_control.csv results/tables/claims_control_summary.csv \
	results/tables/claims_calibration_trials.csv results/tables/claims_parallelism_screen.csv \
	results/tables/claims_calibration_summary.csv results/tables/claims_parallelism_screen_summary.csv
RESULTS += $(LEDGER_TABLES)

# The three scripts each merge their ids into results/values/claims.json, under the values file's lock and sorted
# (study.output.values.write_values): they run in any order or at the same time, with the same bytes (a chain of
# order-only prerequisites here made make start the long control runs last, issue 20).
results/tables/claims_minimal_views.csv results/tables/claims_parallelism.csv results/tables/claims_box_one_view.csv &: $(call py,scripts/claims_calibration.py)
	@echo "study: claims, calibration (guard-free view counts, Fp, metric-free, one box view)"
	@nice $(RUN_PY) scripts/claims_calibration.py

results/tables/claims_lines_per_group.csv results/tables/claims_moving_camera.csv &: $(call py,scripts/claims_pose.py)
	@echo "study: claims, pose (lines per group, plane/cuboid chain, Case 2, (58)/(59), moving camera, (41))"
	@nice $(RUN_PY) scripts/claims_pose.py

results/tables/claims_control.csv results/tables/claims_control_summary.csv &: $(call py,scripts/claims_control.py)
	@echo "study: claims, control runs (about 40 s)"
	@nice $(RUN_PY) scripts/claims_control.py

# Sec. VI-A's calibrated values on a distribution and (18) as a screen (issue 15): batched closed-form trials,
# ~3 s; its own values area `evidence` (one writer).
results/tables/claims_calibration_trials.csv results/tables/claims_parallelism_screen.csv \
		results/tables/claims_calibration_summary.csv results/tables/claims_parallelism_screen_summary.csv &: $(call py,scripts/claims_evidence.py)
	@echo "study: claims, the VI-A calibrated values over seeded trials"
	@nice $(RUN_PY) scripts/claims_evidence.py
