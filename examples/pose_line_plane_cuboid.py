"""Pose without point correspondences (Sec. IV): two cameras see a rectangle, which gives their rotations and R12
(27)-(29); then the direction of a line, the normal of a plane and the rotation of a cuboid (30)-(35), each with
its 95 % error bound. Seeded pixel noise of 0.1 px; the truth is printed beside every answer.

The same on the command line: ``study camera-pose``, ``study line-pose``, ``study plane-pose``, ``study cuboid-pose``.

    python examples/pose_line_plane_cuboid.py
"""
import numpy as np

import study
from study.geometry.camera import C1, C2, look_at, project_world, rectangle_corners
from study.geometry.so3 import angle_between_deg, angle_deg

rng = np.random.default_rng(2006)
noise = 0.1  # px


def seen(points_w, R, t, K):
    """Image points of world points in a camera, with seeded pixel noise."""
    uv = project_world(np.asarray(points_w, dtype=float), R, t, K)
    return uv + rng.normal(0.0, noise, uv.shape)


R1, t1 = look_at([600.0, -900.0, 2600.0], [0.0, 0.0, 0.0], up=(0.3, 1.0, 0.0))  # x_c = R x_w + t, world: the rectangle
R2, t2 = look_at([-700.0, -800.0, 2500.0], [0.0, 0.0, 0.0], up=(-0.2, 1.0, 0.0))
P = rectangle_corners(300.0, 200.0)  # P1..P4 of Fig. 1 (mm)
rect = study.assess_camera_pose(seen(P, R1, t1, C1), C1, seen(P, R2, t2, C2), C2, noise_px=noise)
R12 = rect.R12
print(f"R12: {float(angle_deg(R12, R1 @ R2.T)):.3f} deg from the truth (95 % bound {rect.R12_bound95_deg:.3f})")

ends = np.array([[[-200.0, -150.0, 0.0], [250.0, 100.0, 300.0]]])  # a line in space (mm)
lines = study.assess_line_pose(seen(ends, R1, t1, C1), seen(ends, R2, t2, C2), C1, C2, R12, noise_px=noise)
d = R1 @ (ends[0, 1] - ends[0, 0])
d /= np.linalg.norm(d)
print(f"line: {float(angle_between_deg(lines.directions[0], d)):.3f} deg from the truth "
      f"(95 % bound {lines.bound95_deg[0]:.3f}), status {lines.status[0]!r}")

face = np.array([[-250.0, -200.0, 150.0], [200.0, -150.0, 200.0], [-150.0, 250.0, 100.0]])  # a tilted plane
plane = study.assess_plane_pose(seen(face, R1, t1, C1), seen(face, R2, t2, C2), C1, C2, R12, noise_px=noise)
n = R1 @ np.cross(face[1] - face[0], face[2] - face[0])
n /= np.linalg.norm(n)
print(f"plane: {float(angle_between_deg(plane.normal, n)):.3f} deg from the truth "
      f"(95 % bound {plane.bound95_deg:.3f})")

corner = np.array([-100.0, -50.0, 0.0])  # a cuboid standing on the rectangle's plane, axes along the world's
edges = np.stack([[corner, corner + 200.0 * e] for e in np.eye(3)])
box = study.assess_cuboid_pose(seen(edges, R1, t1, C1), seen(edges, R2, t2, C2), C1, C2, R12, noise_px=noise)
print(f"cuboid: {float(angle_deg(box.R, R1)):.3f} deg from the truth (95 % bound {box.bound95_deg:.3f})")
