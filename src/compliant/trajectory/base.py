"""The sampling contract shared by every trajectory, and the generic re-seed.

Contract (thesis 3.1, docs/architecture.md "Trajectories")
-----------------------------------------------------------
Every trajectory has

* ``duration`` [s], finite and >= 0, and
* ``sample(t) -> (p, v, a)`` for any real ``t`` [s] (local time, 0 at the start).

Vector trajectories (`VectorTrajectory`: polynomials, joint motions, via-point
paths, lines, circles, Euler angles, force profiles, vector sequences) return
three float arrays of shape ``(k,)``, always, also for ``k = 1``; ``k`` is
``traj.dim``. Rotation-valued trajectories return ``(R (3, 3), w (3,), wd (3,))``
and pose trajectories ``(X (4, 4), twist (6,), accel (6,))``; see
`orientation` and `pose`.

Outside ``[0, duration]`` a trajectory holds its end values: ``sample(t)`` for
``t < 0`` equals ``sample(0)`` and for ``t > duration`` equals
``sample(duration)``. Rest-to-rest motions therefore hold with zero velocity
and acceleration; a motion whose end condition has a non-zero velocity holds
that velocity value (the end condition says so) while its position stays put;
chain a continuation with `Sequence` if the motion must go on. Profiles whose
acceleration jumps at the ends (`Trapezoid`, `LinearParabolicBlend`) hold a
zero acceleration for ``t < 0`` and ``t >= duration`` (right-continuous), and
force ramps (`RampForce`) hold a zero rate outside their interval.

Re-seeding (`reseed`)
---------------------
``traj.reseed(p, v=None, a=None, t0=0.0, t_blend=None)`` continues a
trajectory from a measured state, for example from the contact point when
phase 3 starts. ``(p, v, a)`` is the state measured when the trajectory's own
clock reads ``t0``; ``v`` and ``a`` default to zero. The result ``r`` is a
trajectory with its own clock starting at 0 and

* ``r.sample(0) == (p, v, a)`` exactly,
* ``r.sample(t) == traj.sample(t0 + t)`` for ``t >= t_blend``,
* ``r.duration == max(traj.duration - t0, t_blend)``.

In between, the offset ``(p, v, a) - traj.sample(t0)`` decays to zero along a
quintic (zero offset velocity and acceleration at ``t_blend``), so position,
velocity and acceleration stay continuous. ``t_blend`` defaults to the
remaining time ``traj.duration - t0``. For a quintic this equals re-planning
the quintic from the new start state (the sum of two quintics with those
boundary conditions is that quintic); classes whose natural re-plan differs
(orientation slerp, Euler interpolation, poses) override `reseed` and
document it. The offset adds velocity: a re-seeded minimum-time motion may
exceed the limits it was planned for by the size of the offset.
"""

from __future__ import annotations

import math

import numpy as np

from .._check import vec
from ..errors import ConfigError, ShapeError


def check_time(t) -> float:
    """Return `t` [s] as a float; NaN or non-real input raises ShapeError."""
    try:
        tf = float(t)
    except (TypeError, ValueError):
        raise ShapeError(f"time t must be a real scalar [s], got {t!r}") from None
    if tf != tf:
        raise ShapeError("time t must not be NaN")
    return tf


def check_duration(T, name: str = "duration", allow_zero: bool = False) -> float:
    """Return `T` [s] as a float; it must be finite and > 0 (or >= 0 if `allow_zero`)."""
    try:
        Tf = float(T)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be a real number of seconds, got {T!r}") from None
    if not math.isfinite(Tf) or Tf < 0.0 or (Tf == 0.0 and not allow_zero):
        valid = ">= 0" if allow_zero else "> 0"
        raise ConfigError(f"{name} must be finite and {valid} s, got {T!r}")
    return Tf


def check_positive(x, n: int | None, name: str, unit: str = ""):
    """A limit as a (n,) float array, a scalar broadcast; with n None one float. Every entry finite and > 0.

    ConfigError naming `name` (and `unit`, e.g. "m") otherwise.
    """
    try:
        a = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} must be a real number{' (' + unit + ')' if unit else ''}, got {x!r}") from None
    if n is None:
        if a.ndim != 0 or not (math.isfinite(float(a)) and a > 0.0):
            raise ConfigError(f"{name} must be finite and > 0{' ' + unit if unit else ''}, got {x!r}")
        return float(a)
    if a.ndim == 0:
        a = np.full(n, float(a))
    a = vec(a, n, name)
    bad = np.flatnonzero(~(a > 0.0))
    if bad.size:
        i = int(bad[0])
        raise ConfigError(f"{name}[{i}] must be > 0, got {a[i]:g} (all of {name}: {a})")
    return a


def as_vector(x, name: str, n: int | None = None) -> np.ndarray:
    """Return `x` as a float (k,) array; a scalar becomes shape (1,). `n` fixes k."""
    a = np.asarray(x, dtype=float)
    if a.ndim == 0:
        a = a.reshape(1)
    if n is None:
        if a.ndim != 1 or a.shape[0] == 0:
            raise ShapeError(f"{name} must be a scalar or a non-empty 1-D array, got shape {a.shape}")
        n = a.shape[0]
    return vec(a, n, name)


class Trajectory:
    """Base of every trajectory: ``duration`` [s] and ``sample(t) -> (p, v, a)``.

    Subclasses implement ``_eval(t)`` for ``0 <= t <= duration``; `sample`
    validates `t` and clamps it, which gives the hold-the-end-values rule.
    """

    duration: float = 0.0
    #: True for profiles whose acceleration jumps at the ends (trapezoid, blends):
    #: their held acceleration (t < 0, t >= duration) is 0, not the one-sided limit.
    _accel_jumps: bool = False

    def _eval(self, t: float):
        raise NotImplementedError

    def sample(self, t):
        """State at time `t` [s]: ``(p, v, a)``; end values held outside [0, duration]."""
        t = check_time(t)
        T = self.duration
        if self._accel_jumps and (t < 0.0 or t >= T):
            p, v, a = self._eval(min(max(t, 0.0), T))
            return p, v, np.zeros_like(a)
        return self._eval(min(max(t, 0.0), T))

    def sample_many(self, ts):
        """Stack `sample` over the times `ts`: returns three arrays with a leading axis len(ts)."""
        out = [self.sample(t) for t in np.asarray(ts, dtype=float).ravel()]
        return tuple(np.array([o[i] for o in out]) for i in range(3))

    def reseed(self, p, v=None, a=None, t0: float = 0.0, t_blend: float | None = None):
        """Continue from the measured state `(p, v, a)` at own time `t0` (see module doc)."""
        raise ConfigError(
            f"{type(self).__name__} cannot be re-seeded from a vector state; "
            "re-seed its position and orientation parts instead"
        )


class VectorTrajectory(Trajectory):
    """A trajectory whose samples are three (k,) arrays; ``dim`` is k."""

    dim: int = 0

    def reseed(self, p, v=None, a=None, t0: float = 0.0, t_blend: float | None = None):
        """Offset-blended continuation from `(p, v, a)` at own time `t0` (module doc)."""
        return Reseeded(self, p, v, a, t0, t_blend)


def quintic_blend(s: float):
    """Unit rest-to-rest quintic ``h(s) = 10 s^3 - 15 s^4 + 6 s^5`` and h', h'' (s in [0, 1])."""
    s2 = s * s
    h = s2 * s * (10.0 + s * (-15.0 + 6.0 * s))
    dh = 30.0 * s2 * (1.0 - s) ** 2
    ddh = 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s)
    return h, dh, ddh


class Reseeded(VectorTrajectory):
    """`base` continued from a measured state with a decaying quintic offset.

    ``r(t) = base(t0 + t) + c(t)`` where c is the quintic with
    ``c(0) = p - base(t0)``, ``c'(0) = v - base'(t0)``, ``c''(0) = a - base''(t0)``
    and ``c = c' = c'' = 0`` at ``t_blend`` (and after).
    """

    def __init__(self, base: VectorTrajectory, p, v=None, a=None, t0: float = 0.0,
                 t_blend: float | None = None):
        if not isinstance(base, VectorTrajectory):
            raise ConfigError(f"Reseeded needs a vector trajectory, got {type(base).__name__}")
        k = base.dim
        self.base = base
        self.dim = k
        self.t0 = check_time(t0)
        if not math.isfinite(self.t0):
            raise ConfigError(f"t0 must be finite, got {t0!r}")
        remaining = base.duration - self.t0
        if t_blend is None:
            if remaining <= 0.0:
                raise ConfigError(
                    f"t0 = {self.t0:g} s is at or after the end of the trajectory "
                    f"(duration {base.duration:g} s): give t_blend > 0 to blend into the held end"
                )
            t_blend = remaining
        self.t_blend = check_duration(t_blend, "t_blend")
        self.duration = max(remaining, self.t_blend)
        p = as_vector(p, "re-seed position p", k)
        v = np.zeros(k) if v is None else as_vector(v, "re-seed velocity v", k)
        a = np.zeros(k) if a is None else as_vector(a, "re-seed acceleration a", k)
        p0, v0, a0 = base.sample(self.t0)
        dp, dv, da = p - p0, v - v0, a - a0
        # c(t) = dp + dv t + da t^2/2 + c3 t^3 + c4 t^4 + c5 t^5, c = c' = c'' = 0 at T
        T = self.t_blend
        self._c = np.array([dp, dv, 0.5 * da, *_quintic_tail(dp, dv, da, np.zeros(k),
                                                             np.zeros(k), np.zeros(k), T)])

    def _eval(self, t):
        p, v, a = self.base.sample(self.t0 + t)
        if t < self.t_blend:
            c = self._c
            dp = c[0] + t * (c[1] + t * (c[2] + t * (c[3] + t * (c[4] + t * c[5]))))
            dv = c[1] + t * (2 * c[2] + t * (3 * c[3] + t * (4 * c[4] + t * 5 * c[5])))
            da = 2 * c[2] + t * (6 * c[3] + t * (12 * c[4] + t * 20 * c[5]))
            return p + dp, v + dv, a + da
        return p, v, a


def _quintic_tail(q0, v0, a0, q1, v1, a1, T):
    """Coefficients c3, c4, c5 of the quintic with the given boundary values over [0, T]."""
    h = q1 - q0
    c3 = (20 * h - (8 * v1 + 12 * v0) * T - (3 * a0 - a1) * T**2) / (2 * T**3)
    c4 = (-30 * h + (14 * v1 + 16 * v0) * T + (3 * a0 - 2 * a1) * T**2) / (2 * T**4)
    c5 = (12 * h - 6 * (v1 + v0) * T - (a0 - a1) * T**2) / (2 * T**5)
    return c3, c4, c5


class Hold(VectorTrajectory):
    """Stand still at `p` for `duration` [s] (>= 0): ``(p, 0, 0)`` at every t."""

    def __init__(self, p, duration: float = 0.0):
        self.p = as_vector(p, "hold position p")
        self.dim = self.p.shape[0]
        self.duration = check_duration(duration, "duration", allow_zero=True)
        self._zero = np.zeros(self.dim)

    def _eval(self, t):
        return self.p.copy(), self._zero.copy(), self._zero.copy()
