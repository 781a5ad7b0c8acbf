# The paper's schematic figures (Figs. 1-5) and paper/REPORT.md (claims, figures, tables).
# The report is built last: it depends on every result and figure the other fragments declare.
SCHEMATIC_FIGS := fig1_parallels fig2_world_frame fig3_camera_frames fig4_pose_sketch fig5_configuration
SCHEMATIC_PNG := $(SCHEMATIC_FIGS:%=results/figures/%.png)
FIGURES += $(SCHEMATIC_PNG)

results/figures/fig1_parallels.png: $(call py,scripts/fig1_parallels.py)
	@echo "figure: fig1_parallels"
	@$(RUN_PY) scripts/fig1_parallels.py

results/figures/fig2_world_frame.png: $(call py,scripts/fig2_world_frame.py)
	@echo "figure: fig2_world_frame"
	@$(RUN_PY) scripts/fig2_world_frame.py

results/figures/fig3_camera_frames.png: $(call py,scripts/fig3_camera_frames.py)
	@echo "figure: fig3_camera_frames"
	@$(RUN_PY) scripts/fig3_camera_frames.py

results/figures/fig4_pose_sketch.png: $(call py,scripts/fig4_pose_sketch.py)
	@echo "figure: fig4_pose_sketch"
	@$(RUN_PY) scripts/fig4_pose_sketch.py

results/figures/fig5_configuration.png: $(call py,scripts/fig5_configuration.py)
	@echo "figure: fig5_configuration"
	@$(RUN_PY) scripts/fig5_configuration.py

# Facts read off other studies' tables (largest step, constant steps, relative distance errors, the slope of the
# line-pose error against noise, the cross-ratio exponents, ...): study/output/derived.py.
results/values/derived.json: $(call py,scripts/report_derived.py) \
		results/tables/exp1_trajectory.csv results/tables/exp2_trajectory.csv scenes/experiment1.toml scenes/experiment2.toml \
		scenes/calibration_c1.toml scenes/calibration_c2.toml \
		results/tables/pose_line_direction_noise.csv results/tables/pose_relative_rotation.csv \
		results/tables/sensitivity_linearization_cross_ratio.csv results/tables/robustness.csv \
		results/tables/claims_control.csv $(wildcard results/tables/robustness_10k.csv)
	@echo "report: derived values"
	@$(RUN_PY) scripts/report_derived.py
RESULTS += results/values/derived.json

REPORT_INPUTS := paper/claims.toml paper/figures.toml paper/report.toml $(call py,scripts/report.py) \
	$(wildcard results/values/*.json) $(wildcard results/tables/*.csv) $(wildcard results/figures/*.png) \
	$(wildcard scenes/*.toml) $(wildcard results/reference/*.json) requirements.lock $(wildcard results/runtime.json)

# $$(RESULTS) $$(FIGURES): expanded after every fragment is read (fragments included after this one still count).
.SECONDEXPANSION:
paper/REPORT.md: $(REPORT_INPUTS) $$(RESULTS) $$(FIGURES)
	@echo "report: paper/REPORT.md"
	@$(RUN_PY) scripts/report.py

report: paper/REPORT.md

# The report's environment section reads the machine and the run time of a full reproduce from
# results/runtime.json, which only this target writes (so `make reproduce` and `make report` stay byte-identical
# reruns): it removes the cached tables (but the 10,000-seed table of `make robustness-10k`), figures and render
# cache (not the benchmarks), times `make reproduce`
# from there (the same parallel run a user gets; set-up excluded, it is done first), records the time and the
# machine (mk/record_runtime.py) and rebuilds the report. About 2-4 min on the 2-core machine.
# Every recipe line runs through mk/timed_shell.py, which logs its wall and CPU time; record_runtime.py sums them per
# script into runtime.json's "steps" (what the time is spent on; README, "Speed and scale"). make verify runs last
# and gives the target its status (after an intended change of results it fails until they are committed).
TIMING_LOG := results/cache/timing.jsonl
runtime: setup
	@find results/tables -mindepth 1 ! -name robustness_10k.csv -delete 2>/dev/null; \
	rm -rf results/figures results/cache; mkdir -p results/cache; \
	start=$$(date +%s); \
	STUDY_TIMING_LOG=$(CURDIR)/$(TIMING_LOG) $(MAKE) --no-print-directory reproduce VERIFY=0 SHELL=$(CURDIR)/mk/timed_shell.py && \
	$(PY) mk/record_runtime.py --seconds $$(( $$(date +%s) - start )) --timing $(TIMING_LOG) --out results/runtime.json && \
	$(MAKE) --no-print-directory report && \
	$(PY) scripts/verify.py --quiet
