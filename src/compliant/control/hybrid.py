"""Hybrid position/force control in task space, eqs. 3.4-3.6 (Figs. 3.9, 3.10).

    tau   = tau_m + tau_f + h_hat(q, qd, f_e)                                      (3.4)
    tau_m = M_hat J^-1 [ S (a_d + K_P e + K_D (v_d - J qd)) - J_dot qd ]             (3.5)

(for n > 6: J^+ and the null-space posture ``+ M_hat N u_0``, `control.nullspace`)
    tau_f = J^T (I - S) [ f_d + K_fP (f_d - f_e) + K_fI int (f_d - f_e) dt - K_fD J qd ]  (3.6)

S is diagonal in the compliance frame C (1 = motion axis, 0 = force axis;
``Reference.S``), which may be rotated relative to W and may move every
cycle (``Reference.R_WC``); in W it is ``S_W = T6 S T6^T`` with
``T6 = diag(R_WC, R_WC)``. e is the `PoseError` (the thesis: XYZ Euler mapped
by E, ``K_P E (x_d - x)``; or the rotation vector), a_d the reference
acceleration (``E xdd_d + E_dot xd_d`` for Euler references). Gains: Table
4.1 (`gains.TABLE_4_1`); the damping on force axes opposes velocity
(``- K_fD xd``, thesis-errata.md).

Where S sits relative to J_dot qd (our choice, documented). Printed, eq. 3.5
puts S in front of the whole bracket, ``S [... - J_dot qd]``. With a perfect
model the closed loop is then

    xdd = S u + (I - S) J_dot qd + Lambda^-1 (I - S) F

so the force axes also feel the velocity-product acceleration
``(I - S) J_dot qd`` (centripetal/Coriolis motion of the tip) as a
disturbance the force loop must fight. Taking J_dot qd out of the selection,
``S u - J_dot qd`` (the default here, ``jdot_selected=False``), cancels it on
every axis:

    xdd = S u + Lambda^-1 (I - S) F,

the motion axes get exactly u and the force axes are a body of task inertia
Lambda pushed by the force-loop output F. The two are equal whenever the
tip moves without velocity-product acceleration along the force axes; set
``jdot_selected=True`` for the printed form. In both, Lambda^-1 (I - S) F
leaks into the motion axes when Lambda is not diagonal in C (the known
weakness of this scheme, which the motion PD corrects).

Force-axis statics: with h_hat holding +J^T f_e the contact reaction is
cancelled, so at rest F = 0, i.e. the integral settles at ``K_fI i_f = -f_d``
with f_e = f_d. The integral integrates only on force axes (held where S = 1,
so switching an axis to force control does not release a wound-up value).
"""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError
from .common import TaskSpaceController
from .force import force_integral_seed
from .frames import moving_frame_terms
from .gains import HybridGains


class HybridControl(TaskSpaceController):
    """Eqs. 3.4-3.6; `gains` a `HybridGains` or dict (kp, kd, kfp, kfi, kfd)."""

    def __init__(self, robot, gains: HybridGains | dict, jdot_selected: bool = False, **kw):
        super().__init__(robot, **kw)
        if isinstance(gains, dict):
            gains = HybridGains.from_dict(gains)
        if not isinstance(gains, HybridGains):
            raise ConfigError(f"hybrid control needs HybridGains, got {gains!r}")
        self.jdot_selected = bool(jdot_selected)
        self.gains = gains

    def _build_kernel(self):
        return self._make_kernel("Hybrid", self.gains, self.jdot_selected)

    def _step(self, T, m, r) -> np.ndarray:
        gm, gf, s = self.gains.motion, self.gains.force, self.state
        e, ed = self._errors(T, r)
        T6 = self._frame(r)
        S = r.S
        nS = 1.0 - S
        # motion axes, eq. 3.5 (in C, then to W)
        if r.w_C is None:
            uC = self._to_C(T6, r.a) + gm.kp * self._to_C(T6, e) + gm.kd * self._to_C(T6, ed)
        else:  # a turning C: the loop acts on the C-frame error (frames.moving_frame_terms)
            eC = self._to_C(T6, e)
            edC, c = moving_frame_terms(r.R_WC, r.w_C, r.wd_C, eC, self._to_C(T6, ed))
            uC = self._to_C(T6, r.a) + gm.kp * eC + gm.kd * edC + c
        if self.jdot_selected:
            w = self._to_W(T6, S * (uC - self._to_C(T6, T.Jdqd)))
            y = self._joint_accel(T, w)
        else:
            y = self._joint_accel(T, self._to_W(T6, S * uC) - T.Jdqd)
        # force axes, eq. 3.6
        fd = self._to_C(T6, r.f_d)
        ef = fd - self._to_C(T6, m.f_e)
        i = s.i_f
        i += self.period_s * nS * ef
        if gf.clamped:
            np.clip(i, -gf.fi_limit, gf.fi_limit, out=i)
        s.k += 1
        # damping opposes the tip's velocity (relative to a turning C: - eps_dot)
        v_rel = self._to_C(T6, T.V) if r.w_C is None else -edC
        F = nS * (fd + gf.kfp * ef + gf.kfi * i - gf.kfd * v_rel)
        h = self.comp.torque(T, m.f_e)
        h += T.J.T @ self._to_W(T6, F)
        return T.M_times(y, h)

    def seed(self, m, r) -> None:
        """Start the force integral so the force-loop output is zero at the measured f_e (bumpless).

        On the force axes of `r.S`: ``f_d + K_fP (f_d - f_e) + K_fI i_f = 0``;
        the arm then keeps exerting the measured force (h_hat's J^T f_e) and
        the integral moves it to f_d. Motion-axis integrals are set to 0.
        """
        T6 = self._frame(r)
        self.state.i_f[:] = force_integral_seed(self.gains.force, self._to_C(T6, r.f_d),
                                                self._to_C(T6, m.f_e), mask=1.0 - r.S)
