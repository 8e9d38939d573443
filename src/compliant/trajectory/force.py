"""Force (wrench) references (thesis 3.1.2): constant, ramp and smooth profiles.

Every profile is a 6-vector wrench trajectory, linear first ``(f [N], n [N m])``,
per axis, in whatever frame the controller takes its reference in (the
thesis: the compliance frame, 30 N along y). ``sample(t)`` returns
``(f_d, f_d_dot, f_d_ddot)`` [N, N/s, N/s^2 for the force half].

Sign (thesis-errata.md): ``f_d`` is the wrench the end-effector should
exert on the environment; pushing on the plate along +y is ``f_y > 0``.
"""

from __future__ import annotations

import numpy as np

from .._check import vec
from .base import VectorTrajectory, check_duration, check_time, quintic_blend


class ConstantForce(VectorTrajectory):
    """Constant wrench `f` (6,) for `duration` [s] (default 0: just hold it)."""

    def __init__(self, f, duration: float = 0.0):
        self.f = vec(f, 6, "wrench f (fx, fy, fz, nx, ny, nz)")
        self.dim = 6
        self.duration = check_duration(duration, allow_zero=True)

    def _eval(self, t):
        return self.f.copy(), np.zeros(6), np.zeros(6)


class RampForce(VectorTrajectory):
    """Linear ramp from `f0` to `f1` (6,) over `duration` [s] (> 0).

    Rate ``(f1 - f0) / T`` inside the ramp; outside it the wrench is held
    with zero rate (the ramp's kinks have no finite second derivative; the
    returned second rate is 0).
    """

    def __init__(self, f0, f1, duration: float):
        self.f0 = vec(f0, 6, "start wrench f0")
        self.f1 = vec(f1, 6, "end wrench f1")
        self.dim = 6
        self.duration = check_duration(duration)
        self.rate = (self.f1 - self.f0) / self.duration

    def sample(self, t):
        t = check_time(t)
        if t <= 0.0:
            return self.f0.copy(), np.zeros(6), np.zeros(6)
        if t >= self.duration:
            return self.f1.copy(), np.zeros(6), np.zeros(6)
        return self._eval(t)

    def _eval(self, t):
        return self.f0 + self.rate * t, self.rate.copy(), np.zeros(6)


class SmoothForce(VectorTrajectory):
    """Rest-to-rest quintic from `f0` to `f1` (6,) over `duration` [s] (> 0).

    Rate and second rate are zero at both ends; the peak rate is
    ``1.875 |f1 - f0| / T`` at mid-time.
    """

    def __init__(self, f0, f1, duration: float):
        self.f0 = vec(f0, 6, "start wrench f0")
        self.f1 = vec(f1, 6, "end wrench f1")
        self.dim = 6
        self.duration = check_duration(duration)
        self._D = self.f1 - self.f0

    def _eval(self, t):
        T = self.duration
        h, dh, ddh = quintic_blend(t / T)
        return self.f0 + self._D * h, self._D * (dh / T), self._D * (ddh / (T * T))
