"""Redundant (7-joint) arms: J^+ (dynamically consistent), the null-space posture term, on an exact model.

The arm: the Franka Panda's kinematics (its published modified-DH table);
the link inertials are illustrative values of the right size (the tests run
the controller's model as the plant, so only their being a valid rigid body
matters). For each law, one cycle's torque goes through the exact forward
dynamics (`robot.accel`): the tip acceleration J qdd + J_dot qd must be what
the law commands in task space, with and without the posture term (J N = 0).
The closed loop, integrated with the law evaluated at every Runge-Kutta stage
(the continuous-time loop), holds the tip while the self-motion settles as
s'' + k_D s' + k_P s = 0 predicts. The compiled twin must equal the Python
reference to rounding, and a 6-joint arm is unchanged.
"""

import math
import os

import numpy as np
import pinocchio as pin
import pytest
from scipy.linalg import lapack

from compliant.control import (
    TABLE_4_1,
    TABLE_4_2,
    ApproachControl,
    ForceControl,
    HybridControl,
    ImpedanceControl,
    Measurement,
    ModelTerms,
    ParallelControl,
    Reference,
    TaskComputedTorque,
    TaskPID,
    native,
)
from compliant.control.nullspace import KD_DEFAULT, KP_DEFAULT, NullSpacePosture, projector
from compliant.errors import ConfigError
from compliant.model.dh import DHRow
from compliant.model.robot import LinkInertial, Robot
from compliant.robots import rx160
from compliant.spatial import rotx, rotz

H = math.pi / 2
PANDA_DH = [DHRow(0.0, 0.0, 0.333), DHRow(0.0, -H, 0.0), DHRow(0.0, H, 0.316), DHRow(0.0825, H, 0.0),
            DHRow(-0.0825, -H, 0.384), DHRow(0.0, H, 0.0), DHRow(0.088, H, 0.107)]
MASSES = [4.97, 0.65, 3.23, 3.59, 1.23, 1.67, 0.74]
Q_READY = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
IMP = {"Lambda": [1, 7, 1, 1, 1, 1], "B": [24, 20, 26, 16, 16, 17.5], "K": [5500, 1000, 5750, 4700, 4500, 5000]}
RNG = np.random.default_rng(7)
NEED_NATIVE = pytest.mark.skipif(not native.AVAILABLE, reason=native.WHY_NOT or "compiled backend not built")
if os.environ.get("COMPLIANT_REQUIRE_NATIVE") and not native.AVAILABLE:
    pytest.fail(f"COMPLIANT_REQUIRE_NATIVE is set but {native.WHY_NOT}", pytrace=False)


def arm7() -> Robot:
    links = [LinkInertial(m, np.array([0.01, -0.02, 0.03]) * (1 + 0.1 * i), np.diag([0.02, 0.025, 0.015]) * m)
             for i, m in enumerate(MASSES)]
    return Robot.from_dh("panda-dh", PANDA_DH, links)


def states(k=5):
    for _ in range(k):
        yield Q_READY + RNG.uniform(-0.3, 0.3, 7), RNG.uniform(-0.5, 0.5, 7)


def tip_accel(robot, T, q, qd, tau, f_e=None):
    """xdd = J qdd + J_dot qd (6,) of the exact plant under tau (T updated at (q, qd))."""
    qdd = robot.accel(q, qd, tau, f_e)
    return T.J @ qdd + T.Jdqd, qdd


def pose_err(r, T):
    return np.concatenate([r.p - T.p, pin.log3(r.R @ T.R.T)])


def near(a, b, tol):
    a, b = np.asarray(a, float), np.asarray(b, float)
    assert np.max(np.abs(a - b)) <= tol * max(1.0, float(np.max(np.abs(b)))), (a, b)


# ---------------------------------------------------------------------------- (a), (b) the inverse and N
def test_solve_J_is_the_dynamically_consistent_right_inverse():
    robot = arm7()
    T = ModelTerms(robot)
    for q, qd in states():
        T.update(q, qd)
        b = RNG.normal(size=6)
        y = T.solve_J(b)
        assert y.shape == (7,) and not T.singular
        near(T.J @ y, b, 1e-12)  # (a) J J^+ b = b
        Minv = np.linalg.inv(robot.inertia(q))
        ref = Minv @ T.J.T @ np.linalg.solve(T.J @ Minv @ T.J.T, b)
        near(y, ref, 1e-10)  # M^-1 J^T (J M^-1 J^T)^-1 b
        N = projector(T)
        near(T.J @ N, np.zeros((6, 7)), 1e-12)  # (b) J N = 0
        near(N @ N, N, 1e-12)  # a projector
        assert np.trace(N) == pytest.approx(1.0, abs=1e-12)  # rank n - 6 = 1
        M = robot.inertia(q)
        near(M @ N, N.T @ M, 1e-10)  # dynamically consistent: M N = N^T M


def test_solve_J_falls_back_to_damped_least_squares_near_a_singularity():
    robot = arm7()
    T = ModelTerms(robot, sing_tol=0.99)  # every configuration counts as singular
    T.update(Q_READY, np.zeros(7))
    b = RNG.normal(size=6)
    y = T.solve_J(b)
    assert T.singular
    lam2 = 1e-2 ** 2
    near(y, T.J.T @ np.linalg.solve(T.J @ T.J.T + lam2 * np.eye(6), b), 1e-12)
    T2 = ModelTerms(robot)
    T2.update(Q_READY, np.zeros(7))
    T2.solve_J(b)
    assert not T2.singular


# ---------------------------------------------------------------------------- (c) one cycle of each law
def _reference(T, f_d=None, S=None, R_WC=None):
    return Reference(p=T.p + RNG.normal(scale=0.01, size=3), R=T.R @ rotz(0.03) @ rotx(-0.02),
                     v=RNG.normal(size=6) * 0.1, a=RNG.normal(size=6), f_d=f_d, S=S, R_WC=R_WC)


def _laws(robot, posture):
    kw = {"orientation": "rotvec", "backend": "python", "posture": posture}
    return {
        "task_ct": TaskComputedTorque(robot, {"kp": 400, "kd": 40}, **kw),
        "impedance": ImpedanceControl(robot, IMP, **kw),
        "parallel": ParallelControl(robot, TABLE_4_2, **kw),
        "hybrid": HybridControl(robot, TABLE_4_1, **kw),
        "hybrid_jdot": HybridControl(robot, TABLE_4_1, jdot_selected=True, **kw),
        "approach": ApproachControl(ParallelControl(robot, TABLE_4_2, **kw), [0, 0, -1], ki=80.0, a_max=5.0),
    }


def _commanded(name, law, T, r, f_e, Linv_task):
    """The task-space acceleration the law's equation commands (exact model), from its gains."""
    e, ed = pose_err(r, T), r.v - T.V
    dt = 0.004
    if name == "task_ct":
        return r.a + 40 * ed + 400 * e
    if name == "impedance":
        g = law.gains
        return r.a + g.Lambda_inv * (g.B * ed + g.K * e - f_e)
    if name in ("parallel", "approach"):
        g = (law.law if name == "approach" else law).gains
        gi, gf = g.impedance, g.force
        ef = r.f_d - f_e
        w = r.a + gi.Lambda_inv * (gi.B * ed + gi.K * e) + gi.Lambda_inv * (
            r.f_d + gf.kfp * ef + gf.kfi * (dt * ef) - gf.kfd * T.V)
        if name == "approach":
            w[:3] += law.ki * (dt * float(law.axis @ (r.p - T.p))) * law.axis
        return w
    g = law.gains
    gm, gf = g.motion, g.force
    S, nS = r.S, 1.0 - r.S
    u = r.a + gm.kp * e + gm.kd * ed
    ef = r.f_d - f_e
    F = nS * (r.f_d + gf.kfp * ef + gf.kfi * (dt * nS * ef) - gf.kfd * T.V)
    xdd = S * u + Linv_task @ F
    if name == "hybrid_jdot":
        xdd = xdd + nS * T.Jdqd
    return xdd


@pytest.mark.parametrize("name", ["task_ct", "impedance", "parallel", "hybrid", "hybrid_jdot", "approach"])
def test_each_law_gives_its_task_acceleration_with_and_without_the_posture_term(name):
    robot = arm7()
    T = ModelTerms(robot)
    for q, qd in states(3):
        T.update(q, qd)
        f_e = np.concatenate([RNG.uniform(-20, 20, 3), RNG.uniform(-2, 2, 3)])
        r = _reference(T, f_d=RNG.normal(size=6) * 10, S=[1, 1, 0, 1, 1, 1])
        Minv = np.linalg.inv(robot.inertia(q))
        Linv_task = T.J @ Minv @ T.J.T
        m = Measurement(0.0, q, qd, f_e)
        z = np.linalg.svd(T.J)[2][-1]  # unit null vector of J
        q0 = q + 0.5 * z + 0.1 * RNG.uniform(-1, 1, 7)  # N u_0 mostly K_P 0.5 z, |.| ~ 12 rad/s^2
        qdd = {}
        for posture in (None, NullSpacePosture.default(7, q0=q0)):
            law = _laws(robot, posture)[name]
            tau = law.step(m, r)
            xdd, qdd[posture is None] = tip_accel(robot, T, q, qd, tau, f_e)
            near(xdd, _commanded(name, law, T, r, f_e, Linv_task), 1e-9)
        # the term is there (joint accelerations differ by N u_0) and lies in the null space
        u0 = KP_DEFAULT * (q0 - q) - KD_DEFAULT * qd
        dq = qdd[False] - qdd[True]
        near(dq, projector(T) @ u0, 1e-9)
        assert np.linalg.norm(dq) > 1.0


def test_the_latched_posture_is_the_configuration_at_the_first_step():
    robot = arm7()
    law = ImpedanceControl(robot, IMP, backend="python")
    assert law.posture is not None and law.posture.q0 is None and law.posture_reference is None
    T = ModelTerms(robot).update(Q_READY, np.zeros(7))
    r = Reference(p=T.p, R=T.R)
    law.step(Measurement(0.0, Q_READY, np.zeros(7)), r)
    near(law.posture_reference, Q_READY, 0)
    q1 = Q_READY + 0.1
    law.step(Measurement(0.004, q1, np.zeros(7)), r)
    near(law.posture_reference, Q_READY, 0)  # held, not re-taken
    law.reset()
    assert law.posture_reference is None
    law.step(Measurement(0.0, q1, np.zeros(7)), r)
    near(law.posture_reference, q1, 0)
    law.set_posture_reference(Q_READY)
    near(law.posture_reference, Q_READY, 0)
    law.configure(posture={"kp": 9, "kd": 6, "q0": list(Q_READY + 0.2)})
    assert law.posture.kp.tolist() == [9.0] * 7
    near(law.posture_reference, Q_READY + 0.2, 0)
    law.configure(posture=None)
    assert law.posture is None and law.posture_reference is None


def test_bad_posture_and_arm_inputs_are_refused_by_name():
    robot = arm7()
    with pytest.raises(ConfigError, match="kp"):
        ImpedanceControl(robot, IMP, posture={"kp": -1})
    with pytest.raises(ConfigError, match="q0"):
        ImpedanceControl(robot, IMP, posture={"q0": [0.0] * 6})
    with pytest.raises(ConfigError, match="unknown key"):
        ImpedanceControl(robot, IMP, posture={"kq": 1})
    with pytest.raises(ConfigError, match="6 joints"):
        ImpedanceControl(rx160(), IMP, posture=NullSpacePosture.default(6))
    for law, gains in ((TaskPID, {"kp": 100, "kd": 10}), (ForceControl, {"kfp": 1})):
        with pytest.raises(ConfigError, match="null-space"):
            law(robot, gains)
    with pytest.raises(ConfigError, match="at least 6 joints"):
        ImpedanceControl(Robot.from_dh("five", PANDA_DH[:5], [LinkInertial(1.0, np.zeros(3), np.eye(3) * 0.01)] * 5),
                         IMP)


# ---------------------------------------------------------------------------- (d) closed loop
def _on_self_motion(robot, q_a, s0):
    """A configuration at s0 [rad] along the self-motion through q_a, with the tip exactly at its pose at q_a."""
    T = ModelTerms(robot)
    X_a = T.update(q_a, np.zeros(7))
    p_a, R_a = X_a.p.copy(), X_a.R.copy()
    q = q_a.copy()
    for _ in range(60):  # walk along the unit null vector, pulled back onto the pose each time
        T.update(q, np.zeros(7))
        z = np.linalg.svd(T.J)[2][-1]
        if z @ (q - q_a) < 0 and np.linalg.norm(q - q_a) > 0:
            z = -z
        q = q + (s0 / 60) * z
        for _ in range(5):
            T.update(q, np.zeros(7))
            err = np.concatenate([p_a - T.p, pin.log3(R_a @ T.R.T)])
            q = q + np.linalg.pinv(T.J) @ err
    T.update(q, np.zeros(7))
    assert np.linalg.norm(T.p - p_a) < 1e-12
    return q, p_a, R_a


def _run(law, robot, q, p_a, R_a, t_end, dt=1e-3):
    """RK4 of qdd = accel(q, qd, tau(q, qd)), the law evaluated at every stage (the continuous-time loop)."""
    T = ModelTerms(robot)
    r = Reference(p=p_a, R=R_a)
    qd = np.zeros(7)

    def f(q, qd):
        return qd, robot.accel(q, qd, law.step(Measurement(0.0, q, qd), r))

    tip, out = 0.0, []
    for k in range(round(t_end / dt)):
        k1 = f(q, qd)
        k2 = f(q + 0.5 * dt * k1[0], qd + 0.5 * dt * k1[1])
        k3 = f(q + 0.5 * dt * k2[0], qd + 0.5 * dt * k2[1])
        k4 = f(q + dt * k3[0], qd + dt * k3[1])
        q = q + dt / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        qd = qd + dt / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        T.update(q, qd)
        tip = max(tip, float(np.linalg.norm(T.p - p_a)), float(np.linalg.norm(pin.log3(R_a @ T.R.T))))
        out.append((round((k + 1) * dt, 9), q.copy(), qd.copy()))
    return tip, out, T


@pytest.mark.parametrize("law_name", ["impedance", "task_ct"])
def test_closed_loop_posture_settles_on_the_self_motion_while_the_tip_stays(law_name):
    robot = arm7()
    s0 = 0.3  # rad along the self-motion
    q_start, p_a, R_a = _on_self_motion(robot, Q_READY, s0)
    kw = {"orientation": "rotvec", "backend": "python", "posture": NullSpacePosture.default(7, q0=Q_READY)}
    law = ImpedanceControl(robot, IMP, **kw) if law_name == "impedance" else \
        TaskComputedTorque(robot, {"kp": 400, "kd": 40}, **kw)
    tip, out, T = _run(law, robot, q_start, p_a, R_a, t_end=3.0)
    # the task error starts at zero and its dynamics are homogeneous: the tip stays to integration accuracy
    assert tip < 1e-9
    # the self-motion: s'' + 10 s' + 25 s = 0 from s0, s' = 0: s(t) = s0 (1 + 5 t) e^(-5 t), critically damped
    w = math.sqrt(KP_DEFAULT)
    for t, q, _ in out:
        if t in (0.25, 0.5, 1.0, 1.5, 2.0, 3.0):
            s_lin = s0 * (1 + w * t) * math.exp(-w * t)
            s = float(np.linalg.norm(q - Q_READY))
            assert abs(s - s_lin) <= 0.1 * s_lin + 1e-7, (t, s, s_lin)  # first-order prediction within 10 %
    assert np.linalg.norm(out[-1][1] - Q_READY) < 2e-6  # s_lin(3 s) = 1e-6 rad


def test_closed_loop_posture_reaches_the_null_space_component_of_an_unreachable_q0():
    robot = arm7()
    q_start, p_a, R_a = _on_self_motion(robot, Q_READY, 0.2)
    q0 = Q_READY + np.array([0.15, -0.1, 0.2, 0.1, -0.2, 0.1, 0.15])  # not on the self-motion of the pose
    law = ImpedanceControl(robot, IMP, orientation="rotvec", backend="python",
                           posture=NullSpacePosture.default(7, q0=q0))
    tip, out, T = _run(law, robot, q_start, p_a, R_a, t_end=3.0)
    assert tip < 1e-9

    def residual(q, qd):
        T.update(q, qd)
        return float(np.linalg.norm(projector(T) @ (q0 - q)))  # N (q_0 - q): zero where it settles

    r0 = residual(q_start, np.zeros(7))
    assert r0 > 0.1  # it starts away from there
    r2, r3 = residual(*out[1999][1:]), residual(*out[-1][1:])
    assert out[1999][0] == 2.0 and r3 < 1e-3 * r0 and np.linalg.norm(out[-1][2]) < 1e-3
    # The self-motion here is s'' + k_D s' + k s = 0 with k near K_P (the offset of q_0 from the curved
    # self-motion changes it: 23 instead of 25 1/s^2 in this run). With k_D = 10 1/s its slowest mode
    # decays at most at k_D / 2 = 5 /s (k = K_P, critical damping) and at 2.76 /s or more for k >= 0.8 K_P.
    rate = math.log(r2 / r3)  # over the last second [1/s]
    assert 2.76 <= rate <= 5.0 + 1e-6, rate


# ---------------------------------------------------------------------------- (e) six joints: unchanged
def test_a_six_joint_arm_has_no_posture_term_and_the_lu_inverse():
    robot = rx160()
    T = ModelTerms(robot)
    q = np.array([0.1, 0.3, 1.2, 0.2, 0.8, -0.3])
    T.update(q, np.full(6, 0.2))
    b = RNG.normal(size=6)
    x = lapack.dgesv(T.J, b)[2]
    assert np.array_equal(T.solve_J(b), x)  # J^-1 b by LU, bit for bit
    backends = ("python", "compiled") if native.AVAILABLE else ("python",)
    for backend in backends:
        r = Reference(p=T.p + 0.01, R=T.R @ rotz(0.02), a=RNG.normal(size=6), f_d=[0, 0, 10, 0, 0, 0], S=[1, 1, 0, 1, 1, 1])
        m = Measurement(0.0, q, np.full(6, 0.2), np.array([1.0, 2, 3, 0, 0, 0]))
        for make in (lambda **k: HybridControl(robot, TABLE_4_1, **k), lambda **k: ParallelControl(robot, TABLE_4_2, **k),
                     lambda **k: ImpedanceControl(robot, IMP, **k)):
            a, b_ = make(backend=backend), make(backend=backend, posture=None)
            assert a.posture is None and a.posture_reference is None
            assert a.step.__name__ != "_step_posture"
            assert np.array_equal(a.step(m, r), b_.step(m, r))


# ---------------------------------------------------------------------------- the compiled twin, 7 joints
@NEED_NATIVE
@pytest.mark.parametrize("sing_tol", [1e-5, 0.99])
def test_compiled_terms_solve_J_equals_python_for_seven_joints(sing_tol):
    robot = arm7()
    A, B = ModelTerms(robot, sing_tol=sing_tol), native.NativeModelTerms(robot, sing_tol=sing_tol)
    for q, qd in states():
        A.update(q, qd)
        B.update(q, qd)
        b = RNG.normal(size=6)
        ya, yb = A.solve_J(b), B.solve_J(b)
        assert yb.shape == (7,) and A.singular == B.singular == (sing_tol > 0.5)
        near(ya, yb, 1e-10)


@NEED_NATIVE
@pytest.mark.parametrize("rotated", [False, True])
def test_compiled_laws_equal_python_for_seven_joints_with_the_posture_term(rotated):
    robot = arm7()
    T = ModelTerms(robot)
    for posture in (NullSpacePosture.default(7), NullSpacePosture.make(7, [30, 25, 20, 15, 10, 8, 5], 7.0), None):
        makers = {
            "task_ct": lambda **k: TaskComputedTorque(robot, {"kp": 400, "kd": 40, "ki": 50}, **k),
            "impedance": lambda **k: ImpedanceControl(robot, IMP, **k),
            "parallel": lambda **k: ParallelControl(robot, TABLE_4_2, **k),
            "hybrid": lambda **k: HybridControl(robot, TABLE_4_1, **k),
            "hybrid_jdot": lambda **k: HybridControl(robot, TABLE_4_1, jdot_selected=True, **k),
        }
        for name, make in makers.items():
            for orientation in ("euler", "rotvec"):
                py_ = make(backend="python", posture=posture, orientation=orientation)
                cc = make(backend="compiled", posture=posture, orientation=orientation)
                assert cc._kernel is not None, name
                for k, (q, qd) in enumerate(states(4)):
                    T.update(q, qd)
                    f_e = np.concatenate([RNG.uniform(-20, 20, 3), RNG.uniform(-2, 2, 3)])
                    r = _reference(T, f_d=RNG.normal(size=6) * 10, S=[1, 0, 1, 1, 0, 1],
                                   R_WC=rotz(0.4) @ rotx(-0.3) if rotated else None)
                    m = Measurement(0.004 * k, q, qd, f_e)
                    near(py_.step(m, r), cc.step(m, r), 1e-9)
                    near(py_.state.i_f, cc.state.i_f, 1e-12)
                    near(py_.state.i_x, cc.state.i_x, 1e-12)
                    if posture is not None:
                        near(py_.posture_reference, cc.posture_reference, 0)
                if posture is not None:  # a moved reference reaches the kernel without a rebuild
                    q0 = Q_READY - 0.1
                    py_.set_posture_reference(q0)
                    cc.set_posture_reference(q0)
                    near(py_.step(m, r), cc.step(m, r), 1e-9)
