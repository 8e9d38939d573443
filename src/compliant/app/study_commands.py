"""`compliant sweep` and `compliant tune`: check everything, then hand the study to `compliant.studies`."""

from __future__ import annotations

import time
from pathlib import Path

from ..errors import ConfigError
from ..studies import sweep as sweep_mod
from ..studies import tune as tune_mod
from ..studies.evaluate import evaluate, write_report
from ..studies.pool import check_reachable, make_pool, ray_module
from ..tasks.experiments import resolve
from .outdirs import check_out_dir


def _one_scenario(name: str) -> str:
    names = resolve(name)
    if len(names) != 1:
        raise ConfigError(f"{name!r} is a pair ({', '.join(names)}); valid: one scenario (a study runs one)")
    return names[0]


def _check_tune_dir(out: Path) -> None:
    """New, empty, or a folder holding this tuning (its study.db): resumed, never overwritten."""
    if out.is_dir() and any(out.iterdir()) and not (out / "study.db").exists():
        raise ConfigError(f"--out {str(out)!r} is a non-empty folder without a study.db; valid: a new or empty folder, "
                          "or an earlier tuning's folder to resume it")
    if out.exists() and not out.is_dir():
        raise ConfigError(f"--out {str(out)!r} is a file, not a folder")


def _seeds(args) -> list[int]:
    return [args.seed + i for i in range(args.seeds)]


def cmd_sweep(args) -> int:
    name = _one_scenario(args.name)
    seeds = _seeds(args)
    out = Path(args.out) if args.out else Path("runs") / f"sweep-{Path(name).stem}-{time.strftime('%Y%m%d-%H%M%S')}"
    sweep_mod.plan(name, args.config, args.set, args.grid, seeds)  # every combination checked before anything runs
    check_out_dir(out)
    if args.cluster is not None:
        ray_module()
        check_reachable(args.cluster)
    pool = make_pool(args.workers, args.cluster)
    try:
        res = sweep_mod.run_sweep(name, args.config, args.set, args.grid, seeds, pool, out, args.keep_logs, not args.quiet)
    finally:
        pool.close()
    bad = [r for r in res["rows"] if not r.get("completed")]
    print(f"sweep: {res['runs']} runs ({len(bad)} did not complete); wrote {res['parquet']}, {res['csv'].name}, "
          + ", ".join(p.name for p in res["figures"]))
    return 0


def cmd_tune(args) -> int:
    name = _one_scenario(args.name)
    out = Path(args.out) if args.out else Path("runs") / f"tune-{Path(name).stem}"
    _check_tune_dir(out)
    evals = [1000 + args.seed + i for i in range(args.eval_seeds)]
    tuning = tune_mod.Tuning(name, args.config, args.set, args.trials, _seeds(args), out, study_url=args.study,
                             objective=args.objective, weights=args.weights, sampler=args.sampler,
                             prune=not args.no_prune, damping_floor=args.damping_floor, eval_seeds=evals)
    if args.cluster is not None:
        ray_module()
        check_reachable(args.cluster)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    pool = make_pool(args.workers, args.cluster)
    try:
        study = tuning.run(pool, progress=not args.quiet)
        best = tuning.write_best(study)
        figs = tuning.write_figures(study)
        rows = evaluate(tuning, study, pool)
    finally:
        pool.close()
    report = write_report(tuning, study, rows, figs, best, time.perf_counter() - t0)
    print(f"tune: {len(study.trials)} trials in {tuning.study_url}; best: {best if best else 'none feasible'}; report: {report}")
    return 0
