"""Point-to-point profiles (thesis 3.1): cubic, quintic, trapezoidal velocity.

All profiles are per axis: the boundary values are (k,) vectors (a scalar is
one axis), every axis shares one duration [s], and `sample` returns (k,)
arrays (see `base`). Units follow the caller (m or rad, per s, per s^2).

Minimum time under velocity and acceleration limits:

* `min_time_quintic`: the rest-to-rest quintic ``q0 + D h(t/T)`` with
  ``h = 10 s^3 - 15 s^4 + 6 s^5`` peaks at ``|v| = (15/8) |D| / T`` (s = 1/2) and
  ``|a| = (10/sqrt 3) |D| / T^2`` (s = (3 - sqrt 3)/6), so the shortest T has
  ``T_i = max(1.875 |D_i| / v_i, sqrt(5.7735 |D_i| / a_i))`` and ``T = max_i T_i``;
  the limiting axis reaches its limit, the others stay below theirs.
* `Trapezoid`: constant acceleration, cruise, constant deceleration. An axis
  with ``|D| >= v^2 / a`` needs ``|D|/v + v/a`` and reaches both limits; a
  shorter move is triangular, ``2 sqrt(|D|/a)``, and reaches only ``a``.
  Axes are synchronised on the slowest one (thesis 3.1.1): every axis ends at
  the common T, accelerating at its own limit with its cruise speed lowered to
  ``v_c = (a T - sqrt(a^2 T^2 - 4 a |D|)) / 2``. The joint-space path is then
  not exactly straight (each axis has its own blend length).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ConfigError
from .base import VectorTrajectory, _quintic_tail, as_vector, check_duration, check_positive

#: Peak velocity of a rest-to-rest quintic, in units of |D| / T.
QUINTIC_PEAK_VELOCITY = 15.0 / 8.0
#: Peak |acceleration| of a rest-to-rest quintic, in units of |D| / T^2.
QUINTIC_PEAK_ACCELERATION = 10.0 / math.sqrt(3.0)


def _broadcast(names_values: dict) -> tuple[int, list[np.ndarray]]:
    """Validate the given vectors/scalars and broadcast them to one length k."""
    arrays = {}
    for name, x in names_values.items():
        if x is None:
            continue
        arrays[name] = as_vector(x, name)
    k = max(a.shape[0] for a in arrays.values())
    out = []
    for name, x in names_values.items():
        if x is None:
            out.append(np.zeros(k))
            continue
        a = arrays[name]
        if a.shape[0] == 1 and k > 1:
            a = np.full(k, a[0])
        elif a.shape[0] != k:
            raise ConfigError(
                f"{name} has {a.shape[0]} axes but the others have {k}; "
                "give every boundary value with the same length (or a scalar)"
            )
        out.append(a)
    return k, out


class _Polynomial(VectorTrajectory):
    """Per-axis polynomial ``sum_j c[j] t^j`` on [0, T]; c has shape (deg+1, k)."""

    def _set(self, coeffs: np.ndarray, duration: float):
        self._c = np.asarray(coeffs, dtype=float)
        self.dim = self._c.shape[1]
        self.duration = duration
        deg = self._c.shape[0] - 1
        j = np.arange(1, deg + 1)[:, None]
        self._dc = self._c[1:] * j  # velocity coefficients
        self._ddc = self._dc[1:] * j[:-1]  # acceleration coefficients
        self._pow = np.arange(deg + 1, dtype=float)

    def _eval(self, t):
        tp = t ** self._pow  # (1, t, t^2, ...)
        return tp @ self._c, tp[:-1] @ self._dc, tp[:-2] @ self._ddc


class Cubic(_Polynomial):
    """Cubic from ``(q0, v0)`` to ``(q1, v1)`` in `duration` [s] (position and velocity BCs).

    A cubic has no free acceleration: ``a(0) = (6 D - (4 v0 + 2 v1) T) / T^2``.
    """

    def __init__(self, q0, q1, duration: float, v0=None, v1=None):
        T = check_duration(duration)
        self.k, (q0, q1, v0, v1) = _broadcast({"q0": q0, "q1": q1, "v0": v0, "v1": v1})
        h = q1 - q0
        c2 = (3.0 * h - (2.0 * v0 + v1) * T) / T**2
        c3 = (-2.0 * h + (v0 + v1) * T) / T**3
        self.q0, self.q1, self.v0, self.v1 = q0, q1, v0, v1
        self._set(np.array([q0, v0, c2, c3]), T)


class Quintic(_Polynomial):
    """Quintic with position, velocity and acceleration BCs at both ends, over `duration` [s].

    ``duration = 0`` is accepted only for a motion that does not move
    (q0 == q1, all rates zero); it is what `min_time_quintic` returns for a
    zero displacement.
    """

    def __init__(self, q0, q1, duration: float, v0=None, v1=None, a0=None, a1=None):
        self.k, (q0, q1, v0, v1, a0, a1) = _broadcast(
            {"q0": q0, "q1": q1, "v0": v0, "v1": v1, "a0": a0, "a1": a1})
        T = check_duration(duration, allow_zero=True)
        self.q0, self.q1, self.v0, self.v1, self.a0, self.a1 = q0, q1, v0, v1, a0, a1
        if T == 0.0:
            if np.any(q0 != q1) or np.any(v0) or np.any(v1) or np.any(a0) or np.any(a1):
                raise ConfigError("a quintic with duration 0 must not move (q0 == q1, zero rates)")
            self._set(np.array([q1, np.zeros(self.k), np.zeros(self.k)]), 0.0)
            return
        c3, c4, c5 = _quintic_tail(q0, v0, a0, q1, v1, a1, T)
        self._set(np.array([q0, v0, 0.5 * a0, c3, c4, c5]), T)


def quintic_axis_times(D, v_max=None, a_max=None) -> np.ndarray:
    """Per-axis minimum durations [s] of a rest-to-rest quintic over displacements `D`."""
    D = np.abs(as_vector(D, "displacement"))
    n = D.shape[0]
    if v_max is None and a_max is None:
        raise ConfigError("give v_max, a_max or both to time a minimum-time quintic")
    T = np.zeros(n)
    if v_max is not None:
        T = np.maximum(T, QUINTIC_PEAK_VELOCITY * D / check_positive(v_max, n, "v_max"))
    if a_max is not None:
        T = np.maximum(T, np.sqrt(QUINTIC_PEAK_ACCELERATION * D / check_positive(a_max, n, "a_max")))
    return T


def min_time_quintic(q0, q1, v_max=None, a_max=None) -> Quintic:
    """Shortest rest-to-rest `Quintic` from q0 to q1 within |v| <= v_max, |a| <= a_max.

    The axis with the longest own minimum time sets T and touches its limit;
    the returned object carries ``axis_times`` (s, per axis) and
    ``limiting_axis`` (index).
    """
    k, (q0, q1) = _broadcast({"q0": q0, "q1": q1})
    Ti = quintic_axis_times(q1 - q0, v_max, a_max)
    traj = Quintic(q0, q1, float(np.max(Ti)))
    traj.axis_times = Ti
    traj.limiting_axis = int(np.argmax(Ti))
    return traj


def trapezoid_axis_times(D, v_max, a_max) -> np.ndarray:
    """Per-axis minimum durations [s] of a rest-to-rest trapezoidal (or triangular) profile."""
    D = np.abs(as_vector(D, "displacement"))
    n = D.shape[0]
    v = check_positive(v_max, n, "v_max")
    a = check_positive(a_max, n, "a_max")
    return np.where(D >= v * v / a, D / v + v / a, 2.0 * np.sqrt(D / a))


class Trapezoid(VectorTrajectory):
    """Rest-to-rest trapezoidal velocity profile per axis, synchronised on the slowest axis.

    ``duration=None`` gives the minimum time under `v_max`, `a_max` ((k,) or
    scalar, > 0); a longer `duration` slows every axis. Attributes:
    ``axis_times`` (own minimum time per axis), ``limiting_axis``,
    ``v_cruise`` (|cruise speed| per axis), ``t_accel`` (per-axis blend time).
    """

    _accel_jumps = True

    def __init__(self, q0, q1, v_max, a_max, duration: float | None = None):
        self.dim, (q0, q1) = _broadcast({"q0": q0, "q1": q1})
        k = self.dim
        self.q0, self.q1 = q0, q1
        D = q1 - q0
        self.v_max = check_positive(v_max, k, "v_max")
        self.a_max = check_positive(a_max, k, "a_max")
        self.axis_times = trapezoid_axis_times(D, self.v_max, self.a_max)
        self.limiting_axis = int(np.argmax(self.axis_times))
        T_min = float(np.max(self.axis_times))
        if duration is None:
            T = T_min
        else:
            T = check_duration(duration)
            if T < T_min * (1.0 - 1e-12):
                j = self.limiting_axis
                raise ConfigError(
                    f"duration {T:g} s is shorter than the minimum {T_min:g} s set by axis {j} "
                    f"(|D| = {abs(D[j]):g}, v_max = {self.v_max[j]:g}, a_max = {self.a_max[j]:g})"
                )
        self.duration = T
        a = self.a_max
        disc = np.maximum(a * a * T * T - 4.0 * a * np.abs(D), 0.0)
        self.v_cruise = np.minimum(0.5 * (a * T - np.sqrt(disc)), self.v_max)
        self.t_accel = self.v_cruise / a
        self._s = np.sign(D)

    def _eval(self, t):
        s, a, vc, ta, T = self._s, self.a_max, self.v_cruise, self.t_accel, self.duration
        if T == 0.0:
            return self.q1.copy(), np.zeros(self.dim), np.zeros(self.dim)
        tr = T - t
        acc_phase = t < ta
        dec_phase = tr < ta
        p_cruise = self.q0 + s * vc * (t - 0.5 * ta)
        p = np.where(acc_phase, self.q0 + 0.5 * s * a * t * t,
                     np.where(dec_phase, self.q1 - 0.5 * s * a * tr * tr, p_cruise))
        v = np.where(acc_phase, s * a * t, np.where(dec_phase, s * a * tr, s * vc))
        acc = np.where(acc_phase, s * a, np.where(dec_phase, -s * a, 0.0))
        return p, v, acc


def trapezoid(q0, q1, v_max, a_max) -> Trapezoid:
    """Minimum-time synchronised `Trapezoid` from q0 to q1 under v_max, a_max."""
    return Trapezoid(q0, q1, v_max, a_max)
