"""Task-space dynamics of eq. 2.46 at a robot frame (default the tool tip):

    f_e = Lambda a_e + mu + rho,
    Lambda = (J M^-1 J^T)^-1,
    mu     = Lambda J M^-1 b - Lambda J_dot qd,
    rho    = Lambda J M^-1 g,

with J the geometric Jacobian of the frame origin (6, n), linear rows first,
W axes (Pinocchio LOCAL_WORLD_ALIGNED), a_e = J qdd + J_dot qd the classical
acceleration of eq. 2.38, b = C qd and g the joint-space terms of eq. 2.45.
Friction and the balancer are joint-space terms outside eq. 2.46; a
controller adds them in joint space. When J is square and regular,
J^T (Lambda a_e + mu + rho) = M qdd + b + g (tested).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import pinocchio as pin
from scipy.linalg import lapack

from ..errors import SingularityError
from .rigid import GRAVITY, _Gravity

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
RCOND_MIN = 1e-12  # reciprocal condition number of J M^-1 J^T below which Lambda is refused


class TaskDynamics(NamedTuple):
    """Terms of eq. 2.46 at one state; shapes (6, 6), (6,), (6,) and the joint-space pieces."""

    Lambda: np.ndarray  # (6, 6) [kg, kg m, kg m^2 blocks]
    mu: np.ndarray  # (6,) [N, N m]
    rho: np.ndarray  # (6,) [N, N m]
    J: np.ndarray  # (6, n)
    Jdot_qd: np.ndarray  # (6,) [m/s^2, rad/s^2]
    M: np.ndarray  # (n, n)
    b: np.ndarray  # (n,) C qd
    g: np.ndarray  # (n,)


def _lambda_from(J: np.ndarray, Minv: np.ndarray, rcond_min: float, where: str) -> np.ndarray:
    A = J @ Minv @ J.T
    c, info = lapack.dpotrf(A)
    if info == 0:
        rcond, info = lapack.dpocon(c, float(np.abs(A).sum(axis=0).max()))
    if info != 0 or rcond < rcond_min:
        raise SingularityError(
            f"J M^-1 J^T is singular at {where} (reciprocal condition {rcond if info == 0 else 0.0:.2e} "
            f"< {rcond_min:.0e}): Lambda of eq. 2.46 does not exist at a kinematic singularity"
        )
    Lam, _ = lapack.dpotri(c)
    return np.triu(Lam) + np.triu(Lam, 1).T


def _minv(robot, q) -> np.ndarray:
    Minv = pin.computeMinverse(robot.model, robot.data, q)
    return np.triu(Minv) + np.triu(Minv, 1).T


def task_inertia(robot, q, frame: str = "tip", rcond_min: float = RCOND_MIN) -> np.ndarray:
    """Lambda(q) = (J M^-1 J^T)^-1 of eq. 2.46 at `frame` (6, 6); SingularityError at a singularity."""
    q = robot.check_q(q)
    J = pin.computeFrameJacobian(robot.model, robot.data, q, robot._fid(frame), LWA)
    return _lambda_from(J, _minv(robot, q), rcond_min, f"q = {np.round(q, 4)}")


def task_dynamics(robot, q, qd, frame: str = "tip", g: float = GRAVITY, rcond_min: float = RCOND_MIN) -> TaskDynamics:
    """Lambda, mu, rho of eq. 2.46 at `frame` and the joint-space terms they come from.

    One Pinocchio `computeAllTerms` pass (M, C qd + g, g, J, J_dot) plus M^-1.
    """
    q = robot.check_q(q)
    qd = robot.check_q(qd, "qd")
    model, data = robot.model, robot.data
    fid = robot._fid(frame)
    with _Gravity(model, g):
        pin.computeAllTerms(model, data, q, qd)
        gq = data.g.copy()
        b = data.nle - gq
    M = np.triu(data.M) + np.triu(data.M, 1).T
    pin.updateFramePlacements(model, data)
    J = pin.getFrameJacobian(model, data, fid, LWA)
    Jdot_qd = pin.getFrameJacobianTimeVariation(model, data, fid, LWA) @ qd
    Minv = _minv(robot, q)
    Lam = _lambda_from(J, Minv, rcond_min, f"q = {np.round(q, 4)}")
    LJMinv = Lam @ J @ Minv
    mu = LJMinv @ b - Lam @ Jdot_qd
    rho = LJMinv @ gq
    return TaskDynamics(Lam, mu, rho, J, Jdot_qd, M, b, gq)
