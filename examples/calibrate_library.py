"""Calibrate a camera from seeded synthetic views, with error bars, and write camera.yml (the library alone).

    python examples/calibrate_library.py [OUT_DIR]
"""
import sys
from pathlib import Path

import study

out = Path(sys.argv[1] if len(sys.argv) > 1 else ".")
camera = study.Intrinsics(kx=800.0, ky=790.0, u0=322.0, v0=241.0)  # the camera to recover
views = study.synthetic_views(camera, n=10, seed=7, noise_px=0.2, image_size=(640, 480))
cal = study.assess_calibration(views.corners, model=4, image_size=views.image_size, refine=True)
for name, value, se, (lo, hi) in zip(("kx", "ky", "u0", "v0"), cal.values, cal.stderr, cal.ci95):
    print(f"{name} = {value:7.2f} +- {se:.2f} px (95 %: {lo:.1f} .. {hi:.1f}; truth {getattr(camera, name)})")
for warning in cal.warnings:
    print("warning:", warning)
path = study.write_camera_yml(out / "camera.yml", cal.values, image_size=views.image_size,
                              rms_px=cal.refined.rms_reprojection_px)
print("wrote", path)
