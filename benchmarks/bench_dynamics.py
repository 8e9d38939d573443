"""Per-call cost of the dynamics and F/T compensation beside the bare Pinocchio calls, same run.

    python benchmarks/bench_dynamics.py [--repeat 2000] [--json FILE]

A thin wrapper over `compliant.bench.dynamics` (the dynamics section of
`compliant bench`): `--repeat` timed calls per row after a warm-up, median
and 99th percentile in microseconds, ratio to the floor. Speed is reported
here only; no test asserts on time.
"""

from __future__ import annotations

import argparse
import json

from compliant.bench import dynamics
from compliant.bench.report import _timed_section
from compliant.bench.timing import Settings, machine_info


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=2000)
    ap.add_argument("--json", metavar="FILE", help="write the results as JSON")
    args = ap.parse_args(argv)
    block = max(1, min(args.repeat, 500))
    st = Settings(block=block, min_blocks=max(1, args.repeat // block), max_samples=args.repeat, adaptive=False,
                  budget_s=60.0)
    res = dynamics.run(st)
    print("\n".join(_timed_section(f"Dynamics ({res['robot']}), per call", res)))
    out = {"unit": "us per call", "meta": machine_info(), "settings": st.as_dict(), **res}
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)
    return out


if __name__ == "__main__":
    main()
