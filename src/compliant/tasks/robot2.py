"""Robot 2's motion in task 2 (thesis 4.3.2): the plate turns about the world x axis.

Robot 2 is purely motion controlled. Its gripper pose follows a rotation by
theta(t) = A sin(2 pi t / P) about an axis parallel to x_W through a pivot
`pivot_distance_m` below the work point (our choice: the thesis gives the
amplitude, 3.5 deg, and period, 12 s, for two periods, and the resulting
~60 mm travel of robot 1's tip along y; a pivot 0.49 m below the work point
gives 2 * 0.49 m * sin(3.5 deg) = 60 mm).

The joint reference is a cubic spline through closed-form IK samples every
`IK_DT_S` (`compliant.trajectory.to_joint_space`), clamped to rest at both
ends: the sine's start and end velocity (A 2 pi / P) is reached within the
first knot interval instead of as a step.
"""

from __future__ import annotations

import math

import numpy as np

from ..trajectory.task_to_joint import to_joint_space

IK_DT_S = 0.05


def rot_x(theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


class PlateRotation:
    """Pose trajectory of robot 2's tip: X(t) = Rot_x(theta(t)) about `pivot`, applied to X0.

    sample(t) -> (X (4, 4), twist (6,), accel (6,)) in W, linear first.
    """

    def __init__(self, X0, pivot, amplitude_rad: float, period_s: float, periods: float, axis=None):
        """axis (3,): the turn's axis direction in W (a scenario's robot2.swing_axis); None: x of W (the thesis)."""
        self.axis = None if axis is None else np.asarray(axis, float) / np.linalg.norm(axis)
        self.X0 = np.array(X0, dtype=float)
        self.pivot = np.array(pivot, dtype=float)
        self.A = float(amplitude_rad)
        self.w = 2.0 * math.pi / float(period_s)
        self.duration = float(periods) * float(period_s)

    def angle(self, t: float) -> tuple[float, float, float]:
        t = min(max(t, 0.0), self.duration)
        s, c = math.sin(self.w * t), math.cos(self.w * t)
        return self.A * s, self.A * self.w * c, -self.A * self.w * self.w * s

    def sample(self, t: float):
        th, thd, thdd = self.angle(t)
        if self.axis is not None:
            return self._sample_about(self.axis, th, thd, thdd)
        R = rot_x(th)
        X = np.eye(4)
        X[:3, :3] = R @ self.X0[:3, :3]
        r = R @ (self.X0[:3, 3] - self.pivot)
        X[:3, 3] = self.pivot + r
        ex = np.array([1.0, 0.0, 0.0])
        w = thd * ex
        v = np.cross(w, r)
        alpha = thdd * ex
        a = np.cross(alpha, r) + np.cross(w, v)
        return X, np.concatenate([v, w]), np.concatenate([a, alpha])


    def _sample_about(self, e, th, thd, thdd):
        """The same turn about the unit axis e through the pivot (Rodrigues)."""
        K = np.array([[0.0, -e[2], e[1]], [e[2], 0.0, -e[0]], [-e[1], e[0], 0.0]])
        R = np.eye(3) + math.sin(th) * K + (1.0 - math.cos(th)) * (K @ K)
        X = np.eye(4)
        X[:3, :3] = R @ self.X0[:3, :3]
        r = R @ (self.X0[:3, 3] - self.pivot)
        X[:3, 3] = self.pivot + r
        w, alpha = thd * e, thdd * e
        v = np.cross(w, r)
        a = np.cross(alpha, r) + np.cross(w, v)
        return X, np.concatenate([v, w]), np.concatenate([a, alpha])


def joint_reference(robot2, X0_tip, pivot, amplitude_rad: float, period_s: float, periods: float, q_home, axis=None):
    """Joint-space spline for robot 2 following `PlateRotation` (about `axis`, default x of W), or None when it does not move."""
    if amplitude_rad == 0.0 or periods == 0.0:
        return None
    motion = PlateRotation(X0_tip, pivot, amplitude_rad, period_s, periods, axis)
    return to_joint_space(motion, robot2, q_home, IK_DT_S)
