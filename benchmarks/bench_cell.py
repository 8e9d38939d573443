"""Wall time of one simulated second of the two-arm cell: bare mj_step vs the plant interface, same run.

    python benchmarks/bench_cell.py [--seconds 2] [--repeat 5] [--json FILE]

"physics only" is a bare `mujoco.mj_step` loop on the cell's own model and
data (both arms, the held plate, the ball-plate pair) at the configured
timestep. "plant interface" is `read()` / `write(tau1, tau2)` / `step()` at
the control rate with constant static torques, so it adds exactly what the
plant adds: the per-physics-step friction correction and tool spring, the
per-period mj_forward, encoders, F/T model and counters (no Pinocchio calls).
A third line adds robot 2's joint hold (`Cell.hold_robot2`, Pinocchio M(q)
and g(q) per period). Best of `repeat` runs; speed is reported here only.
"""

from __future__ import annotations

import argparse
import gc
import json
import platform
import time

import mujoco
import numpy as np

from compliant.sim import Cell, CellConfig


def best_of(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        gc.collect()
        gc.disable()
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
        gc.enable()
    return min(times)


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=2.0, help="simulated seconds per timed run")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--timestep", type=float, default=0.001)
    ap.add_argument("--json", metavar="FILE", help="write the results as JSON")
    args = ap.parse_args(argv)

    cfg = CellConfig(timestep_s=args.timestep)
    cell = Cell(cfg, seed=0)
    m, d = cell.model, cell.data
    n_phys = int(round(args.seconds / cfg.timestep_s))
    n_ctrl = int(round(args.seconds / cfg.control_period_s))
    tau1 = cell.static_torque(1, cell.home_q1)
    tau2 = cell.static_torque(2, cell.home_q2)

    def physics():
        cell.reset()
        for _ in range(n_phys):
            mujoco.mj_step(m, d)

    def plant():
        cell.reset()
        for _ in range(n_ctrl):
            cell.read()
            cell.write(tau1, tau2)
            cell.step()

    def plant_hold():
        cell.reset()
        cell.hold_robot2()
        for _ in range(n_ctrl):
            cell.read()
            cell.write(tau1)
            cell.step()
        cell.hold_robot2(on=False)

    runs = (("physics", physics), ("plant", plant), ("plant_hold", plant_hold))
    per_s = {name: best_of(fn, args.repeat) / args.seconds for name, fn in runs}
    out = {
        "timestep_s": cfg.timestep_s,
        "control_period_s": cfg.control_period_s,
        "nv": int(m.nv),
        "physics_only_ms_per_sim_s": 1e3 * per_s["physics"],
        "plant_interface_ms_per_sim_s": 1e3 * per_s["plant"],
        "plant_with_robot2_hold_ms_per_sim_s": 1e3 * per_s["plant_hold"],
        "ratio_plant_to_physics": per_s["plant"] / per_s["physics"],
        "ratio_plant_hold_to_physics": per_s["plant_hold"] / per_s["physics"],
        "real_time_factor_plant": 1.0 / per_s["plant"],
        "mj_step_us": 1e6 * per_s["physics"] * cfg.timestep_s,
        "python": platform.python_version(),
        "mujoco": mujoco.__version__,
        "numpy": np.__version__,
    }
    for k, v in out.items():
        print(f"{k:38s} {v:.4g}" if isinstance(v, float) else f"{k:38s} {v}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(out, fh, indent=2)
    return out


if __name__ == "__main__":
    main()
