"""Scene specs: the rig kind and the parallelism index (18)."""
import numpy as np
import pytest

from study.geometry.camera import project_world
from study.geometry.so3 import angle_deg
from study.errors import InputError
from study.geometry.calibration import parallelism_index
from study.world.specs import load_spec


def test_parallelism_index_closed_form():
    sq = np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])
    assert parallelism_index(sq) == pytest.approx([1.0, 1.0])
    trap = np.array([[2.0, 1.0], [-2.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])  # P1P4 and P2P3 converge
    fp = parallelism_index(trap)
    c = abs(np.dot([1.0, 2.0], [-1.0, 2.0])) / 5.0  # |cos| between (1, 2) and (-1, 2)
    assert fp == pytest.approx([1.0, c])


def test_rig_placements_visible_in_both_cameras(tmp_path):
    rig = load_spec("scenes/render_rig.toml")
    assert [c.name for c in rig.cameras] == ["C1", "C2"]
    R12 = rig.relative_rotation()
    assert np.allclose(R12 @ R12.T, np.eye(3)) and 5 < angle_deg(R12, np.eye(3)) < 60
    rects = rig.sample_placements(6)
    again = rig.sample_placements(6)
    assert all(np.array_equal(a.corners_w, b.corners_w) for a, b in zip(rects, again))  # seeded
    W, H = rig.image_size
    for rc in rects:
        for j, cam in enumerate(rig.cameras):
            uv = project_world(rc.corners_w, cam.R, cam.t, cam.intrinsics)
            assert uv.min() >= 20 and uv[:, 0].max() <= W - 21 and uv[:, 1].max() <= H - 21
            Rv, tv = rig.view_of(rc, j)
            assert np.allclose(project_world(np.array([[rc.a, rc.b, 0.0]]), Rv, tv, cam.intrinsics)[0], uv[0])
            assert np.all(parallelism_index(uv) < 1 - 1e-6)


def test_rig_spec_errors(tmp_path):
    p = tmp_path / "r.toml"
    p.write_text('kind = "rig"\nseed = 1\n[cameras.C1]\neye_mm = [0, -2000, 0]\ntarget_mm = [0, 0, 0]\n')
    with pytest.raises(InputError, match="at least two"):
        load_spec(p)
    p.write_text('kind = "rig"\nseed = 1\n[cameras.C1]\neye_mm = [0, -2000, 0]\ntarget_mm = [0, 0, 0]\n'
                 '[cameras.C2]\neye_mm = [100, -2000]\ntarget_mm = [0, 0, 0]\n')
    with pytest.raises(InputError, match=r"cameras.C2.eye_mm: expected 3"):
        load_spec(p)


def test_load_spec_dispatches_every_kind(tmp_path):
    from study.world.rig import Rig
    from study.world.sampling import CalibrationSequence

    assert isinstance(load_spec("scenes/calibration_c1.toml"), CalibrationSequence)
    assert isinstance(load_spec("scenes/render_rig.toml"), Rig)
    assert type(load_spec("scenes/experiment1.toml")).__name__ == "ExperimentSpec"
    p = tmp_path / "x.toml"
    p.write_text('kind = "nope"\n')
    with pytest.raises(InputError, match="unknown or missing kind 'nope'.*rig.*experiment1"):
        load_spec(p)
