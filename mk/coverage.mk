# Calibrated error bars (beyond the paper, issue 11): does each reported 95 % interval hold the truth in 95 % of
# seeded random scenes, near-degenerate ones included?  ~30-40 s on the 2-core machine.
#   results/tables/coverage.csv, results/values/coverage.json   (scripts/coverage.py)
#   results/figures/coverage.{png,pdf}                          (scripts/fig_coverage.py, from the table alone)
RESULTS += results/tables/coverage.csv
FIGURES += results/figures/coverage.png

results/tables/coverage.csv: $(call py,scripts/coverage.py)
	@echo "study: calibrated error bars (coverage, about 40 s)"
	@nice $(RUN_PY) scripts/coverage.py

results/figures/coverage.png: $(call py,scripts/fig_coverage.py) results/tables/coverage.csv
	@echo "figure: coverage"
	@$(RUN_PY) scripts/fig_coverage.py
