"""The 12 Euler angle sets, their conversions and angular-rate maps E_R.

Thesis section 2.1.1.1 (eqs. 2.6, 2.7) and 2.1.1.2 (eq. 2.10). All sets are
*intrinsic* (rotating-frame) sequences: ``"XYZ"`` with angles
``(phi, theta, psi)`` [rad] means ``R = Rx(phi) @ Ry(theta) @ Rz(psi)``
(eq. 2.6). Upper-case names only (lower case means extrinsic elsewhere, e.g.
SciPy, and is refused rather than guessed).

Angle ranges returned by `rot_to_euler`: first and third angle in (-pi, pi];
middle angle in [-pi/2, pi/2] for asymmetric sets (XYZ, ...), [0, pi] for
symmetric sets (ZXZ, ...).

`E_R` maps Euler angle rates to the angular velocity `w` expressed in the
reference (world/base) frame, ``R_dot R^T = skew(w)`` (erratum of eq. 2.9):
``w = E_R(angles) @ angles_dot`` (eq. 2.10). ``|det E_R|`` is ``|cos theta|``
(asymmetric) or ``|sin theta|`` (symmetric): 0 at gimbal lock.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .._check import vec
from ..errors import ConfigError, SingularityError
from .rotation import ROT_AXIS, check_rot, wrap_angle

EULER_SETS = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX", "XYX", "XZX", "YXY", "YZY", "ZXZ", "ZYZ")

#: Default threshold on `euler_singularity_measure` (|det E_R|) below which a set is singular.
SINGULAR_TOL = 1e-6

#: Below this |cos theta| (|sin theta|) the third angle is recovered from R
#: itself, so that euler_to_rot(rot_to_euler(R)) == R even near gimbal lock.
_NEAR_LOCK = 1e-4
#: Below this the first angle is undetermined (gimbal lock) and set to 0.
_AT_LOCK = 1e-12


class _Seq(NamedTuple):
    i: int  # first (and, if symmetric, third) axis
    j: int  # middle axis
    k: int  # third axis
    m: int  # the axis not in {i, j}
    s: float  # e_i x e_j = s e_m
    symmetric: bool


def _make(seq: str) -> _Seq:
    i, j, k = ("XYZ".index(c) for c in seq)
    m = 3 - i - j
    return _Seq(i, j, k, m, 1.0 if (j - i) % 3 == 1 else -1.0, i == k)


_SEQS = {seq: _make(seq) for seq in EULER_SETS}


def _seq(seq) -> _Seq:
    try:
        return _SEQS[seq]
    except (KeyError, TypeError):
        raise ConfigError(
            f"unknown Euler set {seq!r}; valid intrinsic sets are {', '.join(EULER_SETS)}"
        ) from None


def _angles(angles) -> tuple[float, float, float]:
    return tuple(vec(angles, 3, "Euler angles").tolist())


def _axis_quat(axis: int, angle: float) -> list[float]:
    q = [math.cos(0.5 * angle), 0.0, 0.0, 0.0]
    q[axis + 1] = math.sin(0.5 * angle)
    return q


def _qmul(p, q) -> tuple[float, float, float, float]:
    w1, x1, y1, z1 = p
    w2, x2, y2, z2 = q
    return (
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    )


def euler_to_rot(angles, seq: str = "XYZ") -> np.ndarray:
    """Rotation matrix of intrinsic Euler `angles` (a, b, c) [rad]: R_i(a) R_j(b) R_k(c), (3, 3).

    For XYZ this is eq. 2.6. Computed as the product of the three axis
    quaternions (scalar arithmetic, one array allocation); equal to the
    matrix product to ~1e-15.
    """
    q = _seq(seq)
    a, b, c = _angles(angles)
    w, x, y, z = _qmul(_qmul(_axis_quat(q.i, a), _axis_quat(q.j, b)), _axis_quat(q.k, c))
    return np.array(
        [
            [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)],
            [2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)],
            [2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)],
        ]
    )


def rot_to_euler(R, seq: str = "XYZ", check: bool = True) -> np.ndarray:
    """Intrinsic Euler angles (a, b, c) [rad] of rotation `R` for set `seq`, (3,).

    check=False skips the orthonormality check, for rotations that come
    straight from Pinocchio or MuJoCo in a hot loop (a NaN then gives NaN).

    Closed form; for XYZ it is eq. 2.7 literally:
    ``phi = atan2(-r23, r33)``, ``theta = atan2(r13, sqrt(r11^2 + r12^2))``,
    ``psi = atan2(-r12, r11)``. At gimbal lock the first angle is set to 0 and
    the third carries the whole rotation about the locked axis.
    """
    q = _seq(seq)
    R = check_rot(R) if check else np.asarray(R, dtype=float)
    r = R.tolist()
    i, j, k, m, s = q.i, q.j, q.k, q.m, q.s
    if not q.symmetric:
        lock = math.hypot(r[i][i], r[i][j])  # |cos b|
        b = math.atan2(s * r[i][k], lock)
        a = math.atan2(-s * r[j][k], r[k][k]) if lock > _AT_LOCK else 0.0
        c = math.atan2(-s * r[i][j], r[i][i])
    else:
        lock = math.hypot(r[i][j], r[i][m])  # |sin b|
        b = math.atan2(lock, r[i][i])
        a = math.atan2(r[j][i], -s * r[m][i]) if lock > _AT_LOCK else 0.0
        c = math.atan2(r[i][j], s * r[i][m])
    if lock < _NEAR_LOCK:
        # R_k(c) = (R_i(a) R_j(b))^T R, read c from its entries.
        Rk = (ROT_AXIS[i](a) @ ROT_AXIS[j](b)).T @ R
        u, v = (k + 1) % 3, (k + 2) % 3
        c = math.atan2(Rk[v, u], Rk[u, u])
    return np.array([a, b, c])


def euler_rate_matrix(angles, seq: str = "XYZ") -> np.ndarray:
    """E_R of eq. 2.10: ``w_world = E_R(angles) @ angles_dot``, (3, 3).

    Columns: the three rotation axes in the world frame,
    ``[e_i, R_i(a) e_j, R_i(a) R_j(b) e_k]``. For XYZ:
    ``[[1, 0, s(th)], [0, c(phi), -s(phi) c(th)], [0, s(phi), c(phi) c(th)]]``.
    """
    q = _seq(seq)
    a, b, _ = _angles(angles)
    ca, sa, cb, sb = math.cos(a), math.sin(a), math.cos(b), math.sin(b)
    i, j, m, s = q.i, q.j, q.m, q.s
    E = np.zeros((3, 3))
    E[i, 0] = 1.0
    E[j, 1] = ca
    E[m, 1] = s * sa
    if not q.symmetric:  # k == m
        E[i, 2] = s * sb
        E[j, 2] = -s * cb * sa
        E[m, 2] = cb * ca
    else:  # k == i
        E[i, 2] = cb
        E[j, 2] = sb * sa
        E[m, 2] = -s * sb * ca
    return E


def euler_rate_matrix_dot(angles, angles_dot, seq: str = "XYZ") -> np.ndarray:
    """Time derivative dE_R/dt at `angles` moving with rates `angles_dot` [rad/s], (3, 3).

    Needed for ``E_dot`` in the analytic-Jacobian terms of eqs. 3.5, 3.11, 3.13.
    """
    q = _seq(seq)
    a, b, _ = _angles(angles)
    ad, bd, _ = vec(angles_dot, 3, "Euler angle rates").tolist()
    ca, sa, cb, sb = math.cos(a), math.sin(a), math.cos(b), math.sin(b)
    i, j, m, s = q.i, q.j, q.m, q.s
    Ed = np.zeros((3, 3))
    Ed[j, 1] = -sa * ad
    Ed[m, 1] = s * ca * ad
    if not q.symmetric:
        Ed[i, 2] = s * cb * bd
        Ed[j, 2] = -s * (cb * ca * ad - sb * sa * bd)
        Ed[m, 2] = -(sb * ca * bd + cb * sa * ad)
    else:
        Ed[i, 2] = -sb * bd
        Ed[j, 2] = cb * sa * bd + sb * ca * ad
        Ed[m, 2] = -s * (cb * ca * bd - sb * sa * ad)
    return Ed


def euler_singularity_measure(angles, seq: str = "XYZ") -> float:
    """|det E_R| in [0, 1]: |cos b| (asymmetric sets) or |sin b| (symmetric); 0 at gimbal lock."""
    q = _seq(seq)
    b = _angles(angles)[1]
    return abs(math.sin(b)) if q.symmetric else abs(math.cos(b))


def is_euler_singular(angles, seq: str = "XYZ", tol: float = SINGULAR_TOL) -> bool:
    """True when `euler_singularity_measure` is below `tol` (E_R not safely invertible)."""
    return euler_singularity_measure(angles, seq) < tol


def euler_rate_matrix_inv(angles, seq: str = "XYZ", tol: float = SINGULAR_TOL) -> np.ndarray:
    """Inverse of E_R (``angles_dot = E_R^-1 w``), (3, 3); SingularityError at gimbal lock.

    Closed form (adjugate / det); raises when |det E_R| < `tol`.
    """
    E = euler_rate_matrix(angles, seq)
    (a, b, c), (d, e, f), (g, h, k) = E.tolist()
    c0, c1, c2 = e * k - f * h, f * g - d * k, d * h - e * g
    det = a * c0 + b * c1 + c * c2
    if abs(det) < tol:
        raise SingularityError(
            f"Euler set {seq} is at gimbal lock for angles {np.asarray(angles, dtype=float)} rad "
            f"(|det E_R| = {abs(det):.3g} < {tol:g}); choose another set with best_euler_set(R)"
        )
    r = 1.0 / det
    return np.array(
        [
            [c0 * r, (c * h - b * k) * r, (b * f - c * e) * r],
            [c1 * r, (a * k - c * g) * r, (c * d - a * f) * r],
            [c2 * r, (b * g - a * h) * r, (a * e - b * d) * r],
        ]
    )


def best_euler_set(R, candidates=EULER_SETS) -> str:
    """The set in `candidates` farthest from its gimbal lock at orientation `R` (thesis 2.1.1.1, [34]).

    Farthest means largest `euler_singularity_measure`, read directly from R
    (|cos b| = hypot(r_ii, r_ij), |sin b| = hypot(r_ij, r_im)); ties go to the
    earliest candidate.
    """
    r = check_rot(R).tolist()
    cands = (candidates,) if isinstance(candidates, str) else tuple(candidates)
    if not cands:
        raise ConfigError(f"candidates must name at least one Euler set from {', '.join(EULER_SETS)}")
    best, best_measure = None, -1.0
    for seq in cands:
        q = _seq(seq)
        ri = r[q.i]
        mu = math.hypot(ri[q.j], ri[q.m]) if q.symmetric else math.hypot(ri[q.i], ri[q.j])
        if mu > best_measure:
            best, best_measure = seq, mu
    return best


def euler_error(R_d, R, seq: str = "XYZ") -> np.ndarray:
    """Euler-angle error ``rot_to_euler(R_d) - rot_to_euler(R)`` wrapped to (-pi, pi], (3,) [rad].

    The orientation error as the thesis plots it (Figs. 4.6, 4.11, XYZ set).
    """
    e = rot_to_euler(check_rot(R_d, "desired rotation R_d"), seq) - rot_to_euler(R, seq)
    return wrap_angle(e)


def rate_map(x, seq: str = "XYZ") -> np.ndarray:
    """E(x_e) of eq. 2.13: block diag(E_P = I3, E_R), (6, 6); `x` = (p [m], Euler angles [rad]).

    Maps ``x_dot = (p_dot, angles_dot)`` to the twist ``(v, w)`` in the world frame (eq. 2.14).
    """
    x = vec(x, 6, "pose vector x (p, euler angles)")
    E = np.zeros((6, 6))
    E[0, 0] = E[1, 1] = E[2, 2] = 1.0
    E[3:, 3:] = euler_rate_matrix(x[3:], seq)
    return E


def rate_map_inv(x, seq: str = "XYZ", tol: float = SINGULAR_TOL) -> np.ndarray:
    """Inverse of `rate_map` (twist -> x_dot), (6, 6); SingularityError at gimbal lock."""
    x = vec(x, 6, "pose vector x (p, euler angles)")
    E = np.zeros((6, 6))
    E[0, 0] = E[1, 1] = E[2, 2] = 1.0
    E[3:, 3:] = euler_rate_matrix_inv(x[3:], seq, tol)
    return E


def rate_map_dot(x, xd, seq: str = "XYZ") -> np.ndarray:
    """Time derivative of `rate_map` at `x` moving with `xd` = (p_dot, angles_dot), (6, 6)."""
    x = vec(x, 6, "pose vector x (p, euler angles)")
    xd = vec(xd, 6, "pose rate xd (p_dot, euler angle rates)")
    Ed = np.zeros((6, 6))
    Ed[3:, 3:] = euler_rate_matrix_dot(x[3:], xd[3:], seq)
    return Ed
