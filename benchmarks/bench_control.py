"""Time of one controller step for each scheme, next to the bare Pinocchio work that step needs.

    python benchmarks/bench_control.py [--samples N] [--json FILE] [--quick]

A thin wrapper over `compliant.bench.control` (the controller section of
`compliant bench`; its docstring defines the floors): `--samples` individual
calls per row (perf_counter_ns around each, after a warm-up, garbage
collector off) over 64 cycled states near the thesis's work pose, with one
`Measurement` and one `Reference` updated in place. Reported: median and
99th percentile [us], ratio of the median to the scheme's floor, and the
targets of issues 6/9 (median <= 1.5 x floor, < 50 us; p99 < 200 us).
"""

from __future__ import annotations

import argparse
import json

from compliant.bench import control
from compliant.bench.report import _timed_section
from compliant.bench.timing import Settings, machine_info


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=20000)
    ap.add_argument("--quick", action="store_true", help="2000 samples per row")
    ap.add_argument("--json", help="write the results to this file")
    a = ap.parse_args(argv)
    samples = 2000 if a.quick else a.samples
    block = max(1, min(samples, 1000))
    st = Settings(warmup_min=500, block=block, min_blocks=max(1, samples // block), max_samples=samples, adaptive=False,
                  budget_s=60.0)
    res = control.run(st)
    t = res["targets"]
    print("\n".join(_timed_section(f"Controller step ({res['robot']}); targets: median <= {t['x_floor']:g} x floor, "
                                   f"median < {t['median_us']:g} us, p99 < {t['p99_us']:g} us", res, True)))
    if res["supervisor_tripped"]:
        print("note: the supervisor tripped during the benchmark; its row timed the safe state")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump({"meta": machine_info(), "settings": st.as_dict(), **res}, fh, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
