"""Median per-call time of the kinematics API next to the bare Pinocchio calls it wraps.

    python benchmarks/bench_kinematics.py [--robot rx160|rx160l] [--reps N] [--rounds N] [--json FILE]

A thin wrapper over `compliant.bench.kinematics` (the same rows as the
kinematics section of `compliant bench`): per-call timings in `--rounds`
blocks of `--reps` calls after a warm-up, at 64 random configurations
(cycled); median and 99th percentile over all calls, ratio to the floor.
A benchmark, not a test: numbers depend on the machine and its load.
"""

from __future__ import annotations

import argparse
import json

from compliant.bench import kinematics
from compliant.bench.report import _timed_section
from compliant.bench.timing import Settings, machine_info


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", choices=("rx160", "rx160l"), default="rx160")
    ap.add_argument("--reps", type=int, default=2000, help="calls per round (block)")
    ap.add_argument("--rounds", type=int, default=15, help="timed rounds (blocks)")
    ap.add_argument("--json", metavar="FILE", help="also write the results as JSON")
    a = ap.parse_args(argv)
    st = Settings(block=a.reps, min_blocks=a.rounds, stable_blocks=a.rounds, adaptive=False,
                  max_samples=a.reps * a.rounds, budget_s=60.0)
    res = kinematics.run(st, robot=a.robot)
    print("\n".join(_timed_section(f"Kinematics ({res['robot']}), per call", res)))
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"meta": machine_info(), "settings": st.as_dict(), **res}, f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
