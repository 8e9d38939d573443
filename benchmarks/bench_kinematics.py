"""Median per-call time of the kinematics API next to the bare Pinocchio calls it wraps.

    python benchmarks/bench_kinematics.py [--robot rx160|rx160l] [--reps N] [--json FILE]

Each row: warm-up, then `--rounds` timed rounds of `--reps` calls at fixed
random configurations (cycled); the median over rounds of the per-call time
is reported with the spread (min-max) of the rounds. A benchmark, not a test:
numbers depend on the machine and its load.
"""

from __future__ import annotations

import argparse
import gc
import json
import platform
import statistics
import sys
import time

import numpy as np
import pinocchio as pin

from compliant import kinematics as K
from compliant.robots import rx160, rx160l
from compliant.robots.ik import ikine_all

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def time_per_call(fn, args_list, reps: int, rounds: int, warmup: int = 200):
    """Median, min, max over `rounds` of the mean per-call time [s] of `reps` calls."""
    k = len(args_list)
    for i in range(warmup):
        fn(*args_list[i % k])
    per_call = []
    gc.disable()
    try:
        for _ in range(rounds):
            t0 = time.perf_counter()
            for i in range(reps):
                fn(*args_list[i % k])
            per_call.append((time.perf_counter() - t0) / reps)
    finally:
        gc.enable()
    return statistics.median(per_call), min(per_call), max(per_call)


def cases(robot, n_configs: int = 64, seed: int = 0):
    rng = np.random.default_rng(seed)
    Q = list(rng.uniform(robot.limits.lower, robot.limits.upper, size=(n_configs, robot.n)))
    Qd = list(rng.normal(size=(n_configs, robot.n)))
    Xs = [robot.fkine(q) for q in Q]
    model, data, fid = robot.model, robot.data, robot.frame_ids["tip"]

    def pin_fk(q):
        pin.forwardKinematics(model, data, q)
        return pin.updateFramePlacement(model, data, fid)

    def pin_jac(q):
        return pin.computeFrameJacobian(model, data, q, fid, LWA)

    def pin_jdot(q, qd):
        pin.forwardKinematics(model, data, q, qd, np.zeros(robot.n))
        return pin.getFrameClassicalAcceleration(model, data, fid, LWA)

    one = [(q,) for q in Q]
    two = [(q, qd) for q, qd in zip(Q, Qd)]
    return [
        ("pin.forwardKinematics + updateFramePlacement", pin_fk, one),
        ("robot.fkine(q)", robot.fkine, one),
        ("pin.computeFrameJacobian (LWA)", pin_jac, one),
        ("robot.jacob0(q)", robot.jacob0, one),
        ("pin.forwardKinematics(q, qd, 0) + classical acc", pin_jdot, two),
        ("robot.jdot_qd(q, qd)", robot.jdot_qd, two),
        ("robot.ikine_all(X)  (all branches)", lambda X: ikine_all(robot, X), [(X,) for X in Xs]),
        ("robot.ikine(X, q_near)", robot.ikine, list(zip(Xs, Q))),
        ("kinematics.analytic_jacobian(q, 'XYZ')", lambda q: K.analytic_jacobian(robot, q), one),
        ("kinematics.analytic_state(q, qd, 'XYZ')", lambda q, qd: K.analytic_state(robot, q, qd), two),
        ("kinematics.dls_inverse(J)", K.dls_inverse, [(robot.jacob0(q),) for q in Q]),
    ]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", choices=("rx160", "rx160l"), default="rx160")
    ap.add_argument("--reps", type=int, default=2000, help="calls per round")
    ap.add_argument("--rounds", type=int, default=15, help="timed rounds (median taken over them)")
    ap.add_argument("--json", metavar="FILE", help="also write the results as JSON")
    a = ap.parse_args(argv)
    robot = rx160() if a.robot == "rx160" else rx160l()
    rows = []
    print(f"{robot.name}: median per-call time over {a.rounds} rounds of {a.reps} calls")
    print(f"{'call':50s} {'median us':>10s} {'min-max us':>16s}")
    for name, fn, args in cases(robot):
        med, lo, hi = time_per_call(fn, args, a.reps, a.rounds)
        rows.append({"call": name, "median_us": med * 1e6, "min_us": lo * 1e6, "max_us": hi * 1e6})
        print(f"{name:50s} {med * 1e6:10.2f} {lo * 1e6:7.2f}-{hi * 1e6:<8.2f}")
    if a.json:
        meta = {
            "robot": robot.name, "reps": a.reps, "rounds": a.rounds, "python": sys.version.split()[0],
            "pinocchio": pin.__version__, "numpy": np.__version__, "machine": platform.machine(),
        }
        with open(a.json, "w") as f:
            json.dump({"meta": meta, "results": rows}, f, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
