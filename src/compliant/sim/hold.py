"""A simple joint hold for robot 2 (and for tests): computed torque on encoder readings.

    tau = M(q) (Kp (q_ref - q) - Kd qd_hat) + g(q) + tau_spr(q) + tau_load(q)

q from the encoders, qd_hat their backward difference over one control
period, tau_load = -J_c(q)^T m_load g_W the static load of a payload whose
centre of mass is fixed on link 6 (the plate, carried through its pad). It
uses only what a real controller has (measurements and the nominal model);
the task runner replaces it with its own motion controller for task 2.
"""

from __future__ import annotations

import numpy as np

from .._check import vec
from ..robots.model import Robot

GRAVITY_W = np.array([0.0, 0.0, -9.81])


class JointHold:
    """Joint computed-torque hold of `robot` at q_ref [rad]; gains kp [1/s^2], kd [1/s] (6,)."""

    def __init__(self, robot: Robot, q_ref, kp, kd, period_s: float, load_mass: float = 0.0, load_com_link6=None, gravity: bool = True, balancer: bool = True):
        self.robot = robot
        self.q_ref = vec(q_ref, robot.n, "q_ref").copy()
        self.kp = vec(kp, robot.n, "kp")
        self.kd = vec(kd, robot.n, "kd")
        self.period_s = float(period_s)
        self.load_mass = float(load_mass)
        self.load_com = np.zeros(3) if load_com_link6 is None else vec(load_com_link6, 3, "load_com_link6")
        self.gravity = bool(gravity)
        self.balancer = bool(balancer) and robot.balancer is not None
        self._q_prev = None

    def static_torque(self, q) -> np.ndarray:
        """g(q) + tau_spr(q) + tau_load(q) [N m]: what holds the arm and its load still."""
        r = self.robot
        tau = r.gravload(q) if self.gravity else np.zeros(r.n)
        if self.balancer:
            tau = tau + r.balancer(q)
        if self.gravity and self.load_mass > 0:
            J = r.jacobian_point(q, 6, self.load_com)[:3]
            tau = tau - J.T @ (self.load_mass * GRAVITY_W)
        return tau

    def __call__(self, q_meas) -> np.ndarray:
        q = vec(q_meas, self.robot.n, "q")
        qd = np.zeros_like(q) if self._q_prev is None else (q - self._q_prev) / self.period_s
        self._q_prev = q.copy()
        a = self.kp * (self.q_ref - q) - self.kd * qd
        return self.robot.inertia(q) @ a + self.static_torque(q)

    def reset(self, q_ref=None) -> None:
        if q_ref is not None:
            self.q_ref = vec(q_ref, self.robot.n, "q_ref").copy()
        self._q_prev = None
