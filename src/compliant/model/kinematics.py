"""Differential kinematics: analytic Jacobian, J_dot qd, inverse differential kinematics, singularities.

Thesis sections 2.2.3 and 2.2.4. Geometric quantities come from the `Robot`
(Pinocchio): `robot.jacob0` (eqs. 2.32-2.34, (6, n), linear rows first, in W,
reference point at the frame origin) and `robot.jdot_qd` (classical
acceleration at qdd = 0, eq. 2.38). This module adds the Euler-angle
(analytic) versions of eqs. 2.35-2.40, the inverses of eqs. 2.41 and 2.43
with a damped least-squares inverse near singularities, the manipulability
measure, and the wrist / elbow / shoulder singularities of the spherical-wrist
arm family of `compliant.robots.ik`.

Pose vector x_e = (p [m], Euler angles [rad]) of an intrinsic set `seq`
(``"XYZ"``: R = Rx Ry Rz, eq. 2.6); E(x_e) = blockdiag(I, E_R) maps x_dot to
the twist (eq. 2.13), so J_A = E^-1 J_e (eq. 2.36).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .._check import vec
from ..errors import ConfigError, ShapeError, SingularityError
from ..spatial import SINGULAR_TOL, euler_rate_matrix_dot, euler_rate_matrix_inv, rot_to_euler
from .ik import flange_in_frame0, frame0_of, geometry

#: Default DLS parameters (our choice, not from the thesis): damping starts when
#: the smallest singular value of J drops below THRESHOLD and reaches DAMPING at 0.
DLS_DAMPING = 0.05
DLS_THRESHOLD = 0.05


def pose_vector(robot, q, seq: str = "XYZ", frame: str = "tip") -> np.ndarray:
    """x_e = (p, Euler angles of R) of `frame` in W, (6,) [m, rad] (eqs. 2.4, 2.7, 2.28)."""
    X = robot.fkine(q, frame)
    return np.concatenate([X[:3, 3], rot_to_euler(X[:3, :3], seq)])


def _E_R_inv(euler, seq, tol, q, frame):
    try:
        return euler_rate_matrix_inv(euler, seq, tol)
    except SingularityError as e:
        raise SingularityError(f"analytic Jacobian of {frame!r} at q = {np.round(q, 6)}: {e}") from None


def analytic_jacobian(robot, q, seq: str = "XYZ", frame: str = "tip", tol: float = SINGULAR_TOL) -> np.ndarray:
    """J_A(q) = E^-1(x_e) J_e(q), (6, n): x_dot = J_A qd with x = (p, Euler angles) (eqs. 2.36, 2.37).

    SingularityError when the Euler set is at gimbal lock (|det E_R| < tol);
    `compliant.spatial.best_euler_set` picks a set far from it.
    """
    x = pose_vector(robot, q, seq, frame)
    J = robot.jacob0(q, frame)
    J[3:] = _E_R_inv(x[3:], seq, tol, q, frame) @ J[3:]
    return J


class AnalyticState(NamedTuple):
    """Task-space state in Euler parameters: x (6,), x_dot (6,), J_A (6, n), J_A_dot qd (6,)."""

    x: np.ndarray
    xd: np.ndarray
    J_A: np.ndarray
    JA_dot_qd: np.ndarray


def analytic_state(robot, q, qd, seq: str = "XYZ", frame: str = "tip", tol: float = SINGULAR_TOL) -> AnalyticState:
    """x_e, x_dot_e, J_A and J_A_dot qd in one pass (eqs. 2.36-2.40).

    From eq. 2.40 at qdd = 0: a_e = E_dot x_dot + E x_ddot, hence
    J_A_dot qd = x_ddot = E^-1 (a_e - E_dot x_dot), with a_e = J_e_dot qd the
    classical acceleration of the frame (eq. 2.38). E_P = I, so the linear rows
    are those of the geometric terms.
    """
    qd = robot.check_q(qd, "qd")
    x = pose_vector(robot, q, seq, frame)
    J = robot.jacob0(q, frame)
    a = robot.jdot_qd(q, qd, frame)
    Einv = _E_R_inv(x[3:], seq, tol, q, frame)
    J[3:] = Einv @ J[3:]
    xd = J @ qd
    Ed = euler_rate_matrix_dot(x[3:], xd[3:], seq)
    a[3:] = Einv @ (a[3:] - Ed @ xd[3:])
    return AnalyticState(x, xd, J, a)


def analytic_jdot_qd(robot, q, qd, seq: str = "XYZ", frame: str = "tip", tol: float = SINGULAR_TOL) -> np.ndarray:
    """J_A_dot(q, qd) qd, (6,): x_ddot at qdd = 0 (eqs. 2.39, 2.40); see `analytic_state`."""
    return analytic_state(robot, q, qd, seq, frame, tol).JA_dot_qd


def _as_matrix(J) -> np.ndarray:
    J = np.asarray(J, dtype=float)
    if J.ndim != 2 or 0 in J.shape:
        raise ShapeError(f"Jacobian must be a non-empty 2-D (m, n) array, got shape {J.shape}")
    if not np.all(np.isfinite(J)):
        raise ShapeError("Jacobian must be finite")
    return J


def dls_inverse(J, damping: float = DLS_DAMPING, threshold: float = DLS_THRESHOLD) -> np.ndarray:
    """Damped least-squares inverse J^# = V diag(s / (s^2 + lambda^2)) U^T, (n, m).

    Variable damping (Nakamura; Chiaverini): lambda^2 = (1 - (s_min / threshold)^2) damping^2
    when the smallest singular value s_min < threshold, else 0, so J^# is the
    exact (pseudo-)inverse away from singularities and stays bounded at them:
    ||J^#||_2 <= max(1 / threshold, 1 / (2 damping)). damping = 0 gives the
    Moore-Penrose pseudo-inverse (thesis 2.2.4).
    """
    J = _as_matrix(J)
    if not (damping >= 0 and threshold >= 0 and math.isfinite(damping) and math.isfinite(threshold)):
        raise ConfigError(f"damping and threshold must be finite and >= 0, got {damping}, {threshold}")
    U, s, Vt = np.linalg.svd(J, full_matrices=False)
    s_min = float(s[-1])
    lam2 = (1.0 - (s_min / threshold) ** 2) * damping**2 if s_min < threshold else 0.0
    den = s * s + lam2
    inv = np.divide(s, den, out=np.zeros_like(s), where=den > 1e-300)
    return (Vt.T * inv) @ U.T


def manipulability(J) -> float:
    """Yoshikawa's measure sqrt(det(J J^T)) (= |det J| for a square J), the product of singular values."""
    J = _as_matrix(J)
    if J.shape[0] > J.shape[1]:
        return 0.0  # J J^T is rank deficient
    return float(np.prod(np.linalg.svd(J, compute_uv=False)))


def _jacobian(robot, q, seq, frame, tol):
    return robot.jacob0(q, frame) if seq is None else analytic_jacobian(robot, q, seq, frame, tol)


def inverse_diff_kinematics(
    robot, q, v_e, seq: str | None = None, frame: str = "tip",
    damping: float = DLS_DAMPING, threshold: float = DLS_THRESHOLD, tol: float = SINGULAR_TOL,
) -> np.ndarray:
    """qd = J^-1 v (eq. 2.41) through `dls_inverse`, (n,) [rad/s].

    seq None: v_e is the twist (v [m/s], w [rad/s]) in W and J = J_e;
    seq an Euler set: v_e is x_dot = (p_dot, Euler rates) and J = J_A.
    """
    v = vec(v_e, 6, "v_e")
    return dls_inverse(_jacobian(robot, q, seq, frame, tol), damping, threshold) @ v


def inverse_diff_kinematics_acc(
    robot, q, qd, a_e, seq: str | None = None, frame: str = "tip",
    damping: float = DLS_DAMPING, threshold: float = DLS_THRESHOLD, tol: float = SINGULAR_TOL,
) -> np.ndarray:
    """qdd = J^-1 (a_e - J_dot qd) (eq. 2.43), (n,) [rad/s^2].

    seq None: a_e is the classical acceleration (a [m/s^2], alpha [rad/s^2]) in W;
    seq an Euler set: a_e is x_ddot and J, J_dot are the analytic ones.
    """
    a = vec(a_e, 6, "a_e")
    if seq is None:
        J, Jd_qd = robot.jacob0(q, frame), robot.jdot_qd(q, qd, frame)
    else:
        st = analytic_state(robot, q, qd, seq, frame, tol)
        J, Jd_qd = st.J_A, st.JA_dot_qd
    return dls_inverse(J, damping, threshold) @ (a - Jd_qd)


@dataclass(frozen=True)
class SingularityReport:
    """Which singularities of the spherical-wrist arm are near, and how near.

    wrist_measure = |sin theta5| (0: axes 4 and 6 aligned);
    elbow_measure = |sin beta|, beta the elbow angle (0: forearm in line with the upper arm);
    shoulder_distance [m] = in-plane distance of the wrist centre from the axis
    of joint 1 (with a lateral offset d2 + d3: from the plane it must cross).
    """

    wrist: bool
    elbow: bool
    shoulder: bool
    wrist_measure: float
    elbow_measure: float
    shoulder_distance: float

    @property
    def any(self) -> bool:
        return self.wrist or self.elbow or self.shoulder

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(n for n in ("wrist", "elbow", "shoulder") if getattr(self, n))


def singularities(
    robot, q, wrist_tol: float = 1e-2, elbow_tol: float = 1e-2, shoulder_tol: float = 1e-2
) -> SingularityReport:
    """Wrist, elbow and shoulder singularities of the RX160-family arm at q.

    A singularity is reported when its measure is below its tolerance
    (wrist_tol, elbow_tol dimensionless; shoulder_tol [m]). ConfigError for a
    robot whose DH table is not of the family (`compliant.robots.ik`).
    """
    q = robot.check_q(q)
    g = geometry(robot)
    th = (q if g.signs is None else g.signs * q) + np.asarray(g.offsets)
    wrist_m = abs(math.sin(th[4]))
    elbow_m = abs(math.cos(th[2]))  # beta = theta3 - pi/2
    if g.T_F6 is None:
        R_W0, p_W0 = frame0_of(robot)
        pw = R_W0.T @ (robot.fkine(q, "wrist")[:3, 3] - p_W0)  # wrist centre in frame 0
    else:  # a URDF arm: its "wrist" frame (joint 5's origin) need not be the wrist centre
        R06, p06 = flange_in_frame0(robot, robot.fkine(q, "flange"), "flange")
        pw = p06 - g.d6 * R06[:, 2]
    shoulder_d = math.sqrt(max(pw[0] ** 2 + pw[1] ** 2 - g.s**2, 0.0))
    return SingularityReport(
        wrist_m < wrist_tol, elbow_m < elbow_tol, shoulder_d < shoulder_tol, wrist_m, elbow_m, shoulder_d
    )
