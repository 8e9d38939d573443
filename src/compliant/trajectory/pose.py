"""Pose trajectories: a position and an orientation trajectory run together.

``PoseTrajectory(position, orientation).sample(t) -> (X, twist, accel)``:

* ``X`` (4, 4): homogeneous pose ``X_AE`` of the moving frame E in the
  trajectory's frame A (base, inertial or tool frame; see `frames`),
* ``twist`` (6,): ``(p_dot, w)``, linear first: velocity of E's origin and
  angular velocity, both expressed in A [m/s, rad/s],
* ``accel`` (6,): ``(p_ddot, w_dot)``: classical acceleration of E's origin
  and angular acceleration, in A [m/s^2, rad/s^2].

This matches the Jacobian convention of the package (linear rows first,
expressed in W, reference point at the frame origin), so ``twist = J qd`` and
``accel = J qdd + J_dot qd``. Each part holds its end values after its own
duration; ``duration`` is the longer of the two (synchronise them, thesis
3.1.2, by giving both the same duration).
"""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError
from ..spatial import check_transform
from .base import Trajectory


class PoseTrajectory(Trajectory):
    """Position (3-vector trajectory) plus orientation (anything with ``sample_rot``)."""

    def __init__(self, position, orientation):
        if getattr(position, "dim", None) != 3:
            raise ConfigError(
                f"position must be a 3-dimensional trajectory, got {type(position).__name__} "
                f"with dim {getattr(position, 'dim', None)}"
            )
        if not hasattr(orientation, "sample_rot"):
            raise ConfigError(
                f"orientation must provide sample_rot(t) -> (R, w, wd) (OrientationSlerp, "
                f"EulerInterp, FixedOrientation), got {type(orientation).__name__}"
            )
        self.position, self.orientation = position, orientation
        self.duration = max(position.duration, orientation.duration)

    def sample(self, t):
        """``(X (4, 4), twist (6,), accel (6,))`` at time `t` [s] (module doc)."""
        p, v, a = self.position.sample(t)
        R, w, wd = self.orientation.sample_rot(t)
        X = np.eye(4)
        X[:3, :3] = R
        X[:3, 3] = p
        return X, np.concatenate([v, w]), np.concatenate([a, wd])

    def reseed(self, X, twist=None, accel=None, t0: float = 0.0, t_blend: float | None = None):
        """Re-seed both parts from a measured pose state (see `base` and the orientation classes).

        Both parts blend over `t_blend`, by default the pose's remaining time
        ``duration - t0`` (so a fixed orientation also gets a blend time).
        """
        X = check_transform(X, "re-seed pose X")
        if t_blend is None:
            t_blend = self.duration - float(t0)
            if t_blend <= 0.0:
                raise ConfigError(f"t0 = {t0:g} s is at or after the end (duration "
                                  f"{self.duration:g} s): give t_blend > 0")
        if not hasattr(self.orientation, "reseed_rot"):
            raise ConfigError(f"{type(self.orientation).__name__} cannot be re-seeded from a rotation")
        tw = np.zeros(6) if twist is None else np.asarray(twist, dtype=float)
        ac = np.zeros(6) if accel is None else np.asarray(accel, dtype=float)
        if tw.shape != (6,) or ac.shape != (6,):
            raise ConfigError(f"twist and accel must have shape (6,), got {tw.shape} and {ac.shape}")
        pos = self.position.reseed(X[:3, 3], tw[:3], ac[:3], t0, t_blend)
        rot = self.orientation.reseed_rot(X[:3, :3], tw[3:], ac[3:], t0, t_blend)
        return PoseTrajectory(pos, rot)
