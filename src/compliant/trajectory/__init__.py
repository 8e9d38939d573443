"""Trajectory generation (thesis 3.1): references for every controller.

Contract: every trajectory has ``duration`` [s] and ``sample(t)``; vector
trajectories return ``(p, v, a)`` as (k,) float arrays (k = ``dim``, also
for one axis), rotation-valued ones ``(R, w, wd)`` (and ``sample_rot``),
pose trajectories ``(X (4, 4), twist (6,), accel (6,))``, linear first.
Outside ``[0, duration]`` the end values are held. ``reseed`` continues a
trajectory from a measured state (semantics in `compliant.trajectory.base`).

Modules: `polynomial` (Cubic, Quintic, Trapezoid, minimum time), `joint`
(JointTrajectory), `via` (LinearParabolicBlend, SplineTrajectory),
`cartesian` (Line), `circle` (CircleArc), `orientation` (OrientationSlerp,
EulerInterp, FixedOrientation), `pose` (PoseTrajectory), `frames`
(transformed), `task_to_joint` (to_joint_space), `force` (ConstantForce,
RampForce, SmoothForce), `sequence` (Sequence), `base` (contract, Hold,
Reseeded), `surface` (Plane, Cylinder, Sphere: work-piece surfaces charted by
(u, v) with the compliance frame on them), `surface_path` (SurfaceCircle,
SurfaceLine, SurfacePolyline, SurfaceSpline, SurfaceTrajectory).
"""

from .base import Hold, Reseeded, Trajectory, VectorTrajectory
from .cartesian import Line
from .circle import CircleArc, full_circle, plane_axes
from .force import ConstantForce, RampForce, SmoothForce
from .frames import transformed
from .joint import JointTrajectory, check_in_range, limit_arrays
from .orientation import EulerInterp, FixedOrientation, OrientationSlerp, right_jacobian
from .polynomial import (
                         QUINTIC_PEAK_ACCELERATION,
                         QUINTIC_PEAK_VELOCITY,
                         Cubic,
                         Quintic,
                         Trapezoid,
                         min_time_quintic,
                         trapezoid,
)
from .pose import PoseTrajectory
from .sequence import Sequence
from .surface import Cylinder, Plane, Sphere, Surface
from .surface_path import (
    SurfaceCircle,
    SurfaceLine,
    SurfacePolyline,
    SurfaceSample,
    SurfaceSpline,
    SurfaceTrajectory,
)
from .task_to_joint import to_joint_space
from .via import LinearParabolicBlend, SplineTrajectory

__all__ = [
    "Trajectory", "VectorTrajectory", "Hold", "Reseeded",
    "Cubic", "Quintic", "Trapezoid", "min_time_quintic", "trapezoid",
    "QUINTIC_PEAK_VELOCITY", "QUINTIC_PEAK_ACCELERATION",
    "JointTrajectory", "limit_arrays", "check_in_range",
    "LinearParabolicBlend", "SplineTrajectory",
    "Line", "CircleArc", "full_circle", "plane_axes",
    "OrientationSlerp", "EulerInterp", "FixedOrientation", "right_jacobian",
    "PoseTrajectory", "transformed", "to_joint_space",
    "ConstantForce", "RampForce", "SmoothForce", "Sequence",
    "Surface", "Plane", "Cylinder", "Sphere",
    "SurfaceCircle", "SurfaceLine", "SurfacePolyline", "SurfaceSpline", "SurfaceTrajectory", "SurfaceSample",
]
