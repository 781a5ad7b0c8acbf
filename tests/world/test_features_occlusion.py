"""A tool over a corner of the object (Experiment 1's work cell): the detector answers within a fraction of a pixel
or refuses, never a confident answer pixels off. The truth is the analytic projection of the object's corners.

(Found in the rendered Experiment 1: with the tool over P2 in camera C2, a side took in the tool's edge and the
detector returned corners 16 px off; the loop then rotated the tool by 0.5 deg the wrong way.)"""
import numpy as np
import pytest

from study.errors import FeatureError
from study.experiments.visual_control import load_experiment
from study.geometry.camera import project_world
from study.world.features import detect_quad_edges
from study.world.render import Renderer
from study.world.robot import pose_matrix

pytestmark = pytest.mark.render


def test_a_tool_over_a_corner_is_measured_or_refused_never_wrong():
    sc = load_experiment(1).scene
    P = sc.object_corners
    answered = refused = 0
    worst = 0.0
    with Renderer(sc.image_size) as r:
        for dx in np.linspace(-60, 60, 7):
            for dy in np.linspace(-40, 40, 5):
                centre = P[0] + dx * sc.object_R[:, 0] + dy * sc.object_R[:, 1] + 30 * sc.object_R[:, 2]
                H = pose_matrix(sc.desired_R, centre)
                for cam in sc.cameras:
                    rgb = r.render(sc.primitives(H), cam.intrinsics, cam.R, cam.t, noise_sigma=2.0, blur_sigma=0.6,
                                   seed=1).rgb
                    truth = project_world(P, cam.R, cam.t, cam.intrinsics)
                    try:
                        q = detect_quad_edges(rgb, sc.object_color, marker=False)["corners"]
                    except FeatureError:
                        refused += 1
                        continue
                    answered += 1
                    worst = max(worst, min(np.abs(np.roll(q, -k, 0) - truth).max() for k in range(4)))
    assert worst < 0.3, f"a detection {worst:.2f} px off"
    assert answered >= 40 and refused >= 5  # the cases are mixed: the tool hides the corner only in some of them
