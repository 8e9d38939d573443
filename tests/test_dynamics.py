"""Rigid-body dynamics: NE (eq. 2.67), term extraction (corrected 2.74-2.78), forward dynamics (2.73),
task-space dynamics (2.46). Physics checked by identities, finite differences and energy."""

import numpy as np
import pinocchio as pin
import pytest

from compliant.dynamics import (
    NE,
    accel,
    accel_explicit,
    coriolis_ne,
    gravity_ne,
    h,
    h_star,
    inertia_ne,
    kinetic_energy,
    potential_energy,
    rne,
    task_dynamics,
    task_inertia,
    tau_e_ne,
)
from compliant.errors import CompliantError, ShapeError, SingularityError
from compliant.robots import rx160, rx160l


@pytest.fixture(scope="module")
def robot():
    return rx160()


def states(robot, k, seed=1):
    rng = np.random.default_rng(seed)
    lo, hi = robot.limits.lower, robot.limits.upper
    for _ in range(k):
        yield rng.uniform(lo, hi), rng.normal(0, 1.0, robot.n), rng.normal(0, 2.0, robot.n), rng.normal(0, 50.0, 6)


def test_rne_is_M_qdd_plus_C_qd_plus_g_plus_friction_and_spring(robot):
    for q, qd, qdd, _ in states(robot, 20):
        M = robot.inertia(q)
        C = robot.coriolis(q, qd)
        g = robot.gravload(q)
        expected = M @ qdd + C @ qd + g + robot.friction(qd) + robot.balancer(q)
        np.testing.assert_allclose(rne(robot, q, qd, qdd), expected, atol=1e-9, rtol=1e-10)
        np.testing.assert_allclose(robot.rne(q, qd, qdd), expected, atol=1e-9, rtol=1e-10)
        rigid = rne(robot, q, qd, qdd, friction=False, balancer=False)
        np.testing.assert_allclose(rigid, M @ qdd + C @ qd + g, atol=1e-9)


def test_friction_and_balancer_switches_are_separate(robot):
    q, qd, qdd, _ = next(states(robot, 1, seed=5))
    base = rne(robot, q, qd, qdd, friction=False, balancer=False)
    np.testing.assert_allclose(rne(robot, q, qd, qdd, balancer=False) - base, robot.friction(qd), atol=1e-9)
    np.testing.assert_allclose(rne(robot, q, qd, qdd, friction=False) - base, robot.balancer(q), atol=1e-9)
    nograv = rne(robot, q, qd, qdd, gravity=False, friction=False, balancer=False)
    np.testing.assert_allclose(base - nograv, robot.gravload(q), atol=1e-9)


def test_ne_column_extraction_reproduces_M_and_crba(robot):
    for q, *_ in states(robot, 5):
        M_ne = inertia_ne(robot, q)
        M_crba = pin.crba(robot.model, robot.data, q)
        M_crba = np.triu(M_crba) + np.triu(M_crba, 1).T
        np.testing.assert_allclose(M_ne, M_crba, atol=1e-10)
        np.testing.assert_allclose(M_ne, robot.inertia(q), atol=1e-10)
        # armature is part of M (diagonal): remove it and M is still PD (the links alone)
        assert np.all(np.diag(M_ne) > robot.armature)


def test_M_symmetric_positive_definite(robot):
    for q, *_ in states(robot, 20):
        M = robot.inertia(q)
        np.testing.assert_allclose(M, M.T, atol=1e-12)
        assert np.linalg.eigvalsh(M).min() > 0


def test_Mdot_minus_2C_is_skew_symmetric(robot):
    eps = 1e-6
    for q, qd, *_ in states(robot, 10):
        Mdot = (robot.inertia(q + eps * qd) - robot.inertia(q - eps * qd)) / (2 * eps)
        N = Mdot - 2 * robot.coriolis(q, qd)
        np.testing.assert_allclose(N + N.T, 0.0, atol=1e-6 * max(1.0, np.abs(Mdot).max()))
        # and with a C that is not Pinocchio's (b = C qd but not skew) the check fails: it can fail
        assert np.abs(Mdot + Mdot.T).max() > 1e-3


def test_extracted_terms(robot):
    for q, qd, _, fe in states(robot, 10):
        np.testing.assert_allclose(coriolis_ne(robot, q, qd), robot.coriolis(q, qd) @ qd, atol=1e-9)
        np.testing.assert_allclose(gravity_ne(robot, q), robot.gravload(q), atol=1e-9)
        J = robot.jacob0(q)
        np.testing.assert_allclose(tau_e_ne(robot, q, fe), J.T @ fe, atol=1e-9)
        # corrected eq. 2.78: h* = NE(q, qd, 0, g, f_e) = rnea(q, qd, 0) + J^T f_e
        np.testing.assert_allclose(h_star(robot, q, qd, fe), pin.rnea(robot.model, robot.data, q, qd, 0 * qd) + J.T @ fe, atol=1e-9)
        np.testing.assert_allclose(h(robot, q, qd, fe), h_star(robot, q, qd, fe) + robot.friction(qd) + robot.balancer(q), atol=1e-9)


def test_gravity_is_the_gradient_of_the_potential_energy(robot):
    eps = 1e-6
    for q, *_ in states(robot, 3):
        g_fd = np.array([(potential_energy(robot, q + eps * e, balancer=False) - potential_energy(robot, q - eps * e, balancer=False)) / (2 * eps) for e in np.eye(6)])
        np.testing.assert_allclose(gravity_ne(robot, q), g_fd, atol=1e-5)
        # gravity scales with g through the base acceleration (eq. 2.59)
        np.testing.assert_allclose(gravity_ne(robot, q, g=3.0), robot.gravload(q) * 3.0 / 9.81, atol=1e-9)


def test_tip_wrench_alone_gives_JT_fe(robot):
    for q, _, _, fe in states(robot, 10):
        z = np.zeros(6)
        tau = rne(robot, q, z, z, f_e=fe, gravity=False, balancer=False)
        np.testing.assert_allclose(tau, robot.jacob0(q).T @ fe, atol=1e-9)
        # pushing on the environment along +y needs +J^T e_y (sign of eqs. 2.49, 2.64)
        ey = np.array([0, 100.0, 0, 0, 0, 0])
        np.testing.assert_allclose(tau_e_ne(robot, q, ey), robot.jacob0(q).T @ ey, atol=1e-9)


def test_ne_restores_the_model_gravity(robot):
    q = np.zeros(6)
    NE(robot, q, q, q, g=0.0)
    np.testing.assert_array_equal(robot.model.gravity.linear, [0, 0, -9.81])
    with pytest.raises(ShapeError):
        NE(robot, q, q, np.zeros(5), g=1.0)
    np.testing.assert_array_equal(robot.model.gravity.linear, [0, 0, -9.81])


def test_forward_and_inverse_dynamics_are_inverse(robot):
    for q, qd, qdd, fe in states(robot, 20):
        tau = rne(robot, q, qd, qdd, f_e=fe)
        np.testing.assert_allclose(accel(robot, q, qd, tau, f_e=fe), qdd, atol=1e-8)
        np.testing.assert_allclose(robot.accel(q, qd, tau, f_e=fe), qdd, atol=1e-8)
        np.testing.assert_allclose(accel_explicit(robot, q, qd, tau, f_e=fe), qdd, atol=1e-8)
        tau2 = np.random.default_rng(0).normal(0, 100, 6)
        qdd2 = accel(robot, q, qd, tau2, friction=False, balancer=False, gravity=False)
        np.testing.assert_allclose(rne(robot, q, qd, qdd2, friction=False, balancer=False, gravity=False), tau2, atol=1e-8)


def _simulate_energy(robot, q, qd, dt, T, balancer):
    def f(x):
        return np.concatenate([x[6:], accel(robot, x[:6], x[6:], np.zeros(6), friction=False, balancer=balancer)])

    def energy(x):
        return kinetic_energy(robot, x[:6], x[6:]) + potential_energy(robot, x[:6], balancer=balancer)

    x = np.concatenate([q, qd])
    E0 = energy(x)
    drift = 0.0
    Tmax = 0.0
    for _ in range(int(round(T / dt))):
        k1 = f(x)
        k2 = f(x + 0.5 * dt * k1)
        k3 = f(x + 0.5 * dt * k2)
        k4 = f(x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        drift = max(drift, abs(energy(x) - E0))
        Tmax = max(Tmax, kinetic_energy(robot, x[:6], x[6:]))
    return drift / Tmax


def test_free_arm_conserves_energy_to_the_integrator_order(robot):
    q0 = np.array([0.3, 0.6, 0.9, 0.5, 1.0, -0.4])  # the arm falls and swings
    qd0 = np.array([0.5, -0.3, 0.4, 1.0, -1.0, 2.0])
    d1 = _simulate_energy(robot, q0, qd0, 1e-3, 2.0, balancer=False)
    d2 = _simulate_energy(robot, q0, qd0, 2e-3, 2.0, balancer=False)
    assert d1 < 1e-6
    # RK4: error ~ dt^4, so halving the step divides the drift by about 16
    assert 8.0 < d2 / d1 < 32.0, (d1, d2)


def test_balancer_is_conservative_with_its_potential(robot):
    # the spring energy U_s with tau_spr = dU_s/dq2 keeps T + U_g + U_s constant: checks the sign
    q0 = np.array([0.0, 0.8, 0.5, 0.0, 0.5, 0.0])
    d = _simulate_energy(robot, q0, np.zeros(6), 1e-3, 0.5, balancer=True)
    assert d < 1e-6


def test_task_space_dynamics_consistent_with_joint_space(robot):
    for q, qd, qdd, _ in states(robot, 10, seed=3):
        td = task_dynamics(robot, q, qd)
        J = robot.jacob0(q)
        np.testing.assert_allclose(td.J, J, atol=1e-12)
        np.testing.assert_allclose(td.Jdot_qd, robot.jdot_qd(q, qd), atol=1e-9)
        M, b, g = robot.inertia(q), robot.coriolis(q, qd) @ qd, robot.gravload(q)
        np.testing.assert_allclose(td.Lambda, np.linalg.inv(J @ np.linalg.solve(M, J.T)), rtol=1e-7, atol=1e-7)
        np.testing.assert_allclose(task_inertia(robot, q), td.Lambda, atol=1e-9)
        np.testing.assert_allclose(robot.task_inertia(q), td.Lambda, atol=1e-9)
        a = J @ qdd + td.Jdot_qd  # tip acceleration (eq. 2.38); qdd = J^-1 (a - Jdot qd)
        lhs = J.T @ (td.Lambda @ a + td.mu + td.rho)
        np.testing.assert_allclose(lhs, M @ qdd + b + g, rtol=1e-7, atol=1e-6)


def test_task_inertia_refuses_a_singularity(robot):
    q = np.array([0.2, 0.3, 1.0, 0.4, 0.0, 0.1])  # q5 = 0: wrist singularity
    with pytest.raises(SingularityError, match="singular"):
        task_inertia(robot, q)


def test_rx160l_and_bad_input():
    r = rx160l()
    q = np.full(6, 0.3)
    np.testing.assert_allclose(inertia_ne(r, q), r.inertia(q), atol=1e-10)
    with pytest.raises(ShapeError, match="qd"):
        rne(r, q, np.zeros(5), q)
    with pytest.raises(ShapeError, match="f_e"):
        rne(r, q, q, q, f_e=np.zeros(3))
    with pytest.raises(ShapeError, match="finite"):
        rne(r, q, q, np.array([0, 0, np.nan, 0, 0, 0]))
    with pytest.raises(CompliantError, match="g must"):
        NE(r, q, q, q, g=np.inf)
