"""`run --view`: what streaming a run to the 3D viewer costs it (issue 19: at most 1.10x).

Whole runs (`end_to_end.run_once`) of a shortened ``task1-parallel`` (`SHORT`: no identification, the
circle at 0.1 m/s), each without the stream (the floor) and with `viewer.live.LiveView` streaming to
an .rrd file in a temporary folder (the same recording the native viewer would be sent; a file sink
needs no display), measured in the same section run. The figure is the runner's wall time per control
period, the stream's final send at `close` included (its cell copy is built before the run and is not
counted: it is set-up, like the run's own cell). Rounds are interleaved (floor, stream, floor, ...)
and x floor is the median of the per-round ratios; ``x_floor_best`` (best / best) beside it, as in
`bench.scenarios`. On a loaded host whole runs vary by more than the stream costs, so the stream's
own wall time is reported beside them: ``hook_us_per_cycle`` (`LiveView.busy_s`, its frames' work
and sends, per control period) and ``x_hook`` = 1 + it / the floor's period, the slow-down if none
of it were hidden behind the physics thread (it runs while the period's physics does), and
``x_cpu``, every thread's CPU time over the run with the stream / without (median of the rounds):
Rerun's own threads (batching, encoding, writing the file) are in it, and on a host with a spare
core they cost the run no wall time. Without rerun-sdk the section is skipped (None).
"""

from __future__ import annotations

import importlib.util
import statistics
import tempfile
import time
from pathlib import Path

from ..errors import ConfigError
from ..viewer.live import LiveView
from .end_to_end import _config, run_once

EXPERIMENT = "task1-parallel"
SHORT = ("identification.enabled=false", "circle.peak_speed_mps=0.1")
TARGET_X_FLOOR = 1.10  # issue 19: --view slows the run by at most 10 %


def _rerun_installed() -> bool:
    return importlib.util.find_spec("rerun") is not None  # the optional compliant[view] extra


def _streamed(overrides) -> dict:
    cfg = _config(EXPERIMENT, overrides)
    with tempfile.TemporaryDirectory(prefix="compliant-bench-view-") as d:
        view = LiveView(cfg, Path(d) / "view.rrd")
        r = run_once(EXPERIMENT, overrides, watch=view)
        t0, c0 = time.perf_counter(), time.process_time()
        view.close()
        close_s = time.perf_counter() - t0
        r["cpu_time_s"] += time.process_time() - c0
        size = (Path(d) / "view.rrd").stat().st_size
    r["close_s"] = close_s
    r["hook_us_per_cycle"] = 1e6 * view.busy_s / r["cycles"]
    r["frames"] = view.recorder.frames
    r["recording_mb"] = size / 1e6
    r["wall_us_per_cycle"] = 1e6 * (r["wall_time_s"] + close_s) / r["cycles"]
    return r


def run(quick: bool = True, rounds: int | None = None, overrides=(), progress=None) -> dict:
    """`rounds` interleaved rounds (default 1 quick, 3 full) of the run without and with the stream."""
    n = rounds if rounds is not None else (1 if quick else 3)
    if n < 1:
        raise ConfigError(f"viewer bench rounds = {n}; valid: a whole number >= 1")
    over = list(SHORT) + list(overrides)
    out = {"experiment": EXPERIMENT, "overrides": over, "rounds": n, "target_x_floor": TARGET_X_FLOOR}
    if not _rerun_installed():
        return out | {"skipped": "rerun-sdk not installed (pip install 'compliant[view]')", "x_floor": None}
    floor, streamed = [], []
    for i in range(n):
        if progress is not None:
            progress(f"viewer: {EXPERIMENT} without / with --view ({i + 1}/{n})")
        floor.append(run_once(EXPERIMENT, over))
        streamed.append(_streamed(over))
    pairs = [s["wall_us_per_cycle"] / f["wall_us_per_cycle"] for s, f in zip(streamed, floor, strict=True)]
    cpu = [s["cpu_time_s"] / f["cpu_time_s"] for s, f in zip(streamed, floor, strict=True)]
    us_f = [r["wall_us_per_cycle"] for r in floor]
    us_s = [r["wall_us_per_cycle"] for r in streamed]
    return out | {
        "floor_us_per_cycle": statistics.median(us_f), "floor_us_per_cycle_runs": us_f,
        "view_us_per_cycle": statistics.median(us_s), "view_us_per_cycle_runs": us_s,
        "x_floor": statistics.median(pairs), "x_floor_rounds": pairs, "x_floor_best": min(us_s) / min(us_f),
        "x_cpu": statistics.median(cpu), "x_cpu_rounds": cpu,
        "hook_us_per_cycle": statistics.median(r["hook_us_per_cycle"] for r in streamed),
        "x_hook": 1.0 + statistics.median(r["hook_us_per_cycle"] for r in streamed) / statistics.median(us_f),
        "frames": streamed[0]["frames"], "recording_mb": streamed[0]["recording_mb"],
        "close_s": statistics.median(r["close_s"] for r in streamed),
        "cycles": floor[0]["cycles"], "sim_time_s": floor[0]["sim_time_s"],
        "completed": all(r["completed"] for r in floor + streamed),
    }
