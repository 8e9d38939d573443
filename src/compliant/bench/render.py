"""`compliant render`'s speed (issue 19): frames per second and the ratio to real time at 640x480, 30 fps.

A short task1-parallel run (no identification, 0.1 m/s: 9 s of run time) is
written to a temporary folder and rendered as `compliant render` does it.
Rows, each the best of `REPEATS` passes over the same frames:

* ``draw, empty scene`` -- the floor: the same GL context and read-back with no
  geom drawn (clear and `mjr_readPixels`, no overlay);
* ``draw, the cell`` -- each frame's row applied and the cell drawn (no encoding);
* ``encode only`` -- ffmpeg fed the first 60 drawn frames, cycled, as many (the encoder's share);
* ``render_video`` -- the whole video: draw, overlay and H.264 through the pipe.

`x_real_time` = video seconds / wall seconds (the target: >= 3); CPU ms per
frame of this process and of ffmpeg (its child) say where the time goes on a
loaded machine, where the wall figures move with the other processes' load.
"""

from __future__ import annotations

import resource
import tempfile
import time
from pathlib import Path

import mujoco

from ..tasks.experiments import load_config
from ..tasks.runner import run_experiment
from ..viewer.render import FrameRenderer, check_encoder, open_writer, render_video
from ..viewer.scene import Replay

SIZE = (640, 480)
FPS = 30.0
TARGET_X_REAL_TIME = 3.0
REPEATS = 3
ENCODE_CLIP = 60  # frames kept for the encoder-only row (55 MB at 640x480)
SHORT = ("identification.enabled=false", "circle.peak_speed_mps=0.1")


def _child_cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _timed(fn, n: int) -> dict:
    best = None
    for _ in range(REPEATS):
        c0, ch0, t0 = time.process_time(), _child_cpu_s(), time.perf_counter()
        fn()
        wall = time.perf_counter() - t0
        row = {"frames": n, "wall_s": wall, "frames_per_s": n / wall, "cpu_ms_per_frame": 1e3 * (time.process_time() - c0) / n,
               "child_cpu_ms_per_frame": 1e3 * (_child_cpu_s() - ch0) / n}
        if best is None or row["wall_s"] < best["wall_s"]:
            best = row
    return best


def run(quick: bool = True, progress=None) -> dict:
    ffmpeg = check_encoder()
    with tempfile.TemporaryDirectory(prefix="compliant-bench-render-") as tmp:
        tmp = Path(tmp)
        if progress is not None:
            progress("render: a short task1-parallel run")
        run_experiment(load_config("task1-parallel", overrides=list(SHORT), seed=0), tmp / "run", progress=False,
                       figures=False)
        rp = Replay.from_run(tmp / "run")
        t_to = min(rp.t[-1], rp.t[0] + (4.0 if quick else 9.0))
        rows = rp.rows(t_to=t_to, fps=FPS)
        n = len(rows)
        w, h = SIZE
        out = {"size": list(SIZE), "fps": FPS, "frames": n, "video_s": n / FPS, "target_x_real_time": TARGET_X_REAL_TIME, "repeats": REPEATS,
               "rows": []}
        with FrameRenderer(rp, w, h, "cell", rows=rows) as fr:
            def empty():
                for _ in rows:  # the floor: no geoms, the same clear and read-back
                    fr._scene.ngeom = 0
                    mujoco.mjr_render(fr._rect, fr._scene, fr._ctx)
                    mujoco.mjr_readPixels(fr.raw, None, fr._rect, fr._ctx)

            def cell():
                for i in rows:
                    fr.draw(int(i))

            if progress is not None:
                progress("render: draw")
            floor = _timed(empty, n) | {"name": "draw, empty scene (floor)"}
            drawn = _timed(cell, n) | {"name": "draw, the cell"}
            clip = [fr.draw(int(i)).copy() for i in rows[:ENCODE_CLIP]]  # real frames for the encoder

        def encode():
            wr = open_writer(ffmpeg, tmp / "e.mp4", SIZE, FPS)
            wr.send(None)
            for k in range(n):
                wr.send(clip[k % len(clip)])
            wr.close()

        if progress is not None:
            progress("render: encode, video")
        enc = _timed(encode, n) | {"name": f"encode only ({len(clip)} frames cycled)"}
        video = _timed(lambda: render_video(rp, tmp / "v.mp4", fps=FPS, t_to=t_to, size=SIZE), n) | {"name": "render_video"}
    for r in (floor, drawn, enc, video):
        r["x_floor"] = floor["frames_per_s"] / r["frames_per_s"]  # time per frame over the floor's
        r["x_real_time"] = r["frames_per_s"] / FPS
        out["rows"].append(r)
    out["x_real_time"] = video["x_real_time"]
    out["frames_per_s"] = video["frames_per_s"]
    return out
