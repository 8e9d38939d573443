"""Task-space PID motion control through J^T, eq. 3.2 (Fig. 3.6).

    tau = J^T(q) [K_P (x_d - x) + K_D (xd_d - xd) + K_I int (x_d - x) dt]  [+ h_hat]

Gains are diagonal in the compliance frame C (stiffness-like units: N/m,
N s/m, N/(m s); N m/rad ... on the rotations). The pose error is the
`PoseError` of `frames` (XYZ Euler mapped by E_R, or the rotation vector),
the velocity error the twist error v_d - J qd. By default h_hat is the
gravity (and balancer, if the model has one) only, the classic PD + gravity;
pass `compensation` to change it. The integral lives in C, clamped to
``|i_x| <= i_limit``.
"""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError
from .common import TaskSpaceController
from .compensation import Compensation
from .gains import PIDGains
from .joint_pid import integrate


class TaskPID(TaskSpaceController):
    """Eq. 3.2; `gains` a 6-axis `PIDGains` or dict (kp, kd, ki, i_limit)."""

    POSE_TERMS = True  # pose, J, V and g: no M, no C qd, no J_dot qd
    REDUNDANT = False  # through J^T: no null-space posture term, so no redundant arm

    def __init__(self, robot, gains: PIDGains | dict, compensation: Compensation | None = None, **kw):
        if compensation is None:
            compensation = Compensation.gravity_only(robot)
        super().__init__(robot, compensation=compensation, **kw)
        if isinstance(gains, dict):
            gains = PIDGains.from_dict(gains, n=6, owner="task PID gains")
        if not isinstance(gains, PIDGains) or gains.n != 6:
            raise ConfigError(f"task PID needs 6-axis PIDGains, got {gains!r}")
        self.gains = gains

    def _build_kernel(self):
        return self._make_kernel("TaskPD", self.gains, False)

    def _step(self, T, m, r) -> np.ndarray:
        g, s = self.gains, self.state
        e, ed = self._errors(T, r)
        T6 = self._frame(r)
        eC, edC = self._to_C(T6, e), self._to_C(T6, ed)
        integrate(s.i_x, self.period_s, eC, g.i_limit, g.clamped)
        s.k += 1
        F = self._to_W(T6, g.kp * eC + g.kd * edC + g.ki * s.i_x)  # (6,) wrench [N, N m] in W
        return T.J.T @ F + self.comp.torque(T, m.f_e)
