"""Per-call cost of the dynamics and F/T compensation beside the bare Pinocchio calls, same run.

    python benchmarks/bench_dynamics.py [--repeat 2000] [--json FILE]

Medians of `repeat` timed calls after a warm-up, in microseconds. Speed is
reported here only; no test asserts on time.
"""

from __future__ import annotations

import argparse
import gc
import json
import platform
import time

import numpy as np
import pinocchio as pin

from compliant.dynamics import NE, accel, h, inertia_ne, rne, task_dynamics, task_inertia
from compliant.robots import rx160
from compliant.sensors import FTCompensator, ToolGravityModel, compensate


def median_us(fn, repeat: int, warmup: int = 200) -> float:
    for _ in range(warmup):
        fn()
    t = np.empty(repeat)
    clock = time.perf_counter_ns
    for i in range(repeat):
        t0 = clock()
        fn()
        t[i] = clock() - t0
    return float(np.median(t)) / 1e3


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=2000)
    ap.add_argument("--json", metavar="FILE", help="write the results as JSON")
    args = ap.parse_args(argv)

    r = rx160()
    m, d = r.model, r.data
    rng = np.random.default_rng(0)
    q = np.array([0.1, 0.5, 1.2, -0.3, 0.8, 0.2])
    qd, qdd = rng.normal(0, 0.5, 6), rng.normal(0, 1, 6)
    fe = np.array([0, 30.0, 0, 0, 0, 0])
    tau = r.rne(q, qd, qdd)
    fid = r.frame_ids["tip"]
    LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    tm = ToolGravityModel(1.06, np.array([0.0, 0.0, 0.07]))
    comp = FTCompensator(r, np.zeros(6), tm)
    reading = np.array([0.3, -20.0, 5.0, 1.0, 0.2, 0.0])
    X_WS, X_WE = comp.poses(q)
    R_WS = X_WS[:3, :3]

    cases = {
        # bare Pinocchio
        "pin.rnea": lambda: pin.rnea(m, d, q, qd, qdd),
        "pin.crba": lambda: pin.crba(m, d, q),
        "pin.aba": lambda: pin.aba(m, d, q, qd, tau),
        "pin.computeAllTerms": lambda: pin.computeAllTerms(m, d, q, qd),
        "pin.computeMinverse": lambda: pin.computeMinverse(m, d, q),
        "pin.computeFrameJacobian": lambda: pin.computeFrameJacobian(m, d, q, fid, LWA),
        "pin.forwardKinematics+2 frames": lambda: (pin.forwardKinematics(m, d, q), pin.updateFramePlacement(m, d, fid)),
        # compliant
        "NE (no f_e)": lambda: NE(r, q, qd, qdd),
        "NE (with f_e)": lambda: NE(r, q, qd, qdd, f_e=fe),
        "rne (friction + balancer)": lambda: rne(r, q, qd, qdd),
        "rne (with f_e)": lambda: rne(r, q, qd, qdd, f_e=fe),
        "h (eq. 2.45)": lambda: h(r, q, qd, fe),
        "friction(qd)": lambda: r.friction(qd),
        "balancer(q)": lambda: r.balancer(q),
        "inertia (crba, symmetrised)": lambda: r.inertia(q),
        "inertia_ne (6 NE calls, eq. 2.74)": lambda: inertia_ne(r, q),
        "accel (aba)": lambda: accel(r, q, qd, tau),
        "task_inertia": lambda: task_inertia(r, q),
        "task_dynamics (Lambda, mu, rho)": lambda: task_dynamics(r, q, qd),
        "compensate (S only)": lambda: compensate(reading, R_WS, tm, np.zeros(6)),
        "FTCompensator.f_e (poses given)": lambda: comp.f_e(None, reading, X_WS=X_WS, X_WE=X_WE),
        "FTCompensator.f_e (with FK)": lambda: comp.f_e(q, reading),
    }
    gc.collect()
    gc.disable()
    try:
        res = {name: median_us(fn, args.repeat) for name, fn in cases.items()}
    finally:
        gc.enable()
    out = {
        "unit": "us per call (median)",
        "repeat": args.repeat,
        "python": platform.python_version(),
        "pinocchio": pin.__version__,
        "results": res,
    }
    w = max(map(len, res))
    for name, v in res.items():
        print(f"{name:<{w}}  {v:8.2f} us")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=2)
    return out


if __name__ == "__main__":
    main()
