"""Impedance control with the inverse dynamic model, eq. 3.11 (Figs. 3.11, 3.12).

    tau = M_hat J^-1 { a_d + Lambda^-1 [ B (v_d - J qd) + K e - f_e ] - J_dot qd } + h_hat(q, qd, f_e)

With a perfect model and h_hat holding +J^T f_e, the closed loop is the
target impedance of eq. 3.9 in the controller's error coordinates
(thesis-errata.md):

    Lambda (a_d - xdd) + B (v_d - xd) + K e = f_e,

pushing with f_e makes the tip settle f_e / K behind its reference. Lambda
(positive definite), B and K are diagonal in the compliance frame C (Lambda
may be a full SPD matrix); per axis w_n = sqrt(K / Lambda),
zeta = B / (2 sqrt(K Lambda)) (eq. 3.10, `tuning.impedance_axes`).
"""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError
from .common import TaskSpaceController
from .gains import ImpedanceGains


def lambda_inv_times(g: ImpedanceGains, v) -> np.ndarray:
    return g.Lambda_inv * v if g.diagonal else g.Lambda_inv @ v


class ImpedanceControl(TaskSpaceController):
    """Eq. 3.11; `gains` an `ImpedanceGains` or dict (Lambda, B, K)."""

    def __init__(self, robot, gains: ImpedanceGains | dict, **kw):
        super().__init__(robot, **kw)
        if isinstance(gains, dict):
            gains = ImpedanceGains.from_dict(gains)
        if not isinstance(gains, ImpedanceGains):
            raise ConfigError(f"impedance control needs ImpedanceGains, got {gains!r}")
        self.gains = gains

    def _build_kernel(self):
        return self._make_kernel("Impedance", self.gains)

    def _step(self, T, m, r) -> np.ndarray:
        g = self.gains
        e, ed = self._errors(T, r)
        T6 = self._frame(r)
        self.state.k += 1
        fC = g.B * self._to_C(T6, ed) + g.K * self._to_C(T6, e) - self._to_C(T6, m.f_e)
        w = r.a + self._to_W(T6, lambda_inv_times(g, fC))
        return self._tau_from_accel(T, w, self.comp.torque(T, m.f_e))

    def seed(self, m, r) -> None:
        """No integrator to start: the law is bumpless when x_d - x = K^-1 f_e at the hand-over (`switching`)."""
