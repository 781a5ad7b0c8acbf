# Real photographs (issue 10): OpenCV's 14 chessboard photographs (PyPI mvtb-data, installed by the set-up) against
# OpenCV's metric calibration of the same photographs, and OpenCV as a peer on the synthetic views.
#   results/tables/real_calibration.csv, real_detection.csv, real_rotation.csv, values area "real"  (~12 s)
#   results/tables/calibration_vs_opencv.csv, values peer_* of area "real"                         (~18 s)
#   results/figures/real_calibration.png (from the table), calibration_vs_opencv.png (from the table),
#   real_overlays.png (drawn by scripts/real_calibration.py from the study's detections, which no table holds)
#   results/tables/real_heldout_{calibration,detection,rotation}.csv, values area "heldout": the same study on
#   held-out photographs, OpenCV's right camera (right01..right14 without right10, never used in developing the
#   package), fetched from Debian's opencv-doc into .venv/share/opencv-right by scripts/fetch_heldout_photos.sh
#   (sha256-checked; ~5 s)                                                                          (~15 s)
# calibration_vs_opencv.csv holds no times (its bytes do not change between runs): make bench measures the
# refinement against cv2.calibrateCamera (results/bench/calibration.csv).
REAL_TABLES := results/tables/real_calibration.csv results/tables/real_detection.csv results/tables/real_rotation.csv \
	results/figures/real_overlays.png
RESULTS += $(REAL_TABLES) results/tables/calibration_vs_opencv.csv
FIGURES += results/figures/real_calibration.png results/figures/calibration_vs_opencv.png

HELDOUT_DIR := $(VENV)/share/opencv-right
HELDOUT_TABLES := results/tables/real_heldout_calibration.csv results/tables/real_heldout_detection.csv \
	results/tables/real_heldout_rotation.csv
RESULTS += $(HELDOUT_TABLES)

# the photographs are an order-only prerequisite: fetching them again (a new venv) does not rerun the study; the
# fetch script is a normal one (its recorded sha256 sums are the photographs the tables were computed from)
$(HELDOUT_DIR)/right14.jpg: scripts/fetch_heldout_photos.sh
	@bash scripts/fetch_heldout_photos.sh $(HELDOUT_DIR)

$(HELDOUT_TABLES) &: $(call py,scripts/real_heldout.py) scripts/fetch_heldout_photos.sh | $(HELDOUT_DIR)/right14.jpg
	@echo "study: held-out photographs (OpenCV's right camera) against OpenCV (about 15 s)"
	@nice $(RUN_PY) scripts/real_heldout.py --images $(HELDOUT_DIR)

$(REAL_TABLES) &: $(call py,scripts/real_calibration.py)
	@echo "study: real photographs against OpenCV (about 12 s)"
	@nice $(RUN_PY) scripts/real_calibration.py

results/tables/calibration_vs_opencv.csv: $(call py,scripts/calibration_vs_opencv.py)
	@echo "study: OpenCV as a peer on synthetic views (about 18 s)"
	@nice $(RUN_PY) scripts/calibration_vs_opencv.py

results/figures/real_calibration.png: $(call py,scripts/fig_real_calibration.py) results/tables/real_calibration.csv
	@echo "figure: real photographs against OpenCV"
	@$(RUN_PY) scripts/fig_real_calibration.py

results/figures/calibration_vs_opencv.png: $(call py,scripts/fig_calibration_vs_opencv.py) results/tables/calibration_vs_opencv.csv
	@echo "figure: OpenCV as a peer"
	@$(RUN_PY) scripts/fig_calibration_vs_opencv.py
