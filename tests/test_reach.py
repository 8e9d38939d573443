"""reach_check: every point solved along the path, refused with one line when out of reach, near a limit or
near a singularity; the numeric IK behind it (ikine_near) on a 6- and a 7-joint URDF arm."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from compliant.errors import UnreachableError
from compliant.model import characteristic_length, reach_check, robot_from_source, rx160, scaled_sigma_min
from compliant.model.ik import ikine_near
from example_robots import line_poses as _line
from example_robots import needs_example_robots

D2R = np.pi / 180

Q_UR5 = np.deg2rad([10.0, -70.0, 90.0, -110.0, -80.0, 20.0])
Q_PANDA = np.deg2rad([10.0, -20.0, 5.0, -120.0, 10.0, 100.0, 30.0])


@pytest.fixture(scope="module")
def ur5():
    return robot_from_source("ur5", visuals=False)


@pytest.fixture(scope="module")
def panda():
    return robot_from_source("panda", visuals=False)




def _one_line(e):
    msg = str(e.value)
    assert "\n" not in msg
    return msg


@needs_example_robots
@pytest.mark.parametrize("which", ["ur5", "panda"])
def test_accepts_a_path_and_solves_it_continuously(which, ur5, panda):
    robot, q0 = (ur5, Q_UR5) if which == "ur5" else (panda, Q_PANDA)
    Xs = _line(robot, q0, dx=(0.05, -0.04, 0.03), steps=6)
    Q = reach_check(robot, Xs, [f"p{i}" for i in range(6)], q0)
    assert Q.shape == (6, robot.n)
    for q, X in zip(Q, Xs):
        np.testing.assert_allclose(robot.fkine(q), X, atol=1e-9)
    # continuity: 1.4 cm steps of the tip move the joints by a few degrees at most, no branch jump
    assert np.max(np.abs(np.diff(np.vstack([q0, Q]), axis=0))) < 5 * D2R


def test_closed_form_path_on_the_rx160():
    robot = rx160()
    q0 = np.deg2rad([10, 20, 80, 0, 60, 0])
    Xs = _line(robot, q0, dx=(0.1, 0.05, -0.05))
    Q = reach_check(robot, Xs, None, q0)
    for q, X in zip(Q, Xs):
        np.testing.assert_allclose(robot.fkine(q), X, atol=1e-9)
    assert np.max(np.abs(np.diff(Q, axis=0))) < 5 * D2R
    far = Xs[-1].copy()
    far[:3, 3] = (3.0, 0.0, 0.5)
    with pytest.raises(UnreachableError) as e:
        reach_check(robot, [Xs[0], far], ["start", "far away"], q0)
    assert _one_line(e).startswith("point 'far away' is out of reach: ")


@needs_example_robots
def test_refuses_a_point_out_of_reach(ur5):
    Xs = _line(ur5, Q_UR5, steps=2)
    Xs[1][:3, 3] = (1.5, 0.0, 0.3)  # the UR5 reaches 0.85 m
    with pytest.raises(UnreachableError) as e:
        reach_check(ur5, Xs, ["start", "too far"], Q_UR5)
    msg = _one_line(e)
    assert msg.startswith("point 'too far' is out of reach: numerical IK did not converge")
    # the residual it names is at least the distance beyond the reach
    res = float(msg.split("smallest residual ")[1].split(" m")[0])
    assert res > 0.5


@needs_example_robots
def test_refuses_a_point_one_degree_from_a_joint_limit(panda):
    q = Q_PANDA.copy()
    q[3] = panda.limits.upper[3] - 1.0 * D2R  # joint 4: -4.0 deg upper limit
    with pytest.raises(UnreachableError) as e:  # solved from q itself (the arm is redundant: from elsewhere,
        reach_check(panda, [panda.fkine(q)], ["elbow stretched"], q)  # another solution may keep clear of it)
    msg = _one_line(e)
    assert msg.startswith("point 'elbow stretched' is within 2 deg of a joint limit: joint 4 (panda_joint4)")
    assert "is 1.00 deg from its upper limit -4.00 deg" in msg
    # with a 0.5 degree margin the same point passes
    reach_check(panda, [panda.fkine(q)], ["elbow stretched"], q, limit_margin_deg=0.5)


@needs_example_robots
def test_refuses_a_point_at_a_singularity(ur5):
    q = Q_UR5.copy()
    q[4] = 0.3 * D2R  # wrist: joint 4 and 6 axes nearly in line
    with pytest.raises(UnreachableError) as e:
        reach_check(ur5, [ur5.fkine(Q_UR5), ur5.fkine(q)], ["ok", "wrist"], q)
    msg = _one_line(e)
    assert msg.startswith("point 'wrist' is near a singularity: sigma_min of the tip Jacobian (linear rows / 1.19 m)")
    # the measure: sigma_min shrinks linearly toward the singular pose, and is scale-free
    L = characteristic_length(ur5)
    s = [scaled_sigma_min(ur5, np.r_[q[:4], d * D2R, q[5]], L) for d in (0.0, 1.0, 2.0, 4.0)]
    assert s[0] < 1e-9 and s[1] < s[2] < s[3]
    np.testing.assert_allclose(s[2] / s[1], 2.0, rtol=0.01)


def test_sigma_measure_is_scale_free():
    """An arm twice as large, same joint angles: the same scaled sigma_min (J_v doubles, L doubles)."""
    from compliant.model import DHRow, Robot
    from compliant.model.rx160 import dh_table, link_inertials

    big = tuple(DHRow(2 * r.a, r.alpha, 2 * r.d, r.theta_offset) for r in dh_table(0.625))
    a = Robot.from_dh("a", dh_table(0.625), link_inertials("rx160"))
    b = Robot.from_dh("b", big, link_inertials("rx160"))
    q = np.deg2rad([10, 20, 80, 0, 60, 0])
    np.testing.assert_allclose(characteristic_length(b), 2 * characteristic_length(a))
    np.testing.assert_allclose(scaled_sigma_min(b, q), scaled_sigma_min(a, q), rtol=1e-12)


@needs_example_robots
def test_numeric_ik_from_far_starts_and_nearest_on_the_redundant_arm(ur5, panda):
    rng = np.random.default_rng(2)
    for robot in (ur5, panda):
        lo, hi = np.maximum(robot.limits.lower, -np.pi), np.minimum(robot.limits.upper, np.pi)
        for _ in range(3):
            X = robot.fkine(rng.uniform(lo, hi))
            q = ikine_near(robot, X, rng.uniform(lo, hi))
            np.testing.assert_allclose(robot.fkine(q), X, atol=1e-9)
    # 7 joints: the solution is where q_near - q has no component along the self-motion (nearest locally)
    q_near = Q_PANDA + np.deg2rad([8, -5, 6, 4, -7, 5, 3])
    q = ikine_near(panda, panda.fkine(Q_PANDA), q_near)
    J = pin.computeFrameJacobian(panda.model, panda.data, q, panda._fid("tip"), pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
    d = q_near - q
    null = d - np.linalg.pinv(J) @ (J @ d)
    assert np.linalg.norm(null) < 1e-6 * np.linalg.norm(d)
    assert np.linalg.norm(q - q_near) < np.linalg.norm(Q_PANDA - q_near)
