"""Switching without bumps (free motion -> contact, thesis 4.2 phase 2).

Three parts, used together at a phase change:

1. **Re-seed the reference** from the measured state: `hold_reference` gives
   a reference at the current tip pose with zero twist and acceleration, the
   measured wrench as f_d, the new S (the task's trajectories then continue
   from there, e.g. `trajectory`'s ``reseed``).
2. **Start the integrators from a stated value**: the controllers' `seed(m, r)`
   sets the force integral so the force-loop output is zero for the
   measured force (``f_d + K_fP (f_d - f_e) + K_fI i_f = 0``; 0 on axes
   without integral action). With h_hat holding +J^T f_e the arm then keeps
   exerting the measured force at the switch, and the integral (or a force
   ramp in f_d) carries it to the target. Position integrals start at 0.
3. **Bound the torque step**: `BumplessSwitch` wraps the active controller.
   On `switch(new)` it keeps the last command and, at the next step, the
   offset ``tau_last - tau_new`` is added to the new controller's output and
   removed linearly, by at most ``share * max_step`` per cycle and joint.
   The first command after the switch equals the last one before it, and
   the decay adds at most ``share * max_step`` to the controller's own
   per-cycle change: with the default share 0.5, no step exceeds
   `max_step` as long as the new law itself changes by less than half of it
   per cycle.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ConfigError
from .base import Reference


def hold_reference(terms, f_e=None, S=None, R_WC=None) -> Reference:
    """A reference at the pose in `terms` (a `ModelTerms` updated now), zero twist and acceleration.

    f_d is the measured wrench `f_e` (or 0), S the given selection (or all motion).
    """
    return Reference(p=np.array(terms.p), R=np.array(terms.R), f_d=f_e, S=S, R_WC=R_WC)


class BumplessSwitch:
    """Wraps the active controller; `switch(new)` without a torque step larger than `max_step` [N m/cycle]."""

    def __init__(self, controller, max_step, n: int | None = None, share: float = 0.5):
        n = n if n is not None else getattr(controller, "n", None)
        if n is None:
            raise ConfigError("BumplessSwitch needs n (number of joints) when the controller has no `n`")
        self.n = int(n)
        ms = np.array(max_step, dtype=float)
        if ms.ndim == 0:
            ms = np.full(self.n, float(ms))
        if ms.shape != (self.n,) or not np.all(np.isfinite(ms)) or np.any(ms <= 0):
            raise ConfigError(f"max_step must be > 0 N m per cycle, scalar or ({self.n},), got {max_step!r}")
        if not (0 < share <= 1):
            raise ConfigError(f"share must be in (0, 1], got {share}")
        self.max_step = ms
        self.share = float(share)
        self.active = controller
        self._last = None
        self._offset = np.zeros(self.n)
        self._dec = np.zeros(self.n)
        self._left = 0
        self._capture = False

    @property
    def blending(self) -> bool:
        """True while an offset from a switch is still being removed."""
        return self._capture or self._left > 0

    def switch(self, controller) -> None:
        """Make `controller` active from the next step (reset/seed it before, as wanted)."""
        self.active = controller
        self._capture = self._last is not None

    def step(self, m, r) -> np.ndarray:
        tau = np.asarray(self.active.step(m, r), dtype=float)
        if self._capture:
            self._capture = False
            self._offset = self._last - tau  # _last already holds any offset still being removed
            steps = int(math.ceil(float(np.max(np.abs(self._offset) / (self.share * self.max_step)))))
            self._left = steps
            self._dec = self._offset / steps if steps > 0 else np.zeros(self.n)
            out = tau + self._offset
        elif self._left > 0:
            self._offset = self._offset - self._dec
            self._left -= 1
            if self._left == 0:
                self._offset = np.zeros(self.n)
            out = tau + self._offset
        else:
            out = tau
        self._last = out
        return out
