"""Inverse kinematics: closed form for the spherical-wrist 6R arm, damped least squares otherwise.

Thesis section 2.2.2 (eq. 2.29) and Appendix C, written afresh. The arm
decouples (Pieper): the wrist centre (origin of DH frames 4 and 5) depends on
q1..q3 only, the orientation of the flange relative to frame 3 on q4..q6 only.

Accepted DH shape (modified DH, `compliant.robots.dh`), the RX160 family:

    row  a     alpha   d      (theta offsets: any)
    1    any   any     d1     RotX(alpha1) TransX(a1) is folded into the base
    2    a2    -pi/2   d2
    3    a3>0  0       d3     lateral offset s = d2 + d3 along joint-2 axis
    4    0     +pi/2   d4>0   spherical wrist: rows 4-6 meet in one point
    5    0     -pi/2   0
    6    0     +pi/2   d6     flange = DH frame 6

Any other table raises ConfigError; use `ikine_numeric` for it.

URDF arms (no DH table): `geometry` reads a table of this shape off the
joint axes at q = 0 (`dh_axes`, the common-normal construction) when the arm
has one (6 revolute joints, joint 1 across joint 2, 2 parallel to 3, axes
4-6 meeting in one point, ...), with a sign per joint (theta_i = s_i q_i +
offset_i), frame 0 placed in W and the flange hung on DH frame 6 by a
constant transform; the closed form then serves the URDF arm as it serves
the DH arm. `has_closed_form` says whether an arm has it; `Robot.ikine` uses
the numeric `ikine_near` for one that does not (the UR arms, whose wrist
axes do not meet, and every 7-joint arm).

Solution branches and flags (`IKFlags`):

- shoulder: FRONT when the wrist centre lies on the +x side of frame 1
  (q1 faces it), BACK for the other one (q1 + pi); SINGULAR when the wrist
  centre is on the axis of joint 1 (q1 is then free: q_near[0] or 0).
- elbow: POSITIVE / NEGATIVE is the sign of sin(q3 - q3*), q3* the q3 of
  the stretched arm (forearm in line with the upper arm; q3* = 0 on the
  RX160); SINGULAR when the arm is stretched (both branches coincide).
- wrist: POSITIVE / NEGATIVE is the sign of sin(q5 - q5*), q5* the q5 of the
  wrist singularity taken in (-pi/2, pi/2] (q5* = 0 on the RX160); the flip
  is (q4 + pi, -q5, q6 + pi). SINGULAR at the singularity: q4 is then set to
  q_near[3] (or 0) and q6 carries the rest.

Both are read in the arm's own joint coordinates, so a URDF arm's flags do
not depend on which equivalent table `dh_axes` found (a reversed axis is
often absorbed as a pi offset elsewhere): they match the DH arm's for the
same configuration where the joint senses agree. A joint reversed in the
URDF (3 or 5) reverses its own flag, as it reverses its q.

2 pi shifts: joints whose range is wider than 2 pi (q4, q6 of the RX160,
+-270 deg) have several valid representatives. `ikine_all` returns one
solution per branch, each joint shifted by a multiple of 2 pi into its range,
nearest 0; `ikine` shifts every joint nearest `q_near` instead. A branch with
a joint no shift can bring into range is dropped.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass
from enum import Enum
from functools import lru_cache

import numpy as np
import pinocchio as pin

from .._check import mat, vec
from ..errors import ConfigError, ShapeError, UnreachableError
from ..spatial import check_rot, log3
from .dh import DHRow
from .dh_axes import AXIS_TOL, dh_from_axes, wrist_miss

TWO_PI = 2.0 * math.pi
HALF_PI = 0.5 * math.pi

#: Below this (|sin theta5|, shoulder radius / m, |sin beta|) a branch is degenerate.
DEGENERATE_TOL = 1e-12
#: Joint values up to this far [rad] outside a range still count as inside.
RANGE_TOL = 1e-9
#: Relative slack on the reach test (round-off at exactly stretched poses).
REACH_TOL = 1e-12


class Shoulder(str, Enum):
    FRONT = "front"
    BACK = "back"
    SINGULAR = "singular"


class Elbow(str, Enum):
    POSITIVE = "positive"
    NEGATIVE = "negative"
    SINGULAR = "singular"


class Wrist(str, Enum):
    POSITIVE = "positive"
    NEGATIVE = "negative"
    SINGULAR = "singular"


@dataclass(frozen=True)
class IKFlags:
    """Configuration of one IK solution (see the module docstring)."""

    shoulder: Shoulder
    elbow: Elbow
    wrist: Wrist


_FLAGS = {(s, e, w): IKFlags(s, e, w) for s in Shoulder for e in Elbow for w in Wrist}


@dataclass(frozen=True)
class WristArmGeometry:
    """The DH numbers the closed form uses, read from a checked table [m, rad]."""

    T_pre: np.ndarray  # (4, 4) RotX(alpha1) TransX(a1): constant part of row 1
    d1: float
    a2: float
    s: float  # lateral offset d2 + d3
    a3: float
    d4: float
    d6: float
    offsets: np.ndarray  # (6,) theta offsets of rows 1..6
    signs: np.ndarray | None = None  # (6,) theta_i = signs_i q_i + offset_i; None: all +1 (a DH arm)
    T_F6: np.ndarray | None = None  # (4, 4) DH frame 6 in the flange frame; None: the flange is frame 6


_SHAPE = ((None, -HALF_PI), (None, 0.0), (0.0, HALF_PI), (0.0, -HALF_PI), (0.0, HALF_PI))


def _row_reason(i: int, row: DHRow) -> str | None:
    """Why DH row i (2..6) does not fit the closed form (module docstring), or None when it does."""
    a_req, alpha_req = _SHAPE[i - 2]
    if abs(math.remainder(row.alpha - alpha_req, TWO_PI)) > 1e-9 or (a_req is not None and abs(row.a) > 1e-12):
        want = f"alpha = {alpha_req:+.4f}" + ("" if a_req is None else ", a = 0")
        return (f"DH row {i} has a = {row.a}, alpha = {row.alpha}; the spherical-wrist solver needs {want} "
                "(RX160 family shape, see compliant.robots.ik)")
    if i == 5 and abs(row.d) > 1e-12:
        return f"DH row 5 has d = {row.d}; a spherical wrist needs d5 = 0"
    if (i == 3 and row.a <= 0) or (i == 4 and row.d <= 0):
        what = "a3 > 0 (the upper arm's length)" if i == 3 else "d4 > 0 (the forearm's length)"
        return f"the closed form needs {what}, got {row.a if i == 3 else row.d}"
    return None


@lru_cache(maxsize=64)
def _geometry_of(dh: tuple) -> WristArmGeometry:
    if len(dh) != 6:
        raise ConfigError(f"closed-form IK needs a 6-row DH table, got {len(dh)} rows; use ikine_numeric")
    for i in range(2, 7):
        why = _row_reason(i, dh[i - 1])
        if why is not None:
            raise ConfigError(f"closed-form IK: {why}; use ikine_numeric")
    r1 = dh[0]
    ca, sa = math.cos(r1.alpha), math.sin(r1.alpha)
    T_pre = np.array([[1.0, 0, 0, r1.a], [0, ca, -sa, 0], [0, sa, ca, 0], [0, 0, 0, 1.0]])
    return WristArmGeometry(
        T_pre, r1.d, dh[1].a, dh[1].d + dh[2].d, dh[2].a, dh[3].d, dh[5].d, np.array([r.theta_offset for r in dh])
    )


def _geometry_of_axes(robot) -> WristArmGeometry:
    """The closed-form geometry of an arm without a DH table, from its joint axes (`dh_axes`), or ConfigError."""
    if robot.n != 6:
        raise ConfigError(f"{robot.name} has {robot.n} joints; the closed form takes 6")
    miss = wrist_miss(robot)
    if miss > AXIS_TOL:
        raise ConfigError(f"{robot.name}: its last three joint axes do not meet in one point (they miss it by "
                          f"{miss * 1e3:.4g} mm): no spherical wrist")
    t = dh_from_axes(robot, _row_reason)
    g = _geometry_of(t.rows)
    return WristArmGeometry(np.linalg.solve(robot.X_WB, t.T_W0), g.d1, g.a2, g.s, g.a3, g.d4, g.d6, g.offsets,
                            t.signs, np.linalg.inv(t.T_nF))


def geometry(robot) -> WristArmGeometry:
    """The checked closed-form geometry of `robot`, or ConfigError (a DH table of another shape, a URDF arm
    whose axes have none: module docstring)."""
    dh = robot.dh
    source = robot.model if dh is None else dh
    hit = _GEOMETRY_CACHE.get(robot)
    if hit is None or hit[0] is not source:
        try:
            g = _geometry_of(tuple(dh)) if dh is not None else _geometry_of_axes(robot)
        except ConfigError as e:
            if dh is not None:
                raise
            g = ConfigError(f"{e}; closed-form IK is not available, use ikine_numeric")
        hit = (source, g)
        _GEOMETRY_CACHE[robot] = hit
    if isinstance(hit[1], ConfigError):
        raise ConfigError(str(hit[1]))
    return hit[1]


def has_closed_form(robot) -> bool:
    """Whether `robot` has the closed-form IK (a DH table or joint axes of the module docstring's shape)."""
    try:
        geometry(robot)
    except ConfigError:
        return False
    return True


_GEOMETRY_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def check_pose(X, name: str = "pose X") -> np.ndarray:
    """X as a (4, 4) rigid transform: finite, bottom row [0 0 0 1], orthonormal R; else ShapeError."""
    X = mat(X, (4, 4), name)
    if np.max(np.abs(X[3] - (0.0, 0.0, 0.0, 1.0))) > 1e-9:
        raise ShapeError(f"{name} must have bottom row [0, 0, 0, 1], got {X[3]}")
    check_rot(X[:3, :3], f"rotation part of {name}")
    return X


def frame0_of(robot) -> tuple:
    """(R_W0, p_W0) of frame 0 (base placement X_WB times the constant part of row 1), cached per robot."""
    g = geometry(robot)
    key = (robot.X_WB.tobytes(), id(g))
    hit = _FRAME0_CACHE.get(robot)
    if hit is None or hit[0] != key:
        A = robot.X_WB @ g.T_pre
        hit = (key, A[:3, :3].copy(), A[:3, 3].copy())
        _FRAME0_CACHE[robot] = hit
    return hit[1], hit[2]


_FRAME0_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def flange_in_frame0(robot, X, frame: str = "tip") -> tuple[np.ndarray, np.ndarray]:
    """(R_06, p_06): pose of DH frame 6 in frame 0 from X = X_W<frame> ("tip" or "flange").

    The tip sits `robot.tool_length` along the flange z axis (eq. 2.26), with
    the flange's orientation.
    """
    X = check_pose(X)
    R, p = X[:3, :3], X[:3, 3]
    if frame == "tip":
        p = p - robot.tool_length * R[:, 2]
    elif frame != "flange":
        raise ConfigError(f"IK frame must be 'tip' or 'flange', got {frame!r}")
    R_W0, p_W0 = frame0_of(robot)
    T = geometry(robot).T_F6
    if T is not None:  # a URDF arm's flange is not DH frame 6
        R, p = R @ T[:3, :3], p + R @ T[:3, 3]
    return R_W0.T @ R, R_W0.T @ (p - p_W0)


def _wrist(R36, th4_free: float, sense: float = 1.0):
    """The two (or, singular, one) wrist solutions (theta4, theta5, theta6, flag) of R_36, the POSITIVE one
    first: the flag is the sign of sense * sin(theta5) (`_senses`).

    R_36 = RotX(pi/2) Rz(t4) RotX(-pi/2) Rz(t5) RotX(pi/2) Rz(t6)
         = Ry(-t4) Rz(t5) Ry(-t6) RotX(pi/2).
    Column 2 of R_36 is (s5 c4, -c5, s5 s4); theta6 comes from the residual
    rotation Rz(t6) = (R_35)^T R_36, so the pose is reproduced to round-off
    even where theta4 is ill-conditioned (sin t5 -> 0).
    """
    (r00, _, r02), (r10, r11, r12), (r20, _, r22) = R36
    if math.hypot(r02, r22) < DEGENERATE_TOL:
        cands = ((th4_free, Wrist.SINGULAR),)
    else:
        t4 = math.atan2(r22, r02)  # sin(theta5) > 0; the other branch has theta4 + pi, sin(theta5) < 0
        t4f = t4 + math.pi if t4 <= 0 else t4 - math.pi
        cands = ((t4, Wrist.POSITIVE), (t4f, Wrist.NEGATIVE)) if sense > 0 else ((t4f, Wrist.POSITIVE), (t4, Wrist.NEGATIVE))
    out = []
    for t4, flag in cands:
        c4, s4 = math.cos(t4), math.sin(t4)
        t5 = math.atan2(c4 * r02 + s4 * r22, -r12)
        c5, s5 = math.cos(t5), math.sin(t5)
        m00 = c4 * c5 * r00 + s5 * r10 + s4 * c5 * r20
        m10 = -s4 * r00 + c4 * r20
        out.append((t4, t5, math.atan2(m10, m00), flag))
    return out


def _senses(g: WristArmGeometry) -> tuple[float, float]:
    """(elbow, wrist) signs turning the table's sin(theta3 - pi/2), sin(theta5) into the arm's own q3 - q3*,
    q5 - q5* (module docstring): +1, +1 for a DH arm. With theta_i = s_i q_i + offset_i, q3 - q3* =
    s3 (theta3 - pi/2); q5* is -s5 offset5 shifted by k pi into (-pi/2, pi/2], q5 - q5* = s5 theta5 - k pi."""
    if g.signs is None:
        return 1.0, 1.0
    s3, s5 = float(g.signs[2]), float(g.signs[4])
    k = round(-s5 * float(g.offsets[4]) / math.pi)
    return s3, s5 * (-1.0 if k % 2 else 1.0)


def solve_branches(robot, X, frame: str = "tip", q_near=None) -> tuple[np.ndarray, list]:
    """Every closed-form branch before range handling: (Q (m, 6) [rad], [IKFlags] * m).

    theta_i come out of atan2 in (-pi, pi] (q_i = s_i (theta_i - offset_i)).
    UnreachableError when the wrist centre is outside the arm's reach.
    """
    g = geometry(robot)
    R06, p06 = flange_in_frame0(robot, X, frame)
    R = R06.tolist()
    px, py, pz = (p06 - g.d6 * R06[:, 2]).tolist()  # wrist centre, frame 0
    off = g.offsets
    sg = np.ones(6) if g.signs is None else g.signs
    qn = None if q_near is None else vec(q_near, 6, "q_near")
    e_sense, w_sense = _senses(g)

    # q1: (px, py) = Rz(t1) (x, s): x = +-sqrt(rho^2 - s^2) is the in-plane distance to axis 1
    rho2 = px * px + py * py
    x2 = rho2 - g.s * g.s
    if x2 < -REACH_TOL * max(1.0, g.s * g.s):
        raise UnreachableError(
            f"wrist centre at {math.sqrt(rho2):.6g} m from the axis of joint 1 is closer than the "
            f"lateral offset |d2 + d3| = {abs(g.s):.6g} m: pose unreachable"
        )
    x = math.sqrt(max(x2, 0.0))
    if x < DEGENERATE_TOL and abs(g.s) < DEGENERATE_TOL:
        shoulders = (((0.0 if qn is None else sg[0] * qn[0]) + off[0], 0.0, Shoulder.SINGULAR),)
    else:
        phi = math.atan2(py, px)
        shoulders = ((phi - math.atan2(g.s, x), x, Shoulder.FRONT), (phi - math.atan2(g.s, -x), -x, Shoulder.BACK))
        if x < DEGENERATE_TOL:  # lateral offset: front and back coincide
            shoulders = shoulders[:1]

    Z = pz - g.d1
    a3, d4 = g.a3, g.d4
    th4_free = (0.0 if qn is None else sg[3] * qn[3]) + off[3]
    Q, flags, far = [], [], []
    for t1, xi, sflag in shoulders:
        # planar arm in frame 2 before theta2: u = Rz(t2) (a3 + d4 sin t3, -d4 cos t3)
        ux, uy = xi - g.a2, -Z
        u2 = ux * ux + uy * uy
        k = (u2 - a3 * a3 - d4 * d4) / (2.0 * a3 * d4)  # = sin t3 = cos(beta)
        if abs(k) > 1.0 + REACH_TOL:  # this shoulder branch cannot reach; the other may
            far.append(math.sqrt(u2))
            continue
        k = min(1.0, max(-1.0, k))
        beta = math.acos(k)
        if math.sqrt(1.0 - k * k) < DEGENERATE_TOL:
            elbows = ((beta, Elbow.SINGULAR),)
        else:
            be = beta if e_sense > 0 else -beta
            elbows = ((be, Elbow.POSITIVE), (-be, Elbow.NEGATIVE))
        c1, s1 = math.cos(t1), math.sin(t1)
        # columns j of R_06 seen along (c1, s1, 0), (-s1, c1, 0), z of frame 0
        w = [c1 * R[0][j] + s1 * R[1][j] for j in range(3)]
        v = [-s1 * R[0][j] + c1 * R[1][j] for j in range(3)]
        z = R[2]
        for b, eflag in elbows:
            t3 = b + HALF_PI
            t2 = math.atan2(uy, ux) - math.atan2(-d4 * math.cos(t3), a3 + d4 * math.sin(t3))
            c, s = math.cos(t2 + t3), math.sin(t2 + t3)
            # R_03 = Rz(t1) RotX(-pi/2) Rz(t2 + t3); R_36 = R_03^T R_06
            R36 = (
                [c * w[j] - s * z[j] for j in range(3)],
                [-s * w[j] - c * z[j] for j in range(3)],
                v,
            )
            for t4, t5, t6, wflag in _wrist(R36, th4_free, w_sense):
                Q.append((t1, t2, t3, t4, t5, t6))
                flags.append(_FLAGS[sflag, eflag, wflag])
    if not Q:
        raise UnreachableError(
            f"wrist centre at {min(far):.6g} m from the joint-2 axis (nearest shoulder branch) is outside "
            f"the reach [{abs(a3 - d4):.6g}, {a3 + d4:.6g}] m (|a3 - d4|, a3 + d4): pose unreachable"
        )
    Q = np.array(Q) - off
    return (Q if g.signs is None else Q * g.signs), flags


def shift_into_range(Q, lower, upper, ref, tol: float = RANGE_TOL):
    """Shift each joint of Q (m, n) by 2 pi k into [lower, upper], nearest `ref` (n,).

    Returns (Q_shifted, valid) where valid (m,) is False for rows with a joint
    no shift brings into range (within `tol`).
    """
    Q = np.atleast_2d(Q)
    k_lo = np.ceil((lower - tol - Q) / TWO_PI)
    k_hi = np.floor((upper + tol - Q) / TWO_PI)
    k = np.minimum(np.maximum(np.round((ref - Q) / TWO_PI), k_lo), k_hi)
    return Q + TWO_PI * k, np.all(k_lo <= k_hi, axis=1)


def ikine_all(robot, X, frame: str = "tip", include_flags: bool = False, q_near=None, limits: bool = True):
    """Every closed-form IK solution of the pose `X` (eq. 2.29), up to 8.

    X: (4, 4) pose of `frame` ("tip": robot.fkine(q, "tip") convention with the
    current tool length; or "flange") in the world frame W [m].
    Returns a list of (6,) joint vectors [rad] (or (q, IKFlags) pairs with
    `include_flags`), ordered front/back, elbow +/-, wrist +/-. With `limits`
    (default) each joint is shifted by 2 pi into its range nearest 0 and
    branches outside the ranges are dropped (the list may be empty); without,
    raw branches are returned. `q_near` only fixes the free joint at a
    shoulder or wrist singularity. UnreachableError when the pose is outside
    the workspace; ConfigError for a DH table of another shape.
    """
    Q, flags = solve_branches(robot, X, frame, q_near)
    if limits:
        lim = robot.limits
        Q, ok = shift_into_range(Q, lim.lower, lim.upper, 0.0)
        Q, flags = Q[ok], [f for f, o in zip(flags, ok) if o]
    return list(zip(Q, flags)) if include_flags else list(Q)


def ikine(robot, X, q_near=None, frame: str = "tip", weights=None, include_flags: bool = False):
    """The closed-form IK solution nearest `q_near` (default: q = 0).

    Every joint is shifted by 2 pi within its range nearest q_near, then the
    branch with the smallest weighted distance sum_i w_i (q_i - q_near_i)^2
    wins (weights: (6,) >= 0, default all 1). UnreachableError when the pose
    is outside the workspace or no branch lies inside the joint ranges.
    """
    ref = np.zeros(robot.n) if q_near is None else vec(q_near, robot.n, "q_near")
    w = np.ones(robot.n) if weights is None else vec(weights, robot.n, "weights")
    if np.any(w < 0):
        raise ConfigError(f"weights must be >= 0, got {w}")
    Q, flags = solve_branches(robot, X, frame, ref)
    lim = robot.limits
    Q, ok = shift_into_range(Q, lim.lower, lim.upper, ref)
    if not np.any(ok):
        raise UnreachableError(
            f"pose reachable, but none of its {len(flags)} IK branches "
            f"({', '.join(f'{f.shoulder.value}/{f.elbow.value}/{f.wrist.value}' for f in flags)}) "
            f"lies inside the joint ranges [{np.round(np.degrees(lim.lower), 1)}, {np.round(np.degrees(lim.upper), 1)}] deg"
        )
    cost = np.where(ok, ((Q - ref) ** 2) @ w, np.inf)
    i = int(np.argmin(cost))
    return (Q[i], flags[i]) if include_flags else Q[i]


def ikine_numeric(
    robot, X, q0, frame: str = "tip", tol: float = 1e-10, max_iter: int = 100, damping: float = 1e-6, max_step: float = 0.5
) -> np.ndarray:
    """Damped least-squares (Levenberg-Marquardt) IK on the Pinocchio model, for any arm.

    Iterates dq = J^T (J J^T + damping^2 I)^-1 e with the world-frame error
    e = (p_d - p, log3(R_d R^T)) [m, rad] and the LOCAL_WORLD_ALIGNED frame
    Jacobian, step norm capped at `max_step` [rad], q clipped to the joint
    ranges. Converged when |e| < `tol`; UnreachableError after `max_iter`
    iterations otherwise (the pose may be unreachable, or q0 too far).
    """
    X = check_pose(X)
    q = np.clip(robot.check_q(q0, "q0"), robot.limits.lower, robot.limits.upper)
    fid = robot._fid(frame)
    model, data = robot.model, robot.data
    R_d, p_d = X[:3, :3], X[:3, 3]
    lam2 = damping * damping * np.eye(6)
    for it in range(max_iter + 1):
        pin.forwardKinematics(model, data, q)
        M = pin.updateFramePlacement(model, data, fid)
        e = np.concatenate([p_d - M.translation, log3(R_d @ M.rotation.T)])
        err = float(np.linalg.norm(e))
        if err < tol:
            return q
        if it == max_iter:
            break
        J = pin.computeFrameJacobian(model, data, q, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        dq = J.T @ np.linalg.solve(J @ J.T + lam2, e)
        n = float(np.linalg.norm(dq))
        if n > max_step:
            dq *= max_step / n
        q = np.clip(q + dq, robot.limits.lower, robot.limits.upper)
    fail = UnreachableError(
        f"numerical IK did not converge in {max_iter} iterations: |e| = {err:.3g} (> tol {tol:g}; "
        f"position {np.linalg.norm(e[:3]):.3g} m, rotation {np.linalg.norm(e[3:]):.3g} rad) "
        f"at q = {np.round(q, 4)}; the pose may be unreachable or q0 too far from a solution"
    )
    fail.residual = (float(np.linalg.norm(e[:3])), float(np.linalg.norm(e[3:])))  # [m], [rad]
    raise fail


def ikine_near(
    robot, X, q_near, frame: str = "tip", tol: float = 1e-10, restarts: int = 24, seed: int = 0, max_iter: int = 200
) -> np.ndarray:
    """Numerical IK for any arm: a solution of the pose `X` near `q_near`, found robustly.

    Damped least squares (`ikine_numeric`) from q_near first; when that does
    not converge (a local minimum, a joint range in the way), from `restarts`
    starts drawn uniformly in the joint ranges (within +-pi) by a generator
    seeded with `seed` (reproducible), keeping the converged solution nearest
    q_near. For a redundant arm (n > 6) the solution then slides along its
    self-motion toward q_near: steps N (q_near - q), N the null-space
    projector of the tip Jacobian, each followed by a DLS correction back onto
    the pose, until the step is below 1e-9 rad (a local minimum of
    |q - q_near| on the set of solutions). UnreachableError, with the
    smallest residual seen, when no start converges.
    """
    X = check_pose(X)
    ref = np.clip(vec(q_near, robot.n, "q_near"), robot.limits.lower, robot.limits.upper)
    rng = np.random.default_rng(seed)
    lo, hi = np.maximum(robot.limits.lower, -math.pi), np.minimum(robot.limits.upper, math.pi)
    best, best_err, residual = None, math.inf, (math.inf, math.inf)
    for k in range(restarts + 1):
        q0 = ref if k == 0 else rng.uniform(lo, hi)
        try:
            q = ikine_numeric(robot, X, q0, frame=frame, tol=tol, max_iter=max_iter)
        except UnreachableError as e:
            residual = min(residual, e.residual, key=lambda r: r[0] + r[1])
            continue
        d = float(np.linalg.norm(q - ref))
        if d < best_err:
            best, best_err = q, d
        if k == 0:
            break  # the continuation from q_near: the solution on the same branch
    if best is None:
        raise UnreachableError(
            f"numerical IK did not converge from q_near nor from {restarts} other starts: smallest residual "
            f"{residual[0]:.3g} m, {residual[1]:.3g} rad (tol {tol:g}); the pose is out of reach"
        )
    q = best
    if robot.n > 6:
        fid = robot._fid(frame)
        for _ in range(200):
            J = pin.computeFrameJacobian(robot.model, robot.data, q, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
            step = (ref - q) - np.linalg.pinv(J) @ (J @ (ref - q))
            if float(np.linalg.norm(step)) < 1e-9:
                break
            try:
                q_new = ikine_numeric(robot, X, q + step, frame=frame, tol=tol, max_iter=max_iter)
            except UnreachableError:
                break
            if float(np.linalg.norm(q_new - ref)) >= float(np.linalg.norm(q - ref)) - 1e-12:
                break
            q = q_new
    return q
