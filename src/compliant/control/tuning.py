"""Tuning aid: natural frequency and damping of the chosen gains, and what a sampled loop keeps of them.

Continuous design (eq. 3.10): a computed-torque PD axis ``e'' + K_D e' + K_P e = 0``
has ``w_n = sqrt(K_P)``, ``zeta = K_D / (2 sqrt(K_P))``; an impedance axis
``Lambda e'' + B e' + K e = 0`` has ``w_n = sqrt(K / Lambda)``,
``zeta = B / (2 sqrt(K Lambda))`` (Table 4.3; `table_4_3()` reproduces it).

Sampled loop (derived here; the thesis does not discuss it). The controller
samples the state every T and holds its acceleration command for the period
(zero-order hold), the plant being the double integrator the inverse
dynamics leaves. With ``a = w_n T`` the discrete closed loop is

    x_{k+1} = x_k + T v_k + T^2/2 u_k,   v_{k+1} = v_k + T u_k,   u_k = -K_P x_k - K_D v_k
    char. polynomial  z^2 - (2 - a^2/2 - 2 zeta a) z + (1 - 2 zeta a + a^2/2)

Jury's test gives stability iff ``a < 4 zeta`` and ``zeta a < 1``; for small a
the poles have ``|z|^2 = 1 - 2 zeta a + a^2/2``, i.e. the sampled loop decays
at ``-ln|z| / T ~ (zeta - w_n T / 4) w_n`` instead of ``zeta w_n``: it keeps a
damping ratio of about ``zeta - w_n T / 4``, the hold eats w_n T / 4 of it. We warn when ``zeta_s < zeta / 2`` (about ``w_n T > 2 zeta``) and when the
loop is unstable. With a computation delay of d periods (`delay_steps`) the
poles are computed numerically; the loss is larger. At 250 Hz: Table 4.1's
rotation axes (w_n T ~ 0.27-0.28, zeta ~ 0.12) keep less than half of their
damping (warned); Z2 of Table 4.3 (K T / 2 = B: 10000 * 0.004 / 2 = 20) sits
exactly on the stability boundary ``a = 4 zeta``, consistent with the
oscillation the thesis reports for it.

In contact the force-controlled axis closes through the environment stiffness
k_env: parallel control (eq. 3.12) gives ``Lambda x''' + (B + K_fD) x'' +
(K + K_fP k) x' + K_fI k x = 0``; hybrid (eq. 3.6) the same with the arm's
task inertia along the axis (`axis_inertia`) and K = B = 0. `contact_axis`
analyses that third-order sampled loop.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from .gains import AXES6, IMPEDANCES, ImpedanceGains, PIDGains


class TuningWarning(UserWarning):
    """Gains close to (or beyond) what the sampled loop can sustain."""


@dataclass(frozen=True)
class AxisTuning:
    """One axis: continuous w_n [rad/s], zeta; the sampled loop's zeta_s, dominant pole radius
    and damped frequency wd_sampled [rad/s] (the oscillation one sees), stability, warning."""

    axis: str
    wn: float
    zeta: float
    wn_T: float
    zeta_sampled: float
    pole_radius: float
    stable: bool
    warning: str = ""
    wd_sampled: float = float("nan")


def _pd_matrix(kp: float, kd: float, T: float, d: int) -> np.ndarray:
    """Closed-loop matrix of the ZOH double integrator with u = -kp x - kd v delayed by d periods."""
    Phi = np.array([[1.0, T], [0.0, 1.0]])
    G = np.array([T * T / 2, T])
    K = np.array([kp, kd])
    if d == 0:
        return Phi - np.outer(G, K)
    n = 2 + d  # x, v, u_{k-1}, ..., u_{k-d}
    A = np.zeros((n, n))
    A[:2, :2] = Phi
    A[:2, 1 + d] = G  # u_{k-d}
    A[2, :2] = -K  # u_k computed now enters the register
    for j in range(3, n):
        A[j, j - 1] = 1.0
    return A


def _dominant(A: np.ndarray, T: float) -> tuple[float, float, float]:
    """(radius, zeta_s, wd_s) of the eigenvalue of A with the largest modulus (wd_s = |Im ln z| / T)."""
    z = np.linalg.eigvals(A)
    zd = z[np.argmax(np.abs(z))]
    r = float(abs(zd))
    if r == 0.0:
        return 0.0, 1.0, 0.0
    s = complex(np.log(zd)) / T
    wn = abs(s)
    return r, (-s.real / wn if wn > 0 else 1.0), abs(s.imag)


def sampled_pd(kp: float, kd: float, period_s: float, delay_steps: int = 0) -> tuple[float, float, bool]:
    """(zeta_s, pole radius, stable) of a sampled PD double-integrator loop (see the module docstring)."""
    if kp <= 0 or kd < 0:
        raise ConfigError(f"sampled_pd needs kp > 0 and kd >= 0, got kp={kp}, kd={kd}")
    if not (period_s > 0) or delay_steps < 0 or int(delay_steps) != delay_steps:
        raise ConfigError(f"period_s must be > 0 and delay_steps an integer >= 0, got {period_s}, {delay_steps}")
    r, zs, _ = _dominant(_pd_matrix(kp, kd, period_s, int(delay_steps)), period_s)
    return zs, r, r < 1.0


def _sampled_wd(kp, kd, T, d) -> float:
    return _dominant(_pd_matrix(kp, kd, T, int(d)), T)[2]


def _axis(name, kp, kd, T, d) -> AxisTuning:
    wn = math.sqrt(kp)
    zeta = kd / (2.0 * wn)
    zs, r, stable = sampled_pd(kp, kd, T, d)
    if not stable:
        msg = f"{name}: unstable when sampled at {1 / T:g} Hz (w_n T = {wn * T:.3f} >= 4 zeta = {4 * zeta:.3f})"
    elif zs < 0.5 * zeta:
        msg = (f"{name}: the sampled loop keeps zeta = {zs:.3f} of the designed {zeta:.3f} "
               f"(w_n T = {wn * T:.3f} > 2 zeta); lower w_n or raise the damping")
    else:
        msg = ""
    return AxisTuning(name, wn, zeta, wn * T, zs, r, stable, msg, _sampled_wd(kp, kd, T, d))


def _warn(out, warn):
    if warn:
        for a in out:
            if a.warning:
                warnings.warn(a.warning, TuningWarning, stacklevel=3)
    return out


def pd_axes(kp, kd, period_s: float = 0.004, delay_steps: int = 0, axes=AXES6, warn: bool = True):
    """Per axis of a computed-torque PD (hybrid motion loop, eq. 3.5): w_n = sqrt(K_P), zeta = K_D/(2 sqrt K_P)."""
    if isinstance(kp, PIDGains):
        kp, kd = kp.kp, kp.kd
    kp, kd = np.atleast_1d(np.asarray(kp, float)), np.atleast_1d(np.asarray(kd, float))
    if kp.shape != kd.shape or kp.size != len(axes):
        raise ConfigError(f"kp, kd must both have {len(axes)} values, got {kp.shape}, {kd.shape}")
    return tuple(_warn([_axis(a, float(p), float(v), period_s, delay_steps) for a, p, v in zip(axes, kp, kd)], warn))


def impedance_axes(gains: ImpedanceGains | dict, period_s: float = 0.004, delay_steps: int = 0, warn: bool = True):
    """Per axis of a target impedance (eq. 3.10): w_n = sqrt(K/Lambda), zeta = B/(2 sqrt(K Lambda)).

    Axes with K = 0 (pure dampers) have no natural frequency and are skipped.
    """
    g = gains if isinstance(gains, ImpedanceGains) else ImpedanceGains.from_dict(gains)
    lam = g.Lambda_diag
    out = [_axis(a, float(k / m), float(b / m), period_s, delay_steps)
           for a, m, b, k in zip(AXES6, lam, g.B, g.K) if k > 0]
    return tuple(_warn(out, warn))


def table_4_3(period_s: float = 0.004) -> dict:
    """w_n [rad/s] and zeta of the contact (y) axis of Z1, Z2, Z3 (Table 4.3), with the sampled analysis."""
    out = {}
    for name, d in IMPEDANCES.items():
        g = ImpedanceGains.from_dict({k: d[k] for k in ("Lambda", "B", "K")})
        out[name] = impedance_axes(g, period_s, warn=False)[1]
    return out


def axis_inertia(robot, q, axis_W, frame: str = "tip") -> float:
    """The arm's task inertia along a unit direction n of W at the tip [kg]: 1 / (n^T J M^-1 J^T n)."""
    n = np.asarray(axis_W, float)
    if n.shape not in ((3,), (6,)):
        raise ConfigError(f"axis_W must be (3,) (a force direction) or (6,), got shape {n.shape}")
    if n.shape == (3,):
        n = np.concatenate([n, np.zeros(3)])
    n = n / np.linalg.norm(n)
    J = robot.jacob0(q, frame)
    Minv_JT = np.linalg.solve(robot.inertia(q), J.T @ n)
    return float(1.0 / (n @ J @ Minv_JT))


def contact_axis(Lambda: float, B: float, K: float, kfp: float, kfi: float, kfd: float, k_env: float,
                 period_s: float = 0.004, delay_steps: int = 0, name: str = "contact", warn: bool = True,
                 sensed_mass: float = 0.0, arm_inertia: float | None = None,
                 wrench_cutoff_hz: float | None = None) -> AxisTuning:
    """The force-controlled axis in contact with a spring k_env [N/m] (parallel eq. 3.12; hybrid with K=B=0).

    Continuous: ``Lambda s^3 + (B + kfd) s^2 + (K + kfp k) s + kfi k``; w_n and zeta
    are those of the dominant (slowest-decaying) complex pair. Sampled: ZOH on
    the acceleration, integral by the rectangle rule as the controllers do.

    The F/T reading, optionally (`_sensed_loop`): `sensed_mass` [kg] of tool
    beyond the gauges whose inertial force the reading carries (the F/T
    compensation removes its weight only), the arm's task inertia along the
    axis `arm_inertia` [kg] (h_hat's J^T f_e acts on it; hybrid: = Lambda),
    and the first-order wrench filter `wrench_cutoff_hz` the controller reads
    through (None: none). Then the continuous figures are those of
    ``(Lambda + kfp m - Lambda m / Lambda_arm) s^3 + (B + kfd + kfi m) s^2 + ...``
    (the filter left out), and the sampled loop is computed with
    delay_steps = 0 only.
    """
    if not (Lambda > 0 and k_env > 0) or min(B, K, kfp, kfi, kfd) < 0:
        raise ConfigError("contact_axis needs Lambda > 0, k_env > 0 and B, K, kfp, kfi, kfd >= 0")
    if sensed_mass or wrench_cutoff_hz is not None:
        return _sensed_loop(Lambda, B, K, kfp, kfi, kfd, k_env, float(period_s), delay_steps, name, warn,
                            float(sensed_mass), arm_inertia, wrench_cutoff_hz)
    T = float(period_s)
    Ks, Bs, Is = (K + kfp * k_env) / Lambda, (B + kfd) / Lambda, kfi * k_env / Lambda
    roots = np.roots([1.0, Bs, Ks, Is])
    cplx = [r for r in roots if abs(r.imag) > 1e-9]
    dom = max(cplx or list(roots), key=lambda r: r.real)
    wn = abs(dom)
    zeta = -dom.real / wn if wn > 0 else 1.0
    # sampled: state (x, v, i_{k-1}); the controller first integrates, i_k = i_{k-1} + T x_k,
    # then commands u_k = -(Ks x_k + Bs v_k + Is i_k)
    d = int(delay_steps)
    Phi = np.array([[1.0, T], [0.0, 1.0]])
    G = np.array([T * T / 2, T])
    n = 3 + d
    A = np.zeros((n, n))
    A[:2, :2] = Phi
    A[2, :2] = [T, 0.0]  # state i = the integral before this cycle's update: i_{k+1} = i_k + T x_k
    A[2, 2] = 1.0
    Kvec = np.array([Ks + Is * T, Bs, Is])  # u_k = -(Ks x + Bs v + Is (i_{k-1} + T x))
    if d == 0:
        A[:2, :] -= np.outer(G, Kvec)
    else:
        A[:2, 2 + d] = G
        A[3, :3] = -Kvec
        for j in range(4, n):
            A[j, j - 1] = 1.0
    return _contact_result(A, T, wn, zeta, k_env, name, warn)


def _contact_result(A, T, wn, zeta, k_env, name, warn) -> AxisTuning:
    r, zs, wd = _dominant(A, T)
    stable = r < 1.0
    if not stable:
        msg = f"{name}: the force loop in contact (k_env = {k_env:g} N/m) is unstable at {1 / T:g} Hz"
    elif zs < 0.5 * zeta:
        msg = f"{name}: in contact the sampled loop keeps zeta = {zs:.3f} of {zeta:.3f}"
    else:
        msg = ""
    out = AxisTuning(name, float(wn), float(zeta), float(wn * T), zs, r, stable, msg, wd)
    _warn([out], warn)
    return out


def _dominant_pair(c3, c2, c1, c0):
    roots = np.roots([c3, c2, c1, c0])
    cplx = [r for r in roots if abs(r.imag) > 1e-9]
    dom = max(cplx or list(roots), key=lambda r: r.real)
    wn = abs(dom)
    return wn, (-dom.real / wn if wn > 0 else 1.0)


def _sensed_loop(Lambda, B, K, kfp, kfi, kfd, k_env, T, delay_steps, name, warn, m, arm_inertia, fc) -> AxisTuning:
    """`contact_axis` with the tool's inertia in the F/T reading and a first-order wrench filter.

    Per period (ZOH acceleration a_k held over [k, k+1]): the reading at sample k is
    ``f_m = k_env x_k + m a_{k-1}`` (the tool's acceleration just before the sample), the
    filter ``f_k = f_{k-1} + alpha (f_m - f_{k-1})``, ``alpha = 1 - exp(-2 pi f_c T)``
    (`KalmanWrench`), the integral ``i_k = i_{k-1} + T f_k``, the law
    ``w_k = -((B + kfd) v_k + K x_k + kfp f_k + kfi i_k) / Lambda`` and h_hat's
    ``J^T f_e`` against the spring's true force: ``a_k = w_k + (f_k - k_env x_k) / Lambda_arm``.
    State (x, v, i_{k-1}, a_{k-1}, f_{k-1}). The plunger's own mass and the sensor's
    noise are left out.
    """
    if delay_steps:
        raise ConfigError(f"contact_axis with sensed_mass or wrench_cutoff_hz takes delay_steps = 0, got {delay_steps}")
    if not (np.isfinite(m) and m >= 0):
        raise ConfigError(f"contact_axis: sensed_mass must be >= 0 kg, got {m}")
    if m > 0 and not (arm_inertia is not None and np.isfinite(arm_inertia) and arm_inertia > 0):
        raise ConfigError(f"contact_axis: sensed_mass > 0 needs arm_inertia > 0 kg (the arm's task inertia along the "
                          f"axis, `axis_inertia`), got {arm_inertia}")
    if fc is not None and not (np.isfinite(fc) and fc > 0):
        raise ConfigError(f"contact_axis: wrench_cutoff_hz must be > 0 Hz or None, got {fc}")
    inv_arm = 0.0 if arm_inertia is None else 1.0 / float(arm_inertia)
    alpha = 1.0 if fc is None else 1.0 - math.exp(-2.0 * math.pi * float(fc) * T)
    e = np.eye(5)
    x, v, i, a_prev, f_prev = e
    f_m = k_env * x + m * a_prev
    f = (1.0 - alpha) * f_prev + alpha * f_m
    i_new = i + T * f
    a = -((B + kfd) * v + K * x + kfp * f + kfi * i_new) / Lambda + (f - k_env * x) * inv_arm
    A = np.array([x + T * v + T * T / 2 * a, v + T * a, i_new, a, f])
    wn, zeta = _dominant_pair(Lambda + kfp * m - Lambda * m * inv_arm, B + kfd + kfi * m, K + kfp * k_env, kfi * k_env)
    return _contact_result(A, T, wn, zeta, k_env, name, warn)
