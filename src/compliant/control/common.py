"""Machinery shared by the task-space controllers: model update, errors, C frame, inverse dynamics.

A task-space controller holds its robot model (which may differ from the
plant's), a `ModelTerms` (one Pinocchio pass per cycle), a `Compensation`
h_hat, a `PoseError` (XYZ Euler or rotation vector) and the control period.
Its `step` reads like its equation, built from:

* `_update(m)`            -> ModelTerms at (q, qd, f_e)
* `_errors(T, r)`         -> e = x_d - x (6,) and ed = v_d - V (6,), in W
* `_joint_accel(T, b)`     -> y = J^-1 b (n = 6), or J^+ b + N u_0 (n > 6)
* `_tau_from_accel(T, w, h)` -> M y + h with y = `_joint_accel(T, w - J_dot qd)`  (eqs. 3.5, 3.11, 3.16)

Redundant arms (n > 6): the laws that resolve a task acceleration (hybrid,
impedance, parallel, task computed torque) take J^+, the dynamically
consistent inverse, and a null-space posture term, both in the one place
`_joint_accel` (`control.nullspace`: the equation, the defaults, why).
`posture` ("auto", None, a `NullSpacePosture` or a dict kp, kd, q0) is set at
construction or with ``configure(posture=...)``; `set_posture_reference(q0)`
moves q_0 without a rebuild. The J^T laws (task PID, explicit force) have no
null-space term and refuse a redundant arm.

With the compiled backend (`control.native`, the default when built) the
terms are a `NativeModelTerms` and each law's `step` is bound, at
construction, to its kernel (the same equation in C++), which hands the
Python lines below the cycles it does not cover (`control.backend`).
"""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError
from . import native
from .backend import LawBackend, make_terms
from .base import ControllerState, check_period, reset_state
from .compensation import Compensation
from .frames import PoseError, rot6
from .native import NativeModelTerms
from .nullspace import check_posture, joint_accel, posture_accel
from .terms import ModelTerms


class TaskSpaceController(LawBackend):
    """Base of the task-space schemes; see the module docstring."""

    #: the law needs only pose, J, V and g (task PID through J^T): cheaper compiled terms when h_hat allows
    POSE_TERMS = False
    #: the law resolves a task acceleration through J^-1 / J^+, so it holds a null-space posture on a redundant arm
    REDUNDANT = True

    def __init__(self, robot, *, frame: str = "tip", compensation: Compensation | None = None,
                 orientation: str = "euler", period_s: float = 0.004, spring_tool: bool | None = None,
                 backend: str = "auto", posture="auto"):
        self.robot = robot
        self.n = robot.n
        if robot.n < 6:
            raise ConfigError(f"task-space control needs at least 6 joints (J of rank 6), {robot.name} has {robot.n}")
        if robot.n > 6 and not self.REDUNDANT:
            raise ConfigError(f"{type(self).__name__} acts through J^T with no null-space term, so the self-motion of "
                              f"the {robot.n}-joint {robot.name} would be undamped; use a law through J^+ "
                              f"(HybridControl, ImpedanceControl, ParallelControl, TaskComputedTorque)")
        self.posture = check_posture(posture, robot)
        self._q0 = np.zeros(self.n)  # q_0 in use (the compiled kernel reads this buffer)
        self._posture_set = None
        self._posture_changed()
        self.comp = Compensation(robot) if compensation is None else compensation
        if not isinstance(self.comp, Compensation):
            raise ConfigError(f"compensation must be a Compensation, got {type(self.comp).__name__}")
        self._mode = mode = self._terms_mode(self.comp)
        self._terms_args = (frame, spring_tool)
        self.terms = self._own_terms = make_terms(robot, frame, spring_tool, backend, mode)
        self._modes = native.ACCEPTS[mode]  # compiled terms this law accepts in m.terms
        self.pose_error = PoseError(orientation)
        self.period_s = check_period(period_s)
        self.state = ControllerState.zeros(self.n)
        # the compiled twin of h_hat (None: a term is a callable, or the Python backend)
        self._backend = backend
        self._ncomp = native.native_comp(self.comp) if native.use_compiled(backend, robot) else None

    def _terms_mode(self, comp) -> str:
        """The terms mode this law needs with `comp`: the cheapest that holds what the law and h_hat read."""
        return native.terms_mode_for(comp, task=True) if self.POSE_TERMS else "task"

    def _inputs_changed(self) -> None:
        if self.posture is not self._posture_set:
            object.__setattr__(self, "posture", check_posture(self.posture, self.robot))
            self._posture_changed()
        # a new comp may need more of the terms than the old (C qd, J^T f_e): the law's own terms follow it
        mode = self._terms_mode(self.comp)
        if mode != self._mode and self.terms is self._own_terms:
            own = make_terms(self.robot, *self._terms_args, self._backend, mode)
            object.__setattr__(self, "terms", own)
            self._own_terms = own
        self._mode, self._modes = mode, native.ACCEPTS[mode]
        self._ncomp = native.native_comp(self.comp) if native.use_compiled(self._backend, self.robot) else None

    def _make_kernel(self, name: str, *pre, pose: bool = True):
        args = self._native_args()
        if self._ncomp is None or args is None or type(self.terms) is not NativeModelTerms:
            self._run_own = None
            return None
        k = native.kernel(name, *pre, *(args if pose else args[2:]))
        k.own(self.terms, self._ncomp)
        if self.posture is not None:
            k.posture(self.posture.kp, self.posture.kd, self._q0)
        self._run_own = k.run_own  # the common call: own terms, updated from m
        return k

    def _native_args(self):
        """(rotvec, switch_below, period) for a law kernel; None if the orientation error is not XYZ/rotvec."""
        pe = self.pose_error
        if pe.mode == "euler" and pe.seq != "XYZ":
            return None
        return pe.mode == "rotvec", pe.switch_below, self.period_s

    def _step_compiled(self, m, r) -> np.ndarray:
        """Joint torques (n,) [N m] from the law's kernel; the Python `_step` for the cycles it does not cover."""
        if r.w_C is not None:  # a turning compliance frame: the kernels have no moving-frame terms
            return self._step(self._update(m), m, r)
        T = m.terms
        if T is None:  # the controller's own compiled terms, updated by the kernel from m
            tau = self._run_own(m, r, self.state)
            return tau if tau is not None else self._step(self.terms, m, r)
        if type(T) is NativeModelTerms:
            native.check_terms_mode(T, self._modes)
            tau = self._kernel.run(T, self._ncomp, m, r, self.state, False)
            return tau if tau is not None else self._step(T, m, r)
        return self._step(T, m, r)  # Python terms given by the caller: the Python law

    def _step_python(self, m, r) -> np.ndarray:
        """Joint torques (n,) [N m] from the law's Python `_step`."""
        return self._step(self._update(m), m, r)

    def _step(self, T, m, r) -> np.ndarray:
        """The law in Python, on terms already updated this cycle."""
        raise NotImplementedError

    def reset(self, state: ControllerState | None = None) -> None:
        """Start from `state` (copied; None: integrators zero, XYZ Euler set); q_0 = None is taken again at the next step."""
        self.state = reset_state(self.n, state)
        if self.posture is not None and self.posture.q0 is None:
            self._latch = True

    # ------------------------------------------------------------------ null-space posture (n > 6)
    def _posture_changed(self) -> None:
        p = self._posture_set = self.posture
        self._latch = p is not None and p.q0 is None  # q_0: the measured q at the next step
        if p is not None and p.q0 is not None:
            self._q0[:] = p.q0

    def set_posture_reference(self, q0) -> None:
        """Move the null-space posture reference q_0 (n,) [rad] now (until a `reset` takes a q_0 = None again)."""
        if self.posture is None:
            raise ConfigError(f"{type(self).__name__} on {self.robot.name} has no null-space posture term")
        self._q0[:] = self.robot.check_q(q0, "q0")
        self._latch = False

    @property
    def posture_reference(self) -> np.ndarray | None:
        """The q_0 in use (a copy), or None: no posture term, or q_0 is taken at the next step."""
        return None if self.posture is None or self._latch else self._q0.copy()

    def _bind(self) -> None:
        super()._bind()
        if self.posture is not None:
            self._step_law = self.step
            self.step = self._step_posture

    def _step_posture(self, m, r) -> np.ndarray:
        if self._latch:
            self._q0[:] = m.q
            self._latch = False
        return self._step_law(m, r)

    # ------------------------------------------------------------------ pieces
    def _update(self, m) -> ModelTerms:
        T = m.terms
        if T is not None:
            if type(T) is NativeModelTerms:
                native.check_terms_mode(T, self._modes)
            return T
        return self.terms.update(m.q, m.qd, m.f_e)

    def _errors(self, T: ModelTerms, r) -> tuple[np.ndarray, np.ndarray]:
        e = self.pose_error(r.p, r.R, T.p, T.R, self.state)
        return e, r.v - T.V

    @staticmethod
    def _frame(r):
        return None if r.R_WC is None else rot6(r.R_WC)

    @staticmethod
    def _to_C(T6, v):
        return v if T6 is None else T6.T @ v

    @staticmethod
    def _to_W(T6, v):
        return v if T6 is None else T6 @ v

    def _joint_accel(self, T: ModelTerms, b) -> np.ndarray:
        """y = J^-1 b (n = 6); y = J^+ b + N u_0 with the null-space posture u_0 (n > 6, `control.nullspace`)."""
        p = self.posture
        if p is None:
            return T.solve_J(b)
        return joint_accel(T, b, posture_accel(p, self._q0, T.q, T.qd))

    def _tau_from_accel(self, T: ModelTerms, w, h) -> np.ndarray:
        """M y + h with y = `_joint_accel`(w - J_dot qd): the task-space inverse dynamics of eq. 3.16."""
        y = self._joint_accel(T, w - T.Jdqd)
        return T.M_times(y, h)
