"""Where a moving compliance frame C comes from, and what its motion adds to the references.

A `MovingFrame` is a frame F in W at one instant: orientation R, origin p,
the origin's velocity v and acceleration a, angular velocity w and
acceleration wd (all in W). The task's references are made in a still frame
(the thesis's: C with W's axes); `carry` moves them with F from the instant
F0 (the contact switch) on. With xi the reference in F, fixed at F0,

    xi = R0^T (x0 - p0),   xi_dot = R0^T v0,   xi_ddot = R0^T a0,   r = R xi
    x_d = p + r
    v_d = v + w x r + R xi_dot
    a_d = a + wd x r + w x (w x r) + 2 w x (R xi_dot) + R xi_ddot

and the orientation reference turns with F: R_d = R R0^T R_d0, w_d = w, wd_d = wd
(docs/user-guide.md, "Moving compliance frame", derives these and what the laws add).

Two sources, one per cycle each:

* `WorkpieceFrame`: the frame rides on the work-piece, from robot 2's measured
  joint state (what a partner controller shares) through robot 2's forward
  kinematics and the grasp X_GP; the state reaches robot 1 `latency` cycles
  late (1: the state robot 2's controller measured the cycle before). The
  twist is J2 qd2 shifted to P; the acceleration is the difference of that
  twist through a first-order low-pass (`ACCEL_CUTOFF_HZ`). Our
  simplification: the grasp is rigid (the soft pad's deflection under the
  contact force is not modelled).
* `EstimatedFrame`: from robot 1's own sensing only. The surface normal is
  the direction of the measured force f (exerted on the surface) with its
  component along the tip's sliding direction t removed (friction acts along
  t; t is the tip velocity minus its part along the current normal
  estimate, so the surface's own motion along its normal is not taken for
  sliding):  n_raw = unit(f - (f . t_hat) t_hat). A first-order complementary
  filter on the sphere smooths it: each cycle C turns by the minimal rotation
  k d, d = n x n_raw (k = 1 - exp(-2 pi f_c T), f_c = `bandwidth_hz`), so its
  normal moves toward n_raw and C does not spin about the normal (which the
  force cannot see); C's angular velocity is that rotation per period passed
  through a second first-order low-pass of the same cut-off, its angular
  acceleration is taken as 0 and its origin stays at the contact point
  (named simplifications). With friction removed along t, a tilt of the
  normal toward t itself is not observable (f stays in the plane of n and t
  for any normal in that plane): a first-order filter keeps such an error
  where it is until the sliding direction turns (a rate-tracking filter,
  tried first, drifts along it). When |f| is below `min_force_n` (contact
  lost or weak) the estimate holds its last valid value with w = 0, and
  `held` says so.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from ..sensors.filters import LowPass
from ..spatial import exp3, skew

ACCEL_CUTOFF_HZ = 2.0  # Hz, low-pass of the differenced work-piece twist (the thesis's swing is 1/12 Hz) [our choice]
SLIDE_MIN_MPS = 1e-3  # m/s, below this sliding speed the friction direction is not removed [our choice]


@dataclass
class MovingFrame:
    """A frame in W at one instant: R (3, 3), p (3,) [m], v, a of its origin [m/s, m/s^2], w, wd [rad/s, rad/s^2]."""

    R: np.ndarray
    p: np.ndarray
    v: np.ndarray
    a: np.ndarray
    w: np.ndarray
    wd: np.ndarray
    held: bool = False

    @classmethod
    def still(cls, R, p) -> MovingFrame:
        z = np.zeros(3)
        return cls(np.array(R, float), np.array(p, float), z.copy(), z.copy(), z.copy(), z.copy())

    def copy(self) -> MovingFrame:
        return MovingFrame(self.R.copy(), self.p.copy(), self.v.copy(), self.a.copy(), self.w.copy(), self.wd.copy(), self.held)


def carry(F0: MovingFrame, F: MovingFrame, x0, v0, a0):
    """(x_d, v_d, a_d) of the point reference (x0, v0, a0), made in the still frame at F0, carried with F (module doc)."""
    xi = F0.R.T @ (np.asarray(x0, float) - F0.p)
    Rxi_d = F.R @ (F0.R.T @ v0)
    Rxi_dd = F.R @ (F0.R.T @ a0)
    r = F.R @ xi
    W = skew(F.w)
    wxr = W @ r
    x = F.p + r
    v = F.v + wxr + Rxi_d
    a = F.a + skew(F.wd) @ r + W @ wxr + 2.0 * (W @ Rxi_d) + Rxi_dd
    return x, v, a


def turn(F0: MovingFrame, F: MovingFrame, R0) -> np.ndarray:
    """The rotation R0 (made at F0) turned with F: R F0.R^T R0."""
    return F.R @ F0.R.T @ R0


class WorkpieceFrame:
    """The work-piece frame P from robot 2's shared joint state (module doc).

    `robot2`: the controller's model of robot 2 (its tip: the grip point); `X_GP` (4, 4): the work-piece
    frame in robot 2's grip frame; `latency` >= 1 cycles; `period_s` the control period.
    """

    def __init__(self, robot2, X_GP, period_s: float, latency: int = 1):
        if int(latency) != latency or latency < 1:
            raise ConfigError(f"work-piece frame latency = {latency!r} is invalid; valid: a whole number of cycles >= 1")
        self.robot2 = robot2
        self.X_GP = np.array(X_GP, dtype=float)
        self.T = float(period_s)
        self._queue = deque(maxlen=int(latency))
        self._accel = LowPass(self.T, ACCEL_CUTOFF_HZ, 6)
        self._twist_prev = None

    def reset(self) -> None:
        self._queue.clear()
        self._accel.reset()
        self._twist_prev = None

    def update(self, q2, qd2) -> MovingFrame:
        """Push robot 2's state measured this cycle; return the frame from the state `latency` cycles old."""
        self._queue.append((np.array(q2, float), np.array(qd2, float)))
        q, qd = self._queue[0]
        X_WG = self.robot2.fkine(q, "tip")
        X = X_WG @ self.X_GP
        tw = self.robot2.jacob0(q, "tip") @ qd
        w = tw[3:]
        v = tw[:3] + skew(w) @ (X[:3, 3] - X_WG[:3, 3])  # the twist's linear part moved from G to P
        twist = np.concatenate([v, w])
        d = np.zeros(6) if self._twist_prev is None else (twist - self._twist_prev) / self.T
        self._twist_prev = twist
        acc = self._accel.step(d)
        return MovingFrame(X[:3, :3].copy(), X[:3, 3].copy(), v, acc[:3].copy(), w.copy(), acc[3:].copy())


class EstimatedFrame:
    """The surface frame estimated from robot 1's force and motion (module doc).

    `start(R, p)` at contact (C's orientation then, y_C the force axis into the surface; the contact point),
    then `update(f, v_tip)` once per cycle with the measured force exerted on the surface (3,) [N] and the
    tip's velocity (3,) [m/s] in W.
    """

    def __init__(self, period_s: float, bandwidth_hz: float = 0.25, min_force_n: float = 5.0):
        self.T = float(period_s)
        if not (0.0 < bandwidth_hz < 0.1 / self.T):
            raise ConfigError(f"estimated-frame bandwidth_hz = {bandwidth_hz!r} is invalid; valid: in (0, {0.1 / self.T:g}) Hz")
        if not (min_force_n > 0.0):
            raise ConfigError(f"estimated-frame min_force_n = {min_force_n!r} is invalid; valid: a force > 0 N")
        self.k = 1.0 - math.exp(-2.0 * math.pi * bandwidth_hz * self.T)
        self.min_force_n = float(min_force_n)
        self.frame = None

    def start(self, R, p) -> MovingFrame:
        self.frame = MovingFrame.still(R, p)
        return self.frame.copy()

    def normal_measurement(self, f, v_tip, n):
        """unit(f - (f . t_hat) t_hat), t the tip velocity's part normal to n; None when |f| < min_force_n."""
        f = np.asarray(f, float)
        if not (np.linalg.norm(f) >= self.min_force_n):  # also NaN
            return None
        t = np.asarray(v_tip, float) - (v_tip @ n) * n
        s = np.linalg.norm(t)
        if s > SLIDE_MIN_MPS:
            t /= s
            f = f - (f @ t) * t
        return f / np.linalg.norm(f)

    def update(self, f, v_tip) -> MovingFrame:
        F = self.frame
        n_raw = self.normal_measurement(f, v_tip, F.R[:, 1])
        if n_raw is None:  # hold the last valid frame, still
            F.w[:] = 0.0
            F.held = True
            return F.copy()
        d = self.k * (skew(F.R[:, 1]) @ n_raw)  # the minimal rotation taking the normal part of the way to n_raw
        F.R = _orthonormal(exp3(d) @ F.R)
        F.w += self.k * (d / self.T - F.w)  # its rate, low-passed
        F.held = False
        return F.copy()


def _orthonormal(R) -> np.ndarray:
    """R re-orthonormalised (drift of the repeated products), y kept exact."""
    y = R[:, 1] / np.linalg.norm(R[:, 1])
    x = R[:, 0] - (R[:, 0] @ y) * y
    x /= np.linalg.norm(x)
    return np.column_stack([x, y, skew(x) @ y])
