"""Machinery shared by the task-space controllers: model update, errors, C frame, inverse dynamics.

A task-space controller holds its robot model (which may differ from the
plant's), a `ModelTerms` (one Pinocchio pass per cycle), a `Compensation`
h_hat, a `PoseError` (XYZ Euler or rotation vector) and the control period.
Its `step` reads like its equation, built from:

* `_update(m)`            -> ModelTerms at (q, qd, f_e)
* `_errors(T, r)`         -> e = x_d - x (6,) and ed = v_d - V (6,), in W
* `_gain(k, T6, v)`       -> diag(k) v with k diagonal in C (T6: C -> W, None if C = W)
* `_tau_from_accel(T, w, h)` -> M J^-1 (w - J_dot qd) + h       (eqs. 3.5, 3.11, 3.16)
"""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError
from .base import ControllerState, check_period, reset_state
from .compensation import Compensation
from .frames import PoseError, rot6
from .terms import ModelTerms


class TaskSpaceController:
    """Base of the task-space schemes; see the module docstring."""

    def __init__(self, robot, *, frame: str = "tip", compensation: Compensation | None = None,
                 orientation: str = "euler", period_s: float = 0.004, spring_tool: bool | None = None):
        self.robot = robot
        self.n = robot.n
        if robot.n != 6:
            raise ConfigError(f"task-space control needs a 6-joint arm (J square), {robot.name} has {robot.n}")
        self.terms = ModelTerms(robot, frame, spring_tool)
        self.comp = Compensation(robot) if compensation is None else compensation
        if not isinstance(self.comp, Compensation):
            raise ConfigError(f"compensation must be a Compensation, got {type(self.comp).__name__}")
        self.pose_error = PoseError(orientation)
        self.period_s = check_period(period_s)
        self.state = ControllerState.zeros(self.n)

    def reset(self, state: ControllerState | None = None) -> None:
        """Start from `state` (copied; None: integrators zero, XYZ Euler set)."""
        self.state = reset_state(self.n, state)

    # ------------------------------------------------------------------ pieces
    def _update(self, m) -> ModelTerms:
        if m.terms is not None:
            return m.terms
        return self.terms.update(m.q, m.qd, m.f_e)

    def _errors(self, T: ModelTerms, r) -> tuple[np.ndarray, np.ndarray]:
        e = self.pose_error(r.p, r.R, T.p, T.R, self.state)
        return e, r.v - T.V

    @staticmethod
    def _frame(r):
        return None if r.R_WC is None else rot6(r.R_WC)

    @staticmethod
    def _gain(k, T6, v) -> np.ndarray:
        """diag(k) v for k diagonal in C; v and the result in W."""
        if T6 is None:
            return k * v
        return T6 @ (k * (T6.T @ v))

    @staticmethod
    def _to_C(T6, v):
        return v if T6 is None else T6.T @ v

    @staticmethod
    def _to_W(T6, v):
        return v if T6 is None else T6 @ v

    def _tau_from_accel(self, T: ModelTerms, w, h) -> np.ndarray:
        """M J^-1 (w - J_dot qd) + h: the task-space inverse dynamics of eq. 3.16."""
        y = T.solve_J(w - T.Jdqd)
        return T.M_times(y, h)
