"""Free motion of phase 1 (thesis 4.2) on an arm whose joints stick: the scheme's motion law plus two terms (ours).

Thesis 4.2 moves the tip toward the plate "in constant velocity", "controlled
by using motion control equivalents of the implemented control schemes":
hybrid control with S = I (eqs. 3.4-3.5) or parallel control without its
force loop (eqs. 3.13-3.16). Both compensate friction inside h_hat(q, qd, f_e)
from the *measured* joint velocity. On joints with stiction that term is ~0
while a joint sticks and jumps to the full model the moment it breaks away,
so a slow approach goes in stick-slip: the tip stalls, then jumps at several
times the commanded speed. `ApproachControl` keeps the law and adds, in
phase 1 only, two terms that are our choice, not the thesis's:

    tau = tau_law(m, r)                                          eqs. 3.4-3.5 (S = I) or 3.13-3.16 (K_f* = 0)
        + tau_frc_hat(qd_d) - tau_frc_hat(qd),  qd_d = J^-1 v_d     h_hat's friction on the reference velocity
        + M_hat J^-1 [n a_I; 0],  a_I = k_I int n . (x_d - x) dt    approach-axis integral, |a_I| <= a_max

The first moves the friction term of h_hat (tau_frc of eq. 2.45) from the
measured to the reference joint velocity: the same while the arm tracks, but
present while a joint sticks and without a jump at break-away. The second,
in acceleration units like the law's own gains (so one value serves both
schemes), supplies what the partial friction model leaves to the position
error (the plant's friction differs from the model by its spread and its
Stribeck peak); its bound is the anti-windup. With a perfect model of a
frictionless arm that follows its reference, both are zero. With an exact
model in the loop (x = x_d, qd = J^-1 v_d) the closed approach axis is

    e''' + k_D e'' + k_P e' + k_I e = 0,    stable for k_D k_P > k_I (Routh).

On a redundant arm (n > 6) J^-1 is the law's J^+ (`control.nullspace`):
qd_d = J^+ v_d and the integral's acceleration J^+ [n a_I; 0] carry no
posture term (the law's own step holds it; adding it here would count it
twice).

Phase 3 never runs this: the runner hands over to the contact law at the
contact flag (the approach's integral stays behind; `reset` clears it when
an approach begins) and `BumplessSwitch` removes the torque difference as
for any switch. The law's own step runs compiled when it can; the two terms
are a few small vector operations on the same model terms, in Python.
"""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError
from .base import ControllerState


class ApproachControl:
    """`law` plus the reference-velocity friction feed-forward and the approach-axis integral above.

    law: a task-space controller (its `comp` and `period_s` are used); axis: (3,) approach
    direction n in W; ki [1/s^3]; a_max [m/s^2]: bound of k_I i (the integral stops there);
    friction_ff: move h_hat's friction term to J^-1 v_d (no effect when the law has none).
    """

    def __init__(self, law, axis, ki: float, a_max: float, friction_ff: bool = True):
        self.law = law
        self.n = law.n
        a = np.array(axis, dtype=float)
        if a.shape != (3,) or not np.all(np.isfinite(a)) or not np.linalg.norm(a) > 0:
            raise ConfigError(f"approach axis must be a non-zero (3,) vector in W, got {axis!r}")
        self.axis = a / np.linalg.norm(a)
        for name, v in (("ki", ki), ("a_max", a_max)):
            if not (isinstance(v, (int, float, np.floating)) and np.isfinite(v) and v >= 0):
                raise ConfigError(f"approach {name} must be a finite number >= 0, got {v!r}")
        self.ki = float(ki)
        self.a_max = float(a_max)
        self.friction_ff = bool(friction_ff)
        self.i = 0.0  # m s, integral of the approach-axis position error n . (x_d - x)
        self._w = np.zeros(6)

    @property
    def state(self) -> ControllerState:
        return self.law.state

    @property
    def terms(self):
        return self.law.terms

    def reset(self, state: ControllerState | None = None) -> None:
        """Start the law from `state` and the approach integral from 0."""
        self.law.reset(state)
        self.i = 0.0

    def step(self, m, r) -> np.ndarray:
        """Joint torques (n,) [N m]: the law's, plus the two approach terms."""
        tau = np.array(self.law.step(m, r), dtype=float)
        T = m.terms if m.terms is not None else self.law.terms  # updated at (q, qd, f_e) by the law's step
        comp = self.law.comp
        if self.friction_ff and comp.friction is not None:
            tau += comp.friction_torque(T.solve_J(r.v))
            tau -= comp.friction_torque(T.qd)
        if self.ki > 0.0:
            lim = self.a_max / self.ki
            i = self.i + self.law.period_s * float(self.axis @ (r.p - T.p))
            self.i = i = min(max(i, -lim), lim)
            w = self._w
            w[:3] = (self.ki * i) * self.axis
            tau += T.M_times(T.solve_J(w))
        return tau

    def integral_accel(self) -> float:
        """k_I i [m/s^2], the integral's acceleration along the approach axis now."""
        return self.ki * self.i
