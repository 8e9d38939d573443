"""One job of a study: a scenario on one seed (or a trial's seeds one after another), its metrics as flat rows.

A job is a plain dict (picklable for a process pool and for Ray): the scenario's name or file, the
`--config` file, the `--set` items, the seeds, the output folder and whether to keep the runs' logs.
`run_job` is the only function a worker calls.

Pruning (a tuning's): with `report` set, the run's phase-3 errors are watched (`RunningErrors`, the
runner's `watch` hook, which only reads them) and, once the path is half done, the running mean is
sent to the driver through `report.ask(step, value)`; a True answer (Optuna's pruner decided) ends
the run there. A trial's seed i reports at step i: the pruner compares seed i of this trial with
seed i of the others.
"""

from __future__ import annotations

import math
import shutil
import tempfile
import time
import traceback
from pathlib import Path

from ..tasks.experiments import load_config
from ..tasks.phases import Phase
from ..tasks.runner import run_experiment

HALF = 0.5  # the fraction of the path after which a tuning's run reports its running error


class RunningErrors:
    """Phase-3 running means of |e_pos| [mm] and |e_f| [N] over the metrics' window (after `settle_s`),
    and the peak measured force |f_e| [N] over the run; with `on_half`, asks it once at half the path."""

    def __init__(self, settle_s: float, on_half=None):
        self.settle_s = settle_s
        self.on_half = on_half
        self.n, self.sum_pos, self.sum_f, self.peak_force_n = 0, 0.0, 0.0, 0.0
        self.asked = False

    def __call__(self, ex, t, phase, e_pos, e_f) -> bool:
        f = ex.f_e
        self.peak_force_n = max(self.peak_force_n, math.sqrt(f[0] * f[0] + f[1] * f[1] + f[2] * f[2]))
        t0 = ex.phases.t_circle
        if phase != Phase.CIRCLE or t0 is None or t - t0 < self.settle_s or not math.isfinite(e_pos):
            return False
        self.n += 1
        self.sum_pos += abs(e_pos) * 1e3
        self.sum_f += abs(e_f)
        if self.on_half is not None and not self.asked and t - t0 >= HALF * ex.phases.circle_duration_s:
            self.asked = True
            return bool(self.on_half(self.sum_pos / self.n, self.sum_f / self.n))
        return False


def row_of(metrics: dict) -> dict:
    """The flat row of one run's metrics that a study keeps (None where the run has no value)."""
    pos, f = metrics.get("position_error_mm") or {}, metrics.get("force_error_n") or {}
    events = metrics.get("safety_events") or []
    trip = next((e for e in events if e.get("trip")), None)
    return {
        "completed": bool(metrics.get("completed")),
        "position_error_mean_mm": pos.get("mean"), "position_error_max_mm": pos.get("max"),
        "force_error_mean_n": f.get("mean"), "force_error_max_n": f.get("max"),
        "contact_lost_s": metrics.get("contact_lost_s"),
        "safety_events": len(events), "safety_trip": None if trip is None else trip["reason"],
        "sim_time_s": metrics.get("sim_time_s"), "run_wall_s": metrics.get("wall_time_s"),
        "stopped_at_s": metrics.get("stopped_at_s"),
        "min_zeta_sampled": min((a["zeta_sampled"] for a in (metrics.get("tuning") or {}).values()), default=None),
    }


def _one(job: dict, seed: int, out: Path, report, step: int) -> dict:
    cfg = load_config(job["name"], job.get("config"), list(job.get("sets", ())), seed)
    cfg["seed"] = seed
    on_half = None if report is None else (lambda pos, f: report.ask(step, job["weights"][0] * pos + job["weights"][1] * f))
    watch = RunningErrors(cfg["task.settle_s"], on_half)
    wall0 = time.perf_counter()
    res = run_experiment(cfg, out, progress=False, watch=watch, figures=job.get("keep_logs", False))
    row = row_of(res.metrics)
    row.update(seed=seed, peak_force_n=watch.peak_force_n, wall_s=time.perf_counter() - wall0,
               pruned=res.metrics.get("stopped_at_s") is not None,
               force_limit_n=cfg["safety.wrench_limit_n"], error="")
    return row


def run_job(job: dict, report=None) -> list[dict]:
    """Run `job`'s scenario on each of its seeds in turn: one row per seed (the worker's peak RSS [MB] with it).

    A run that raises gives a row with `error` set and `completed` False (the study records it as
    failed; the worker lives on). Logs go to `job["out"]/seed-N` when `keep_logs`, else to a
    temporary folder removed after the run. A pruned seed ends the job: its later seeds do not run.
    """
    rows = []
    for i, seed in enumerate(job["seeds"]):
        keep = job.get("keep_logs", False)
        out = Path(job["out"]) / f"seed-{seed}" if keep else Path(tempfile.mkdtemp(prefix="compliant-job-"))
        try:
            row = _one(job, seed, out, report, i)
        except Exception as e:  # recorded as the run's failure, not the worker's
            row = {"seed": seed, "completed": False, "pruned": False,
                   "error": f"{type(e).__name__}: {e}".splitlines()[0] + " | " + traceback.format_exc(limit=1).splitlines()[-1]}
        finally:
            if not keep:
                shutil.rmtree(out, ignore_errors=True)
        import resource  # noqa: PLC0415 (platform-only: POSIX)

        row["worker_peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
        rows.append(row)
        if row.get("pruned"):
            break
    return rows
