#!/usr/bin/env python
"""Example renders of scenes/render_rig.toml in cameras C1 and C2 with the detected features overlaid.

Writes results/figures/render_examples.{png,pdf}: the first rectangle placement and the box of the rig, seen
by both cameras; detected rectangle corners (P1 circled) and box face outlines, with their largest error.
"""
import argparse
import os


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rig-spec", default="scenes/render_rig.toml")
    args = ap.parse_args()
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
    import matplotlib.pyplot as plt
    import numpy as np

    from study.features import detect_box_faces, detect_rectangle
    from study.figures import save_figure
    from study.render import Box, Quad, Renderer
    from study.scenes import load_spec

    rig = load_spec(args.rig_spec)
    rect = rig.sample_placements(1)[0]
    bx = rig.boxes[0]
    rows = [("rectangle placement 0", [Quad(rect.corners_w, color=(1.0, 1.0, 1.0))]),
            ("box", [Box(bx.R, bx.center, bx.size, color=bx.color)])]
    fig, axes = plt.subplots(2, 2, figsize=(9, 7))
    with Renderer(rig.image_size) as r:
        for (label, prims), axrow in zip(rows, axes):
            for ax, cam in zip(axrow, rig.cameras):
                fr = r.render(prims, cam.K, cam.R, cam.t)
                ax.imshow(fr.rgb, extent=(-0.5, fr.rgb.shape[1] - 0.5, fr.rgb.shape[0] - 0.5, -0.5))
                truth = np.array(fr.truth["primitives"][0]["corners_uv"])
                try:
                    if isinstance(prims[0], Quad):
                        c = detect_rectangle(fr.rgb, name=cam.name)
                        err = np.abs(c - truth).max()
                        ax.plot(*np.vstack([c, c[:1]]).T, "-", color="C3", lw=0.8)
                        ax.plot(*c[0], "o", mfc="none", color="C3", ms=9)
                        for k, p in enumerate(c):
                            ax.annotate(f"P{k + 1}", p, textcoords="offset points", xytext=(4, 4), color="C3", fontsize=7)
                    else:
                        faces = detect_box_faces(fr.rgb, bx.color, name=cam.name)
                        err = max(np.linalg.norm(f["corners"][:, None] - truth[None], axis=-1).min(axis=1).max()
                                  for f in faces)
                        for f in faces:
                            c = f["corners"]
                            ax.plot(*np.vstack([c, c[:1]]).T, "-", color="y", lw=0.8)
                    ax.set_title(f"{label}, camera {cam.name}: max corner error {err:.3f} px", fontsize=8)
                except Exception as exc:  # noqa: BLE001 - a failure is shown, not hidden
                    ax.set_title(f"{label}, camera {cam.name}: {exc}", fontsize=6, color="r")
                ax.set_xticks([])
                ax.set_yticks([])
                ax.grid(False)
    fig.suptitle("scenes/render_rig.toml rendered (flat shading, 4x MSAA): detected corners P1..P4 and box faces")
    save_figure(fig, "results/figures/render_examples")


if __name__ == "__main__":
    main()
