"""Self-calibrate a real camera, lens distortion included, from OpenCV's 14 sample photographs (mvtb-data):
the chessboard's rows and columns as the paper's parallels; then write camera.yml.

The same on the command line: ``study calibrate-images left*.jpg --target chessboard --out DIR``.

    python examples/calibrate_photographs.py [OUT_DIR]
"""
import sys
from pathlib import Path

import study
from study.experiments.real_study import image_dir  # the photographs of the installed mvtb-data

out = Path(sys.argv[1] if len(sys.argv) > 1 else ".")
photos = sorted(image_dir().glob("left*.jpg"))
cal = study.calibrate_images(photos, target="chessboard", pattern=(9, 6)).calibration
print(f"{len(cal.used)} of {len(photos)} photographs used; rejected:", [cal.names[i] for i, _ in cal.rejected])
for name, value in zip(("kx", "ky", "u0", "v0"), cal.K):
    print(f"{name} = {value:6.1f} +- {cal.stderr[name]:.1f} px")
print("distortion k1, k2, p1, p2, k3 =", [round(float(k), 4) for k in cal.coefficients])
print(f"reprojection RMS {cal.rms_px:.3f} px ({cal.rms_kind})")
for warning in cal.warnings:
    print("warning:", warning)
path = study.write_camera_yml(out / "camera.yml", cal.K, cal.coefficients, cal.image_size, rms_px=cal.rms_px)
print("wrote", path, "(cv2.FileStorage reads it; study.read_camera_yml too)")
