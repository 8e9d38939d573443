"""Time of one controller step for each scheme, next to the bare Pinocchio work that step needs.

    python benchmarks/bench_control.py [--samples N] [--json FILE] [--quick]

Every row times `--samples` individual calls (perf_counter_ns around each
call, after a warm-up, garbage collector off) over 64 cycled states of the
RX160 near the thesis's work pose, with one `Measurement` and one `Reference`
updated in place (as a real-time loop does). Reported: median and 99th
percentile [us] and the ratio of the median to the floor.

The floor is the minimal Pinocchio/LAPACK work of a task-space step, timed
the same way in the same run: ``computeAllTerms`` (M, C qd + g, g, joint
Jacobians, accelerations at qdd = 0), ``updateFramePlacement`` of the tip,
``getFrameJacobian`` (LOCAL_WORLD_ALIGNED), ``getFrameClassicalAcceleration``
(J_dot qd) and one 6x6 ``dgesv`` (J^-1 b). Targets (issue 6/9): median at
most 1.5 x floor, median < 50 us, p99 < 200 us. A benchmark, not a test.
"""

from __future__ import annotations

import argparse
import gc
import json
import platform
import sys
import time

import numpy as np
import pinocchio as pin
import scipy
from scipy.linalg import lapack

from compliant.control import (TABLE_4_1, TABLE_4_2, Compensation, ForceControl, HybridControl, ImpedanceControl,
                               JointComputedTorque, JointPID, Measurement, ModelTerms, ParallelControl, PoseError,
                               Reference, SafetySupervisor, TaskComputedTorque, TaskPID)
from compliant.control.base import ControllerState
from compliant.robots import rx160
from compliant.sensors.filters import KalmanVelocity, KalmanWrench

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
Q_WORK = np.array([1.201, 0.205, 1.976, -0.595, -0.7, -1.093])  # tool along +y at (0.3, 1.1, 1.0) m


def states(robot, k=64, seed=0):
    rng = np.random.default_rng(seed)
    Q = Q_WORK + rng.uniform(-0.05, 0.05, (k, 6))
    Qd = rng.normal(scale=0.05, size=(k, 6))
    F = np.column_stack([rng.normal(0, 1, k), 30 + rng.normal(0, 1, k), rng.normal(0, 1, k),
                         rng.normal(0, 0.05, (k, 3))])
    X = [robot.fkine(q) for q in Q]
    return Q, Qd, F, X


def timed(fn, prepare, samples: int, warmup: int = 500) -> np.ndarray:
    """Per-call times [us] of fn() with prepare(i) (untimed) before call i."""
    out = np.empty(samples)
    for i in range(warmup):
        prepare(i)
        fn()
    ns = time.perf_counter_ns
    gc.collect()
    gc.disable()
    try:
        for i in range(samples):
            prepare(i)
            t0 = ns()
            fn()
            out[i] = ns() - t0
    finally:
        gc.enable()
    return out / 1000.0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=20000)
    ap.add_argument("--quick", action="store_true", help="2000 samples per row")
    ap.add_argument("--json", help="write the results to this file")
    a = ap.parse_args(argv)
    samples = 2000 if a.quick else a.samples

    robot = rx160()
    model = robot.model
    data = model.createData()
    fid = robot.frame_ids["tip"]
    Q, Qd, F, X = states(robot)
    k = len(Q)
    m = Measurement(0.0, Q[0], Qd[0], F[0])
    S = np.array([1, 0, 1, 1, 1, 1.0])
    r = Reference(p=X[0][:3, 3], R=X[0][:3, :3], v=np.full(6, 0.01), a=np.full(6, 0.1),
                  f_d=[0, 30, 0, 0, 0, 0], S=S)
    rj = Reference.joint(Q[0], Qd[0], np.zeros(6))
    b = np.ones(6)

    clock = [0]

    def prep(i):
        j = i % k
        m.q[:] = Q[j]
        m.qd[:] = Qd[j]
        m.f_e[:] = F[j]
        clock[0] += 1
        m.t = clock[0] * 0.004  # always advancing (the supervisor checks it)
        r.p[:] = X[(j + 1) % k][:3, 3]
        r.R[:] = X[(j + 1) % k][:3, :3]
        rj.q[:] = Q[(j + 1) % k]

    def floor():
        pin.computeAllTerms(model, data, m.q, m.qd)
        pin.updateFramePlacement(model, data, fid)
        J = pin.getFrameJacobian(model, data, fid, LWA)
        pin.getFrameClassicalAcceleration(model, data, fid, LWA)
        lapack.dgesv(J, b)

    full = Compensation(robot)  # gravity, Coriolis, J^T f_e, smooth friction, balancer
    rows = [("floor: computeAllTerms + frame placement + J + J_dot qd + dgesv", floor, prep)]
    schemes = [
        ("JointPID (eq. 3.1), bare", JointPID(robot, {"kp": 1000, "kd": 50, "ki": 10}), rj),
        ("JointComputedTorque, full h_hat", JointComputedTorque(robot, {"kp": 400, "kd": 40}), rj),
        ("TaskPID (eq. 3.2), gravity", TaskPID(robot, {"kp": 2000, "kd": 100}), r),
        ("TaskComputedTorque, full h_hat", TaskComputedTorque(robot, {"kp": TABLE_4_1["kp"], "kd": TABLE_4_1["kd"]}), r),
        ("ForceControl (eq. 3.3), full h_hat", ForceControl(robot, {"kfp": 1, "kfi": 5, "kfd": 100}), r),
        ("HybridControl (3.4-3.6), full h_hat", HybridControl(robot, TABLE_4_1), r),
        ("ImpedanceControl (3.11), full h_hat",
         ImpedanceControl(robot, {key: TABLE_4_2[key] for key in ("Lambda", "B", "K")}), r),
        ("ParallelControl (3.12-3.16), full h_hat", ParallelControl(robot, TABLE_4_2), r),
        ("ParallelControl, rotvec, no spring tool", ParallelControl(robot, TABLE_4_2, orientation="rotvec",
                                                                     spring_tool=False), r),
        ("ParallelControl, h_hat = g + C qd + J^T f_e only",
         ParallelControl(robot, TABLE_4_2, compensation=Compensation(robot, friction=False, balancer=False),
                         spring_tool=False), r),
    ]
    for name, c, ref in schemes:
        rows.append((name, (lambda c=c, ref=ref: c.step(m, ref)), prep))
    # pieces of a step, for the profile
    terms = ModelTerms(robot)
    terms_ns = ModelTerms(robot, spring_tool=False)
    pe, st = PoseError("euler"), ControllerState.zeros(6)
    terms_ns.update(Q[0], Qd[0])
    kv = KalmanVelocity.for_robot(robot)
    kw = KalmanWrench(0.004)
    sup = SafetySupervisor(robot)
    tau0 = np.zeros(6)
    rows += [
        ("  ModelTerms.update (spring tool)", lambda: terms.update(m.q, m.qd, m.f_e), prep),
        ("  ModelTerms.update (no spring tool)", lambda: terms_ns.update(m.q, m.qd), prep),
        ("  Compensation.torque (full)", lambda: full.torque(terms_ns, m.f_e), prep),
        ("  friction: dynamics.FrictionModel (smooth)", lambda: full.friction(m.qd), prep),
        ("  friction: its FastSmoothFriction form", lambda: full._friction(m.qd), prep),
        ("  balancer alone", lambda: full.balancer(m.q), prep),
        ("  PoseError XYZ Euler", lambda: pe(r.p, r.R, terms_ns.p, terms_ns.R, st), prep),
        ("  ModelTerms.solve_J", lambda: terms_ns.solve_J(b), prep),
        ("estimator: KalmanVelocity.step", lambda: kv.step(m.q), prep),
        ("estimator: KalmanWrench.step", lambda: kw.step(m.f_e), prep),
        ("safety: SafetySupervisor.check", lambda: sup.check(m, tau0), prep),
    ]

    results = []
    print(f"compliant bench_control: {platform.processor() or platform.machine()}, Python {sys.version.split()[0]}, "
          f"numpy {np.__version__}, scipy {scipy.__version__}, pinocchio {pin.__version__}; {samples} samples per row")
    print(f"{'':58s} {'median us':>9s} {'p99 us':>8s} {'x floor':>8s}")
    floor_med = None
    for name, fn, pr in rows:
        t = timed(fn, pr, samples)
        med, p99 = float(np.median(t)), float(np.percentile(t, 99))
        floor_med = med if floor_med is None else floor_med
        ratio = med / floor_med
        results.append({"name": name.strip(), "median_us": med, "p99_us": p99, "x_floor": ratio})
        print(f"{name:58s} {med:9.2f} {p99:8.2f} {ratio:8.2f}")
    if sup.tripped:
        print(f"note: the supervisor tripped during the benchmark ({sup.trip_event}); its row timed the safe state")
    if a.json:
        with open(a.json, "w") as fh:
            json.dump({"samples": samples, "python": sys.version.split()[0], "numpy": np.__version__,
                       "pinocchio": pin.__version__, "rows": results}, fh, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
