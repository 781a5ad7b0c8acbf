#!/usr/bin/env python
"""Frames per second of rendering and feature extraction at 768x576 -> results/bench/render.csv."""
import argparse
import os
import time


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", default="scenes/calibration_c1.toml")
    ap.add_argument("--frames", type=int, default=40)
    args = ap.parse_args()
    os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
    import numpy as np
    import pandas as pd

    from study.geometry.camera import rectangle_corners
    from study.world.features import detect_bar, detect_rectangle
    from study.io import write_csv
    from study.world.primitives import Bar, Quad
    from study.world.render import Renderer, select_platform
    from study.experiments.render import calibration_views

    seq, R, t = calibration_views("C1", n=args.frames, spec=args.spec)
    quad = Quad(rectangle_corners(seq.a, seq.b), color=(1.0, 1.0, 1.0))
    rows = []
    t0 = time.perf_counter()
    r = Renderer(seq.image_size)
    first = r.render([quad], seq.camera, R[0], t[0])
    rows.append({"case": "renderer_open_and_first_frame", "frames": 1, "seconds": time.perf_counter() - t0})

    def timed(case, fn, n):
        t1 = time.perf_counter()
        for i in range(n):
            fn(i)
        dt = time.perf_counter() - t1
        rows.append({"case": case, "frames": n, "seconds": dt, "fps": n / dt})

    frames = []
    timed("render_quad", lambda i: frames.append(r.render([quad], seq.camera, R[i], t[i]).rgb), args.frames)
    # a moving tool: the mesh is rebuilt for each new pose (Quad corners change), the bar is re-posed
    timed("render_quad_moving_tool_bar", lambda i: r.render(
        [quad, Quad(rectangle_corners(40, 30) + [0, 0, 50 + i], color=(0.95, 0.5, 0.1), marker=False),
         Bar([200.0, 0, 300 - i], [60.0, 20.0, 100.0], 4.0)], seq.camera, R[i], t[i]), args.frames)
    timed("render_quad_noise_blur", lambda i: r.render([quad], seq.camera, R[i], t[i], noise_sigma=5.0,
                                                       blur_sigma=1.0, seed=i), args.frames)
    timed("detect_rectangle", lambda i: detect_rectangle(frames[i]), args.frames)
    timed("detect_rectangle_by_colour", lambda i: detect_rectangle(frames[i], (1.0, 1.0, 1.0)), args.frames)
    from study.geometry.camera import look_at

    Rb, tb = look_at([300.0, -2500.0, 600.0], [0.0, 0.0, 0.0])
    bar = Bar([150.0, -100.0, 200.0], [-60.0, 0.0, -50.0], radius=4.0)
    bimg = r.render([bar], seq.camera, Rb, tb).rgb
    timed("detect_bar", lambda i: detect_bar(bimg, bar.color, bar.tip_color), args.frames)
    r.close()
    df = pd.DataFrame(rows)
    df.insert(0, "image_size", f"{seq.image_size[0]}x{seq.image_size[1]}")
    df.insert(1, "platform", select_platform())
    df["first_frame_ok"] = bool(np.asarray(first.rgb).any())
    write_csv("results/bench/render.csv", df)
    print(df.to_string(index=False))


if __name__ == "__main__":
    main()
