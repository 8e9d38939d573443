"""Pose errors and the compliance frame C.

Pose error (6,), in W, linear first: ``e = (p_d - p, e_o)``. Two orientation
errors are offered:

* ``"euler"`` (the thesis, eqs. 3.5, 3.11, 3.13): ``e_o = E_R(phi) (phi_d - phi)``
  with ``phi`` the Euler angles of the set in use (XYZ by default, wrapped
  to [-pi, pi)) and `E_R` the rate map of eq. 2.10, so the gains act on an
  angular displacement in W. Near the set's gimbal lock (|cos theta| below
  `switch_below`) the set is switched to `spatial.best_euler_set(R)` and back
  to the preferred set once it is clear again (|cos theta| above
  `switch_back`); to first order in the error, E_R (phi_d - phi) is the same
  rotation vector for every set, so the switch does not bump the command.
* ``"rotvec"``: ``e_o = log3(R_d R^T)``, the rotation vector turning R into R_d
  (no singularity anywhere but at a half-turn error).

The XYZ path is written out in scalars (this is the hot path of every
task-space controller); other sets go through `compliant.spatial`.

Compliance frame: gains and S are diagonal in C. `rot6(R_WC)` is the 6x6
block rotation taking C components to W; a W vector goes to C as
``rot6.T @ v``. With ``R_WC = None`` (C has W's axes) nothing is rotated.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from ..errors import ConfigError
from ..spatial import best_euler_set, euler_rate_matrix, euler_singularity_measure, rot_to_euler

_TWO_PI = 2.0 * math.pi
MODES = ("euler", "rotvec")


def _wrap(a: float) -> float:
    return (a + math.pi) % _TWO_PI - math.pi


def xyz_angles(r) -> tuple[float, float, float]:
    """XYZ Euler angles (eq. 2.7) of a rotation given as nested lists r[i][j]."""
    return (math.atan2(-r[1][2], r[2][2]),
            math.atan2(r[0][2], math.hypot(r[0][0], r[0][1])),
            math.atan2(-r[0][1], r[0][0]))


class PoseError:
    """Pose error e = (p_d - p, e_o) (6,) in W; `mode` "euler" (thesis) or "rotvec"."""

    def __init__(self, mode: str = "euler", seq: str = "XYZ", switch_below: float = 0.1, switch_back: float = 0.2):
        if mode not in MODES:
            raise ConfigError(f"orientation error mode {mode!r} is not valid; valid modes: {', '.join(MODES)}")
        if not (0 < switch_below < switch_back < 1):
            raise ConfigError(f"Euler-set switching needs 0 < switch_below < switch_back < 1, "
                              f"got {switch_below}, {switch_back}")
        rot_to_euler(np.eye(3), seq)  # validates seq
        self.mode = mode
        self.seq = seq
        self.switch_below = switch_below
        self.switch_back = switch_back
        self._out = np.empty(6)

    def __call__(self, p_d, R_d, p, R, state) -> np.ndarray:
        """Error (6,) [m, rad]; `state.euler_seq` holds (and receives) the Euler set in use."""
        e = np.empty(6)
        e[:3] = p_d - p
        if self.mode == "rotvec":
            e[3:] = pin.log3(R_d @ R.T)
            return e
        seq = self._choose(R, state)
        if seq == "XYZ":
            r = R.tolist()
            a, b, c = xyz_angles(r)
            ad, bd, cd = xyz_angles(R_d.tolist())
            da, db, dc = _wrap(ad - a), _wrap(bd - b), _wrap(cd - c)
            ca, sa, cb, sb = math.cos(a), math.sin(a), math.cos(b), math.sin(b)
            # E_R(a, b) @ (da, db, dc), eq. 2.10 for XYZ
            e[3] = da + sb * dc
            e[4] = ca * db - sa * cb * dc
            e[5] = sa * db + ca * cb * dc
            return e
        ang = rot_to_euler(R, seq)
        d = rot_to_euler(R_d, seq) - ang
        d = (d + math.pi) % _TWO_PI - math.pi
        e[3:] = euler_rate_matrix(ang, seq) @ d
        return e

    def _choose(self, R, state) -> str:
        seq = state.euler_seq
        pref = self.seq
        if seq == pref == "XYZ":
            if math.hypot(R[0, 0], R[0, 1]) >= self.switch_below:
                return seq
        elif seq == pref:
            if _measure(R, seq) >= self.switch_below:
                return seq
        else:
            if _measure(R, pref) >= self.switch_back:
                state.euler_seq = pref
                return pref
            if _measure(R, seq) >= self.switch_below:
                return seq
        state.euler_seq = best_euler_set(R)
        return state.euler_seq


def _measure(R, seq: str) -> float:
    """|det E_R| of set `seq` at R (|cos| of the middle angle, or |sin| for symmetric sets)."""
    return euler_singularity_measure(rot_to_euler(R, seq), seq)


def rot6(R_WC) -> np.ndarray:
    """(6, 6) block-diagonal rotation diag(R_WC, R_WC): C components -> W components."""
    T = np.zeros((6, 6))
    T[:3, :3] = R_WC
    T[3:, 3:] = R_WC
    return T


def diag_in_W(k, T6) -> np.ndarray:
    """(6, 6) matrix of the C-diagonal gain `k` (6,) acting on W vectors: T6 diag(k) T6^T."""
    return (T6 * k) @ T6.T


def moving_frame_terms(R_WC, w, wd, eC, edC) -> tuple[np.ndarray, np.ndarray]:
    """What a compliance frame turning at w, wd [rad/s, rad/s^2] (in W) adds to a law (docs/user-guide.md).

    `eC` = R^T e and `edC` = R^T (v_d - V), the errors' W components in C (6,). Returns
    (eps_dot, c): the rate of the C-frame error eps = R^T e seen from the turning frame,
    ``eps_dot = R^T e_dot - w_C x eps``, and the term that makes the law's C-diagonal loop act on eps
    as it does in a still frame, ``c = -2 w_C x (R^T e_dot) - wd_C x eps + w_C x (w_C x eps)``
    (``R^T e_ddot = eps_ddot + 2 w_C x R^T e_dot + wd_C x eps - w_C x (w_C x eps)``), each 3-vector half
    (linear, angular) alike; w_C = R^T w, wd_C = R^T wd.
    """
    W, A = _skew(R_WC.T @ w), _skew(R_WC.T @ wd)  # w_C x, wd_C x
    WW = W @ W
    eps_dot = np.empty(6)
    c = np.empty(6)
    for k in (slice(0, 3), slice(3, 6)):
        eps, ed = eC[k], edC[k]
        eps_dot[k] = ed - W @ eps
        c[k] = -2.0 * (W @ ed) - A @ eps + WW @ eps
    return eps_dot, c


def _skew(v) -> np.ndarray:
    x, y, z = v.tolist()
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
