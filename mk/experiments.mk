# Visual control (Sec. V) and Experiments 1-2 (Sec. VII).
# Whole fragment: ~3.5 min (two rendered experiments ~50 s, robustness sweep ~2.5 min, figures ~15 s).

EXP_TABLES := results/tables/exp1_trajectory.csv results/tables/exp2_trajectory.csv results/tables/robustness.csv
RESULTS += $(EXP_TABLES)
FIGURES += results/figures/fig6_scenes.png results/figures/fig7a_trajectory.png results/figures/fig7b_euler.png \
	results/figures/fig7c_direction.png results/figures/fig7d_distances.png results/figures/fig8a_trajectories.png \
	results/figures/fig8b_tool_directions.png results/figures/fig8c_distances.png results/figures/fig9_end_scenes.png \
	results/figures/robustness.png

results/tables/exp1_trajectory.csv results/tables/exp1_summary.json &: $(call py,scripts/experiment.py)
	@echo "study: experiment 1 (rendered)"
	@nice $(RUN_PY) scripts/experiment.py --number 1

results/tables/exp2_trajectory.csv results/tables/exp2_summary.json &: $(call py,scripts/experiment.py)
	@echo "study: experiment 2 (rendered)"
	@nice $(RUN_PY) scripts/experiment.py --number 2

results/tables/robustness.csv: $(call py,scripts/robustness.py)
	@echo "study: robustness sweep (analytic observer)"
	@nice $(RUN_PY) scripts/robustness.py

results/figures/fig6_scenes.png: $(call py,scripts/fig6_scenes.py) results/tables/exp1_trajectory.csv
	@nice $(RUN_PY) scripts/fig6_scenes.py

results/figures/fig7a_trajectory.png results/figures/fig7b_euler.png results/figures/fig7c_direction.png results/figures/fig7d_distances.png &: $(call py,scripts/fig7_experiment1.py) results/tables/exp1_trajectory.csv
	@$(RUN_PY) scripts/fig7_experiment1.py

results/figures/fig8a_trajectories.png results/figures/fig8b_tool_directions.png results/figures/fig8c_distances.png &: $(call py,scripts/fig8_experiment2.py) results/tables/exp2_trajectory.csv
	@$(RUN_PY) scripts/fig8_experiment2.py

results/figures/fig9_end_scenes.png: $(call py,scripts/fig9_end_scenes.py) results/tables/exp2_trajectory.csv
	@nice $(RUN_PY) scripts/fig9_end_scenes.py

# The README's 10,000-seed check of the robustness sweep (claim beyond_similar_success: Experiment 2 at 0.2 px,
# both methods): 20,000 analytic runs, about 5 min of wall time on 2 dask workers (about 510 s of CPU). Not part
# of `make reproduce` (too long for every run): `make robustness-10k` writes the committed table, which
# `make clean-results` and `make runtime` keep; study/output/derived.py reads it into the robust10k_* values.
# Only `make robustness-10k` reruns it when its code changed: in every other run the committed table has no
# prerequisites (it is up to date as it stands), so `make reproduce` never starts the 10,000-seed sweep.
ROBUSTNESS_10K := results/tables/robustness_10k.csv
ifneq ($(filter robustness-10k,$(MAKECMDGOALS)),)
$(ROBUSTNESS_10K): $(call py,scripts/robustness.py)
else
$(ROBUSTNESS_10K):
endif
	@echo "study: robustness, 10,000 seeds of Experiment 2 at 0.2 px (about 5 min on 2 workers)"
	@nice $(PY) scripts/robustness.py --experiment 2 --axis noise --level 0.2 --seeds 10000 --workers 2 --out $@

.PHONY: robustness-10k
robustness-10k: $(ROBUSTNESS_10K)

results/figures/robustness.png: $(call py,scripts/fig_robustness.py) results/tables/robustness.csv
	@$(RUN_PY) scripts/fig_robustness.py

results/reference/experiments.json: $(call py,scripts/reference_experiments.py)
	@echo "reference: experiments"
	@$(RUN_PY) scripts/reference_experiments.py

BENCH += results/bench/experiments.csv
results/bench/experiments.csv: $(call py,scripts/bench_experiments.py)
	@echo "bench: experiments"
	@nice $(PY) scripts/bench_experiments.py
