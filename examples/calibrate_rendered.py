"""Self-calibrate the paper's camera C1 from rendered views: render, detect the corners, calibrate with error bars.

The same chain on the command line: ``study render-views SPEC.json --out DIR``, then
``study detect-rectangle DIR/view_*.png | study calibrate - --model 4 --refine``.

    python examples/calibrate_rendered.py [OUT_DIR]
"""
import sys
from pathlib import Path

import numpy as np

import study
from study.world.images import read_png
from study.world.views import render_views

out = Path(sys.argv[1] if len(sys.argv) > 1 else "rendered")
camera = study.Intrinsics(2499.9, 2364.1, 367.4, 285.2)  # the paper's C1 (Sec. VI-A)
views = study.synthetic_views(camera, n=8, seed=3)  # seeded poses around a 600 x 400 mm rectangle
spec = {"image_size": list(views.image_size), "camera": camera.as_dict(), "rectangle": {"a": views.a, "b": views.b},
        "poses": [{"R": R.tolist(), "t": t.tolist()} for R, t in zip(views.R, views.t)]}
truth = render_views(spec, out)  # out/view_000.png ... and out/truth.json
corners = np.stack([study.detect_rectangle(read_png(out / v["file"])) for v in truth["views"]])
print(f"corners: {np.sqrt(np.mean((corners - views.exact) ** 2)):.3f} px RMS from the exact projections")
cal = study.assess_calibration(corners, model=4, image_size=views.image_size, refine=True)
for name, value, se in zip(("kx", "ky", "u0", "v0"), cal.values, cal.stderr):
    print(f"{name} = {value:7.1f} +- {se:.1f} px (truth {getattr(camera, name)})")
print("noise behind the error bars:", f"{cal.noise_px:.3f} px ({cal.noise_source})")
for warning in cal.warnings:
    print("warning:", warning)
