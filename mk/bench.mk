# Benchmarks against a peer measured in the same run, on the same inputs (make bench; study/experiments/benchmarks.py).
# Ratios are what is reported (README): absolute times depend on the machine and its load.
#   results/bench/detection.csv   the rectangle detector vs OpenCV's contour + cornerSubPix and LSD + line-fit
#                                 pipelines on the 128 rendered views of render_corners (~40 s)
#   results/bench/detection_sizes.csv  the same on 20 views of the paper's C1 geometry, the rectangle 60-120,
#                                 140-300 and 280-600 px across (the paper's size last)
# The ML refinement against cv2.calibrateCamera on the same views is results/bench/calibration.csv
# (scripts/bench_calibration.py, its rule in mk/calibration.mk); pose, render and experiments have theirs in
# mk/pose.mk, mk/render.mk and mk/experiments.mk.
BENCH += results/bench/detection.csv results/bench/detection_sizes.csv

results/bench/detection.csv results/bench/detection_sizes.csv &: $(call py,scripts/bench_detection.py)
	@echo "bench: detection vs OpenCV pipelines"
	@OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1 nice $(PY) scripts/bench_detection.py

#   results/bench/photos.csv      study calibrate-images on OpenCV's 14 chessboard photographs (chessboard and card
#                                 targets) vs OpenCV's findChessboardCorners + cornerSubPix + calibrateCamera on the
#                                 same files, in process and as whole processes (~30 s)
BENCH += results/bench/photos.csv

results/bench/photos.csv: $(call py,scripts/bench_photos.py)
	@echo "bench: calibrate-images on photographs vs OpenCV's pipeline"
	@OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1 nice $(PY) scripts/bench_photos.py
