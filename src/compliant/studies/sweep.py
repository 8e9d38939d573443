"""`compliant sweep`: the full factorial of configuration keys, every run's metrics in one table, figures.

Each combination runs on each seed as its own job (the pool balances them); the table has one row
per run: the combination's keys (as given, text), the seed, and the run's metrics (`jobs.row_of`).
Rows are sorted by combination and seed, so the table does not depend on the order runs finished in.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import ConfigError
from . import figures
from .grid import check_all, combinations, parse_grid
from .progress import StudyProgress
from .tables import write_table

POLL_S = 0.5


def plan(name: str, config: str | None, sets: list[str], grid_items: list[str], seeds: list[int]):
    """(grid, combinations), every one validated: ConfigError before anything runs."""
    grid = parse_grid(grid_items)
    if not grid:
        raise ConfigError("sweep needs at least one --grid KEY=START:STOP:STEP or KEY=V1,V2,...")
    combos = combinations(grid)
    check_all(name, config, sets, combos, seeds)
    return grid, combos


def jobs_of(name: str, config: str | None, sets: list[str], combos: list[dict], seeds: list[int], out: Path,
            keep_logs: bool) -> list[tuple[tuple[int, int], dict]]:
    return [((i, s), {"name": name, "config": config, "sets": list(sets) + [f"{k}={v}" for k, v in c.items()],
                      "seeds": [s], "out": str(out / "runs" / f"{i:04d}"), "keep_logs": keep_logs})
            for i, c in enumerate(combos) for s in seeds]


def run_sweep(name: str, config: str | None, sets: list[str], grid_items: list[str], seeds: list[int], pool, out: Path,
              keep_logs: bool = False, progress: bool = True) -> dict:
    grid, combos = plan(name, config, sets, grid_items, seeds)
    keys = [k for k, _ in grid]
    out.mkdir(parents=True, exist_ok=True)
    jobs = jobs_of(name, config, sets, combos, seeds, out, keep_logs)
    prog = StudyProgress("sweep", len(jobs), progress)
    for key, job in jobs:
        pool.submit(key, job)
    rows = []
    while pool.pending:
        for (i, s), got in pool.wait(POLL_S):
            for r in got:
                row = {"scenario": name, "combination": i, **combos[i], **r}
                rows.append(row)
                how = "completed" if r.get("completed") else (r.get("safety_trip") or r.get("error") or "did not complete")
                pos, f = r.get("position_error_mean_mm"), r.get("force_error_mean_n")
                prog.step(f"{', '.join(f'{k}={v}' for k, v in combos[i].items())} seed {s}: {how}"
                          + (f", pos {pos:.3f} mm, force {f:.3f} N" if pos is not None and f is not None else ""))
    rows.sort(key=lambda r: (r["combination"], r["seed"]))
    pq_path, csv_path = write_table(rows, out / "sweep")
    figs = figures.sweep_lines(rows, keys, out)
    if len(keys) == 2:
        figs.append(figures.sweep_heatmap(rows, keys, out))
    return {"rows": rows, "parquet": pq_path, "csv": csv_path, "figures": figs, "runs": len(rows)}
