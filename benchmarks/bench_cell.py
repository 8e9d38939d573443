"""Wall time of one simulated second of the two-arm cell: bare mj_step vs the plant interface, same run.

    python benchmarks/bench_cell.py [--seconds 2] [--repeat 5] [--timestep 0.001] [--json FILE]

A thin wrapper over `compliant.bench.cell` (the cell section of `compliant
bench`; its docstring says what each row adds): the task-2 cell (both arms,
the held plate, the ball tool) at rest, bare `mujoco.mj_step` as the floor,
then the plant interface at the control rate, with the log's truth() read,
and with robot 2 on the cell's joint hold. Best of `--repeat` runs.
"""

from __future__ import annotations

import argparse
import json

from compliant.bench import cell
from compliant.bench.report import _cell_section
from compliant.bench.timing import Settings, machine_info


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=2.0, help="simulated seconds per timed run")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--timestep", type=float, default=0.001, help="physics step [s]")
    ap.add_argument("--json", metavar="FILE", help="write the results as JSON")
    args = ap.parse_args(argv)
    st = Settings(wall_repeats=args.repeat, sim_seconds=args.seconds)
    out = cell.run(st, overrides=[f"control.physics_dt_s={args.timestep}"])
    print("\n".join(_cell_section(out)))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"meta": machine_info(), **out}, fh, indent=1)
    return out


if __name__ == "__main__":
    main()
