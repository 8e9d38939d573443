"""A modified-DH table read off a serial arm's joint axes (the common-normal construction), for closed-form IK.

A URDF arm has no DH table, but its joint axes at q = 0 define one
(Khalil-Dombre, thesis 2.1.4; `dh`): z_i along axis i, x_i along the common
normal from axis i to axis i + 1 and the origin O_i where that normal leaves
axis i. Row i + 1 (frame i to frame i + 1) then reads

    a_{i+1}     = distance from axis i to axis i + 1 along x_i
    alpha_{i+1} = angle from z_i to z_{i+1} about x_i
    d_{i+1}     = from the normal's foot on axis i + 1 to O_{i+1}, along z_{i+1}
    theta_{i+1} = angle from x_i to x_{i+1} about z_{i+1} (the offset at q = 0)

Free choices: the sign of each z_i (joint i turns by theta_i = s_i q_i +
offset_i, s_i = +-1), the sign of x_i where two axes meet, O_i on axis i where
two axes are parallel (there: the foot of the previous normal, d_i = 0).
Frame 0 is frame 1 at q = 0 (row 1 = 0, 0, 0, 0), frame n has x_n = x_{n-1}
and its origin at the flange's projection onto axis n; the flange hangs on
frame n by a constant transform T_nF. `dh_from_axes` searches the sign
choices for a table that a caller's `row_ok` accepts (the closed-form
solver's shape, `ik`) and checks the result: the DH product reproduces the
model's flange pose at random joint values to `FK_TOL`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..errors import ConfigError
from .dh import DHRow, dh_transform

#: Two axes closer than this [m] meet; unit axes whose cross product is below this [rad] are parallel.
AXIS_TOL = 1e-9
#: The table must reproduce the model's flange pose to this [m, rad] at random configurations.
FK_TOL = 1e-9
FK_CHECKS = 8  # random configurations of that check [our choice]


@dataclass(frozen=True)
class AxesTable:
    """A modified-DH table of an arm (`rows`), theta_i = signs_i q_i + rows[i].theta_offset.

    T_W0: frame 0 in W; T_nF: the flange in the last DH frame (both (4, 4)).
    """

    rows: tuple[DHRow, ...]
    signs: np.ndarray
    T_W0: np.ndarray
    T_nF: np.ndarray

    def flange(self, q) -> np.ndarray:
        """X_WF(q) by the plain DH product (independent of Pinocchio)."""
        T = self.T_W0.copy()
        for row, s, qi in zip(self.rows, self.signs, q):
            T = T @ dh_transform(row, s * qi)
        return T @ self.T_nF


def joint_lines(robot) -> tuple[np.ndarray, np.ndarray]:
    """(points (n, 3), unit directions (n, 3)) of the joint axes in W at q = 0; ConfigError for a prismatic joint."""
    model = robot.model
    data = model.createData()
    q0 = np.zeros(robot.n)
    pin.computeJointJacobians(model, data, q0)
    pts, dirs = [], []
    for j in range(1, model.njoints):
        w = pin.getJointJacobian(model, data, j, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)[3:, model.idx_vs[j]]
        if abs(float(np.linalg.norm(w)) - 1.0) > AXIS_TOL:
            raise ConfigError(f"{robot.name}: joint {model.names[j]!r} is not revolute; the closed form needs revolute joints")
        pts.append(data.oMi[j].translation.copy())
        dirs.append(w / np.linalg.norm(w))
    return np.array(pts), np.array(dirs)


def wrist_miss(robot) -> float:
    """How far [m] the last three joint axes (at q = 0) are from meeting in one point: the largest distance
    from the point nearest all three (least squares) to any of them. 0 for a spherical wrist."""
    P, U = joint_lines(robot)
    A = np.zeros((3, 3))
    b = np.zeros(3)
    for p, u in zip(P[-3:], U[-3:]):
        M = np.eye(3) - np.outer(u, u)  # projector across the axis
        A += M
        b += M @ p
    c = np.linalg.lstsq(A, b, rcond=None)[0]
    return max(float(np.linalg.norm((np.eye(3) - np.outer(u, u)) @ (c - p))) for p, u in zip(P[-3:], U[-3:]))


def _normal(o_a, u_a, o_b, u_b):
    """Common normal of two lines: (foot on a, None if parallel; unit x from a to b, None if they meet; c).

    Parallel lines: c is the part of o_b - o_a across them; otherwise c = u_a x u_b normalised.
    """
    c = np.cross(u_a, u_b)
    nc = float(np.linalg.norm(c))
    w = o_b - o_a
    if nc < AXIS_TOL:  # parallel: the normal anywhere along a
        return None, None, w - np.dot(w, u_a) * u_a
    # minimise |o_a + t_a u_a - o_b - t_b u_b|
    b = float(np.dot(u_a, u_b))
    da, db = float(np.dot(u_a, w)), float(np.dot(u_b, w))
    den = 1.0 - b * b
    t_a, t_b = (da - b * db) / den, (b * da - db) / den
    fa, fb = o_a + t_a * u_a, o_b + t_b * u_b
    gap = float(np.linalg.norm(fb - fa))
    return fa, (None if gap < AXIS_TOL else (fb - fa) / gap), c / nc


def _angle(a, b, axis) -> float:
    return math.atan2(float(np.dot(np.cross(a, b), axis)), float(np.dot(a, b)))


def dh_from_axes(robot, row_ok) -> AxesTable:
    """The DH table of `robot`'s joint axes (module docstring) whose rows 2..n all pass `row_ok(i, row)`.

    row_ok(i, DHRow) -> None when row i (2..n) is acceptable, else a reason (str). ConfigError naming the
    first reason no sign choice avoids, or when the table does not reproduce the model's kinematics.
    """
    P, U = joint_lines(robot)
    n = len(P)
    X_WF0 = robot.fkine(np.zeros(n), "flange")
    why: list[tuple[int, str]] = []  # (row, reason) of every rejected choice

    def frames_of(i, z, F, x_prev):
        """Candidate frames i (0-based): (x, O) given z_i and the previous normal's foot F on axis i."""
        if i == n - 1:  # the last frame: x along the previous x, origin at the flange's projection on the axis
            return [(x_prev, P[i] + np.dot(X_WF0[:3, 3] - P[i], z) * z)]
        fa, x, c = _normal(P[i], z, P[i + 1], U[i + 1])
        if fa is None:  # parallel axes: the normal from F (d_i = 0)
            if np.linalg.norm(c) < AXIS_TOL:
                why.append((i + 2, f"axes {i + 1} and {i + 2} coincide"))
                return []
            return [(c / np.linalg.norm(c), P[i] if F is None else F)]
        return [(x, fa)] if x is not None else [(c, fa), (-c, fa)]  # axes that meet: x = +-(z_i x z_{i+1})

    def search(frames, signs, rows):
        """Every complete choice below these frames whose rows pass row_ok."""
        i = len(frames)  # the frame to build next (0-based)
        if i == n:
            yield frames, signs, rows
            return
        z0, x0, O0 = frames[-1]
        F = O0 + x0 * np.dot(P[i] - O0, x0)  # where the normal from axis i - 1 meets axis i
        for s in (1.0, -1.0):
            z = s * U[i]
            for x, O in frames_of(i, z, F, x0):
                row = DHRow(float(np.dot(F - O0, x0)), _angle(z0, z, x0), float(np.dot(O - F, z)), _angle(x0, x, z))
                reason = row_ok(i + 1, row)
                if reason is not None:
                    why.append((i + 1, reason))
                    continue
                yield from search([*frames, (z, x, O)], [*signs, s], [*rows, row])

    # of the tables that fit, the one nearest the URDF's own joint senses and zero offsets
    found = min((c for x, O in frames_of(0, U[0], None, None) for c in search([(U[0], x, O)], [1.0], [DHRow(0.0, 0.0, 0.0, 0.0)])),
                key=lambda c: (sum(s < 0 for s in c[1]), sum(abs(r.theta_offset) for r in c[2])), default=None)
    if found is None:
        deepest = max(why, key=lambda w: w[0], default=(0, "no frames"))[1]  # the row that no choice got past
        raise ConfigError(f"{robot.name}: no DH table of the closed form's shape: {deepest}")
    frames, signs, rows = found
    z, x, O = frames[0]
    T_W0 = np.eye(4)
    T_W0[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    T_W0[:3, 3] = O
    table = AxesTable(tuple(rows), np.array(signs), T_W0, np.eye(4))
    T_Wn = table.flange(np.zeros(n))  # with T_nF = I: the last DH frame at q = 0
    table = AxesTable(table.rows, table.signs, T_W0, np.linalg.solve(T_Wn, X_WF0))
    rng = np.random.default_rng(0)
    for q in rng.uniform(-math.pi, math.pi, size=(FK_CHECKS, n)):
        X, Y = table.flange(q), robot.fkine(q, "flange")
        err = max(float(np.max(np.abs(X[:3, 3] - Y[:3, 3]))), float(np.max(np.abs(X[:3, :3] - Y[:3, :3]))))
        if err > FK_TOL:
            raise ConfigError(f"{robot.name}: the DH table read off its axes misses its flange by {err:.3g} "
                              f"(> {FK_TOL:g}); the closed form does not apply")
    return table
