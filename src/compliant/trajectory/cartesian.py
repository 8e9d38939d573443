"""Straight-line task-space motion (thesis 3.1.2), timed by a quintic.

``p(t) = p0 + (p1 - p0) h(t / T)`` with the unit rest-to-rest quintic
``h = 10 s^3 - 15 s^4 + 6 s^5``: the path is the segment, the speed along it
peaks at ``1.875 L / T`` and the |acceleration| at ``5.7735 L / T^2``
(L = |p1 - p0|). Positions in m (any dimension k, usually 3), frame is the
caller's (base, inertial or tool: see `frames.transformed`).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ConfigError
from .base import VectorTrajectory, as_vector, check_duration, check_positive, quintic_blend
from .polynomial import QUINTIC_PEAK_ACCELERATION, QUINTIC_PEAK_VELOCITY


class Line(VectorTrajectory):
    """Rest-to-rest straight line from `p0` to `p1` [m].

    duration [s], or ``duration=None`` with a path speed limit `v_max` [m/s]
    and/or a path acceleration limit `a_max` [m/s^2] (scalars): the shortest
    duration whose peak speed / acceleration equals the limit. A zero-length
    line without a duration has duration 0 (it holds p0).

    Attributes: ``p0``, ``p1``, ``length`` [m], ``direction`` (unit, or zeros).
    """

    def __init__(self, p0, p1, duration: float | None = None, v_max: float | None = None,
                 a_max: float | None = None):
        self.p0 = as_vector(p0, "line start p0")
        self.dim = self.p0.shape[0]
        self.p1 = as_vector(p1, "line end p1", self.dim)
        self._D = self.p1 - self.p0
        self.length = float(np.linalg.norm(self._D))
        self.direction = self._D / self.length if self.length > 0 else np.zeros(self.dim)
        if duration is not None:
            self.duration = check_duration(duration)
            return
        if v_max is None and a_max is None:
            raise ConfigError("give a duration or a path limit v_max [m/s] / a_max [m/s^2]")
        T = 0.0
        if v_max is not None:
            T = max(T, QUINTIC_PEAK_VELOCITY * self.length / float(check_positive(v_max, 1, "v_max")[0]))
        if a_max is not None:
            T = max(T, math.sqrt(QUINTIC_PEAK_ACCELERATION * self.length
                                 / float(check_positive(a_max, 1, "a_max")[0])))
        self.duration = T

    def _eval(self, t):
        T = self.duration
        if T == 0.0:
            z = np.zeros(self.dim)
            return self.p1.copy(), z, z.copy()
        h, dh, ddh = quintic_blend(t / T)
        return self.p0 + self._D * h, self._D * (dh / T), self._D * (ddh / (T * T))
