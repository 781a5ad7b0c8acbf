"""plane-pose near its singular regime (issue 18): the 95 % bound of the normal, with its second-order term
(:data:`study.geometry.uncertainty.PLANE_SECOND_ORDER`), holds 95 +- 3 % of the errors over short-baseline point
sets (Monte Carlo: the coverage study's sampler at seeds of its own, against the planted plane), and without the
term it covers less where the information is low (so the test can fail)."""
import numpy as np
import pytest

from study.errors import StudyError
from study.experiments.coverage import PLANE_KINDS, SIGMAS, plane_points
from study.geometry import uncertainty
from study.geometry.assessed import assess_plane_pose
from study.geometry.camera import C1, C2
from study.geometry.so3 import angle_between_deg


def _errors(n_cases: int):
    out = []
    for case in range(n_cases):
        rng = np.random.default_rng([97, case])
        p1, p2, R12, n = plane_points(rng, **PLANE_KINDS["short_baseline"])
        s = float(rng.choice(SIGMAS))
        q1, q2 = p1 + rng.normal(0, s, p1.shape), p2 + rng.normal(0, s, p2.shape)
        try:
            ans = assess_plane_pose(q1, q2, C1, C2, R12, noise_px=s)
        except StudyError:
            continue
        *_, snr = uncertainty.plane_normal_uncertainty(q1, q2, C1, C2, R12, s, use=ans.used)
        out.append((float(angle_between_deg(ans.normal, n)), ans.bound95_deg, snr))
    return np.array(out)


def test_short_baseline_plane_bound_covers(monkeypatch):
    a = _errors(800)
    assert len(a) >= 212  # 2 binomial standard errors of 95 % within 3 %
    cov = np.mean(a[:, 0] <= a[:, 1])
    assert 0.92 <= cov <= 0.98, cov
    low = a[:, 2] < 50
    # the first order alone (the bound divided by its second-order factor) covers less where snr is low
    first = a[:, 1] / np.sqrt(1 + uncertainty.PLANE_SECOND_ORDER / a[:, 2])
    assert np.mean(a[low, 0] <= first[low]) < np.mean(a[low, 0] <= a[low, 1]) - 0.02


@pytest.mark.parametrize("c", [0.0])
def test_second_order_term_is_used(monkeypatch, c):
    """The factor is applied: with the constant set to 0 the same input gets a smaller bound."""
    rng = np.random.default_rng([97, 3])
    p1, p2, R12, _ = plane_points(rng, **PLANE_KINDS["short_baseline"])
    b = uncertainty.plane_normal_uncertainty(p1, p2, C1, C2, R12, 0.1)[3]
    monkeypatch.setattr(uncertainty, "PLANE_SECOND_ORDER", c)
    assert uncertainty.plane_normal_uncertainty(p1, p2, C1, C2, R12, 0.1)[3] < b
