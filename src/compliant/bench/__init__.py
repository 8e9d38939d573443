"""`compliant bench`: speed and memory figures, each beside its floor, measured in the same run.

    compliant bench [--quick] [--json FILE]
    python -m compliant.bench [--quick] [--json FILE] [--markdown FILE] [--only SECTION ...]

Sections (each a module of this package, each usable alone):

==============  ==========================================================  ==============
section         what                                                        floor
==============  ==========================================================  ==============
kinematics      fkine, jacob0, jdot_qd, ikine, analytic Jacobian per call   bare Pinocchio
dynamics        rne, inertia, task_inertia, accel, F/T compensation         bare Pinocchio
control         one `step` per scheme, median and p99                       Pinocchio work the step needs
cell            wall time per simulated second of the two-arm cell;         bare mj_step;
                building a cell from a URDF arm with meshes                 the RX160 DH cell
link            robot-link HMAC tag and check per datagram                  untagged encode
end_to_end      real-time factor of task1/task2-parallel, time shares        (targets)
scenarios       wall time per control period, UR5 and Panda scenarios          task1-parallel (RX160 pair)
viewer          run --view: wall time per control period streaming to        the run without it
                the 3D viewer (an .rrd file; target <= 1.10)
render          `compliant render` frames/s and x real time, 640x480 30 fps  an empty scene's draw
memory          peak RSS (and tracemalloc peak) of one run, subprocess       --
memory_length   peak RSS of task2-parallel at ~46, 300, 1800 s simulated:    the shortest run
                max / min (target <= 1.10); end-of-run time of the longest
==============  ==========================================================  ==============

`memory_length` takes tens of minutes (the 1800 s run): it runs only when asked
(`--only memory_length`), never by default.

`run()` returns one dict (meta, settings, sections, targets); `format_report`
renders it as text. Quick mode keeps the whole run near a minute, full near
five. A benchmark reports; no test asserts on these numbers.
"""

from __future__ import annotations

import json
import sys
import time
import traceback

from ..errors import ConfigError
from . import cell, control, dynamics, end_to_end, kinematics, link, memory, render, scenarios, timing, viewer
from .markdown import to_markdown
from .report import format_report, targets

SECTIONS = ("kinematics", "dynamics", "control", "cell", "link", "end_to_end", "scenarios", "viewer", "render", "memory")
LONG_SECTIONS = ("memory_length",)  # only when asked for by name


def _progress(enabled: bool):
    if not enabled:
        return None
    t0 = time.perf_counter()

    def say(what: str) -> None:
        sys.stderr.write(f"\r[{time.perf_counter() - t0:6.1f} s] {what[:70]:<70}")
        sys.stderr.flush()

    return say


def run(quick: bool = False, sections=SECTIONS, settings: timing.Settings | None = None, experiments=None,
        overrides=(), memory_trace: bool | None = None, progress: bool = False) -> dict:
    """Run the chosen sections; a failing section is recorded under `errors` and the others still run.

    settings: timing settings (default `timing.QUICK` or `timing.FULL`); experiments: end-to-end
    experiment names (default task1-parallel, task2-parallel); overrides: `--set` items applied to
    every end-to-end, scenarios and memory run (for short test runs); memory_trace: tracemalloc in the memory
    run (default: full mode only).
    """
    unknown = [s for s in sections if s not in SECTIONS + LONG_SECTIONS]
    if unknown:
        raise ConfigError(f"unknown bench section(s) {unknown}; valid: {', '.join(SECTIONS + LONG_SECTIONS)}")
    st = settings if settings is not None else (timing.QUICK if quick else timing.FULL)
    exps = tuple(experiments) if experiments is not None else end_to_end.EXPERIMENTS
    trace = (not quick) if memory_trace is None else bool(memory_trace)
    say = _progress(progress)
    res = {"mode": "quick" if quick else "full", "meta": timing.machine_info(), "settings": st.as_dict(),
           "sections": {}, "errors": {}}
    t0 = time.perf_counter()
    jobs = {
        "kinematics": lambda: kinematics.run(st, progress=say),
        "dynamics": lambda: dynamics.run(st, progress=say),
        "control": lambda: control.run(st, progress=say),
        "cell": lambda: cell.run(st, progress=say),
        "link": lambda: link.run(st, progress=say),
        "end_to_end": lambda: end_to_end.run(quick, exps, overrides, progress=say),
        "scenarios": lambda: scenarios.run(quick, overrides=overrides, progress=say),
        "viewer": lambda: viewer.run(quick, overrides=overrides, progress=say),
        "render": lambda: render.run(quick, progress=say),
        "memory": lambda: memory.measure(exps[-1], overrides, trace),
        "memory_length": lambda: memory.lengths(progress=say),
    }
    for name in SECTIONS + LONG_SECTIONS:
        if name not in sections:
            continue
        if say:
            say(name)
        ts = time.perf_counter()
        try:
            res["sections"][name] = jobs[name]()
            res["sections"][name]["section_wall_s"] = time.perf_counter() - ts
        except Exception as e:  # noqa: BLE001 - a benchmark reports a broken section and goes on
            res["errors"][name] = f"{type(e).__name__}: {e}"
            res["errors_traceback"] = res.get("errors_traceback", {}) | {name: traceback.format_exc()}
    if say:
        sys.stderr.write("\n")
    res["meta"]["drift_check"] = timing.drift_check()
    res["meta"]["load_end"] = timing.load()
    res["meta"]["total_wall_s"] = time.perf_counter() - t0
    res["targets"] = targets(res)
    return res


def main(quick: bool = False, json_path=None, markdown_path=None, sections=SECTIONS, progress=None) -> int:
    """Run, print the table, write JSON / Markdown if asked; exit status 1 if a section failed."""
    res = run(quick=quick, sections=sections, progress=sys.stderr.isatty() if progress is None else progress)
    print(format_report(res))
    if json_path:
        with open(json_path, "w") as fh:
            json.dump(res, fh, indent=1)
        print(f"wrote {json_path}")
    if markdown_path:
        with open(markdown_path, "w") as fh:
            fh.write(to_markdown(res))
        print(f"wrote {markdown_path}")
    return 1 if res["errors"] else 0


__all__ = ["SECTIONS", "LONG_SECTIONS", "run", "main", "format_report", "targets"]
