"""F/T sensing at the wrist (thesis 2.3.1.4): bias and tool-gravity compensation, sensor -> tip.

Sign convention (eq. 2.70). The transducer reports the wrench the tool side
applies ON the sensor, at the origin of the sensor frame S, S axes, linear
first. In a static (or slow) state the tool is in equilibrium under the
sensor's wrench, its weight and the contact, so what the tool applies on the
sensor is weight + contact:

    f_s^(S) = f_c^(S) + f_bias^(S) + f_g,e^(S)                        (2.70)

- f_c^(S): contact wrench acting ON the tool (the environment on the ball),
  moved to S; f_c = -f_e (eqs. 2.64, 2.72);
- f_bias^(S): the sensor's offset (drifts; identified at start-up);
- f_g,e^(S) = (F, c x F), F = m R_WS^T (0, 0, -g): the weight of the part
  of the tool the gauges carry, at its centre of mass c (in S), moved to S
  (eq. 2.71: S X_CoM applied to the weight at the CoM).

Pushing the tip into a surface along +y_W (f_e_y > 0) makes the surface push
the tool along -y_W; the sensor reads that push.

`to_tip` moves f_c^(S) to the tip with world axes and flips the sign (eq. 2.72):
f_e = -X f_c^(S). Inertial forces of the tool (its acceleration) are not
compensated, as in the thesis; they are small at the tool's ~1.5 kg and the
task speeds, but they shape the force loop: K_fP turns the acceleration of
the tool beyond the gauges into inertia on the contact axis, without which
Table 4.2's loop is not stable on the spring tool (docs/user-guide.md, "What
keeps the contact loop stable").
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .._check import mat, vec
from ..errors import ConfigError
from ..spatial.rotation import check_rot

GRAVITY = 9.81  # m/s^2; gravity is (0, 0, -g) in W


def _cross(a, b):
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def gravity_direction_S(R_WS) -> np.ndarray:
    """Unit vector of gravity (-z_W) in sensor axes, R_WS^T (0, 0, -1)."""
    R = np.asarray(R_WS, dtype=float)
    return -R[2, :].copy()


class ToolGravityModel:
    """The weight the gauges carry: mass [kg] and centre of mass com_S [m] in S (eq. 2.71)."""

    __slots__ = ("mass", "com_S", "g")

    def __init__(self, mass: float, com_S, g: float = GRAVITY):
        if not (np.isfinite(mass) and mass >= 0):
            raise ConfigError(f"tool mass must be a finite number of kg >= 0, got {mass}")
        if not (np.isfinite(g) and g >= 0):
            raise ConfigError(f"g must be a finite gravity magnitude >= 0 m/s^2, got {g}")
        self.mass = float(mass)
        self.com_S = vec(com_S, 3, "com_S").copy()
        self.g = float(g)

    def wrench_S(self, R_WS) -> np.ndarray:
        """f_g,e^(S) (6,) [N, N m]: the tool's weight at S, S axes, for sensor orientation R_WS."""
        R = np.asarray(R_WS, dtype=float)
        F = (-self.mass * self.g) * R[2, :]  # R^T (0, 0, -m g)
        return np.concatenate([F, _cross(self.com_S, F)])

    def com_flange(self, X_FS) -> np.ndarray:
        """The centre of mass in the flange frame F [m] (Appendix D's tool_CoM_6F)."""
        X = mat(X_FS, (4, 4), "X_FS")
        return X[:3, :3] @ self.com_S + X[:3, 3]

    @classmethod
    def from_tool(cls, tool, X_FS, flange_side_com_F=None, g: float = GRAVITY) -> ToolGravityModel:
        """Nominal model of a `compliant.robots.Tool` (before identification).

        The gauges carry the tool's mass minus `tool.sensor_mass`, the part of
        the transducer on the flange side of the gauges. Where that part sits
        is not published: [est] at a quarter of the sensor height from the
        flange (the centre of the flange-side half), unless given.
        """
        X = mat(X_FS, (4, 4), "X_FS")
        m_fs = float(tool.sensor_mass)
        m = float(tool.mass) - m_fs
        if m <= 0:
            raise ConfigError(f"tool {tool.name!r}: mass {tool.mass} kg minus sensor_mass {m_fs} kg leaves nothing on the gauges")
        c_fs = np.array([0.0, 0.0, tool.sensor_height / 4]) if flange_side_com_F is None else vec(flange_side_com_F, 3, "flange_side_com_F")
        c_F = (tool.mass * np.asarray(tool.com_F, float) - m_fs * c_fs) / m
        return cls(m, X[:3, :3].T @ (c_F - X[:3, 3]), g)

    def __repr__(self) -> str:
        return f"ToolGravityModel(mass={self.mass:.4f} kg, com_S={np.round(self.com_S, 5).tolist()} m)"


def _wrench(x, name: str) -> np.ndarray:
    return vec(x, 6, name)


def compensate(reading_S, R_WS, tool_model: ToolGravityModel, bias) -> np.ndarray:
    """f_c^(S) = f_s^(S) - f_bias^(S) - f_g,e^(S) (eq. 2.70): contact wrench ON the tool at S, S axes."""
    R = check_rot(R_WS, "R_WS")
    return _wrench(reading_S, "reading_S") - _wrench(bias, "bias") - tool_model.wrench_S(R)


def reading_from_contact(f_c_S, R_WS, tool_model: ToolGravityModel, bias) -> np.ndarray:
    """The forward model of eq. 2.70: what the sensor reads for a contact wrench f_c^(S) (for simulation)."""
    R = check_rot(R_WS, "R_WS")
    return _wrench(f_c_S, "f_c_S") + _wrench(bias, "bias") + tool_model.wrench_S(R)


def _tip_from(f_S, R_WS, p_SE_W):
    """-(force, moment about E) in W from a wrench at S in S; p_SE_W = p_E - p_S in W."""
    f = R_WS @ f_S[:3]
    n = R_WS @ f_S[3:] - _cross(p_SE_W, f)  # n_E = n_S + (p_S - p_E) x f
    return np.concatenate([-f, -n])


def to_tip(f_c_S, X_WS, X_WE) -> np.ndarray:
    """f_e (6,) of eq. 2.72: the wrench the tip exerts on the environment, at the tip point, W axes.

    f_c_S: contact wrench on the tool at S, S axes. X_WS, X_WE: poses of the
    sensor and the tip in W (only the tip's position is used: world axes).
    """
    f_c_S = _wrench(f_c_S, "f_c_S")
    X_WS = mat(X_WS, (4, 4), "X_WS")
    X_WE = mat(X_WE, (4, 4), "X_WE")
    R = check_rot(X_WS[:3, :3], "rotation of X_WS")
    return _tip_from(f_c_S, R, X_WE[:3, 3] - X_WS[:3, 3])


def contact_at_sensor(f_e, X_WS, X_WE) -> np.ndarray:
    """Inverse of `to_tip`: the contact wrench on the tool at S, S axes, for a tip wrench f_e."""
    f_e = _wrench(f_e, "f_e")
    X_WS = mat(X_WS, (4, 4), "X_WS")
    X_WE = mat(X_WE, (4, 4), "X_WE")
    R = check_rot(X_WS[:3, :3], "rotation of X_WS")
    f = -f_e[:3]
    n_S = -f_e[3:] + _cross(X_WE[:3, 3] - X_WS[:3, 3], f)  # n_S = n_E + (p_E - p_S) x f
    return np.concatenate([R.T @ f, R.T @ n_S])


class FTCompensator:
    """Bias + tool gravity + frame change for one robot: `comp.f_e(q, reading_S)` -> f_e at the tip, W.

    bias (6,) and tool_model from the identification (`identification.py`).
    Give `X_WS`, `X_WE` when the cycle already has them (no forward
    kinematics then); otherwise one FK pass computes both.
    """

    def __init__(self, robot, bias, tool_model: ToolGravityModel, tip_frame: str = "tip"):
        if not isinstance(tool_model, ToolGravityModel):
            raise ConfigError(f"tool_model must be a ToolGravityModel, got {type(tool_model).__name__}")
        self.robot = robot
        self.bias = _wrench(bias, "bias").copy()
        self.tool_model = tool_model
        self._fid_S = robot._fid("sensor")
        self._fid_E = robot._fid(tip_frame)

    def poses(self, q) -> tuple[np.ndarray, np.ndarray]:
        """(X_WS, X_WE) at q, one forward-kinematics pass."""
        q = self.robot.check_q(q)
        m, d = self.robot.model, self.robot.data
        pin.forwardKinematics(m, d, q)
        return pin.updateFramePlacement(m, d, self._fid_S).homogeneous, pin.updateFramePlacement(m, d, self._fid_E).homogeneous

    def f_c_S(self, reading_S, R_WS) -> np.ndarray:
        """Contact wrench on the tool at S, S axes (eq. 2.70)."""
        return _wrench(reading_S, "reading_S") - self.bias - self.tool_model.wrench_S(R_WS)

    def f_e_trusted(self, reading_S, R_WS, p_SE_W) -> np.ndarray:
        """f_e (6,) from arrays the control cycle already holds: reading (6,), R_WS (3, 3), p_E - p_S (3,) in W.

        The hot-path form of `f_e`: no shape or finiteness checks, so a NaN
        reading passes through to the safety supervisor (which trips on it)
        instead of raising in the middle of a cycle.
        """
        # The same operations, in the same order, as
        #     _tip_from(reading_S - self.bias - self.tool_model.wrench_S(R_WS), R_WS, p_SE_W)
        # with the elementwise 3-vector arithmetic (weight, cross products, signs) on Python floats,
        # which round exactly as NumPy's float64 does; the two rotations stay NumPy products (BLAS,
        # whose summation order a hand-written dot product would not reproduce bit for bit).
        tm = self.tool_model
        k = -tm.mass * tm.g
        r0, r1, r2 = R_WS[2].tolist()
        F0, F1, F2 = k * r0, k * r1, k * r2  # R^T (0, 0, -m g)
        c0, c1, c2 = tm.com_S.tolist()
        f_S = reading_S - self.bias
        f_S -= (F0, F1, F2, c1 * F2 - c2 * F1, c2 * F0 - c0 * F2, c0 * F1 - c1 * F0)  # - (F, c x F)
        f0, f1, f2 = (R_WS @ f_S[:3]).tolist()
        n0, n1, n2 = (R_WS @ f_S[3:]).tolist()
        p0, p1, p2 = p_SE_W.tolist()
        return np.array((-f0, -f1, -f2, -(n0 - (p1 * f2 - p2 * f1)), -(n1 - (p2 * f0 - p0 * f2)),
                         -(n2 - (p0 * f1 - p1 * f0))))  # n_E = n_S + (p_S - p_E) x f; f_e = -(f, n_E)

    def f_e(self, q, reading_S, X_WS=None, X_WE=None) -> np.ndarray:
        """f_e (6,) at the tip, W axes (eqs. 2.70-2.72). q may be None when both poses are given."""
        if X_WS is None or X_WE is None:
            X_WS, X_WE = self.poses(q)
        else:
            X_WS = mat(X_WS, (4, 4), "X_WS")
            X_WE = mat(X_WE, (4, 4), "X_WE")
        R = X_WS[:3, :3]
        return _tip_from(self.f_c_S(reading_S, R), R, X_WE[:3, 3] - X_WS[:3, 3])
