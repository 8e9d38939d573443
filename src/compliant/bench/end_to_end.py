"""End to end: real-time factor of whole experiments and where their loop time goes (issue 7 "Speed").

A run is `compliant.tasks.runner.Experiment(cfg, out_dir).run(...)`, the
loop `run_experiment` runs, without the figures it draws afterwards. The
real-time factor is the runner's own `metrics["real_time_factor"]`
(simulated seconds / wall seconds of the identification + task loop).

Shares: one run under the statistical sampler of `bench.profiling`
(categories: physics = compliant.sim + MuJoCo, control = compliant.control
with its Pinocchio calls, estimation = compliant.sensors (Kalman filters,
F/T compensation), logging = compliant.analysis + the runner's `_log`,
reference = compliant.trajectory + task phases, orchestration = the rest of
compliant.tasks). Clean (unsampled) runs give the reported real-time
factor; the sampled run's own factor is reported beside it.

The in-process cell runs each period's physics on a second core while the
runner writes the log row (`Cell.step(during=...)`), so the shares are of
the main thread's wall time: "logging" is the row, mostly hidden behind the
physics, and "physics" is the wait for the physics thread beyond it.
`plant_period_us` is MuJoCo's own time per period as the compiled period
measures it on its thread (mean over the run, median over the clean runs):
1e6 * control period / it is the real-time factor MuJoCo alone allows.
"""

from __future__ import annotations

import cProfile
import statistics
import tempfile
import time
from pathlib import Path

from ..tasks.experiments import load_config
from ..tasks.runner import Experiment, Progress
from .profiling import Sampler, cprofile_summary

EXPERIMENTS = ("task1-parallel", "task2-parallel")
TARGET_RTF = {"task2-parallel": 40.0}  # issue 7 / 9


def _config(name: str, overrides=(), seed: int = 0) -> dict:
    return load_config(name, overrides=list(overrides), seed=seed)


def run_once(name: str, overrides=(), seed: int = 0, sampler: Sampler | None = None,
             profile: cProfile.Profile | None = None, watch=None) -> dict:
    """One run of experiment `name` in a temporary directory; the runner's timing metrics (`watch`: the
    runner's hook, `bench.viewer`)."""
    cfg = _config(name, overrides, seed)
    with tempfile.TemporaryDirectory(prefix="compliant-bench-") as d:
        ex = Experiment(cfg, Path(d), watch=watch)
        prog = Progress(1.0, False, name)
        cpu0 = time.process_time()
        if sampler is not None:
            with sampler:
                m = ex.run(prog)
        elif profile is not None:
            profile.enable()
            try:
                m = ex.run(prog)
            finally:
                profile.disable()
        else:
            m = ex.run(prog)
        cpu_s = time.process_time() - cpu0  # every thread's CPU time over the run (the loop, its end-of-run metrics)
        sub = getattr(ex.cell, "_substeps", None)  # the compiled period times itself (native/plant.cpp)
        periods, period_s = sub.timing if sub is not None else (0, 0.0)
    T = cfg["control.period_s"]
    cycles = int(round(m["sim_time_s"] / T))
    return {
        "sim_time_s": m["sim_time_s"],
        "wall_time_s": m["wall_time_s"],
        "real_time_factor": m["real_time_factor"],
        "completed": bool(m.get("completed")),
        "cycles": cycles,
        "control_period_s": T,
        "physics_dt_s": cfg["control.physics_dt_s"],
        "wall_us_per_cycle": 1e6 * m["wall_time_s"] / cycles if cycles else None,
        "cpu_time_s": cpu_s,
        # MuJoCo's own time per period (substeps + control-instant forward, on the physics thread)
        "plant_period_us": 1e6 * period_s / periods if periods else None,
    }


def bench_experiment(name: str, clean_runs: int = 1, overrides=(), seed: int = 0,
                     sampler_interval: float = 0.001, cprofile: bool = False) -> dict:
    """`clean_runs` unsampled runs (median factor), one sampled run (shares), optionally one cProfile run."""
    clean = [run_once(name, overrides, seed) for _ in range(max(0, clean_runs))]
    s = Sampler(sampler_interval)
    sampled = run_once(name, overrides, seed, sampler=s)
    prof = s.summary()
    basis = clean if clean else [sampled]
    rtf = statistics.median(r["real_time_factor"] for r in basis)
    wall = statistics.median(r["wall_us_per_cycle"] for r in basis)
    out = {
        "experiment": name,
        "overrides": list(overrides),
        "seed": seed,
        "real_time_factor": rtf,
        "rtf_runs": [r["real_time_factor"] for r in basis],
        "rtf_from": f"median of {len(clean)} unsampled runs" if clean else "the sampled run (no clean run)",
        "wall_us_per_cycle": wall,
        "plant_period_us": _median_or_none(r["plant_period_us"] for r in basis),
        "sampled_run": sampled,
        "sampler_slowdown": (rtf / sampled["real_time_factor"] - 1.0) if clean and sampled["real_time_factor"] else None,
        "profile": prof,
        "us_per_cycle": {c: sh * wall for c, sh in prof["shares"].items()},
    }
    for k in ("sim_time_s", "cycles", "control_period_s", "physics_dt_s", "completed"):
        out[k] = sampled[k]
    if cprofile:
        p = cProfile.Profile()
        r = run_once(name, overrides, seed, profile=p)
        out["cprofile"] = cprofile_summary(p, r["cycles"])
    return out


def _median_or_none(values):
    v = [x for x in values if x is not None]
    return statistics.median(v) if v else None


def run(quick: bool = True, experiments=EXPERIMENTS, overrides=(), progress=None) -> dict:
    """Each experiment: quick = 1 clean + 1 sampled run; full = 3 clean + 1 sampled (+ cProfile of task2)."""
    res = []
    for name in experiments:
        if progress is not None:
            progress(name)
        res.append(bench_experiment(name, clean_runs=1 if quick else 3, overrides=overrides,
                                    cprofile=(not quick and name == "task2-parallel")))
    return {"runs": res, "targets_rtf": dict(TARGET_RTF)}
