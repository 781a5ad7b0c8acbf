# Visual control (Sec. V) and Experiments 1-2 (Sec. VII): issue 5, visual-control part.
# Whole fragment: ~3.5 min (two rendered experiments ~50 s, robustness sweep ~2.5 min, figures ~15 s).
EXP_CORE := $(CORE) study/control.py study/robot.py study/observers.py study/experiments.py study/pose.py \
	study/calibration.py study/refine.py study/scenes.py study/values.py
EXP_RENDER := study/render.py study/features.py
EXP_FIG := $(FIG) study/experiment_figures.py

EXP_TABLES := results/tables/exp1_trajectory.csv results/tables/exp2_trajectory.csv results/tables/robustness.csv
RESULTS += $(EXP_TABLES)
FIGURES += results/figures/fig6_scenes.png results/figures/fig7a_trajectory.png results/figures/fig7b_euler.png \
	results/figures/fig7c_direction.png results/figures/fig7d_distances.png results/figures/fig8a_trajectories.png \
	results/figures/fig8b_tool_directions.png results/figures/fig8c_distances.png results/figures/fig9_end_scenes.png \
	results/figures/robustness.png

results/tables/exp1_trajectory.csv results/tables/exp1_summary.json &: scripts/experiment1.py study/cli_experiment.py $(EXP_CORE) $(EXP_RENDER) scenes/experiment1.toml
	@echo "study: experiment 1 (rendered)"
	@nice $(PY) scripts/experiment1.py

results/tables/exp2_trajectory.csv results/tables/exp2_summary.json &: scripts/experiment2.py study/cli_experiment.py $(EXP_CORE) $(EXP_RENDER) scenes/experiment2.toml
	@echo "study: experiment 2 (rendered)"
	@nice $(PY) scripts/experiment2.py

results/tables/robustness.csv: scripts/robustness.py study/robustness.py $(EXP_CORE) scenes/experiment1.toml scenes/experiment2.toml
	@echo "study: robustness sweep (analytic observer)"
	@nice $(PY) scripts/robustness.py

results/figures/fig6_scenes.png: scripts/fig6_scenes.py results/tables/exp1_trajectory.csv $(EXP_FIG) $(EXP_RENDER) study/experiments.py scenes/experiment1.toml
	@nice $(PY) scripts/fig6_scenes.py

results/figures/fig7a_trajectory.png results/figures/fig7b_euler.png results/figures/fig7c_direction.png results/figures/fig7d_distances.png &: scripts/fig7_experiment1.py results/tables/exp1_trajectory.csv $(EXP_FIG)
	@$(PY) scripts/fig7_experiment1.py

results/figures/fig8a_trajectories.png results/figures/fig8b_tool_directions.png results/figures/fig8c_distances.png &: scripts/fig8_experiment2.py results/tables/exp2_trajectory.csv $(EXP_FIG)
	@$(PY) scripts/fig8_experiment2.py

results/figures/fig9_end_scenes.png: scripts/fig9_end_scenes.py results/tables/exp2_trajectory.csv $(EXP_FIG) $(EXP_RENDER) study/experiments.py scenes/experiment2.toml
	@nice $(PY) scripts/fig9_end_scenes.py

results/figures/robustness.png: scripts/fig_robustness.py results/tables/robustness.csv $(EXP_FIG)
	@$(PY) scripts/fig_robustness.py

results/reference/experiments.json: scripts/reference_experiments.py $(EXP_CORE)
	@echo "reference: experiments"
	@$(PY) scripts/reference_experiments.py

BENCH += results/bench/experiments.csv
results/bench/experiments.csv: scripts/bench_experiments.py $(EXP_CORE) $(EXP_RENDER)
	@echo "bench: experiments"
	@nice $(PY) scripts/bench_experiments.py
