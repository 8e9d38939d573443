"""Spatial math of thesis section 2.1: rotations, the 12 Euler sets and their
rate maps, angle-axis, unit quaternions, homogeneous and Plücker transforms.

Conventions: SI units, angles in rad; twists (v, w) and wrenches (f, n) are
linear first; Euler sets are intrinsic (``"XYZ"``: R = Rx Ry Rz, eq. 2.6);
quaternions are (w, x, y, z); angular velocities are in the reference frame,
``R_dot R^T = skew(w)`` (eq. 2.9 with its erratum).

Submodules: `rotation`, `euler`, `quaternion`, `transforms`.
"""

from .euler import (
    EULER_SETS,
    SINGULAR_TOL,
    best_euler_set,
    euler_error,
    euler_rate_matrix,
    euler_rate_matrix_dot,
    euler_rate_matrix_inv,
    euler_singularity_measure,
    euler_to_rot,
    is_euler_singular,
    rate_map,
    rate_map_dot,
    rate_map_inv,
    rot_to_euler,
)
from .quaternion import QUAT_TOL, quat_conj, quat_mul, quat_slerp, quat_to_rot, rot_to_quat
from .rotation import (
    ORTHO_TOL,
    axis_angle_to_rot,
    check_rot,
    exp3,
    log3,
    orientation_error,
    rot_to_axis_angle,
    rotx,
    roty,
    rotz,
    skew,
    unskew,
    wrap_angle,
)
from .transforms import (
    check_transform,
    pos_of,
    rot_of,
    transform,
    transform_inv,
    transl,
    twist_transform,
    twist_transform_inv,
    wrench_transform,
    wrench_transform_inv,
)

__all__ = [
    "EULER_SETS", "SINGULAR_TOL", "ORTHO_TOL", "QUAT_TOL",
    "rotx", "roty", "rotz", "skew", "unskew", "check_rot", "wrap_angle",
    "exp3", "log3", "axis_angle_to_rot", "rot_to_axis_angle", "orientation_error",
    "euler_to_rot", "rot_to_euler", "euler_rate_matrix", "euler_rate_matrix_inv",
    "euler_rate_matrix_dot", "euler_singularity_measure", "is_euler_singular",
    "best_euler_set", "euler_error", "rate_map", "rate_map_inv", "rate_map_dot",
    "quat_to_rot", "rot_to_quat", "quat_mul", "quat_conj", "quat_slerp",
    "transform", "transform_inv", "transl", "rot_of", "pos_of", "check_transform",
    "wrench_transform", "wrench_transform_inv", "twist_transform", "twist_transform_inv",
]
