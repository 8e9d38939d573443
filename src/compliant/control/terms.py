"""Per-cycle model quantities of the controller's robot model, from one Pinocchio pass.

`ModelTerms.update(q, qd, f_e)` runs ``pin.computeAllTerms`` once (M, C qd + g,
g, joint Jacobians and the joint accelerations at qdd = 0), then reads the
tip frame's pose, geometric Jacobian J (LOCAL_WORLD_ALIGNED: linear rows
first, in W, at the tip origin) and the classical acceleration ``J_dot qd``
(eq. 2.38). It owns its own `pin.Data`, so it never disturbs `robot.data`.

Spring tool (eq. 2.27, corrected): with `spring_tool=True` the tip frame is
moved to ``d_e(f)`` along the flange z axis before the tip quantities are
read, where f = z_F . f_e[:3] is the axial force the tool transmits
(compressive when the tip pushes along its own axis). This changes the tip
frame of `robot.model`, as `Robot.set_tool_force` does everywhere.

`solve_J(b)` returns J^-1 b by LU (LAPACK dgesv, ~1 us); near a kinematic
singularity (smallest LU pivot below `sing_tol` times the largest, or an exactly
singular J) it falls back to the damped least-squares solution
``J^T (J J^T + lambda^2 I)^-1 b`` and sets `singular = True` for this cycle.
It is a guard, not a singularity-robust control scheme.

For a redundant arm (n > 6, J is 6 x n) `solve_J(b)` returns the dynamically
consistent generalized inverse (Khatib 1987) applied to b,
``J^+ b = M^-1 J^T (J M^-1 J^T)^-1 b``: Cholesky of M (upper triangle) and of
the 6 x 6 ``J M^-1 J^T``; near a singularity (smallest diagonal of that
Cholesky factor below `sing_tol` times the largest, or not positive definite)
the same damped least-squares fallback as above (`control.nullspace` says
why this inverse and what the laws add in its null space). For n = 6 the LU
path is unchanged.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
from scipy.linalg import blas, lapack

from ..errors import ConfigError

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_dgesv = lapack.dgesv
_dposv = lapack.dposv
_dpotrf = lapack.dpotrf
_dpotrs = lapack.dpotrs
_dsymv = blas.dsymv


def check_terms_options(robot, frame, spring_tool, sing_tol, dls_damping) -> bool:
    """Validate the options of `ModelTerms` (and its compiled twin); return whether the spring tool is on."""
    if frame not in robot.frame_ids:
        raise ConfigError(f"unknown frame {frame!r}; valid frames: {sorted(robot.frame_ids)}")
    tool = robot.tool
    has_spring = tool is not None and getattr(tool, "spring", False) and frame == "tip"
    if spring_tool is None:
        spring_tool = has_spring
    if spring_tool and not has_spring:
        raise ConfigError(f"spring_tool=True needs a spring tool on the 'tip' frame; {robot.name} has "
                          f"tool {getattr(tool, 'name', None)!r} and frame {frame!r}")
    if not (0 <= sing_tol < 1):
        raise ConfigError(f"sing_tol must be in [0, 1), got {sing_tol}")
    if not dls_damping > 0:
        raise ConfigError(f"dls_damping must be > 0 [m], got {dls_damping}")
    return bool(spring_tool)


class ModelTerms:
    """M, h = C qd + g, g, J, J_dot qd, pose and twist of one frame, updated once per cycle.

    Attributes after `update` (do not modify; they are overwritten next cycle):
      M (n, n) joint inertia [kg m^2] (upper triangle authoritative, see `M_times`)
      h (n,) C(q, qd) qd + g(q) [N m];  g (n,) gravity torques [N m]
      J (6, n) geometric Jacobian of the frame origin, in W
      Jdqd (6,) classical acceleration J_dot qd [m/s^2, rad/s^2], in W
      p (3,) [m], R (3, 3): pose of the frame in W;  V (6,) = J qd, twist in W
      q, qd: the joint state of this update; singular: last solve_J used the DLS fallback
    """

    def __init__(self, robot, frame: str = "tip", spring_tool: bool | None = None,
                 sing_tol: float = 1e-5, dls_damping: float = 1e-2):
        self.spring_tool = check_terms_options(robot, frame, spring_tool, sing_tol, dls_damping)
        self.robot = robot
        self.model = robot.model
        self.data = robot.model.createData()
        self.fid = robot.frame_ids[frame]
        self.frame = frame
        self.n = robot.n
        self.sing_tol = float(sing_tol)
        self._lam2 = float(dls_damping) ** 2
        self.singular = False
        self._redundant = self.n > 6
        self._R_flange = self.data.oMi[self.n].rotation  # a view: follows every computeAllTerms on self.data
        z6, zn = np.zeros(6), np.zeros(self.n)
        self.update(zn, zn, z6)

    def update(self, q, qd, f_e=None) -> ModelTerms:
        """Recompute every term at (q, qd); `f_e` (6,) sets the spring-tool length if enabled."""
        model, data = self.model, self.data
        pin.computeAllTerms(model, data, q, qd)
        if self.spring_tool and f_e is not None:
            z0, z1, z2 = self._R_flange[:, 2].tolist()  # flange z axis in W (a live view into data.oMi[n])
            f0, f1, f2 = f_e[0], f_e[1], f_e[2]
            f_ax = float(z0 * f0 + z1 * f1 + z2 * f2)
            L = self.robot.tool.length(f_ax)
            if L != self.robot.tool_length:
                self.robot.set_tool_length(L)
        oMf = pin.updateFramePlacement(model, data, self.fid)
        self.p = oMf.translation
        self.R = oMf.rotation
        self.J = J = pin.getFrameJacobian(model, data, self.fid, LWA)
        acc = pin.getFrameClassicalAcceleration(model, data, self.fid, LWA)
        self.Jdqd = acc.vector  # linear first
        self.M = data.M
        self.h = data.nle
        self.g = data.g
        self.q = q
        self.qd = qd
        self.V = J @ qd
        return self

    def M_times(self, y, add=None) -> np.ndarray:
        """M y (+ add) from the upper triangle of M (BLAS dsymv), (n,)."""
        if add is None:
            return _dsymv(1.0, self.M, y)
        return _dsymv(1.0, self.M, y, 1.0, add)

    def frame_pose(self, name: str) -> np.ndarray:
        """(4, 4) pose in W of a frame of the robot at the state of the last update."""
        if name not in self.robot.frame_ids:
            raise ConfigError(f"unknown frame {name!r}; valid frames: {sorted(self.robot.frame_ids)}")
        return pin.updateFramePlacement(self.model, self.data, self.robot.frame_ids[name]).homogeneous

    def solve_J(self, b) -> np.ndarray:
        """J^-1 b (6,), LU with a damped least-squares fallback near singularities; J^+ b (n,) for n > 6."""
        if self._redundant:
            return self._solve_redundant(b)
        lu, _, x, info = _dgesv(self.J, b)
        if info == 0:
            d = lu.diagonal().tolist()
            amin = min(abs(d[0]), abs(d[1]), abs(d[2]), abs(d[3]), abs(d[4]), abs(d[5])) if len(d) == 6 else \
                min(abs(v) for v in d)
            amax = max(abs(v) for v in d)
            if amin > self.sing_tol * amax:
                self.singular = False
                return x.ravel() if x.ndim > 1 else x
        self.singular = True
        J = self.J
        A = J @ J.T
        A[np.diag_indices_from(A)] += self._lam2
        _, y, info = _dposv(A, b)
        return J.T @ (y.ravel() if y.ndim > 1 else y)

    def _solve_redundant(self, b) -> np.ndarray:
        """M^-1 J^T (J M^-1 J^T)^-1 b (n,), the damped least-squares fallback near singularities."""
        J = self.J
        U, info = _dpotrf(self.M, lower=0, clean=1)  # M = U^T U, from the upper triangle
        if info == 0:
            X, info = _dpotrs(U, J.T, lower=0)  # M^-1 J^T (n, 6)
            A = J @ X  # J M^-1 J^T, the inverse task inertia (6, 6)
            UA, infoA = _dpotrf(A, lower=0, clean=1)
            d = np.abs(UA.diagonal())
            if infoA == 0 and d.min() > self.sing_tol * d.max():
                self.singular = False
                z, _ = _dpotrs(UA, b, lower=0)
                return X @ z
        self.singular = True
        A = J @ J.T
        A[np.diag_indices_from(A)] += self._lam2
        _, y, info = _dposv(A, b)
        return J.T @ y


class JointTerms:
    """The joint-space part of `ModelTerms` only: M, h = C qd + g, g (no frame quantities).

    For joint-space controllers (`JointComputedTorque`, `JointPID` with a
    compensation without the contact term): crba + nonLinearEffects +
    generalized gravity instead of computeAllTerms and the tip frame, about
    half the cost. `J` is None, so a compensation with ``contact=True``
    cannot use it.
    """

    J = None

    def __init__(self, robot):
        self.robot = robot
        self.model = robot.model
        self.data = robot.model.createData()
        self.n = robot.n
        z = np.zeros(self.n)
        self.update(z, z)

    def update(self, q, qd, f_e=None) -> JointTerms:
        model, data = self.model, self.data
        self.M = pin.crba(model, data, q)  # upper triangle authoritative, as ModelTerms.M
        self.h = pin.nonLinearEffects(model, data, q, qd)
        self.g = pin.computeGeneralizedGravity(model, data, q)
        self.q = q
        self.qd = qd
        return self

    def M_times(self, y, add=None) -> np.ndarray:
        """M y (+ add) from the upper triangle of M (BLAS dsymv), (n,)."""
        if add is None:
            return _dsymv(1.0, self.M, y)
        return _dsymv(1.0, self.M, y, 1.0, add)
