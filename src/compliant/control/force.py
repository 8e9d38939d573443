"""Explicit force control, eq. 3.3 (Fig. 3.7), with feed-forward, integral action and velocity damping.

    tau = J^T [f_d + K_fP (f_d - f_e) + K_fI int (f_d - f_e) dt - K_fD xd] + h_hat

As the thesis advises for noisy wrench signals, the derivative of the force
error is replaced by damping on the measured task velocity xd = J qd (the
K_fD xd term), and the feed-forward f_d keeps the applied force continuous.
f_e and f_d are exerted BY the tip on the environment, at the tip, in W.
Gains are diagonal in the compliance frame C; the integral is in C.

With h_hat containing +J^T f_e (the default) the reaction of the contact is
cancelled and the tip behaves as a free body pushed by the force-loop
output: at rest the integral settles where f_e = f_d (its value then cancels
the feed-forward, ``K_fI i_f = -f_d``). `seed_integral` starts it there for
the measured force (bumpless start, see `switching`).
"""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError
from .common import TaskSpaceController
from .gains import ForceGains
from .joint_pid import integrate


def force_integral_seed(gains: ForceGains, f_d_C, f_e_C, mask=None) -> np.ndarray:
    """Integrator value (6,) [N s] at which the force-loop output is zero for this f_d and f_e (xd = 0).

    ``f_d + K_fP (f_d - f_e) + K_fI i = 0`` on axes with K_fI > 0 (and `mask`
    true); 0 elsewhere. Clamped to the integrator limit.
    """
    kfi = gains.kfi
    on = kfi > 0
    if mask is not None:
        on = on & (np.asarray(mask) > 0.5)
    i = np.zeros(6)
    i[on] = -(f_d_C[on] + gains.kfp[on] * (f_d_C[on] - f_e_C[on])) / kfi[on]
    return np.clip(i, -gains.fi_limit, gains.fi_limit)


class ForceControl(TaskSpaceController):
    """Eq. 3.3 on all six axes of C; `gains` a `ForceGains` or dict (kfp, kfi, kfd, fi_limit)."""

    REDUNDANT = False  # through J^T: no null-space posture term, so no redundant arm

    def __init__(self, robot, gains: ForceGains | dict, **kw):
        super().__init__(robot, **kw)
        if isinstance(gains, dict):
            gains = ForceGains.from_dict(gains, owner="force gains")
        if not isinstance(gains, ForceGains):
            raise ConfigError(f"force control needs ForceGains, got {gains!r}")
        self.gains = gains

    def _build_kernel(self):
        return self._make_kernel("Force", self.gains, pose=False)

    def _step(self, T, m, r) -> np.ndarray:
        g, s = self.gains, self.state
        T6 = self._frame(r)
        fd = self._to_C(T6, r.f_d)
        ef = fd - self._to_C(T6, m.f_e)
        integrate(s.i_f, self.period_s, ef, g.fi_limit, g.clamped)
        s.k += 1
        F = fd + g.kfp * ef + g.kfi * s.i_f - g.kfd * self._to_C(T6, T.V)
        return T.J.T @ self._to_W(T6, F) + self.comp.torque(T, m.f_e)

    def seed(self, m, r) -> None:
        """Start the integral so the force-loop output is zero at the current f_e (bumpless start)."""
        T6 = self._frame(r)
        self.state.i_f[:] = force_integral_seed(self.gains, self._to_C(T6, r.f_d), self._to_C(T6, m.f_e))
