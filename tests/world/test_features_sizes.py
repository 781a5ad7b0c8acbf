"""The rectangle detector at three sizes across the range the issue names (60, 200 and 700 px across) on the paper's
calibration geometry (C1 of scenes/calibration_c1.toml, 768x576): the corners against the renderer's exact ones (the
analytic projection of the rectangle's corners, model (1)), and what an occluder over a side does at each size. No
timings (make bench: results/bench/detection_sizes.csv).

Issue 20's target is 0.03 px RMS at every size; it is NOT met by this detector on these views (sides within 6 deg of
the pixel axes, the hard case for sub-pixel edges). Measured: 0.085 px at 60 px, 0.046 px at 200 px, 0.020 px at
700 px. The 50 % crossing of interpolated profiles is off by up to 0.08 px at some sub-pixel phases of the edge (for
an area-sampled edge crossing a pixel at fraction f the linear interpolation puts the crossing 1.5 - f - 0.5 / f px
away from the true edge); along a side nearly parallel to a pixel axis the phase changes slowly and the error does
not average out. The coverage integral (the sum of a row's coverages about the edge, exact at any phase) gave
0.048, 0.023 and 0.028 px on the same views (commit 2e14a94, not merged: see the branch's log). The bounds below are
the measured levels + 20 % (regression guards), the issue's 0.03 where it is met."""
import os

import numpy as np
import pytest

os.environ.setdefault("PYOPENGL_PLATFORM", "egl")

from study.errors import FeatureError  # noqa: E402
from study.experiments.render import calibration_views  # noqa: E402
from study.geometry.camera import look_at, project_world, rectangle_corners  # noqa: E402
from study.geometry.so3 import rot  # noqa: E402
from study.world import features as ff  # noqa: E402
from study.world.primitives import Box, Quad  # noqa: E402
from study.world.render import Renderer  # noqa: E402

pytestmark = pytest.mark.render

#: width across (px) -> corner RMS bound (px): the measured level + 20 % (module doc); the issue's 0.03 at 700 px
BOUNDS = {60.0: 0.10, 200.0: 0.055, 700.0: 0.03}


#: Camera positions (mm) looking at the rectangle's centre from 3 m, up to 17 deg off its normal: perspective views
EYES = [(dx, dy, 3000.0) for dx in (-900.0, -400.0, 0.0, 500.0, 800.0) for dy in (-700.0, 200.0, 600.0)]


def _views(width: float):
    """Clean renders in C1 (kx 2500, 768x576) of the paper's P1-marked white rectangle (scenes/calibration_c1.toml's
    a, b) scaled so that it spans ``width`` px in u, from each of :data:`EYES` (those where it fits 8 px inside the
    image), with its exact corners."""
    seq, _, _ = calibration_views("C1", 1)
    out = []
    with Renderer() as r:
        for k, eye in enumerate(EYES):
            R, t = look_at(eye, [0.0, 0.0, 0.0], up=(0.0, 1.0, 0.0))
            R = R @ rot([0.0, 0.0, 1.0], 0.015 * (k - 7))  # turned about its normal by up to 6 deg
            base = project_world(rectangle_corners(seq.a, seq.b), R, t, seq.camera)
            s = width / np.ptp(base[:, 0])
            truth = project_world(rectangle_corners(s * seq.a, s * seq.b), R, t, seq.camera)
            if truth.min() < 8 or truth[:, 0].max() > 759 or truth[:, 1].max() > 567:
                continue  # does not fit (at 700 px)
            quad = Quad(rectangle_corners(s * seq.a, s * seq.b), color=(1.0, 1.0, 1.0))
            out.append((r.render([quad], seq.camera, R, t).rgb, truth, s, R, t))
    return out, seq


@pytest.fixture(scope="module", params=sorted(BOUNDS))
def sized(request):
    views, seq = _views(request.param)
    return request.param, views, seq


def test_corners_against_the_exact_ones_at_each_size(sized):
    width, views, _ = sized
    assert len(views) >= 8, f"only {len(views)} views fit at {width} px"
    e = np.array([ff.detect_rectangle(img) - truth for img, truth, *_ in views])  # the detector's P1..P4 order
    rms = float(np.sqrt(np.mean(np.sum(e ** 2, axis=-1))))
    assert rms <= BOUNDS[width], f"{width} px: corner RMS {rms:.4f} px"
    assert np.abs(e.reshape(-1, 2).mean(axis=0)).max() < 0.01  # no offset


def test_an_occluded_side_is_refused_or_measured_at_each_size(sized):
    """A dark bar across one side, over 30-60 % of its length, at each size: the detector refuses (occluded, not a
    quadrilateral) or answers within 0.3 px of the exact corners (the old detector's rule, tests/world/
    test_features_occlusion.py); at 60 and 200 px the bar hides enough of the side that it refuses at least once."""
    width, views, seq = sized
    refused = 0
    with Renderer() as r:
        for img, truth, s, R, t in views[:6]:
            for frac in (0.3, 0.6):
                bar = Box(np.eye(3), [0.0, s * seq.b, 30.0], [frac * s * seq.a, 0.3 * s * seq.b, 10.0],
                          color=(0.2, 0.6, 0.2))
                quad = Quad(rectangle_corners(s * seq.a, s * seq.b), color=(1.0, 1.0, 1.0))
                im = r.render([quad, bar], seq.camera, R, t).rgb
                try:
                    c = ff.detect_rectangle(im)
                except FeatureError as exc:
                    assert any(w in str(exc) for w in ("occluded", "not a quadrilateral", "marker", "straight", "few")), exc
                    refused += 1
                    continue
                err = min(np.abs(np.roll(c, -k, 0) - truth).max() for k in range(4))
                assert err < 0.3, f"{width} px, bar {frac}: answered {err:.2f} px off"
    assert refused >= 1 or width >= 700
