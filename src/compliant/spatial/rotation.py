"""Rotation matrices, skew matrices, angle-axis and the SO(3) exp/log maps.

Thesis section 2.1.1 (eqs. 2.5, 2.9). Angles in rad. A rotation matrix
``R = R_AB`` maps coordinates in frame B to coordinates in frame A
(``r_A = R_AB r_B``). Angular velocities ``w`` are expressed in the reference
(world/base) frame: ``R_dot R^T = skew(w)``.

Errata applied: eq. 2.9 is printed transposed; here ``skew(w) @ r == w x r``
(thesis-errata.md).
"""

from __future__ import annotations

import math

import numpy as np

from .._check import mat, vec
from ..errors import ShapeError

#: Largest accepted ``max|R R^T - I|`` for a matrix to count as a rotation.
ORTHO_TOL = 1e-6

#: Below this angle [rad] exp/log use Taylor series instead of sin(t)/t.
_SMALL_ANGLE = 1e-6


def rotx(a: float) -> np.ndarray:
    """Elementary rotation about x by `a` [rad], (3, 3)."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def roty(a: float) -> np.ndarray:
    """Elementary rotation about y by `a` [rad], (3, 3)."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rotz(a: float) -> np.ndarray:
    """Elementary rotation about z by `a` [rad], (3, 3)."""
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


ROT_AXIS = (rotx, roty, rotz)


def skew(v) -> np.ndarray:
    """Skew-symmetric matrix [v]x with ``skew(v) @ r == cross(v, r)``, (3, 3).

    This is the angular velocity tensor ``R_dot R^T = skew(w)`` of eq. 2.9
    with the erratum applied (the thesis prints the transpose).
    """
    x, y, z = vec(v, 3, "skew vector v").tolist()
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def unskew(S, tol: float = 1e-9) -> np.ndarray:
    """Vector `v` with ``skew(v) == S``, (3,); `S` must be skew-symmetric within `tol`."""
    S = mat(S, (3, 3), "skew matrix S")
    asym = float(np.max(np.abs(S + S.T)))
    if asym > tol * max(1.0, float(np.max(np.abs(S)))):
        raise ShapeError(f"skew matrix S must be skew-symmetric: max|S + S^T| = {asym:.3g} > {tol:g}")
    return np.array([S[2, 1] - S[1, 2], S[0, 2] - S[2, 0], S[1, 0] - S[0, 1]]) * 0.5


def check_rot(R, name: str = "rotation matrix R", tol: float = ORTHO_TOL) -> np.ndarray:
    """Return `R` as a float (3, 3) array if it is a proper rotation, else ShapeError.

    Proper means ``max|R R^T - I| <= tol`` and ``det R > 0``; the message gives
    the residual so a caller can tell a typo from accumulated round-off.
    """
    R = mat(R, (3, 3), name)
    (a, b, c), (d, e, f), (g, h, i) = R.tolist()
    # max|R R^T - I| from the six distinct entries of the symmetric R R^T
    res = max(
        abs(a * a + b * b + c * c - 1.0),
        abs(d * d + e * e + f * f - 1.0),
        abs(g * g + h * h + i * i - 1.0),
        abs(a * d + b * e + c * f),
        abs(a * g + b * h + c * i),
        abs(d * g + e * h + f * i),
    )
    if res > tol:
        raise ShapeError(
            f"{name} must be orthonormal: orthogonality residual max|R R^T - I| = {res:.3g} > {tol:g}"
        )
    if a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g) < 0.0:
        raise ShapeError(f"{name} must be a proper rotation (det R = +1), got a reflection (det R = -1)")
    return R


def wrap_angle(a):
    """Wrap angle(s) [rad] to (-pi, pi]; works on floats and arrays."""
    w = math.pi - np.mod(math.pi - np.asarray(a, dtype=float), 2.0 * math.pi)
    return float(w) if np.ndim(w) == 0 else w


def exp3(w) -> np.ndarray:
    """Rotation matrix of the rotation vector `w` = angle * unit axis [rad] (Rodrigues), (3, 3)."""
    x, y, z = vec(w, 3, "rotation vector w").tolist()
    t2 = x * x + y * y + z * z
    if t2 < _SMALL_ANGLE**2:
        a, b = 1.0 - t2 / 6.0, 0.5 - t2 / 24.0
    else:
        t = math.sqrt(t2)
        a, b = math.sin(t) / t, (1.0 - math.cos(t)) / t2
    # R = I + a [w]x + b [w]x^2, [w]x^2 = w w^T - t2 I
    return np.array(
        [
            [1.0 - b * (y * y + z * z), b * x * y - a * z, b * x * z + a * y],
            [b * x * y + a * z, 1.0 - b * (x * x + z * z), b * y * z - a * x],
            [b * x * z - a * y, b * y * z + a * x, 1.0 - b * (x * x + y * y)],
        ]
    )


def axis_angle_to_rot(axis, angle: float) -> np.ndarray:
    """Rotation by `angle` [rad] about `axis` (any non-zero length, normalised here), (3, 3)."""
    u = vec(axis, 3, "axis")
    n = math.sqrt(float(u @ u))
    if n < 1e-12:
        raise ShapeError(f"axis must be a non-zero 3-vector, got {u}")
    angle = float(angle)
    if not math.isfinite(angle):
        raise ShapeError(f"angle must be finite, got {angle}")
    return exp3(u * (angle / n))


def _rot_to_quat_unchecked(R: np.ndarray) -> np.ndarray:
    """Shepperd's method on a validated rotation matrix; returns (w, x, y, z), w >= 0."""
    (r11, r12, r13), (r21, r22, r23), (r31, r32, r33) = R.tolist()
    tr = r11 + r22 + r33
    # Pick the largest of 4 w^2, 4 x^2, 4 y^2, 4 z^2 to divide by (Shepperd 1978).
    k = max((tr, 0), (r11, 1), (r22, 2), (r33, 3))[1]
    if k == 0:
        s = 2.0 * math.sqrt(1.0 + tr)
        q = (0.25 * s, (r32 - r23) / s, (r13 - r31) / s, (r21 - r12) / s)
    elif k == 1:
        s = 2.0 * math.sqrt(max(1.0 + r11 - r22 - r33, 0.0))
        q = ((r32 - r23) / s, 0.25 * s, (r12 + r21) / s, (r13 + r31) / s)
    elif k == 2:
        s = 2.0 * math.sqrt(max(1.0 - r11 + r22 - r33, 0.0))
        q = ((r13 - r31) / s, (r12 + r21) / s, 0.25 * s, (r23 + r32) / s)
    else:
        s = 2.0 * math.sqrt(max(1.0 - r11 - r22 + r33, 0.0))
        q = ((r21 - r12) / s, (r13 + r31) / s, (r23 + r32) / s, 0.25 * s)
    qa = np.array(q)
    if qa[0] < 0.0:
        qa = -qa
    return qa / math.sqrt(float(qa @ qa))


def log3(R) -> np.ndarray:
    """Rotation vector angle * axis of `R`, angle in [0, pi], (3,). Inverse of exp3.

    Computed through the quaternion (Shepperd), so it stays accurate at
    angle 0 and angle pi (at exactly pi the sign of the axis is arbitrary).
    """
    return _log3_unchecked(check_rot(R))


def _log3_unchecked(R: np.ndarray) -> np.ndarray:
    q = _rot_to_quat_unchecked(R)
    w = float(q[0])
    v = q[1:]
    n = math.sqrt(float(v @ v))
    if n < _SMALL_ANGLE:
        # angle = 2 atan2(n, w) ~ 2 n / w (1 - n^2 / (3 w^2)); w ~ 1 here
        return v * (2.0 / w * (1.0 - n * n / (3.0 * w * w)))
    return v * (2.0 * math.atan2(n, w) / n)


def rot_to_axis_angle(R) -> tuple[np.ndarray, float]:
    """(unit axis (3,), angle [rad] in [0, pi]) of `R`.

    At angle 0 the axis is undefined and returned as (1, 0, 0); at angle pi
    either sign of the axis is valid.
    """
    q = _rot_to_quat_unchecked(check_rot(R))
    v = q[1:]
    n = math.sqrt(float(v @ v))
    if n < 1e-15:
        return np.array([1.0, 0.0, 0.0]), 0.0
    return v / n, 2.0 * math.atan2(n, float(q[0]))


def orientation_error(R_d, R) -> np.ndarray:
    """Rotation error `log3(R_d R^T)` [rad], (3,), expressed in the world/base frame.

    It is the rotation vector that turns the actual orientation `R` into the
    desired `R_d` (both R_W*, world frame), so ``exp3(e) @ R == R_d``; for
    small errors it is the angular displacement a proportional orientation
    gain acts on.
    """
    R_d = check_rot(R_d, "desired rotation R_d")
    R = check_rot(R, "rotation R")
    return _log3_unchecked(R_d @ R.T)
