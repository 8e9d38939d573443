"""Identification of the sensor bias, tool mass and tool centre of mass from static readings.

Static model (eqs. 2.70-2.71 with no contact): in an orientation where
gravity points along the unit vector d (in S),

    F = b_f + m g d,        T = b_t + c x (m g d) = b_t - g [d]x (m c),

linear in the 10 unknowns (b_f, b_t, m, m c). Forces determine (b_f, m),
torques (b_t, m c); c = (m c) / m.

Two methods:

- `identify_three_orientation`: the thesis's method (Appendix D), written
  afresh. It needs the averaged readings in three orientations, named by
  the reading they maximise, i.e. the S axis gravity points along:
    "FyMax": gravity along +y_S (Fy = b_fy + m g is largest),
    "FyMin": gravity along -y_S,
    "FxMax": gravity along +x_S.
  Then b_f = ((FyMax_x + FyMin_x)/2, (FyMax_y + FyMin_y)/2, FyMin_z),
  b_t = ((FyMax_Tx + FyMin_Tx)/2, FyMax_Ty, (FyMax_Tz + FyMin_Tz)/2),
  m = (FyMax_y - FyMin_y) / (2 g),
  c = ((FyMax_Tz - b_tz)/(m g), -(FxMax_Tz - b_tz)/(m g), (FyMin_Tx - b_tx)/(m g))
  (the last with the parenthesis fixed, thesis-errata.md).
- `identify_least_squares`: the linear model over any number (>= 3) of
  distinct orientations, with residual RMS and the conditioning of the
  regressor; degenerate sets (orientations alike) raise ConfigError.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._check import mat, vec
from ..errors import ConfigError
from ..spatial.rotation import check_rot
from .ft import GRAVITY, ToolGravityModel, gravity_direction_S

# The S axis gravity must point along in each of the thesis's three orientations.
THREE_ORIENTATIONS = {"FyMax": np.array([0.0, 1.0, 0.0]), "FyMin": np.array([0.0, -1.0, 0.0]), "FxMax": np.array([1.0, 0.0, 0.0])}
MAX_CONDITION = 1e3  # of the column-normalised regressor; beyond it the orientations are too alike


@dataclass(frozen=True)
class ToolIdentification:
    """Result of an identification. bias (6,) [N, N m] in S; mass [kg]; com_S (3,) [m] in S.

    residual_rms_force [N], residual_rms_torque [N m]: RMS of reading minus
    model over all readings (about the noise of the averaged readings for a
    good fit); condition: of the column-normalised regressor; *_std: standard
    errors from the residuals (least squares only, else None).
    """

    bias: np.ndarray
    mass: float
    com_S: np.ndarray
    residual_rms_force: float
    residual_rms_torque: float
    condition: float
    n_orientations: int
    method: str
    bias_std: np.ndarray | None = None
    mass_std: float | None = None
    com_std: np.ndarray | None = None

    def tool_model(self, g: float = GRAVITY) -> ToolGravityModel:
        return ToolGravityModel(self.mass, self.com_S, g)


def regressor(d_S, g: float = GRAVITY) -> np.ndarray:
    """(6, 10) Y with reading = Y (b_f, b_t, m, m c) for gravity direction d_S (unit, in S)."""
    d = np.asarray(d_S, dtype=float)
    Y = np.zeros((6, 10))
    Y[:3, :3] = np.eye(3)
    Y[3:, 3:6] = np.eye(3)
    Y[:3, 6] = g * d
    # -g [d]x
    Y[3:, 7:] = -g * np.array([[0.0, -d[2], d[1]], [d[2], 0.0, -d[0]], [-d[1], d[0], 0.0]])
    return Y


def _residuals(readings, dirs, bias, mass, com, g):
    res = []
    for r, d in zip(readings, dirs):
        F = mass * g * np.asarray(d)  # the weight, in S
        res.append(r - (bias + np.concatenate([F, np.cross(com, F)])))
    res = np.array(res)
    return float(np.sqrt(np.mean(res[:, :3] ** 2))), float(np.sqrt(np.mean(res[:, 3:] ** 2)))


def _conditioning(Y: np.ndarray) -> float:
    Yn = Y / np.linalg.norm(Y, axis=0)
    s = np.linalg.svd(Yn, compute_uv=False)
    return float(s[0] / s[-1]) if s[-1] > 0 else float("inf")


def identify_three_orientation(fy_max, fy_min, fx_max, g: float = GRAVITY, R_WS=None, tol_deg: float = 5.0) -> ToolIdentification:
    """The thesis's three-orientation identification (Appendix D, parenthesis fixed).

    fy_max, fy_min, fx_max: averaged static readings (6,) [N, N m] in the
    orientations "FyMax", "FyMin", "FxMax" (gravity along +y_S, -y_S, +x_S).
    R_WS: optional dict {"FyMax": R, "FyMin": R, "FxMax": R} of the sensor
    orientations; each is checked to put gravity within tol_deg of its axis.
    """
    a = vec(fy_max, 6, "fy_max (FyMax reading)")
    b = vec(fy_min, 6, "fy_min (FyMin reading)")
    c = vec(fx_max, 6, "fx_max (FxMax reading)")
    if not (np.isfinite(g) and g > 0):
        raise ConfigError(f"g must be > 0 m/s^2, got {g}")
    if R_WS is not None:
        for name, axis in THREE_ORIENTATIONS.items():
            if name not in R_WS:
                raise ConfigError(f"R_WS needs the keys {list(THREE_ORIENTATIONS)}, missing {name!r}")
            d = gravity_direction_S(check_rot(R_WS[name], f"R_WS[{name!r}]"))
            ang = np.degrees(np.arccos(np.clip(d @ axis, -1.0, 1.0)))
            if ang > tol_deg:
                raise ConfigError(f"orientation {name!r}: gravity is {ang:.1f} deg from {axis.tolist()} in S (tolerance {tol_deg} deg)")
    mass = (a[1] - b[1]) / (2 * g)
    if not mass > 0:
        raise ConfigError(
            f"FyMax Fy ({a[1]:.4g} N) must exceed FyMin Fy ({b[1]:.4g} N): the readings are swapped or not "
            "taken with gravity along +y_S / -y_S"
        )
    bias = np.array([(a[0] + b[0]) / 2, (a[1] + b[1]) / 2, b[2], (a[3] + b[3]) / 2, a[4], (a[5] + b[5]) / 2])
    mg = mass * g
    com = np.array([(a[5] - bias[5]) / mg, -(c[5] - bias[5]) / mg, (b[3] - bias[3]) / mg])
    dirs = list(THREE_ORIENTATIONS.values())
    rf, rt = _residuals([a, b, c], dirs, bias, mass, com, g)
    cond = _conditioning(np.vstack([regressor(d, g) for d in dirs]))
    return ToolIdentification(bias, float(mass), com, rf, rt, cond, 3, "three-orientation")


def identify_least_squares(readings, R_WS, g: float = GRAVITY, max_condition: float = MAX_CONDITION) -> ToolIdentification:
    """Least-squares bias, mass and COM from k >= 3 static readings (k, 6) at orientations R_WS (k, 3, 3)."""
    readings = np.asarray(readings, dtype=float)
    Rs = np.asarray(R_WS, dtype=float)
    if readings.ndim != 2 or readings.shape[1] != 6:
        raise ConfigError(f"readings must have shape (k, 6), got {readings.shape}")
    k = readings.shape[0]
    if Rs.shape != (k, 3, 3):
        raise ConfigError(f"R_WS must have shape ({k}, 3, 3) to match {k} readings, got {Rs.shape}")
    if k < 3:
        raise ConfigError(f"least-squares identification needs at least 3 orientations (10 unknowns), got {k}")
    mat(readings, (k, 6), "readings")
    if not (np.isfinite(g) and g > 0):
        raise ConfigError(f"g must be > 0 m/s^2, got {g}")
    dirs = [gravity_direction_S(check_rot(R, f"R_WS[{i}]")) for i, R in enumerate(Rs)]
    Y = np.vstack([regressor(d, g) for d in dirs])
    cond = _conditioning(Y)
    if cond > max_condition:
        raise ConfigError(
            f"the {k} orientations are too alike to separate bias, mass and COM: regressor condition {cond:.3g} "
            f"> {max_condition:g}; use at least 3 orientations with gravity along clearly different sensor axes"
        )
    y = readings.reshape(-1)
    x, *_ = np.linalg.lstsq(Y, y, rcond=None)
    bias, mass, mc = x[:6], float(x[6]), x[7:]
    if not mass > 0:
        raise ConfigError(f"identified tool mass {mass:.4g} kg is not positive: readings and orientations disagree (frame or sign)")
    com = mc / mass
    rf, rt = _residuals(readings, dirs, bias, mass, com, g)
    # standard errors: forces fix (b_f, m), torques (b_t, m c); each block with its own residual variance
    dof_f, dof_t = 3 * k - 4, 3 * k - 6
    fr, tr = np.r_[0:3], np.r_[3:6]
    rows_f = np.concatenate([fr + 6 * i for i in range(k)])
    rows_t = np.concatenate([tr + 6 * i for i in range(k)])
    r = y - Y @ x
    s2f = float(r[rows_f] @ r[rows_f]) / dof_f if dof_f > 0 else np.nan
    s2t = float(r[rows_t] @ r[rows_t]) / dof_t if dof_t > 0 else np.nan
    cf = np.linalg.inv(Y[np.ix_(rows_f, [0, 1, 2, 6])].T @ Y[np.ix_(rows_f, [0, 1, 2, 6])]) * s2f
    ct = np.linalg.inv(Y[np.ix_(rows_t, [3, 4, 5, 7, 8, 9])].T @ Y[np.ix_(rows_t, [3, 4, 5, 7, 8, 9])]) * s2t
    bias_std = np.sqrt(np.concatenate([np.diag(cf)[:3], np.diag(ct)[:3]]))
    mass_std = float(np.sqrt(cf[3, 3]))
    com_std = np.sqrt(np.diag(ct)[3:] / mass**2 + (com / mass) ** 2 * cf[3, 3])
    return ToolIdentification(bias, mass, com, rf, rt, cond, k, "least-squares", bias_std, mass_std, com_std)


def three_orientation_rotations(yaw: float = 0.0) -> dict[str, np.ndarray]:
    """One sensor orientation R_WS per thesis orientation (gravity along +y_S, -y_S, +x_S).

    Any rotation about the vertical keeps the property: `yaw` [rad] picks one.
    The robot reaches them by IK of the sensor (or tip) frame.
    """
    c, s = np.cos(yaw), np.sin(yaw)
    Rz = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    out = {}
    for name, axis in THREE_ORIENTATIONS.items():
        # columns: S axes in W. The S axis `axis` must point down (-z_W).
        down = -axis  # so that -R[2, :] = axis, i.e. R[2, :] = -axis
        # build an orthonormal R with third row = -axis: pick two rows orthogonal to it
        r3 = down
        r1 = np.cross(r3, [0.0, 0.0, 1.0]) if abs(r3[2]) < 0.9 else np.cross(r3, [1.0, 0.0, 0.0])
        r1 /= np.linalg.norm(r1)
        r2 = np.cross(r3, r1)
        out[name] = Rz @ np.array([r1, r2, r3])
    return out
