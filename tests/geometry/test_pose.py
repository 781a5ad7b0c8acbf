"""Pose detection, Sec. IV: exact recovery without noise, sign conventions, degenerate cases, the CLI."""
import json

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from study.geometry.camera import look_at, C1, C2, project, project_world, rectangle_corners
from study.geometry.so3 import angle_between_deg
from study.cli import main as cli_main
from study.errors import DegenerateGeometryError, InputError
from study.geometry.pose import (cuboid_rotation, interpretation_plane_angle_deg, line_direction, plane_normal,
                        plane_normal_from_points, project_to_so3, rectangle_lines, relative_rotation,
                        rotation_from_parallels, rotation_from_rectangle)


def random_views(rng, n, a=200.0, b=120.0, K=C1):
    """Random camera poses (R, t) that see the rectangle P1..P4 in front and inside the image."""
    Rs, ts = [], []
    while len(Rs) < n:
        R = Rotation.random(random_state=rng).as_matrix()
        t = np.array([*rng.uniform(-150, 150, 2), rng.uniform(1500, 3500)])
        Xc = rectangle_corners(a, b) @ R.T + t
        normal_c = R[:, 2]
        # the rectangle must face the camera obliquely (not edge-on, not exactly frontal)
        cosang = abs(normal_c @ (t / np.linalg.norm(t)))
        if np.all(Xc[:, 2] > 100) and 0.3 < cosang < 0.95:
            uv = project(Xc, K)
            if np.all((uv > 0) & (uv < [768, 576])):
                Rs.append(R)
                ts.append(t)
    return np.array(Rs), np.array(ts)


@pytest.mark.parametrize("method", ["svd", "paper"])
def test_rotation_from_rectangle_exact_and_batched(method):
    rng = np.random.default_rng(11)
    R, t = random_views(rng, 25)
    corners = project_world(rectangle_corners(200.0, 120.0), R, t, C1)          # (25, 4, 2)
    E = rotation_from_rectangle(corners, C1, method)
    assert E.shape == (25, 3, 3)
    assert np.allclose(E, R, atol=1e-9)
    for i in range(3):                                                          # unbatched gives the same
        assert np.allclose(rotation_from_rectangle(corners[i], C1.array, method), R[i], atol=1e-9)


def test_rotation_from_many_parallels_and_relative_rotation():
    rng = np.random.default_rng(5)
    R1, t1 = random_views(rng, 1, K=C1)
    R2, t2 = random_views(rng, 1, K=C2)
    ys, xs = np.linspace(-120, 120, 4), np.linspace(-200, 200, 3)
    LX = np.array([[[-200, y, 0], [200, y, 0]] for y in ys], float)
    LY = np.array([[[x, -120, 0], [x, 120, 0]] for x in xs], float)

    def img(L, R, t, K):
        return project_world(L.reshape(-1, 3), R, t, K).reshape(L.shape[0], 2, 2)

    for method in ("svd", "paper"):
        E1 = rotation_from_parallels(img(LX, R1[0], t1[0], C1), img(LY, R1[0], t1[0], C1), C1, method)
        E2 = rotation_from_parallels(img(LX, R2[0], t2[0], C2), img(LY, R2[0], t2[0], C2), C2, method)
        assert np.allclose(E1, R1[0], atol=1e-9) and np.allclose(E2, R2[0], atol=1e-9)
        R12 = relative_rotation(E1, E2)
        assert np.allclose(R12, R1[0] @ R2[0].T, atol=1e-9)
        # 1R2 maps camera-2 vectors into camera 1: a world direction seen in camera 2, mapped, equals camera 1's
        assert np.allclose(R12 @ (R2[0] @ [0.3, -0.5, 0.8]), R1[0] @ [0.3, -0.5, 0.8], atol=1e-9)


def test_sign_conventions_follow_corner_order():
    rng = np.random.default_rng(2)
    R, t = random_views(rng, 1)
    c = project_world(rectangle_corners(200.0, 120.0), R[0], t[0], C1)
    lx, ly = rectangle_lines(c)
    assert np.allclose(lx[0], c[[1, 0]]) and np.allclose(ly[1], c[[3, 0]])  # P2->P1 is +X, P4->P1 is +Y
    E = rotation_from_rectangle(c, C1)
    # columns: world +X and +Y in the camera, i.e. the directions P2->P1 and P4->P1 (Fig. 1)
    X = rectangle_corners(200.0, 120.0) @ R[0].T
    assert np.allclose(E[:, 0], (X[0] - X[1]) / np.linalg.norm(X[0] - X[1]), atol=1e-9)
    assert np.allclose(E[:, 1], (X[0] - X[3]) / np.linalg.norm(X[0] - X[3]), atol=1e-9)
    assert np.allclose(E[:, 2], np.cross(E[:, 0], E[:, 1]))
    # reversing the X lines turns world X (and so Z) around
    Ef = rotation_from_parallels(lx[:, ::-1], ly, C1)
    assert np.allclose(Ef, R[0] @ np.diag([-1.0, 1.0, -1.0]), atol=1e-9)


def rig():
    R1, t1 = np.eye(3), np.zeros(3)
    R2, t2 = look_at(np.array([600.0, -100.0, 200.0]), np.array([0.0, 0.0, 2000.0]), up=(0.0, -1.0, 0.0))
    return R1, t1, R2, t2


def test_line_direction_exact_from_unmatched_points():
    rng = np.random.default_rng(3)
    R1, t1, R2, t2 = rig()
    R12 = R1 @ R2.T
    n = 400
    A = rng.uniform([-150, -100, 1800], [150, 100, 2200], (n, 3))
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    B = A + rng.uniform(100, 300, (n, 1)) * d
    s = rng.uniform(-0.5, 1.5, (n, 2))                      # other points of the same lines for camera 2
    X2 = A[:, None] + s[..., None] * (B - A)[:, None]
    p1 = project(np.stack([A, B], 1) @ R1.T + t1, C1)
    p2 = project(X2 @ R2.T + t2, C2)
    ang = interpretation_plane_angle_deg(p1, p2, C1, C2, R12)
    ok = ang > 0.5
    L = line_direction(p1[ok], p2[ok], C1, C2.array, R12)
    assert L.shape == (ok.sum(), 3)
    assert np.allclose(np.linalg.norm(L, axis=-1), 1.0)
    assert angle_between_deg(L, d[ok] @ R1.T).max() < 1e-7           # oriented from P11 to P12 as well
    # reversing camera 1's points reverses the direction; reversing camera 2's does not
    assert np.allclose(line_direction(p1[ok][:, ::-1], p2[ok], C1, C2, R12), -L)
    assert np.allclose(line_direction(p1[ok], p2[ok][:, ::-1], C1, C2, R12), L)


def test_line_in_an_epipolar_plane_is_degenerate():
    R1, t1, R2, t2 = rig()
    R12 = R1 @ R2.T
    c2 = -R2.T @ t2                                           # camera 2's centre in the rig (= camera 1) frame
    A = np.array([0.0, 0.0, 2000.0])
    B = A + 0.3 * c2 + 0.2 * A                               # A, B and both centres in one plane
    X = np.stack([A, B])
    good = np.stack([A, A + [200.0, 50.0, 10.0]])
    p1 = np.stack([project(good @ R1.T + t1, C1), project(X @ R1.T + t1, C1)])
    p2 = np.stack([project(good @ R2.T + t2, C2), project(X @ R2.T + t2, C2)])
    ang = interpretation_plane_angle_deg(p1, p2, C1, C2, R12)
    assert ang[0] > 1.0 and ang[1] < 1e-6                      # the companion reports without raising
    with pytest.raises(DegenerateGeometryError, match=r"line 1: the two interpretation planes are .* deg apart"):
        line_direction(p1, p2, C1, C2, R12)
    # a nearly degenerate line passes when the threshold allows it
    assert line_direction(p1[:1], p2[:1], C1, C2, R12, min_plane_angle_deg=0.0).shape == (1, 3)


def test_degenerate_and_bad_inputs():
    rng = np.random.default_rng(4)
    R, t = random_views(rng, 1)
    c = project_world(rectangle_corners(200.0, 120.0), R[0], t[0], C1)
    lx, ly = rectangle_lines(c)
    with pytest.raises(InputError, match="at least two lines"):
        rotation_from_parallels(lx[:1], ly, C1)
    with pytest.raises(DegenerateGeometryError, match="lines_x.*one image line"):
        rotation_from_parallels(np.stack([lx[0], lx[0]]), ly, C1)
    with pytest.raises(DegenerateGeometryError, match="lines_y.*coincide"):
        rotation_from_parallels(lx, np.stack([ly[0], ly[0][[0, 0]]]), C1)
    with pytest.raises(DegenerateGeometryError, match="parallel directions"):
        rotation_from_parallels(lx, lx, C1)
    with pytest.raises(InputError, match="non-finite"):
        rotation_from_rectangle(np.where(np.arange(8).reshape(4, 2) == 3, np.nan, c), C1)
    with pytest.raises(InputError, match="corners: expected shape"):
        rotation_from_rectangle(c[:3], C1)
    with pytest.raises(InputError, match="method"):
        rotation_from_rectangle(c, C1, "qr")
    with pytest.raises(InputError, match="kx and ky must be positive"):
        rotation_from_rectangle(c, [0.0, 1.0, 0.0, 0.0])
    with pytest.raises(InputError, match="R_2w: not a rotation"):
        relative_rotation(np.eye(3), 2 * np.eye(3))
    p = np.array([[100.0, 100.0], [100.0, 100.0]])
    with pytest.raises(DegenerateGeometryError, match="points1.*coincide"):
        line_direction(p, p + [[0, 0], [30, 5]], C1, C2, np.eye(3))


def test_plane_normal_and_cuboid_rotation():
    rng = np.random.default_rng(6)
    R = Rotation.random(random_state=rng).as_matrix()
    d = np.array([[1.0, 0.2, 0.0], [-0.3, 1.0, 0.0], [0.5, 0.5, 0.0]]) @ R.T   # in the plane z = 0, rotated
    assert np.allclose(plane_normal(d[:2]), R[:, 2])                           # n = d1 x d2 orientation
    assert np.allclose(plane_normal(d), R[:, 2])
    assert np.allclose(plane_normal(d[[1, 0]]), -R[:, 2])
    with pytest.raises(DegenerateGeometryError, match="parallel"):
        plane_normal([d[0], 2 * d[0]])
    with pytest.raises(InputError, match="k >= 2"):
        plane_normal(d[:1])
    # cuboid: exact edges give R; perturbed edges give a rotation close to R
    assert np.allclose(cuboid_rotation(R[:, 0], R[:, 1], R[:, 2]), R)
    noisy = R + rng.normal(0, 0.01, (3, 3))
    E = cuboid_rotation(noisy[:, 0], noisy[:, 1], noisy[:, 2])
    assert np.allclose(E @ E.T, np.eye(3)) and np.linalg.det(E) == pytest.approx(1.0)
    assert np.degrees(Rotation.from_matrix(E.T @ R).magnitude()) < 2.0
    with pytest.raises(InputError, match="left-handed"):
        cuboid_rotation(R[:, 0], R[:, 1], -R[:, 2])
    with pytest.raises(DegenerateGeometryError, match="coplanar"):
        cuboid_rotation(R[:, 0], R[:, 1], R[:, 0] + R[:, 1])
    assert np.allclose(project_to_so3(3.0 * R), R)


def test_plane_normal_from_three_image_points():
    R1, t1, R2, t2 = rig()
    Rp = Rotation.from_euler("xyz", [30, -20, 10], degrees=True).as_matrix()
    P = np.array([[0, 0, 0], [150, 0, 0], [0, 100, 0], [120, 90, 0]], float) @ Rp.T + [0, 0, 2000.0]
    p1 = project(P @ R1.T + t1, C1)
    p2 = project(P @ R2.T + t2, C2)
    n_true = np.cross(P[1] - P[0], P[2] - P[0])
    n_true /= np.linalg.norm(n_true)
    assert np.allclose(plane_normal_from_points(p1[:3], p2[:3], C1, C2, R1 @ R2.T), n_true, atol=1e-9)
    assert np.allclose(plane_normal_from_points(p1, p2, C1, C2, R1 @ R2.T), n_true, atol=1e-9)
    with pytest.raises(InputError, match="k >= 3"):
        plane_normal_from_points(p1[:2], p2[:2], C1, C2, R1 @ R2.T)


# ------------------------------------------------------------------------------------------------ CLI
def _pose_doc():
    R1, t1, R2, t2 = rig()
    Rw = Rotation.from_euler("xyz", [25, -30, 15], degrees=True).as_matrix()
    R1w, R2w = R1 @ Rw, R2 @ Rw
    X = rectangle_corners(150.0, 100.0) @ Rw.T + [0, 0, 2000.0]
    c1 = project(X @ R1.T + t1, C1)
    c2 = project(X @ R2.T + t2, C2)
    return {"camera1": C1.as_dict(), "camera2": C2.as_dict(), "corners1": c1.tolist(), "corners2": c2.tolist()}, R1w, R2w


def test_cli_camera_pose(tmp_path, capsys):
    doc, R1w, R2w = _pose_doc()
    f = tmp_path / "pose.json"
    f.write_text(json.dumps(doc))
    assert cli_main(["camera-pose", str(f)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert np.allclose(out["R1w"], R1w, atol=1e-9) and np.allclose(out["R2w"], R2w, atol=1e-9)
    assert np.allclose(out["R12"], R1w @ R2w.T, atol=1e-9)


def test_cli_line_pose(tmp_path, capsys):
    R1, t1, R2, t2 = rig()
    A = np.array([[0, 0, 2000.0], [50, -40, 1900]])
    d = np.array([[0.8, 0.1, 0.3], [-0.2, 0.9, -0.1]])
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    lines = []
    for a, u in zip(A, d):
        p1 = project(np.stack([a, a + 200 * u]) @ R1.T + t1, C1)
        p2 = project(np.stack([a + 30 * u, a + 150 * u]) @ R2.T + t2, C2)
        lines.append({"points1": p1.tolist(), "points2": p2.tolist()})
    doc = {"camera1": C1.as_dict(), "camera2": C2.as_dict(), "R12": (R1 @ R2.T).tolist(), "lines": lines}
    f = tmp_path / "lines.json"
    f.write_text(json.dumps(doc))
    assert cli_main(["line-pose", str(f)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert np.allclose(out["directions_c1"], d, atol=1e-9)


@pytest.mark.parametrize("cmd, edit, msg", [
    ("camera-pose", lambda d: d.pop("corners2"), "missing field 'corners2'"),
    ("camera-pose", lambda d: d.update(corners1=[[1, 2]] * 3), "corners1: expected shape"),
    ("camera-pose", lambda d: d["camera1"].pop("kx"), "camera1: missing kx"),
    ("camera-pose", lambda d: d.update(corners1=[[100, 100]] * 4), "corners1: .*coincide"),
    ("line-pose", lambda d: d.update(R12=[[2, 0, 0], [0, 1, 0], [0, 0, 1]]), "R12: not a rotation"),
    ("line-pose", lambda d: d.update(lines=[]), "lines: expected a non-empty list"),
    ("line-pose", lambda d: d["lines"][0].pop("points2"), r"lines\[0\]: missing field 'points2'"),
    ("line-pose", lambda d: d["lines"][0].update(points2=d["lines"][0]["points1"]), "lines: line 0: .*interpretation planes"),
])
def test_cli_errors_are_one_line_exit_2(tmp_path, capsys, cmd, edit, msg):
    if cmd == "camera-pose":
        doc = _pose_doc()[0]
    else:
        p = [[300.0, 200.0], [500.0, 260.0]]
        doc = {"camera1": C1.as_dict(), "camera2": C1.as_dict(), "R12": np.eye(3).tolist(),
               "lines": [{"points1": p, "points2": [[200.0, 100.0], [260.0, 400.0]]}]}
    edit(doc)
    f = tmp_path / "in.json"
    f.write_text(json.dumps(doc))
    assert cli_main([cmd, str(f)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith(f"study {cmd}: error: {f}")
    import re
    assert re.search(msg, err), err


def test_cli_missing_file(tmp_path, capsys):
    assert cli_main(["line-pose", str(tmp_path / "nope.json")]) == 2
    assert "no such file" in capsys.readouterr().err


def test_batched_intrinsics_per_view():
    rng = np.random.default_rng(12)
    R, t = random_views(rng, 4, K=C1)
    Ks = np.array([C1.array, C2.array, C1.array * [1.1, 0.9, 1, 1], C2.array])
    c = np.stack([project_world(rectangle_corners(200.0, 120.0), R[i], t[i], Ks[i]) for i in range(4)])
    for method in ("svd", "paper"):
        assert np.allclose(rotation_from_rectangle(c, Ks, method), R, atol=1e-9)
