"""Experiments 1 and 2 in the loop against ground truth, the start-up calibration, the spec parser, the
rendered observer's features, and the ``study experiment`` command's outputs and errors."""
import copy
import json
import os
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from study.geometry.camera import project_world
from study.geometry.so3 import angle_deg
from study.cli import main
from study.errors import InputError
from study.control import R_1R_ALIGNED
from study.world.specs import LOADERS
from study.experiments.visual_control import (RunConfig, load_experiment, run_pose_based,
                               run_position_based)

SCENES = Path(__file__).resolve().parents[2] / "scenes"


@pytest.fixture(scope="module")
def spec1():
    return load_experiment(1)


@pytest.fixture(scope="module")
def spec2():
    return load_experiment(2)


def test_c1_is_aligned_with_the_robot_frame(spec1):
    c1 = spec1.scene.cameras[0]
    assert np.allclose(c1.R, R_1R_ALIGNED)
    # moving along robot x moves the image point horizontally only, along robot z vertically only
    p = spec1.scene.object_center
    uv = project_world(np.array([p, p + [50.0, 0, 0], p + [0, 0, 50.0]]), c1.R, c1.t, c1.intrinsics)
    assert abs(uv[1, 1] - uv[0, 1]) < 1e-9 and uv[1, 0] > uv[0, 0]
    assert abs(uv[2, 0] - uv[0, 0]) < 1e-9 and uv[2, 1] < uv[0, 1]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_experiment1_converges_to_the_true_target(spec1, seed):
    r = run_pose_based(spec1, RunConfig(seed=seed, noise_px=0.15))
    s = r.summary
    assert s["converged"] and s["steps"] < spec1.control.max_steps
    # ground truth from the simulated robot, independent of the loop's estimates
    err = np.linalg.norm(r.final_H[:3, 3] - spec1.scene.object_center)
    assert err == pytest.approx(s["final_position_error_mm"]) and err <= 2.0
    assert angle_deg(r.final_H[:3, :3], spec1.scene.desired_R) <= 1.0
    # the first three steps are constant 25 mm steps along the estimated direction (42)
    steps = np.array([[row["x_mm"], row["y_mm"], row["z_mm"]] for row in r.rows[:4]])
    assert np.linalg.norm(np.diff(steps, axis=0), axis=1) == pytest.approx([25.0] * 3, abs=0.5)
    assert all(row["step_mm"] <= 25.0 + 1e-9 for row in r.rows)


def test_experiment1_without_noise_is_nearly_exact(spec1):
    s = run_pose_based(spec1, RunConfig(seed=5, noise_px=0.0)).summary
    assert s["converged"]
    assert s["final_position_error_mm"] < 1.0 and s["final_orientation_error_deg"] < 0.1
    assert s["R_12_error_deg"] < 0.01
    for c in s["calibration"]:
        assert c["estimated"]["kx"] == pytest.approx(c["truth"]["kx"], rel=1e-4)


def test_self_calibration_in_the_loop_is_close_to_truth(spec1):
    s = run_pose_based(spec1, RunConfig(seed=3, noise_px=0.15)).summary
    for c in s["calibration"]:
        assert c["estimated"]["kx"] == pytest.approx(c["truth"]["kx"], rel=0.01)
        assert c["estimated"]["u0"] == pytest.approx(c["truth"]["u0"], abs=15.0)
    assert s["R_12_error_deg"] < 1.5


@pytest.mark.parametrize("seed", [0, 1])
def test_experiment2_both_methods_reach_the_target(spec2, seed):
    cfg = RunConfig(seed=seed, noise_px=0.15)
    for fn in (run_pose_based, run_position_based):
        r = fn(spec2, cfg)
        s = r.summary
        assert s["converged"], fn.__name__
        tip = r.final_H[:3, 3]
        assert np.linalg.norm(tip - spec2.scene.object_center) <= 2.0
        axis_err = np.degrees(np.arccos(np.clip(r.final_H[:3, 2] @ spec2.scene.desired_R[:, 2], -1, 1)))
        assert axis_err == pytest.approx(s["final_orientation_error_deg"], abs=1e-6) and axis_err <= 1.5


def test_baseline_orientation_degrades_with_extrinsic_error_pose_based_needs_none(spec2):
    """Noise-free, true intrinsics: a 2 deg / 10 mm extrinsic error leaves the baseline's position closed-loop
    (tool and target triangulated alike) but tilts its tool axis; the pose-based loop uses no extrinsics."""
    ori_bl, ori_bl0, ori_pb = [], [], []
    for seed in range(4):
        cfg = RunConfig(seed=seed, noise_px=0.0, extrinsic_deg=2.0, extrinsic_mm=10.0, intrinsic_error=0.0)
        cfg0 = RunConfig(seed=seed, noise_px=0.0, extrinsic_deg=0.0, extrinsic_mm=0.0, intrinsic_error=0.0,
                         baseline_intrinsic_error=0.0)
        ori_bl.append(run_position_based(spec2, cfg).summary["final_orientation_error_deg"])
        ori_bl0.append(run_position_based(spec2, cfg0).summary["final_orientation_error_deg"])
        ori_pb.append(run_pose_based(spec2, cfg).summary["final_orientation_error_deg"])
    assert np.median(ori_bl) > 0.5 and np.median(ori_bl0) < 0.1 and np.median(ori_pb) < 0.1


def _spec_dict(n: int) -> dict:
    return tomllib.loads((SCENES / f"experiment{n}.toml").read_text())


@pytest.mark.parametrize("mutate, msg", [
    (lambda d: d.pop("object"), "missing table \\[object\\]"),
    (lambda d: d["cameras"]["C1"].update(aligned_with_robot=False), "parallel to W_r"),
    (lambda d: d["tool"].update(kind="sphere"), "tool.kind"),
    (lambda d: d["control"].update(k_theta="fast"), "k_theta: expected a number"),
    (lambda d: d["object"].update(band_mm=500.0), "band_mm"),
    (lambda d: d.update(kind="experiment3"), "kind must be"),
])
def test_spec_errors_name_the_field(mutate, msg):
    d = copy.deepcopy(_spec_dict(1))
    mutate(d)
    with pytest.raises(InputError, match=msg):
        LOADERS["experiment1"](d, "experiment1")


def test_cli_writes_trajectory_and_summary(tmp_path, capsys):
    out = tmp_path / "e2"
    assert main(["experiment", "2", "--observer", "analytic", "--seed", "4", "--noise-px", "0.1", "--out", str(out)]) == 0
    df = pd.read_csv(out / "trajectory.csv")
    s = json.loads((out / "summary.json").read_text())
    for col in ("step", "x_mm", "y_mm", "z_mm", "roll_deg", "pitch_deg", "yaw_deg", "est_distance_mm",
                "true_distance_mm", "method"):
        assert col in df.columns
    for m in ("pose_based", "position_based"):
        for k in ("converged", "steps", "final_position_error_mm", "final_orientation_error_deg"):
            assert k in s[m]
        d = df[df.method == m]
        assert len(d) == s[m]["steps"] + 1
        last = d.iloc[-1]
        assert last.true_distance_mm == pytest.approx(s[m]["final_position_error_mm"])
    assert s["seed"] == 4 and s["noise_px"] == 0.1


@pytest.mark.parametrize("argv, msg", [
    (["experiment", "1", "--noise-px", "-0.5", "--out", "{tmp}/x"], "--noise-px"),
    (["experiment", "1", "--noise-px", "nan", "--out", "{tmp}/x"], "--noise-px"),
    (["experiment", "1", "--seed", "-3", "--out", "{tmp}/x"], "--seed"),
    (["experiment", "1", "--out", "{tmp}/file"], "not a directory"),
])
def test_cli_errors_are_one_line_exit_2(tmp_path, capsys, argv, msg):
    (tmp_path / "file").write_text("x")
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert msg in err and err.count("\n") == 1 and "Traceback" not in err


def test_cli_rejects_unknown_experiment(capsys):
    with pytest.raises(SystemExit) as e:
        main(["experiment", "3", "--out", "/tmp/never"])
    assert e.value.code == 2
    assert "invalid choice" in capsys.readouterr().err


@pytest.mark.render
def test_rendered_observer_matches_exact_projection(spec1, spec2):
    """Features detected in the rendered images agree with the exact projections (same corner labels)."""
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
    from study.errors import RenderError
    from study.world.observers import AnalyticObserver, RenderedObserver

    for spec in (spec1, spec2):
        try:
            ob = RenderedObserver(spec.scene, 0.0, 0, image_noise=0.0)
        except RenderError as exc:
            pytest.skip(str(exc))
        with ob:
            got = ob.observe(spec.start_H)
        exact = AnalyticObserver(spec.scene, 0.0, 0).observe(spec.start_H)
        for g, e in zip(got, exact):
            assert np.abs(g["object"] - e["object"]).max() < 0.5
            assert np.linalg.norm(g["tool"] - e["tool"]) < 1.0


def test_c1_misalignment_biases_experiment1_not_experiment2(spec1, spec2):
    """1R_r is assumed from C1's placement: a C1 rotated by 2 deg from W_r's axes tilts Experiment 1's final
    pose (desired pose from vision, measured pose from the controller) by about 2 deg, while Experiment 2,
    whose tool direction and object normal are both measured in C1, still aligns exactly."""
    cfg = RunConfig(seed=2, noise_px=0.0, intrinsic_error=0.0, c1_misalignment_deg=2.0)
    s1 = run_pose_based(spec1, cfg).summary
    s2 = run_pose_based(spec2, cfg).summary
    assert s1["converged"] and s2["converged"]
    assert s1["final_orientation_error_deg"] == pytest.approx(2.0, abs=0.2)
    assert s2["final_orientation_error_deg"] < 0.1
    assert s1["final_position_error_mm"] < 2.0 and s2["final_position_error_mm"] < 2.0
