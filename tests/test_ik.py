"""Closed-form and numerical inverse kinematics (thesis 2.2.2, eq. 2.29, Appendix C)."""

import math

import numpy as np
import pytest

from compliant.errors import ConfigError, ShapeError, UnreachableError
from compliant.robots import DHRow, JointLimits, Robot, rx160, rx160l
from compliant.robots.ik import Elbow, Shoulder, Wrist, ikine, ikine_all, ikine_numeric, solve_branches
from compliant.robots.rx160 import dh_table, limits, link_inertials
from compliant.robots.urdf import rx160_urdf

N_RANDOM = 10_000
SING_MARGIN = 1e-3  # skip configurations this near a singularity (|sin| or metres)


def wrap(a):
    return np.remainder(a + np.pi, 2 * np.pi) - np.pi


def rotation_angle(R):
    """Angle [rad] of each rotation in a stack (k, 3, 3), accurate near 0."""
    w = 0.5 * np.stack([R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]], axis=1)
    c = 0.5 * (np.trace(R, axis1=1, axis2=2) - 1.0)
    return np.arctan2(np.linalg.norm(w, axis=1), c)


def near_singular(robot, q):
    """Independent of the IK code: wrist |sin q5|, elbow |sin q3|, wrist centre to axis 1 (Table 2.1 geometry)."""
    a2, a3, d4 = robot.dh[1].a, robot.dh[2].a, robot.dh[3].d
    x = a2 + a3 * np.sin(q[:, 1]) + d4 * np.sin(q[:, 1] + q[:, 2])
    return (np.abs(np.sin(q[:, 4])) < SING_MARGIN) | (np.abs(np.sin(q[:, 2])) < SING_MARGIN) | (np.abs(x) < SING_MARGIN)


def check_pose_error(robot, X_expected, Qs, frame="tip"):
    """Max position [m] and rotation [rad] error of fkine(q) for every q against X (k, 4, 4)."""
    Y = np.array([robot.fkine(q, frame) for q in Qs])
    dp = np.linalg.norm(Y[:, :3, 3] - X_expected[:, :3, 3], axis=1)
    dr = rotation_angle(Y[:, :3, :3] @ np.transpose(X_expected[:, :3, :3], (0, 2, 1)))
    return dp.max(), dr.max()


@pytest.mark.parametrize("make", [rx160, rx160l])
def test_random_poses_all_solutions_reproduce_and_contain_original(make):
    robot = make()
    rng = np.random.default_rng(2024 if make is rx160 else 2025)
    Q = rng.uniform(robot.limits.lower, robot.limits.upper, size=(N_RANDOM, 6))
    skip = near_singular(robot, Q)
    n_skipped = int(skip.sum())
    print(f"{robot.name}: skipped {n_skipped} of {N_RANDOM} configurations within {SING_MARGIN} of a singularity")
    assert n_skipped < 0.01 * N_RANDOM
    X_all, S_all, owner, n_sol, worst_match = [], [], [], [], 0.0
    for i, q in enumerate(Q[~skip]):
        X = robot.fkine(q)
        sols = robot.ikine_all(X)
        assert 1 <= len(sols) <= 8
        S = np.array(sols)
        assert np.all(S >= robot.limits.lower - 1e-9) and np.all(S <= robot.limits.upper + 1e-9)
        worst_match = max(worst_match, np.min(np.max(np.abs(wrap(S - q)), axis=1)))
        X_all.append(X)
        S_all.append(S)
        owner += [i] * len(sols)
        n_sol.append(len(sols))
    X_all = np.array(X_all)
    dp, dr = check_pose_error(robot, X_all[owner], np.concatenate(S_all))
    assert dp < 1e-9, f"position error {dp:.3g} m"
    assert dr < 1e-9, f"rotation error {dr:.3g} rad"
    assert worst_match < 1e-8, f"original configuration missing: nearest solution {worst_match:.3g} rad away"
    assert max(n_sol) == 8  # all eight branches occur inside the ranges


@pytest.mark.parametrize("make", [rx160, rx160l])
def test_ikine_with_q_near_returns_the_original(make):
    """ikine(X, q_near=q) gives back q itself, including the 2 pi shift of q4/q6 beyond +-180 deg."""
    robot = make()
    rng = np.random.default_rng(11)
    Q = rng.uniform(robot.limits.lower, robot.limits.upper, size=(2000, 6))
    Q = Q[~near_singular(robot, Q)]
    err = max(np.max(np.abs(robot.ikine(robot.fkine(q), q_near=q) - q)) for q in Q)
    assert err < 1e-8
    assert np.any(np.abs(Q[:, 3]) > np.pi) and np.any(np.abs(Q[:, 5]) > np.pi)


def brute_force_nearest(robot, X, q_near, w):
    """Every in-range 2 pi shift of every solution; the one with the smallest weighted distance."""
    shifts = 2 * np.pi * np.array(np.meshgrid(*[[-1, 0, 1]] * 6)).reshape(6, -1).T  # (729, 6)
    C = np.concatenate([q + shifts for q in ikine_all(robot, X, limits=False)])
    lo, hi = robot.limits.lower - 1e-9, robot.limits.upper + 1e-9
    C = C[np.all((C >= lo) & (C <= hi), axis=1)]
    return C[np.argmin(((C - q_near) ** 2) @ w)]


def test_ikine_picks_nearest_solution_weighted():
    robot = rx160()
    rng = np.random.default_rng(5)
    for _ in range(100):
        q = rng.uniform(robot.limits.lower, robot.limits.upper)
        q_near = rng.uniform(robot.limits.lower, robot.limits.upper)
        w = rng.uniform(0.1, 3.0, 6)
        X = robot.fkine(q)
        np.testing.assert_allclose(ikine(robot, X, q_near=q_near, weights=w), brute_force_nearest(robot, X, q_near, w), atol=1e-12)
    # a configuration next to one of the other branches selects that branch
    q = np.array([0.4, -0.3, 1.1, 0.6, 0.8, -0.5])
    for other, flags in ikine_all(robot, robot.fkine(q), include_flags=True):
        got, got_flags = ikine(robot, robot.fkine(q), q_near=other + 0.05, include_flags=True)
        np.testing.assert_allclose(got, other, atol=1e-12)
        assert got_flags == flags


def test_flags_match_joint_signs_and_orders():
    robot = rx160()
    q = np.array([0.4, -0.3, 1.1, 0.6, 0.8, -0.5])
    sols = ikine_all(robot, robot.fkine(q), include_flags=True, limits=False)
    assert len(sols) == 8
    for s, f in sols:
        assert f.elbow == (Elbow.POSITIVE if s[2] > 0 else Elbow.NEGATIVE)
        assert f.wrist == (Wrist.POSITIVE if s[4] > 0 else Wrist.NEGATIVE)
        # front: the wrist centre is on the +x side of frame 1 (link1 x axis)
        T1, pw = robot.fkine(s, "link1"), robot.fkine(s, "wrist")[:3, 3]
        assert f.shoulder == (Shoulder.FRONT if T1[:3, 0] @ (pw - T1[:3, 3]) > 0 else Shoulder.BACK)
    assert len({(f.shoulder, f.elbow, f.wrist) for _, f in sols}) == 8
    assert sols[0][1].shoulder == Shoulder.FRONT and sols[-1][1].shoulder == Shoulder.BACK
    assert {f.shoulder.value for _, f in sols} == {"front", "back"}  # str enums compare as strings


def test_wrist_singularity_q4_from_q_near():
    robot = rx160()
    q = np.array([0.3, -0.4, 1.0, 0.5, 0.0, -0.2])
    X = robot.fkine(q)
    got, flags = ikine(robot, X, q_near=q + np.array([0, 0, 0, 0.3, 0, 0]), include_flags=True)
    assert flags.wrist == Wrist.SINGULAR
    assert got[3] == pytest.approx(0.8, abs=1e-12)
    assert got[3] + got[5] == pytest.approx(q[3] + q[5], abs=1e-12)  # only q4 + q6 is determined
    sols = ikine_all(robot, X, include_flags=True)
    singular = [s for s, f in sols if f.wrist == Wrist.SINGULAR]
    assert len(singular) == 1 and singular[0][3] == 0.0  # q4 = 0 without q_near
    dp, dr = check_pose_error(robot, np.array([X] * len(sols)), [s for s, _ in sols])
    assert dp < 1e-12 and dr < 1e-12


def test_elbow_and_shoulder_singularities():
    robot = rx160()
    # stretched elbow (q3 = 0): both elbow branches coincide, flagged singular
    q = np.array([0.3, 0.4, 0.0, 0.5, 0.7, -0.2])
    X = robot.fkine(q)
    sols = ikine_all(robot, X, include_flags=True)
    assert any(f.elbow == Elbow.SINGULAR and np.max(np.abs(wrap(s - q))) < 1e-6 for s, f in sols)
    # wrist centre on the axis of joint 1: a2 + a3 sin q2 + d4 sin(q2 + q3) = 0, solved for q2
    a2, a3, d4, q3 = 0.15, 0.825, 0.625, 1.2
    A, B = a3 + d4 * math.cos(q3), d4 * math.sin(q3)
    q2 = -math.asin(a2 / math.hypot(A, B)) - math.atan2(B, A)
    q = np.array([0.3, q2, q3, 0.5, 0.7, -0.2])
    X = robot.fkine(q)
    assert np.hypot(*robot.fkine(q, "wrist")[:2, 3]) < 1e-14
    got, flags = ikine(robot, X, q_near=q + 0.01, include_flags=True)
    assert flags.shoulder == Shoulder.SINGULAR
    assert got[0] == pytest.approx(q[0] + 0.01)  # q1 free: taken from q_near
    dp, dr = check_pose_error(robot, X[None], [got])
    assert dp < 1e-12 and dr < 1e-12


def test_tool_length_and_flange_frame():
    robot = rx160()
    q = np.array([-0.7, 0.2, 0.9, -2.0, 1.0, 3.5])
    robot.set_tool_force(60.0)  # spring tool shorter than free length
    np.testing.assert_allclose(ikine(robot, robot.fkine(q), q_near=q), q, atol=1e-10)
    np.testing.assert_allclose(ikine(robot, robot.fkine(q, "flange"), q_near=q, frame="flange"), q, atol=1e-10)
    with pytest.raises(ConfigError, match="'tip' or 'flange'"):
        ikine(robot, robot.fkine(q), frame="sensor")


def test_general_family_member_offsets_and_base():
    """Lateral offset d2 + d3, a non-trivial row 1, theta offsets and a rotated base."""
    dh = (
        DHRow(0.2, 0.3, 0.5, 0.4),
        DHRow(0.1, -np.pi / 2, 0.12, -0.7),
        DHRow(0.7, 0.0, -0.05, 1.1),
        DHRow(0.0, np.pi / 2, 0.8, 0.2),
        DHRow(0.0, -np.pi / 2, 0.0, -0.3),
        DHRow(0.0, np.pi / 2, 0.2, 0.5),
    )
    X_WB = np.eye(4)
    c, s = math.cos(0.6), math.sin(0.6)
    X_WB[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
    X_WB[:3, 3] = [1.0, -2.0, 0.3]
    robot = Robot.from_dh("custom", dh, link_inertials("rx160"), JointLimits.unbounded(6), X_WB=X_WB)
    rng = np.random.default_rng(3)
    for q in rng.uniform(-np.pi, np.pi, size=(300, 6)):
        X = robot.fkine(q, "flange")
        sols = ikine_all(robot, X, frame="flange", limits=False)
        dp, dr = check_pose_error(robot, np.array([X] * len(sols)), sols, "flange")
        assert dp < 1e-9 and dr < 1e-9
        assert min(np.max(np.abs(wrap(s - q))) for s in sols) < 1e-7


def test_solutions_outside_ranges_are_dropped():
    lim = limits()
    lower, upper = lim.lower.copy(), lim.upper.copy()
    lower[0], upper[0] = -0.1, 0.1
    narrow = JointLimits(lower, upper, lim.v_nominal, lim.v_max, lim.tau_max, lim.encoder_res)
    robot = Robot.from_dh("narrow", dh_table(0.625), link_inertials("rx160"), narrow)
    X = robot.fkine(np.array([1.0, 0.2, 0.5, 0.0, 0.6, 0.0]))  # q1 = 1.0 and 1.0 - pi: both outside
    assert ikine_all(robot, X) == []
    raw = np.array(ikine_all(robot, X, limits=False))
    assert len(raw) >= 2 and np.all(np.abs(raw[:, 0]) > 0.1)
    with pytest.raises(UnreachableError, match="joint ranges"):
        ikine(robot, X)


def test_unreachable_poses_say_why():
    robot = rx160()
    X = robot.fkine(np.zeros(6))
    X[:3, 3] = [3.0, 0.0, 1.0]
    with pytest.raises(UnreachableError, match=r"outside the reach \[0\.2, 1\.45\] m"):
        robot.ikine_all(X)
    with pytest.raises(UnreachableError, match="outside the reach"):
        robot.ikine(X)
    # too close: wrist centre on axis 1 at shoulder height, 0.15 m from the joint-2 axis
    # for either shoulder branch, inside the inner radius |a3 - d4| = 0.2 m
    X = np.eye(4)
    X[:3, 3] = [0.0, 0.0, 0.55 + 0.11]
    with pytest.raises(UnreachableError, match=r"0\.15 m from the joint-2 axis"):
        ikine_all(robot, X, frame="flange")


def test_bad_pose_input():
    robot = rx160()
    X = robot.fkine(np.zeros(6))
    with pytest.raises(ShapeError, match=r"shape \(4, 4\)"):
        robot.ikine_all(X[:3])
    bad = X.copy()
    bad[0, 3] = np.nan
    with pytest.raises(ShapeError, match="finite"):
        robot.ikine(bad)
    bad = X.copy()
    bad[:3, :3] *= 1.01
    with pytest.raises(ShapeError, match="orthonormal"):
        robot.ikine_all(bad)
    bad = X.copy()
    bad[:3, 0] *= -1
    with pytest.raises(ShapeError, match="reflection"):
        robot.ikine_all(bad)
    bad = X.copy()
    bad[3] = [0, 0, 1, 1]
    with pytest.raises(ShapeError, match="bottom row"):
        robot.ikine_all(bad)
    with pytest.raises(ShapeError, match="q_near"):
        robot.ikine(X, q_near=np.zeros(5))
    with pytest.raises(ConfigError, match="weights"):
        robot.ikine(X, weights=-np.ones(6))


def test_unsupported_tables_point_to_numeric_ik(tmp_path):
    dh = list(dh_table(0.625))
    dh[3] = DHRow(0.0, -np.pi / 2, 0.625, 0.0)
    robot = Robot.from_dh("odd", dh, link_inertials("rx160"))
    with pytest.raises(ConfigError, match="row 4.*ikine_numeric"):
        ikine_all(robot, robot.fkine(np.zeros(6)))
    dh = list(dh_table(0.625))
    dh[4] = DHRow(0.0, -np.pi / 2, 0.05, 0.0)
    robot = Robot.from_dh("offset-wrist", dh, link_inertials("rx160"))
    with pytest.raises(ConfigError, match="spherical wrist needs d5 = 0"):
        solve_branches(robot, robot.fkine(np.zeros(6)))
    path = tmp_path / "offset-wrist.urdf"  # the RX160 with axis 5 moved 5 cm off axis 4: no spherical wrist
    path.write_text(rx160_urdf("rx160").replace('<origin xyz="0 0 0.625" rpy="0 0 0"/><parent link="link_4"/>',
                                                '<origin xyz="0.05 0 0.625" rpy="0 0 0"/><parent link="link_4"/>'))
    with pytest.raises(ConfigError, match="no spherical wrist.*ikine_numeric"):
        Robot.from_urdf(str(path)).ikine_all(np.eye(4))


def test_numeric_ik_on_urdf_robot(tmp_path):
    path = tmp_path / "rx160.urdf"
    path.write_text(rx160_urdf("rx160"))
    robot = Robot.from_urdf(str(path))
    rng = np.random.default_rng(9)
    for q in rng.uniform(robot.limits.lower * 0.8, robot.limits.upper * 0.8, size=(10, 6)):
        X = robot.fkine(q, "flange")
        got = ikine_numeric(robot, X, q + rng.uniform(-0.2, 0.2, 6), frame="flange")
        dp, dr = check_pose_error(robot, X[None], [got], "flange")
        assert dp < 1e-9 and dr < 1e-9
    X = robot.fkine(np.zeros(6), "flange")
    X[:3, 3] = [3.0, 0.0, 1.0]
    with pytest.raises(UnreachableError, match="did not converge in 30 iterations"):
        ikine_numeric(robot, X, np.zeros(6), frame="flange", max_iter=30)
