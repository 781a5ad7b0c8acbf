"""The closed form's large-n bias (issue 18): its bias is second order in the noise and does not shrink with the
views, its standard errors do. With 3,000 generated views at 0.5 px the model-4 closed form's kx and ky lie several
standard errors above the planted camera (the independent truth) while the ML refinement does not; the answer must
say so in words. With few views (where the bias is a small part of the error bars) no such warning."""
import numpy as np

from study import Intrinsics, assess_calibration, synthetic_views
from study.geometry.assessed import BIAS_CHECK_VIEWS, BIAS_CHECK_Z

C1 = Intrinsics(2499.9, 2364.1, 367.4, 285.2)


def _bias_warnings(a):
    return [w for w in a.warnings if "bias outgrows its error bars" in w]


def test_3000_views_closed_form_bias_is_warned():
    v = synthetic_views(C1, n=3000, seed=0, noise_px=0.5)
    a = assess_calibration(v.corners, 4, image_size=v.image_size)
    z = (a.values - C1.array) / a.stderr
    assert z[0] > 2.5 and z[1] > 2.5  # the finding: the closed form is off by more than its error bars
    w = _bias_warnings(a)
    assert len(w) == 1 and "kx by +" in w[0] and "--refine" in w[0] and f"{BIAS_CHECK_Z:g} standard" in w[0]
    r = assess_calibration(v.corners, 4, image_size=v.image_size, refine=True)
    assert np.all(np.abs(r.values - C1.array) < 3 * r.stderr)  # the refinement it points to is right
    assert not _bias_warnings(r)


def test_few_views_no_bias_warning():
    """Below BIAS_CHECK_VIEWS nothing is checked; just above it, well-posed sets at the study's noises give no
    false alarm in 20 seeds (the test's rate at 3 sd: about 1 in 370 per parameter)."""
    for seed in range(20):
        v = synthetic_views(C1, n=BIAS_CHECK_VIEWS + 10, seed=seed, noise_px=(0.05, 0.2, 0.5)[seed % 3])
        assert not _bias_warnings(assess_calibration(v.corners, 4, image_size=v.image_size)), seed
