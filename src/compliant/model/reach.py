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

`reach_check_path(robot, pose_at, times, name_at, q_near)` does the same
along a path sampled at `times` (a scenario's: every vertex and via point,
and at most 5 mm of arc apart, `SurfaceTrajectory.check_times`), and checks
that the joints move continuously between neighbours. A step is halved
(up to HALVINGS times) while a joint moves more than MAX_JUMP_DEG over it
or it changes the IK branch: closed form, the shoulder/elbow/wrist flags of
the two solutions differ; numeric, a joint moves more than
sigma_min / SIGMA_PER_DEG degrees, about the distance in q5 to the wrist
singularity, so a wrist flip (q4 + 180, -q5, q6 + 180: q5 moves twice that)
is caught near the singularity where q4 and q6 swing widely anyway. A step
still failing after the last halving is refused (the IK changed branch, or
no continuous motion exists there). Margins are checked on the kept
solutions only, not on a discarded branch the arm never visits.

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
#: reach_check_path: a joint moving more than this [deg] between neighbouring samples has left its IK branch,
#: halving the step at most HALVINGS times to tell (a continuous motion's step shrinks with it) [our choice]
MAX_JUMP_DEG = 10.0
HALVINGS = 7
#: sigma_min per degree of q5 from the wrist singularity (measured, below): a numeric arm's per-step jump bound
#: is sigma_min(q) / SIGMA_PER_DEG deg (a heuristic for arms whose branches the solver does not name)
SIGMA_PER_DEG = 0.0055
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


def _margins(robot, q, name, limit_margin_deg: float, sigma_min: float, L: float, frame: str) -> float:
    """sigma_min of J_n at q; UnreachableError when q is within limit_margin_deg of a joint limit or that is
    below sigma_min."""
    lim = robot.limits
    to_lo, to_hi = q - lim.lower, lim.upper - q
    gap = np.minimum(to_lo, to_hi)
    j = int(np.argmin(gap))
    if gap[j] < limit_margin_deg * D2R:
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
    return s


def _check_args(limit_margin_deg, sigma_min) -> None:
    if not (math.isfinite(limit_margin_deg) and limit_margin_deg >= 0):
        raise ConfigError(f"limit_margin_deg must be a finite angle >= 0, got {limit_margin_deg}")
    if not (math.isfinite(sigma_min) and sigma_min >= 0):
        raise ConfigError(f"sigma_min must be finite and >= 0, got {sigma_min}")


def _solver(robot, frame: str, flags: bool = False):
    """solve(X, q_seed, name) -> q: the IK solution nearest q_seed (closed form where the arm has it), or
    UnreachableError naming the point. flags: -> (q, IKFlags of the closed form or None)."""
    closed = ik.has_closed_form(robot)

    def solve(X, q, name):
        try:
            if closed:
                return robot.ikine(X, q_near=q, frame=frame, **({"include_flags": True} if flags else {}))
            q = ik.ikine_near(robot, X, q, frame=frame)
            return (q, None) if flags else q
        except UnreachableError as e:
            raise UnreachableError(f"point {name!r} is out of reach: {e}") from None

    return solve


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
    Only the given poses are checked: for a path, `reach_check_path`.
    """
    Xs = list(X_WE_list)
    names = [f"point {i}" for i in range(1, len(Xs) + 1)] if names is None else [str(n) for n in names]
    if len(names) != len(Xs):
        raise ConfigError(f"reach_check: {len(Xs)} poses but {len(names)} names; give one name per pose")
    _check_args(limit_margin_deg, sigma_min)
    q = vec(q_near, robot.n, "q_near")
    solve = _solver(robot, frame)
    L = characteristic_length(robot)
    out = []
    for X, name in zip(Xs, names):
        q = solve(X, q, name)
        _margins(robot, q, name, limit_margin_deg, sigma_min, L, frame)
        out.append(q.copy())
    return np.array(out).reshape(len(out), robot.n)


def reach_check_path(
    robot,
    pose_at,
    times,
    name_at,
    q_near,
    limit_margin_deg: float = 2.0,
    sigma_min: float = SIGMA_MIN,
    frame: str = "tip",
    max_jump_deg: float = MAX_JUMP_DEG,
    halvings: int = HALVINGS,
) -> np.ndarray:
    """`reach_check` along a path, continuous between its samples: (m, n) joint solutions [rad] at `times`.

    pose_at(t) -> (4, 4) pose of `frame` in W; times: increasing sample times [s] (a path's every vertex and
    points close enough that nothing between them matters, `SurfaceTrajectory.check_times`); name_at(t) ->
    the point's name for the error line. Each sample is solved from the previous solution and checked as in
    `reach_check`. Where a joint moves more than `max_jump_deg` between neighbours (numeric IK: or more than
    sigma_min / SIGMA_PER_DEG deg) or the closed form's branch flags differ, the IK may have left its branch
    (or the arm swings through a near-singularity between them): the interval is halved, its midpoint
    solved from the earlier neighbour, up to `halvings` times; a step that still jumps or changes branch
    then is refused, in one line naming the two points and the jump or the branches. Only the kept
    solutions are checked against the margins (module docstring).
    """
    ts = np.asarray(times, dtype=float)
    if ts.ndim != 1 or ts.size == 0 or not np.all(np.isfinite(ts)) or np.any(np.diff(ts) <= 0):
        raise ConfigError(f"reach_check_path: times must be a non-empty increasing sequence of finite seconds, got {times!r}")
    _check_args(limit_margin_deg, sigma_min)
    if not (math.isfinite(max_jump_deg) and max_jump_deg > 0):
        raise ConfigError(f"max_jump_deg must be a finite angle > 0, got {max_jump_deg}")
    solve = _solver(robot, frame, flags=True)
    closed = ik.has_closed_form(robot)
    L = characteristic_length(robot)
    bound = max_jump_deg * D2R
    branch = lambda f: f"{f.shoulder.value}/{f.elbow.value}/{f.wrist.value}"  # noqa: E731

    def keep(t, q):
        """sigma_min at the kept solution q at t, after its margin check."""
        return _margins(robot, q, name_at(t), limit_margin_deg, sigma_min, L, frame)

    def step(ta, a, tb, depth):
        """(q, flags, sigma_min) at tb from a = that at ta: solved from q_a, margins checked once kept; where
        it jumps or changes branch, through the midpoint."""
        qa, fa, sa = a
        qb, fb = solve(pose_at(tb), qa, name_at(tb))
        jump = np.abs(qb - qa)
        lim = bound if closed else min(bound, sa / SIGMA_PER_DEG * D2R)
        if jump.max() <= lim and fb == fa:
            return qb, fb, keep(tb, qb)
        if depth >= halvings:
            j, after = int(np.argmax(jump)), f"after {halvings} halvings of the step"
            what = [f"joint {j + 1} ({robot.model.names[j + 1]}) jumps {jump[j] / D2R:.1f} deg (> {lim / D2R:.3g} deg "
                    f"{after})"] if jump[j] > lim else []
            if fb != fa:
                what.append(f"the IK branch changes ({branch(fa)} -> {branch(fb)})" + ("" if what else f" {after}"))
            raise UnreachableError(
                f"between {name_at(ta)!r} and {name_at(tb)!r} {' and '.join(what)}: the arm has no continuous "
                f"motion there (a branch change, a singularity or a joint limit in the way)")
        tm = 0.5 * (ta + tb)
        return step(tm, step(ta, a, tm, depth + 1), tb, depth + 1)

    q, f = solve(pose_at(ts[0]), vec(q_near, robot.n, "q_near"), name_at(ts[0]))
    a = (q, f, keep(ts[0], q))
    out = [q]
    for ta, tb in zip(ts[:-1], ts[1:]):
        a = step(ta, a, tb, 0)
        out.append(a[0])
    return np.array(out).reshape(len(out), robot.n)
