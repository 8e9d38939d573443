"""Task-space to joint-space conversion through inverse kinematics (thesis 3.1.2, Fig. 3.2).

`to_joint_space` samples a pose trajectory every `dt`, solves the inverse
geometric model near the previous solution (so the arm stays on one branch),
checks every sample against the joint ranges and the interpolating spline
against the joint speed limits, and returns the joint motion as a
`SplineTrajectory`. The robot is duck-typed: it needs

* ``robot.ikine(X, q_near=q) -> q (n,)`` raising `UnreachableError`, where X
  is the pose the trajectory gives (the "tip" frame in the robot's world
  frame for `compliant.robots.Robot`),
* ``robot.limits`` with ``lower``, ``upper`` [rad] and ``v_max`` [rad/s]
  (or ``v_nominal``, with ``speed="nominal"``).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ConfigError, UnreachableError
from .base import as_vector, check_duration
from .joint import check_in_range, limit_arrays
from .via import SplineTrajectory

#: End twists below this norm count as "at rest": the joint spline is then clamped at zero velocity.
REST_TOL = 1e-9


def to_joint_space(pose_traj, robot, q_start, dt: float, speed: str = "max") -> SplineTrajectory:
    """Joint-space spline following `pose_traj` through IK, sampled every `dt` [s] (or less).

    q_start: (n,) configuration used as ``q_near`` for the first sample.
    speed: "max" checks against ``limits.v_max``, "nominal" against
    ``limits.v_nominal``.

    Raises UnreachableError (with the time) when IK fails or a solution lies
    outside the joint ranges; ConfigError when the joint speed exceeds the
    limit (including a jump between IK branches), naming joint, time and speed.
    The returned spline has attributes ``times`` and ``points`` (the IK samples).
    """
    dt = check_duration(dt, "dt")
    keys = {"max": "v_max", "nominal": "v_nominal"}
    if speed not in keys:
        raise ConfigError(f"speed must be 'max' or 'nominal', got {speed!r}")
    q = as_vector(q_start, "q_start")
    n = q.shape[0]
    lim = limit_arrays(robot, n)
    v_lim = lim[keys[speed]]
    T = float(pose_traj.duration)
    if T <= 0.0:
        raise ConfigError(f"the pose trajectory must have a duration > 0 s, got {T:g}")
    m = max(int(math.ceil(T / dt - 1e-9)), 1)
    ts = np.linspace(0.0, T, m + 1)
    qs = np.empty((m + 1, n))
    for i, t in enumerate(ts):
        X = pose_traj.sample(t)[0]
        try:
            q = np.asarray(robot.ikine(X, q_near=q), dtype=float)
        except UnreachableError as e:
            raise UnreachableError(f"at t = {t:.4f} s of the pose trajectory: {e}") from e
        try:
            check_in_range(q, lim["lower"], lim["upper"], "IK solution")
        except UnreachableError as e:
            raise UnreachableError(f"at t = {t:.4f} s: {e}") from e
        qs[i] = q
    tw0 = pose_traj.sample(0.0)[1]
    tw1 = pose_traj.sample(T)[1]
    at_rest = np.linalg.norm(tw0) < REST_TOL and np.linalg.norm(tw1) < REST_TOL
    spline = SplineTrajectory(qs, ts, bc_type="clamped" if at_rest else "not-a-knot")
    if v_lim is not None:
        _check_speed(spline, qs, ts, v_lim)
    return spline


def _check_speed(spline: SplineTrajectory, qs, ts, v_lim):
    """Exact peak |qd| per segment of the spline against the limit; names the first violation."""
    ratio = spline.peak_velocity / v_lim
    if np.max(ratio) <= 1.0:
        return
    j = int(np.argmax(ratio))
    dq = np.abs(np.diff(qs[:, j])) / np.diff(ts)
    i = int(np.argmax(dq))
    raise ConfigError(
        f"joint {j + 1} (index {j}) would move at up to {spline.peak_velocity[j]:.4g} rad/s, above its "
        f"limit {v_lim[j]:.4g} rad/s (fastest between t = {ts[i]:.4f} and {ts[i + 1]:.4f} s, "
        f"{np.degrees(qs[i, j]):.2f} -> {np.degrees(qs[i + 1, j]):.2f} deg): lengthen the motion, "
        "or check for a jump between IK branches"
    )
