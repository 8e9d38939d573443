"""Peak memory of an end-to-end run, measured in a fresh subprocess.

    python -m compliant.bench.memory EXPERIMENT [--tracemalloc] [--set KEY=VALUE ...]

The child imports the package, records its peak resident set so far
(Linux: ``VmHWM`` of /proc/self/status; elsewhere
``resource.getrusage(RUSAGE_SELF).ru_maxrss``, which on Linux can carry the
parent's peak across fork/exec and is reported beside it), runs the experiment
as `compliant run` does (`runner.run_experiment`: the loop, then the
end-of-run metrics and figures, whose wall time it reports as `end_of_run_s`)
and records the peak again; with ``--tracemalloc`` it also reports the peak of Python-level
allocations during the run (tracemalloc slows the run several times, so the
full benchmark only). It prints one JSON object on stdout; `measure` runs it.

`lengths` is the row "memory vs run length": task2-parallel stretched to about
46 s, 300 s and 1800 s of simulated time (`LENGTHS`: the swing's periods and the
circle's speed), each in a fresh subprocess, and the ratio of the largest peak
RSS to the smallest (a run's memory must not grow with its length: target
<= 1.10) beside the end-of-run time of the longest. The 1800 s run takes tens of
minutes: `python -m compliant.bench --only memory_length`, not part of the
default sections.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import compliant.tasks.runner as runner
from compliant.tasks.experiments import load_config

from ..errors import CompliantError


def _proc_status_mb(key: str) -> float | None:
    """VmHWM (peak RSS) / VmRSS of this process from /proc/self/status [MB]; None off Linux."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith(key + ":"):
                return float(line.split()[1]) / 1024.0  # kB
    except (OSError, ValueError, IndexError):
        pass
    return None


def _peak_mb() -> float | None:
    """Peak resident set of this process [MB]: VmHWM on Linux (ru_maxrss can carry the parent's
    peak across fork/exec), else ru_maxrss."""
    v = _proc_status_mb("VmHWM")
    return v if v is not None else _maxrss_mb()


def _maxrss_mb() -> float | None:
    try:
        import resource  # noqa: PLC0415 (optional: POSIX only)
    except ImportError:  # not POSIX
        return None
    kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return kb / (1024.0 * 1024.0) if sys.platform == "darwin" else kb / 1024.0  # bytes on macOS, KiB on Linux


def child(name: str, overrides=(), trace: bool = False, beyond=None) -> dict:
    """Run in the child process: the measurement itself. `beyond`: key -> value set on the loaded
    configuration without its range checks (`LENGTHS`: a run longer than the schema allows)."""
    cfg = load_config(name, overrides=list(overrides), seed=0)
    cfg.update(beyond or {})
    out = {"experiment": name, "overrides": list(overrides), "beyond_schema": dict(beyond or {}),
           "rss_after_import_mb": _peak_mb()}
    if trace:
        import tracemalloc  # noqa: PLC0415 (optional: only when tracing, its import costs memory)

        tracemalloc.start()
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="compliant-bench-mem-") as d:
        m = runner.run_experiment(cfg, Path(d) / "run", progress=False).metrics
        log_mb = sum(p.stat().st_size for p in (Path(d) / "run" / "log").rglob("*") if p.is_file()) / 1e6
    out["wall_s"] = time.perf_counter() - t0
    out["end_of_run_s"] = out["wall_s"] - m["wall_time_s"]  # after the loop: metrics, figures, files
    if trace:
        cur, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        out["tracemalloc_peak_mb"] = peak / 1e6
    out["peak_rss_mb"] = _peak_mb()
    out["ru_maxrss_mb"] = _maxrss_mb()
    out["sim_time_s"] = m["sim_time_s"]
    out["log_on_disk_mb"] = log_mb
    out["tracemalloc"] = bool(trace)
    return out


def measure(name: str = "task2-parallel", overrides=(), trace: bool = False, timeout_s: float = 600.0,
            beyond=None) -> dict:
    """Spawn the child with this interpreter and return its JSON result."""
    cmd = [sys.executable, "-m", "compliant.bench.memory", name]
    if trace:
        cmd.append("--tracemalloc")
    for o in overrides:
        cmd += ["--set", o]
    if beyond:
        cmd += ["--beyond-schema", json.dumps(beyond)]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s)
    if p.returncode != 0:
        tail = (p.stderr or p.stdout).strip().splitlines()[-3:]
        raise CompliantError(f"memory benchmark child {' '.join(cmd[2:])!r} failed (exit {p.returncode}): "
                             + " | ".join(tail))
    res = json.loads(p.stdout.strip().splitlines()[-1])
    res["method"] = ("fresh subprocess; peak resident set (Linux VmHWM, else ru_maxrss) after import and after the run"
                     + ("; tracemalloc peak of Python allocations during the run" if trace else ""))
    return res


# simulated length [s] -> task2-parallel (--set overrides, values beyond the schema's ranges) giving it: the
# circle at a lower speed, the swing for as long. The schema stops at 600 s (task.max_time_s), 5 periods and
# 2 mm/s: the 1800 s run sets its three values on the loaded configuration directly (a benchmark's stretch).
_SLOW = ("robot2.periods=5", "robot2.period_s=60", "circle.peak_speed_mps=0.002", "task.max_time_s=600")
LENGTHS = {
    46: ((), None),
    300: (_SLOW, None),
    1800: (_SLOW, {"robot2.periods": 30.0, "circle.peak_speed_mps": 0.000334, "task.max_time_s": 2400.0}),
}
LENGTH_RATIO_TARGET = 1.10


def lengths(name: str = "task2-parallel", lengths=LENGTHS, timeout_s: float = 7200.0, progress=None) -> dict:
    """Peak RSS of `name` at each length of `lengths` (fresh subprocesses) and their max / min ratio."""
    rows = []
    for length, (overrides, beyond) in lengths.items():
        if progress:
            progress(f"memory_length: {name} ~{length} s simulated")
        r = measure(name, overrides, timeout_s=timeout_s, beyond=beyond)
        rows.append({"length_s": length, "sim_time_s": r["sim_time_s"], "peak_rss_mb": r["peak_rss_mb"],
                     "rss_after_import_mb": r["rss_after_import_mb"], "end_of_run_s": r["end_of_run_s"],
                     "wall_s": r["wall_s"], "log_on_disk_mb": r["log_on_disk_mb"], "overrides": list(overrides),
                     "beyond_schema": beyond or {}})
    peaks = [r["peak_rss_mb"] for r in rows]
    return {"experiment": name, "rows": rows, "rss_ratio": max(peaks) / min(peaks),
            "target_ratio": LENGTH_RATIO_TARGET, "longest_end_of_run_s": rows[-1]["end_of_run_s"],
            "method": "fresh subprocess per length; peak RSS (Linux VmHWM) of `run_experiment` (loop, metrics, figures)"}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description="peak memory of one end-to-end run (prints JSON)")
    ap.add_argument("experiment")
    ap.add_argument("--tracemalloc", action="store_true")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--beyond-schema", default=None, metavar="JSON", help="key -> value set without range checks")
    a = ap.parse_args(argv)
    beyond = json.loads(a.beyond_schema) if a.beyond_schema else None
    print(json.dumps(child(a.experiment, a.set, a.tracemalloc, beyond)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
