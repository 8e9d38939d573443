"""Parallel position/force control (impedance with an explicit force loop), eqs. 3.12-3.16 (Fig. 3.13).

    w_x = a_d + Lambda^-1 [ B (v_d - J qd) + K e ]                                      (3.13)
    w_f = Lambda^-1 [ f_d + K_fP (f_d - f_e) + K_fI int (f_d - f_e) dt - K_fD J qd ]     (3.14, corrected)
    w   = w_x + w_f                                                                      (3.15)
    tau = M_hat J^-1 (w - J_dot qd) + h_hat(q, qd, f_e)                                  (3.16)

Eq. 3.14 is printed with ``+ K_fD xd``; damping opposes velocity
(thesis-errata.md), as in eqs. 3.6 and 3.12. With a perfect model the closed
loop is eq. 3.12:

    Lambda (a_d - xdd) + B (v_d - xd) + K e + K_fP (f_d - f_e) + K_fI int (f_d - f_e) - K_fD xd + f_d = 0.

With f_d = 0, K_fP = 1 and the other force gains 0 it is exactly impedance
control (eq. 3.11): the tests check that the torques agree to rounding.
Gains: Table 4.2 / Table 4.3 (`gains.TABLE_4_2`, `gains.IMPEDANCES`), diagonal
in the compliance frame C. At rest in contact the integral settles at
``K_fI i_f = -f_d - K e`` (the force loop absorbs the spring K of the
position loop along the contact axis).
"""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError
from .common import TaskSpaceController
from .force import force_integral_seed
from .frames import moving_frame_terms
from .gains import ParallelGains
from .impedance import lambda_inv_times


class ParallelControl(TaskSpaceController):
    """Eqs. 3.12-3.16; `gains` a `ParallelGains` or dict (Lambda, B, K, kfp, kfi, kfd)."""

    def __init__(self, robot, gains: ParallelGains | dict, **kw):
        super().__init__(robot, **kw)
        if isinstance(gains, dict):
            gains = ParallelGains.from_dict(gains)
        if not isinstance(gains, ParallelGains):
            raise ConfigError(f"parallel control needs ParallelGains, got {gains!r}")
        self.gains = gains

    def _build_kernel(self):
        return self._make_kernel("Parallel", self.gains)

    def _step(self, T, m, r) -> np.ndarray:
        gi, gf, s = self.gains.impedance, self.gains.force, self.state
        e, ed = self._errors(T, r)
        T6 = self._frame(r)
        # motion loop, eq. 3.13
        if r.w_C is None:
            w_x = lambda_inv_times(gi, gi.B * self._to_C(T6, ed) + gi.K * self._to_C(T6, e))
        else:  # a turning C: the impedance acts on the C-frame error (frames.moving_frame_terms)
            eC = self._to_C(T6, e)
            edC, c = moving_frame_terms(r.R_WC, r.w_C, r.wd_C, eC, self._to_C(T6, ed))
            w_x = lambda_inv_times(gi, gi.B * edC + gi.K * eC) + c
        # force loop, eq. 3.14 with -K_fD xd
        fd = self._to_C(T6, r.f_d)
        ef = fd - self._to_C(T6, m.f_e)
        i = s.i_f
        i += self.period_s * ef
        if gf.clamped:
            np.clip(i, -gf.fi_limit, gf.fi_limit, out=i)
        s.k += 1
        v_rel = self._to_C(T6, T.V) if r.w_C is None else -edC  # relative to a turning C: - eps_dot
        w_f = lambda_inv_times(gi, fd + gf.kfp * ef + gf.kfi * i - gf.kfd * v_rel)
        w = r.a + self._to_W(T6, w_x + w_f)  # eq. 3.15
        return self._tau_from_accel(T, w, self.comp.torque(T, m.f_e))

    def seed(self, m, r) -> None:
        """Start the force integral so w_f = 0 at the measured f_e and e = 0 (bumpless, see `switching`)."""
        T6 = self._frame(r)
        self.state.i_f[:] = force_integral_seed(self.gains.force, self._to_C(T6, r.f_d), self._to_C(T6, m.f_e))
