"""Studies: throughput of 2 local workers against 1, Ray's overhead per trial, and a worker's peak memory.

    python benchmarks/bench_studies.py [--runs 6] [--scenario task1-hybrid] [--cluster ADDRESS] [--json FILE]

The same short runs (seeds 0 .. runs-1 of one scenario, no identification, a small fast circle:
the test suite's TINY settings) go through `compliant.studies.pool` four ways, each timed from the
first submission to the last result after one untimed warm-up run per worker (a worker's spawn
and imports, about 9 s, are paid once per pool, not per run):

- the local pool with 1 worker, then with 2 (target: 2 workers >= 1.7x one; a 2-core machine shared
  with other work will not show it);
- the Ray cluster at `--cluster` (default $COMPLIANT_RAY_ADDRESS; skipped without one) against the
  local pool with as many workers as the cluster has CPUs: Ray's overhead per trial is
  (wall on Ray - wall on the pool) / runs x workers, as a share of a run's own wall time (target <= 10 %);
- memory: the peak RSS a worker reports after its last run against that of a worker that ran one.

Ratios only, each against a floor measured in the same invocation; the machine's load average is printed with them.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time

from compliant.studies.pool import LocalPool, RayPool

TINY = ["identification.enabled=false", "circle.peak_speed_mps=0.1", "circle.radius_m=0.02", "task.settle_s=0.5",
        "task.approach_speed_mps=0.03", "task.force_ramp_s=0.3"]


def _drain(pool, scenario: str, seeds: list[int]) -> list[dict]:
    for s in seeds:
        pool.submit(s, {"name": scenario, "sets": TINY, "seeds": [s], "out": "", "keep_logs": False})
    rows = []
    while pool.pending:
        for _, got in pool.wait(0.05):
            rows.extend(got)
    return rows


def timed(pool, scenario: str, seeds: list[int], warm: bool = True) -> tuple[float, list[dict]]:
    """Wall time of `seeds`' runs on `pool`; `warm`: after one untimed run per worker (spawn and imports)."""
    if warm:
        _drain(pool, scenario, [10_000 + i for i in range(pool.workers)])
    t0 = time.perf_counter()
    rows = _drain(pool, scenario, seeds)
    wall = time.perf_counter() - t0
    pool.close()
    bad = [r for r in rows if not r.get("completed")]
    if bad:
        raise SystemExit(f"bench_studies: {len(bad)} runs did not complete: {bad[0]}")
    return wall, sorted(rows, key=lambda r: r["seed"])


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=6)
    ap.add_argument("--scenario", default="task1-hybrid")
    ap.add_argument("--cluster", default=os.environ.get("COMPLIANT_RAY_ADDRESS"))
    ap.add_argument("--json", metavar="FILE")
    args = ap.parse_args(argv)
    seeds = list(range(args.runs))
    out: dict = {"load_average": os.getloadavg(), "runs": args.runs, "scenario": args.scenario}
    w1, r1 = timed(LocalPool(1), args.scenario, seeds)
    w2, r2 = timed(LocalPool(2), args.scenario, seeds)
    same = [(a["position_error_mean_mm"], a["force_error_mean_n"]) for a in r1] == \
           [(b["position_error_mean_mm"], b["force_error_mean_n"]) for b in r2]
    out["local"] = {"wall_1_worker_s": w1, "wall_2_workers_s": w2, "speedup": w1 / w2, "same_metrics": same,
                    "run_wall_s_median": statistics.median(r["wall_s"] for r in r1)}
    print(f"local pool: {args.runs} runs in {w1:.1f} s on 1 worker, {w2:.1f} s on 2: {w1 / w2:.2f}x (target >= 1.7x); "
          f"same metrics: {same}")
    _, one = timed(LocalPool(1), args.scenario, seeds[:1], warm=False)
    rss_one, rss_all = one[0]["worker_peak_rss_mb"], max(r["worker_peak_rss_mb"] for r in r1)
    out["memory"] = {"worker_peak_rss_after_1_run_mb": rss_one, "worker_peak_rss_after_all_runs_mb": rss_all,
                     "ratio": rss_all / rss_one}
    print(f"memory: a worker's peak RSS {rss_one:.0f} MB after 1 run, {rss_all:.0f} MB after up to {args.runs + 1} ({rss_all / rss_one:.2f}x)")
    if args.cluster:
        ray_pool = RayPool(args.cluster)
        n = ray_pool.workers
        wr, rr = timed(ray_pool, args.scenario, seeds)
        wl, rl = timed(LocalPool(n), args.scenario, seeds)
        same = [(a["position_error_mean_mm"], a["force_error_mean_n"]) for a in rr] == \
               [(b["position_error_mean_mm"], b["force_error_mean_n"]) for b in rl]
        run_s = statistics.median(r["wall_s"] for r in rl)
        per_trial = (wr - wl) / args.runs * n
        out["ray"] = {"workers": n, "wall_ray_s": wr, "wall_local_s": wl, "overhead_per_trial_s": per_trial,
                      "run_wall_s_median": run_s, "overhead_share": per_trial / run_s, "same_metrics": same}
        print(f"ray: {args.runs} runs in {wr:.1f} s on the cluster ({n} CPUs), {wl:.1f} s on a local pool of {n}: "
              f"{per_trial:+.2f} s per trial, {100 * per_trial / run_s:+.0f} % of a run's {run_s:.1f} s (target <= 10 %); "
              f"same metrics: {same}")
    print(f"load average at the start: {out['load_average'][0]:.1f} (1 min)")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=1)
    return out


if __name__ == "__main__":
    main()
