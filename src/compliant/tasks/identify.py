"""Phase 0: F/T bias and tool identification at three orientations (thesis 2.3.1.4, Appendix D).

At robot 1's home the tool axis is horizontal (along +y_W), so gravity lies
in the sensor's xy-plane and turning the last joint alone (joint 6 of the
RX160; its axis is the flange z axis on every arm `compliant` builds) puts it
along +y_S ("FyMax"), -y_S ("FyMin") and +x_S ("FxMax"), the three
orientations of the thesis's method. The robot moves there under joint computed torque, waits,
averages the raw readings, and comes back home.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ConfigError
from ..sensors.ft import FTCompensator, gravity_direction_S
from ..sensors.identification import THREE_ORIENTATIONS, identify_least_squares, identify_three_orientation
from ..trajectory.polynomial import Quintic

SETTLE_S = 0.3  # s, wait after each move before averaging [our choice]


def wrap_into(q: float, lo: float, hi: float) -> float:
    """q shifted by whole turns into [lo, hi] nearest its original value, or ConfigError."""
    for k in (0, -1, 1, -2, 2):
        v = q + 2 * math.pi * k
        if lo <= v <= hi:
            return v
    raise ConfigError(f"the last joint cannot reach {q:.3f} rad within [{lo:.3f}, {hi:.3f}]")


def identification_targets(robot, q_home) -> dict[str, np.ndarray]:
    """Joint configurations putting gravity along +y_S, -y_S and +x_S by turning the last joint from q_home."""
    R_WS = robot.fkine(q_home, "sensor")[:3, :3]
    d = gravity_direction_S(R_WS)
    if abs(d[2]) > 1e-3:
        raise ConfigError(f"the sensor z axis must be horizontal at home for the three-orientation method, gravity in S is {d}")
    phi0 = math.atan2(d[1], d[0])
    out = {}
    last = robot.n - 1  # joint 6 of the RX160
    lo, hi = robot.limits.lower[last], robot.limits.upper[last]
    for name, axis in THREE_ORIENTATIONS.items():
        # turning the last joint by delta rotates S about its z by delta: gravity's angle in S becomes phi0 - delta
        delta = phi0 - math.atan2(axis[1], axis[0])
        delta = math.atan2(math.sin(delta), math.cos(delta))
        q = np.array(q_home, dtype=float)
        q[last] = wrap_into(q[last] + delta, lo, hi)
        out[name] = q
    return out


def identify(readings: dict, R_WS: dict, method: str):
    """ToolIdentification from averaged readings {name: (6,)} and sensor orientations {name: R_WS}."""
    if method == "three":
        return identify_three_orientation(readings["FyMax"], readings["FyMin"], readings["FxMax"], R_WS=R_WS)
    names = list(readings)
    return identify_least_squares(np.array([readings[n] for n in names]), np.array([R_WS[n] for n in names]))


def compensator(robot, ident) -> FTCompensator:
    return FTCompensator(robot, ident.bias, ident.tool_model())


def plan(robot, q_home, move_s: float, average_s: float):
    """The identification schedule: list of (name or None, quintic from -> to, average window [s]).

    name None is the move back home (no averaging).
    """
    targets = identification_targets(robot, q_home)
    steps = []
    q = np.array(q_home, dtype=float)
    for name, qt in targets.items():
        steps.append((name, Quintic(q, qt, move_s), average_s))
        q = qt
    steps.append((None, Quintic(q, np.array(q_home, dtype=float), move_s), 0.0))
    return steps, targets
