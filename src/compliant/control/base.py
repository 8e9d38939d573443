"""The controller interface: measurement in, reference in, joint torque out.

Every controller of this package (joint PID, task PID, computed torque,
force, hybrid, impedance, parallel) has

    controller.reset(state=None)          # integrators and filter state, explicit
    tau = controller.step(measurement, reference)   # (n,) joint torques [N m]

and keeps its integrator state in `controller.state`, a `ControllerState`.

Conventions (docs/architecture.md, thesis-errata.md):

* Everything is in the world frame W unless a name says otherwise; twists and
  wrenches are linear first.
* `f_e` is the wrench the tip **exerts on the environment**, at the tip, in W
  (pushing a surface along +y gives f_e[1] > 0); the joint torque that exerts
  it is +J^T f_e, which is part of h_hat.
* Selection matrix `S`: 1 on motion axes, 0 on force axes, diagonal in the
  compliance frame C whose orientation in W is `R_WC` (None: C has W's axes).

Hot loops: `Measurement` and `Reference` check shapes once at construction;
a real-time loop builds one of each and overwrites their arrays in place
(``m.q[:] = q``), which costs nothing and is not re-checked. Finiteness is
*not* checked here: NaN measurements are the safety supervisor's to catch
(`compliant.control.safety`), so they trip to a safe state instead of
raising in the middle of a cycle.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from ..errors import ConfigError, ShapeError
from ..spatial import euler_to_rot, rate_map, rate_map_dot


def _arr(x, shape, name: str) -> np.ndarray:
    a = np.array(x, dtype=float)  # copy: the object owns its buffers
    if a.shape != shape:
        raise ShapeError(f"{name} must have shape {shape}, got {a.shape}")
    return a


def _opt(x, shape, name):
    return None if x is None else _arr(x, shape, name)


@dataclass(slots=True)
class Measurement:
    """One cycle's feedback.

    t    : s, time stamp of the sample (monotonic)
    q    : (n,) joint angles [rad] (encoders)
    qd   : (n,) estimated joint velocities [rad/s] (Kalman filter, `sensors.filters`)
    f_e  : (6,) compensated wrench exerted by the tip on the environment, at the
           tip, in W [N, N m]; zeros if there is no sensor
    terms: optional `ModelTerms` already updated at (q, qd, f_e) with the
           controller's robot model; the controller then skips its own update
    """

    t: float
    q: np.ndarray
    qd: np.ndarray
    f_e: np.ndarray = None
    terms: object = None

    def __post_init__(self):
        self.t = float(self.t)
        q = np.array(self.q, dtype=float)
        if q.ndim != 1:
            raise ShapeError(f"Measurement.q must be 1-D (n,), got shape {q.shape}")
        self.q = q
        self.qd = _arr(self.qd, q.shape, "Measurement.qd")
        self.f_e = np.zeros(6) if self.f_e is None else _arr(self.f_e, (6,), "Measurement.f_e")


def _selection(S) -> np.ndarray:
    if S is None:
        return np.ones(6)
    a = np.array(S, dtype=float)
    if a.shape == (6, 6):
        if np.any(a - np.diag(np.diag(a))):
            raise ShapeError("selection matrix S must be diagonal in the compliance frame; "
                             "for other motion/force subspaces rotate the compliance frame (Reference.R_WC)")
        a = np.diag(a).copy()
    if a.shape != (6,):
        raise ShapeError(f"selection matrix S must be (6,) diagonal or (6, 6), got shape {a.shape}")
    if np.any((a < 0) | (a > 1)) or not np.all(np.isfinite(a)):
        raise ShapeError(f"selection matrix S entries must lie in [0, 1] (1 = motion, 0 = force axis), got {a.tolist()}")
    return a


@dataclass(slots=True)
class Reference:
    """One cycle's reference, in W.

    p    : (3,) desired tip position [m]
    R    : (3, 3) desired tip orientation R_WE
    v    : (6,) desired twist (v [m/s], w [rad/s]) of the tip
    a    : (6,) desired acceleration (classical linear [m/s^2], angular [rad/s^2]);
           for Euler-angle references this is the thesis's ``E xdd_d + E_dot xd_d``
           (see `from_euler`)
    f_d  : (6,) desired wrench exerted by the tip on the environment [N, N m]
    S    : (6,) diagonal selection matrix in C (1 motion, 0 force); (6, 6) diagonal accepted
    R_WC : (3, 3) orientation of the compliance frame C in W, or None (C has W's axes);
           may change every cycle (a compliance frame moving with the tip or the work-piece)
    w_C, wd_C : (3,) angular velocity [rad/s] and acceleration [rad/s^2] of C in W, or None (a
           still frame, the thesis's laws); given, the laws add the moving-frame terms
           (`frames.moving_frame_terms`) and take the Python path (the compiled kernels have no such terms)
    q, qd, qdd : (n,) joint-space reference for the joint-space controllers, or None
    """

    p: np.ndarray = None
    R: np.ndarray = None
    v: np.ndarray = None
    a: np.ndarray = None
    f_d: np.ndarray = None
    S: np.ndarray = None
    R_WC: np.ndarray = None
    w_C: np.ndarray = None
    wd_C: np.ndarray = None
    q: np.ndarray = None
    qd: np.ndarray = None
    qdd: np.ndarray = None

    def __post_init__(self):
        self.p = np.zeros(3) if self.p is None else _arr(self.p, (3,), "Reference.p")
        self.R = np.eye(3) if self.R is None else _arr(self.R, (3, 3), "Reference.R")
        self.v = np.zeros(6) if self.v is None else _arr(self.v, (6,), "Reference.v")
        self.a = np.zeros(6) if self.a is None else _arr(self.a, (6,), "Reference.a")
        self.f_d = np.zeros(6) if self.f_d is None else _arr(self.f_d, (6,), "Reference.f_d")
        self.S = _selection(self.S)
        self.R_WC = _opt(self.R_WC, (3, 3), "Reference.R_WC")
        self.w_C = _opt(self.w_C, (3,), "Reference.w_C")
        self.wd_C = _opt(self.wd_C, (3,), "Reference.wd_C")
        if (self.w_C is not None or self.wd_C is not None) and (self.R_WC is None or self.w_C is None or self.wd_C is None):
            raise ConfigError("Reference: a moving compliance frame needs R_WC, w_C and wd_C together")
        if self.q is not None:
            self.q = np.array(self.q, dtype=float)
            if self.q.ndim != 1:
                raise ShapeError(f"Reference.q must be 1-D (n,), got shape {self.q.shape}")
            n = self.q.shape
            self.qd = np.zeros(n) if self.qd is None else _arr(self.qd, n, "Reference.qd")
            self.qdd = np.zeros(n) if self.qdd is None else _arr(self.qdd, n, "Reference.qdd")
        elif self.qd is not None or self.qdd is not None:
            raise ConfigError("Reference: qd / qdd given without q; give the joint position reference too")

    @classmethod
    def from_pose(cls, X, twist=None, accel=None, **kw) -> Reference:
        """From a (4, 4) pose X_WE and its twist/acceleration (a pose trajectory's `sample(t)`)."""
        X = _arr(X, (4, 4), "pose X")
        return cls(p=X[:3, 3], R=X[:3, :3], v=twist, a=accel, **kw)

    @classmethod
    def from_euler(cls, x, xd=None, xdd=None, seq: str = "XYZ", **kw) -> Reference:
        """From the thesis's pose vector x = (p, Euler angles) and its rates (eqs. 2.13-2.14, 3.5).

        v = E(x) xd and a = E(x) xdd + E_dot(x, xd) xd: the feed-forward bracket
        ``E xdd_d + E_dot xd_d`` of eqs. 3.5, 3.11 and 3.13, evaluated on the
        reference (where it is exactly the desired angular velocity and
        acceleration).
        """
        x = _arr(x, (6,), "pose vector x")
        xd = np.zeros(6) if xd is None else _arr(xd, (6,), "pose rate xd")
        xdd = np.zeros(6) if xdd is None else _arr(xdd, (6,), "pose acceleration xdd")
        E = rate_map(x, seq)
        v = E @ xd
        a = E @ xdd + rate_map_dot(x, xd, seq) @ xd
        return cls(p=x[:3], R=euler_to_rot(x[3:], seq), v=v, a=a, **kw)

    @classmethod
    def joint(cls, q, qd=None, qdd=None) -> Reference:
        """A joint-space reference (joint PID, joint computed torque)."""
        return cls(q=q, qd=qd, qdd=qdd)


@dataclass(slots=True)
class ControllerState:
    """The explicit state of a controller (integrators; the Euler set in use).

    i_q : (n,) integral of the joint error [rad s]            (eq. 3.1)
    i_x : (6,) integral of the task pose error, in C [m s, rad s] (eq. 3.2)
    i_f : (6,) integral of the force error f_d - f_e, in C [N s]  (eqs. 3.3, 3.6, 3.14)
    euler_seq : Euler set of the orientation error (switched near gimbal lock)
    k   : number of steps taken since reset
    """

    i_q: np.ndarray
    i_x: np.ndarray
    i_f: np.ndarray
    euler_seq: str = "XYZ"
    k: int = 0

    @classmethod
    def zeros(cls, n: int) -> ControllerState:
        return cls(np.zeros(n), np.zeros(6), np.zeros(6))

    def copy(self) -> ControllerState:
        return ControllerState(self.i_q.copy(), self.i_x.copy(), self.i_f.copy(), self.euler_seq, self.k)


@runtime_checkable
class Controller(Protocol):
    """What the control loop needs from a controller."""

    state: ControllerState

    def reset(self, state: ControllerState | None = None) -> None:
        """Start afresh from `state` (None: all integrators zero)."""

    def step(self, measurement: Measurement, reference: Reference) -> np.ndarray:
        """Joint torques (n,) [N m] for this cycle."""


def check_period(period_s) -> float:
    """The control period [s], > 0 and finite."""
    try:
        T = float(period_s)
    except (TypeError, ValueError):
        raise ConfigError(f"period_s must be a number of seconds > 0, got {period_s!r}") from None
    if not (np.isfinite(T) and T > 0):
        raise ConfigError(f"period_s must be a finite number of seconds > 0, got {period_s!r}")
    return T


def reset_state(n: int, state: ControllerState | None) -> ControllerState:
    """A private copy of `state` checked against `n` joints (None: zeros)."""
    if state is None:
        return ControllerState.zeros(n)
    if not isinstance(state, ControllerState):
        raise ConfigError(f"reset(state) needs a ControllerState or None, got {type(state).__name__}")
    s = state.copy()
    for name, k in (("i_q", n), ("i_x", 6), ("i_f", 6)):
        if getattr(s, name).shape != (k,):
            raise ShapeError(f"ControllerState.{name} must have shape ({k},), got {getattr(s, name).shape}")
    return s
