"""Unit quaternions, scalar first: ``q = (w, x, y, z)`` = (cos(t/2), sin(t/2) * axis).

Thesis section 2.1.1.1 mentions them as the singularity-free alternative to
Euler angles. `quat_mul` is the Hamilton product, so
``quat_to_rot(quat_mul(q1, q2)) == quat_to_rot(q1) @ quat_to_rot(q2)``.
`rot_to_quat` returns the representative with ``w >= 0``.
"""

from __future__ import annotations

import math

import numpy as np

from .._check import vec
from ..errors import ShapeError
from .rotation import _rot_to_quat_unchecked, check_rot

#: Largest accepted | |q| - 1 | for a unit quaternion (it is renormalised inside).
QUAT_TOL = 1e-6


def _unit(q, name: str) -> np.ndarray:
    q = vec(q, 4, name)
    n = math.sqrt(float(q @ q))
    if abs(n - 1.0) > QUAT_TOL:
        raise ShapeError(f"{name} must be a unit quaternion (w, x, y, z): |q| = {n:.9g}, tolerance {QUAT_TOL:g}")
    return q / n


def quat_to_rot(q) -> np.ndarray:
    """Rotation matrix (3, 3) of the unit quaternion `q` = (w, x, y, z)."""
    w, x, y, z = _unit(q, "quaternion q").tolist()
    return np.array(
        [
            [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)],
            [2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)],
            [2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)],
        ]
    )


def rot_to_quat(R) -> np.ndarray:
    """Unit quaternion (w, x, y, z), w >= 0, of rotation `R` (Shepperd's method), (4,).

    Accurate for every angle including 0 and pi (divides by the largest of
    the four components). At angle pi (w = 0) both signs are valid.
    """
    return _rot_to_quat_unchecked(check_rot(R))


def quat_mul(q1, q2) -> np.ndarray:
    """Hamilton product q1 * q2 (rotate by q2, then by q1 in the fixed frame), (4,)."""
    w1, x1, y1, z1 = vec(q1, 4, "quaternion q1").tolist()
    w2, x2, y2, z2 = vec(q2, 4, "quaternion q2").tolist()
    return np.array(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ]
    )


def quat_conj(q) -> np.ndarray:
    """Conjugate (w, -x, -y, -z), (4,); the inverse rotation for a unit quaternion."""
    w, x, y, z = vec(q, 4, "quaternion q").tolist()
    return np.array([w, -x, -y, -z])


def quat_slerp(q0, q1, s: float) -> np.ndarray:
    """Spherical linear interpolation from `q0` (s = 0) to `q1` (s = 1), (4,).

    Takes the shorter arc (q1 is negated when q0 . q1 < 0), so the rotation
    angle from q0 grows at a constant rate s * angle(q0^-1 q1). `s` outside
    [0, 1] extrapolates along the same geodesic.
    """
    q0 = _unit(q0, "quaternion q0")
    q1 = _unit(q1, "quaternion q1")
    s = float(s)
    if not math.isfinite(s):
        raise ShapeError(f"slerp parameter s must be finite, got {s}")
    if float(q0 @ q1) < 0.0:
        q1 = -q1
    # half-angle between them, accurate also when they are nearly equal
    d, p = q1 - q0, q1 + q0
    half = 2.0 * math.atan2(math.sqrt(float(d @ d)), math.sqrt(float(p @ p)))
    if half < 1e-9:
        q = q0 + s * d
    else:
        sh = math.sin(half)
        q = (math.sin((1.0 - s) * half) / sh) * q0 + (math.sin(s * half) / sh) * q1
    return q / math.sqrt(float(q @ q))
