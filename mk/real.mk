# Real photographs (issue 10): OpenCV's 14 chessboard photographs (PyPI mvtb-data, installed by the set-up) against
# OpenCV's metric calibration of the same photographs, and OpenCV as a peer on the synthetic views.
#   results/tables/real_calibration.csv, real_detection.csv, real_rotation.csv, values area "real"  (~12 s)
#   results/tables/calibration_vs_opencv.csv, values peer_* of area "real"                         (~18 s)
#   results/figures/real_calibration.png (from the table), calibration_vs_opencv.png (from the table),
#   real_overlays.png (detects and calibrates again, ~9 s: a study-phase target, so that make reproduce runs it
#   beside the other studies instead of alone at the end of the figures)
# calibration_vs_opencv.csv holds no times (its bytes do not change between runs): make bench measures the
# refinement against cv2.calibrateCamera (results/bench/calibration.csv).
REAL_TABLES := results/tables/real_calibration.csv results/tables/real_detection.csv results/tables/real_rotation.csv
RESULTS += $(REAL_TABLES) results/tables/calibration_vs_opencv.csv results/figures/real_overlays.png
FIGURES += results/figures/real_calibration.png results/figures/calibration_vs_opencv.png

$(REAL_TABLES) &: $(call py,scripts/real_calibration.py)
	@echo "study: real photographs against OpenCV (about 12 s)"
	@nice $(PY) scripts/real_calibration.py

results/tables/calibration_vs_opencv.csv: $(call py,scripts/calibration_vs_opencv.py)
	@echo "study: OpenCV as a peer on synthetic views (about 18 s)"
	@nice $(PY) scripts/calibration_vs_opencv.py

results/figures/real_calibration.png: $(call py,scripts/fig_real_calibration.py) results/tables/real_calibration.csv
	@echo "figure: real photographs against OpenCV"
	@$(PY) scripts/fig_real_calibration.py

results/figures/calibration_vs_opencv.png: $(call py,scripts/fig_calibration_vs_opencv.py) results/tables/calibration_vs_opencv.csv
	@echo "figure: OpenCV as a peer"
	@$(PY) scripts/fig_calibration_vs_opencv.py

# detects and calibrates (no cached table to draw from); in RESULTS, not FIGURES (above)
results/figures/real_overlays.png: $(call py,scripts/fig_real_overlays.py)
	@echo "figure: real photographs, fitted lines"
	@nice $(PY) scripts/fig_real_overlays.py
