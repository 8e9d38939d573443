"""Can the arm do it? Every point of a task solved before it starts, with margins.

`reach_check(robot, X_WE_list, names, q_near)` solves the inverse kinematics
of each pose in turn, each from the previous solution (continuity along a
path; the first from q_near), and refuses with one line naming the first bad
point (UnreachableError) when it is

- out of reach: no IK solution (closed form when the arm has it, a DH table or
  URDF joint axes of the RX160's shape, `ik.ikine`; numeric otherwise,
  `ik.ikine_near`, with the residual it could not remove);
- within `limit_margin_deg` of a joint limit (the joint and the margin named);
- near a singularity: `sigma_min(J_n) < sigma_min`, where J_n is the tip
  Jacobian made dimensionless, its linear rows divided by the arm's
  characteristic length L (`characteristic_length`; prismatic columns
  multiplied by it). J_n maps joint rates [rad/s] to (v / L, w) [1/s], so
  1 / sigma_min is the largest joint rate per unit normalised tip rate, the
  same number for an arm scaled up or down.

The default threshold SIGMA_MIN = 0.01: measured on the RX160 and the UR5,
sigma_min grows by 0.0055 per degree of q5 away from the wrist singularity
and by 0.0025 per degree of elbow angle away from the stretched arm, so 0.01
refuses poses within about 2 degrees of the wrist singularity and 4 of the
stretched elbow, where a tip moving at 0.1 L per second asks up to 10 rad/s
of some joint (above every joint's speed limit on these arms). Random poses
have a median of 0.06 (UR5) to 0.11 (Panda); 1 to 5 % fall below 0.01.
"""

from __future__ import annotations

import math

import numpy as np

from .._check import vec
from ..errors import ConfigError, UnreachableError
from . import ik

SIGMA_MIN = 0.01
D2R = math.pi / 180.0


def characteristic_length(robot) -> float:
    """L [m]: the summed distances from joint 1's origin through each joint's origin to the tip, at q = 0."""
    q = np.zeros(robot.n)
    pts = [robot.fkine(q, f"link{i}")[:3, 3] for i in range(1, robot.n + 1)] + [robot.fkine(q, "tip")[:3, 3]]
    L = float(sum(np.linalg.norm(b - a) for a, b in zip(pts[:-1], pts[1:])))
    if not L > 0:
        raise ConfigError(f"{robot.name}: all joint origins and the tip coincide at q = 0; no characteristic length")
    return L


def scaled_sigma_min(robot, q, length: float | None = None, frame: str = "tip") -> float:
    """Smallest singular value of the tip Jacobian with linear rows divided by L (module docstring)."""
    L = characteristic_length(robot) if length is None else float(length)
    J = robot.jacob0(q, frame).copy()
    J[:3] /= L
    for j in range(1, robot.n + 1):
        if robot.model.joints[j].shortname().startswith("JointModelP"):  # prismatic: m/m -> dimensionless
            J[:, j - 1] *= L
    return float(np.linalg.svd(J, compute_uv=False)[-1])


def reach_check(
    robot,
    X_WE_list,
    names,
    q_near,
    limit_margin_deg: float = 2.0,
    sigma_min: float = SIGMA_MIN,
    frame: str = "tip",
) -> np.ndarray:
    """(m, n) joint solutions [rad] of the m poses X_WE_list (each (4, 4), of `frame`, in W), or UnreachableError.

    names: one name per pose for the error line (None: "point 1", ...).
    q_near: where the first solution is sought; each next one starts from the
    previous solution. The error names the first bad point and why: out of
    reach (with the IK residual), within limit_margin_deg of a joint limit, or
    sigma_min of the scaled tip Jacobian below `sigma_min` (module docstring).
    """
    Xs = list(X_WE_list)
    names = [f"point {i}" for i in range(1, len(Xs) + 1)] if names is None else [str(n) for n in names]
    if len(names) != len(Xs):
        raise ConfigError(f"reach_check: {len(Xs)} poses but {len(names)} names; give one name per pose")
    if not (math.isfinite(limit_margin_deg) and limit_margin_deg >= 0):
        raise ConfigError(f"limit_margin_deg must be a finite angle >= 0, got {limit_margin_deg}")
    if not (math.isfinite(sigma_min) and sigma_min >= 0):
        raise ConfigError(f"sigma_min must be finite and >= 0, got {sigma_min}")
    q = vec(q_near, robot.n, "q_near")
    closed = ik.has_closed_form(robot)
    L = characteristic_length(robot)
    lim = robot.limits
    margin = limit_margin_deg * D2R
    out = []
    for X, name in zip(Xs, names):
        try:
            q = robot.ikine(X, q_near=q, frame=frame) if closed else ik.ikine_near(robot, X, q, frame=frame)
        except UnreachableError as e:
            raise UnreachableError(f"point {name!r} is out of reach: {e}") from None
        to_lo, to_hi = q - lim.lower, lim.upper - q
        gap = np.minimum(to_lo, to_hi)
        j = int(np.argmin(gap))
        if gap[j] < margin:
            side, bound = ("lower", lim.lower[j]) if to_lo[j] <= to_hi[j] else ("upper", lim.upper[j])
            raise UnreachableError(
                f"point {name!r} is within {limit_margin_deg:g} deg of a joint limit: joint {j + 1} "
                f"({robot.model.names[j + 1]}) at {q[j] / D2R:.2f} deg is {gap[j] / D2R:.2f} deg from its "
                f"{side} limit {bound / D2R:.2f} deg"
            )
        s = scaled_sigma_min(robot, q, L, frame)
        if s < sigma_min:
            raise UnreachableError(
                f"point {name!r} is near a singularity: sigma_min of the tip Jacobian (linear rows / {L:.3g} m) is "
                f"{s:.3g} < {sigma_min:g}, at q = [{', '.join(f'{x / D2R:.1f}' for x in q)}] deg"
            )
        out.append(q.copy())
    return np.array(out).reshape(len(out), robot.n)
