"""Null-space posture of a redundant arm (n > 6): the joint acceleration the task leaves free (ours).

For n > 6 the 6 x n Jacobian has no inverse. `ModelTerms.solve_J` then gives
the dynamically consistent generalized inverse (Khatib 1987)

    J^+ = M^-1 J^T (J M^-1 J^T)^-1,      J J^+ = I,

the joint acceleration of least M-norm (y^T M y) that gives the task
acceleration. The task-space laws (hybrid, impedance, parallel, task computed
torque, and the approach law through them) add a posture acceleration in its
null space:

    y   = J^+ b + N u_0,     N = I - J^+ J,    u_0 = K_P,ns (q_0 - q) - K_D,ns qd
    tau = M_hat y + h_hat (+ the law's J^T F)

with b the law's task acceleration minus J_dot qd. It is computed as
``y = u_0 + J^+ (b - J u_0)``, the same vector in one solve. J N = 0, so the
term changes no task-space acceleration; N N = N. With this inverse the
torque of the term, M N u_0 = N^T M u_0, is dynamically consistent: no task
force, and the force loop's J^T F (hybrid) causes no self-motion
(z^T M M^-1 J^T F = (J z)^T F = 0 for any null-space direction z).

With an exact model and the task held, the self-motion coordinate s
(qd = z s', z in the null space of J) obeys, to first order,

    s'' + K_D,ns s' + K_P,ns (s - s_0) = 0,

and the arm settles where N (q_0 - q) = 0: at q_0's null-space component.
Defaults: K_P,ns = 25 1/s^2 and K_D,ns = 10 1/s on every joint, w_n = 5 rad/s,
zeta = 1 (critically damped, no overshoot of the elbow), an order of magnitude
slower than the task loops of Tables 4.1/4.2 (w_n = sqrt(1000 .. 5750) =
32 .. 76 rad/s), so the posture never competes with the task for torque.
q_0 defaults to the measured configuration at the law's first step after
construction or `reset` (the arm holds the posture it started in).

A 6-joint arm has no null space: the term is absent and every law computes
exactly what it did before (J^-1 by LU).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from .gains import axis_vector

KP_DEFAULT = 25.0  # 1/s^2: w_n = 5 rad/s
KD_DEFAULT = 10.0  # 1/s: zeta = KD / (2 sqrt(KP)) = 1


@dataclass(frozen=True)
class NullSpacePosture:
    """Gains (n,) kp [1/s^2], kd [1/s] and posture reference q0 (n,) [rad] (None: q at the law's start)."""

    kp: np.ndarray
    kd: np.ndarray
    q0: np.ndarray | None = None

    @property
    def n(self) -> int:
        return self.kp.shape[0]

    @classmethod
    def default(cls, n: int, q0=None) -> NullSpacePosture:
        return cls.make(n, KP_DEFAULT, KD_DEFAULT, q0)

    @classmethod
    def make(cls, n: int, kp=KP_DEFAULT, kd=KD_DEFAULT, q0=None) -> NullSpacePosture:
        """Validated gains (a scalar is broadcast to every joint) and reference."""
        owner = "null-space posture"
        kp = axis_vector(kp, n, "kp", owner)
        kd = axis_vector(kd, n, "kd", owner)
        if q0 is not None:
            try:
                q0 = np.array(q0, dtype=float)
            except (TypeError, ValueError):
                raise ConfigError(f"{owner}: 'q0' must be a list of {n} joint angles [rad], got {q0!r}") from None
            if q0.shape != (n,) or not np.all(np.isfinite(q0)):
                raise ConfigError(f"{owner}: 'q0' must be {n} finite joint angles [rad], got {q0.tolist()}")
            q0.flags.writeable = False
        return cls(kp, kd, q0)

    @classmethod
    def from_dict(cls, d: dict, n: int) -> NullSpacePosture:
        """From a config dict with keys kp, kd (scalar or per joint) and q0 (per joint), all optional."""
        bad = sorted(set(d) - {"kp", "kd", "q0"})
        if bad:
            raise ConfigError(f"null-space posture: unknown key(s) {', '.join(bad)}; valid: kp, kd, q0")
        return cls.make(n, d.get("kp", KP_DEFAULT), d.get("kd", KD_DEFAULT), d.get("q0"))


def check_posture(posture, robot) -> NullSpacePosture | None:
    """The posture term of a task-space law on `robot`: "auto" (the default for n > 6, none for n = 6), None, or given."""
    n = robot.n
    if isinstance(posture, str) and posture == "auto":
        return NullSpacePosture.default(n) if n > 6 else None
    if posture is None:
        return None
    if n == 6:
        raise ConfigError(f"{robot.name} has 6 joints: J is square and there is no null space for a posture term; "
                          f"give posture='auto' or None")
    if isinstance(posture, dict):
        posture = NullSpacePosture.from_dict(posture, n)
    if not isinstance(posture, NullSpacePosture):
        raise ConfigError(f"posture must be 'auto', None, a NullSpacePosture or a dict (kp, kd, q0), got {posture!r}")
    if posture.n != n:
        raise ConfigError(f"null-space posture has gains for {posture.n} joints, {robot.name} has {n}")
    return posture


def posture_accel(p: NullSpacePosture, q0, q, qd) -> np.ndarray:
    """u_0 = K_P,ns (q_0 - q) - K_D,ns qd (n,) [rad/s^2]."""
    return p.kp * (q0 - q) - p.kd * qd


def joint_accel(T, b, u0) -> np.ndarray:
    """y = J^+ b + N u_0 = u_0 + J^+ (b - J u_0) (n,): the task acceleration b with the posture u_0 in N."""
    return u0 + T.solve_J(b - T.J @ u0)


def projector(T) -> np.ndarray:
    """N = I - J^+ J (n, n) at the terms' last update, column by column through `solve_J` (for tests and analysis)."""
    n = T.J.shape[1]
    JpJ = np.column_stack([T.solve_J(T.J[:, k].copy()) for k in range(n)])
    return np.eye(n) - JpJ
