"""Joint-space motions (thesis 3.1.1): synchronisation on the slowest joint, ranges, robot limits."""

from types import SimpleNamespace

import numpy as np
import pytest

from compliant.errors import ConfigError, UnreachableError
from compliant.trajectory import JointTrajectory, limit_arrays

DEG = np.pi / 180
# Thesis Table A.2 (reference-data.md), entered here so the test does not depend on compliant.robots
TABLE_A2 = SimpleNamespace(
    lower=np.array([-160, -137.5, -150, -270, -105, -270]) * DEG,
    upper=np.array([160, 137.5, 150, 270, 120, 270]) * DEG,
    v_nominal=np.array([165, 150, 190, 295, 260, 440]) * DEG,
    v_max=np.array([278, 278, 356, 409, 800, 1125]) * DEG,
)


def peak_rates(traj, n=20001):
    _, v, a = traj.sample_many(np.linspace(0, traj.duration, n))
    return np.max(np.abs(v), axis=0), np.max(np.abs(a), axis=0)


def test_synchronised_quintic_timed_by_slowest_joint():
    q0 = np.zeros(6)
    q1 = np.array([90, -30, 45, 180, 10, -200]) * DEG
    traj = JointTrajectory.synchronised(q0, q1, TABLE_A2.v_nominal)
    own = 1.875 * np.abs(q1 - q0) / TABLE_A2.v_nominal
    np.testing.assert_allclose(traj.joint_times, own, rtol=1e-14)
    assert traj.duration == pytest.approx(np.max(own), rel=1e-14)
    j = traj.limiting_joint
    assert j == int(np.argmax(own))
    vpk, _ = peak_rates(traj)
    assert vpk[j] == pytest.approx(TABLE_A2.v_nominal[j], rel=1e-7)
    assert np.all(vpk <= TABLE_A2.v_nominal * (1 + 1e-12))
    # all joints start and finish together, at rest
    p, v, a = traj.sample(traj.duration)
    np.testing.assert_allclose(p, q1, atol=1e-12)
    assert np.max(np.abs(v)) < 1e-12 and np.max(np.abs(a)) < 1e-10
    p_mid = traj.sample(0.5 * traj.duration)[0]
    np.testing.assert_allclose(p_mid, 0.5 * (q0 + q1), atol=1e-12)  # synchronous: straight line


def test_synchronised_trapezoid_attains_limits_of_slowest_joint():
    q0 = np.zeros(3)
    q1 = np.array([1.0, 2.0, -0.3])
    v, a = np.array([1.0, 1.0, 2.0]), np.array([3.0, 3.0, 3.0])
    traj = JointTrajectory.synchronised(q0, q1, v, a, profile="trapezoid")
    assert traj.limiting_joint == 1
    assert traj.duration == pytest.approx(2.0 / 1.0 + 1.0 / 3.0, rel=1e-14)
    vpk, apk = peak_rates(traj)
    assert vpk[1] == pytest.approx(1.0, rel=1e-12) and apk[1] == pytest.approx(3.0, rel=1e-12)
    assert np.all(vpk <= v * (1 + 1e-12)) and np.all(apk <= a * (1 + 1e-12))
    np.testing.assert_allclose(traj.sample(traj.duration)[0], q1, atol=1e-12)


def test_acceleration_limit_can_set_the_time():
    traj = JointTrajectory.synchronised([0.0, 0.0], [0.1, 1.0], v_max=[10.0, 10.0], a_max=[0.01, 10.0])
    assert traj.limiting_joint == 0
    assert traj.duration == pytest.approx(np.sqrt(5.773502691896258 * 0.1 / 0.01), rel=1e-12)
    _, apk = peak_rates(traj)
    assert apk[0] == pytest.approx(0.01, rel=1e-6)


def test_single_joint_moves_only_that_joint():
    q0 = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    traj = JointTrajectory.single(q0, 2, 1.3, TABLE_A2.v_max, lower=TABLE_A2.lower, upper=TABLE_A2.upper)
    assert traj.duration == pytest.approx(1.875 * 1.0 / TABLE_A2.v_max[2], rel=1e-14)
    for t in np.linspace(0, traj.duration, 11):
        p = traj.sample(t)[0]
        np.testing.assert_array_equal(np.delete(p, 2), np.delete(q0, 2))
    assert traj.sample(traj.duration)[0][2] == pytest.approx(1.3, abs=1e-14)


def test_target_outside_range_names_joint_value_and_range():
    q1 = np.zeros(6)
    q1[4] = 125 * DEG  # joint 5 range is -105 .. +120 deg
    with pytest.raises(UnreachableError) as e:
        JointTrajectory.synchronised(np.zeros(6), q1, TABLE_A2.v_max, lower=TABLE_A2.lower,
                                     upper=TABLE_A2.upper)
    msg = str(e.value)
    assert "joint 5" in msg and "125.00 deg" in msg and "-105.00, 120.00" in msg


def test_for_robot_uses_nominal_or_maximum_limits():
    q0, q1 = np.zeros(6), np.array([0.5, 0.5, 0.5, 0.5, 0.5, 0.5])
    nom = JointTrajectory.for_robot(TABLE_A2, q0, q1, speed="nominal")
    fast = JointTrajectory.for_robot(SimpleNamespace(limits=TABLE_A2), q0, q1, speed="max")
    assert nom.duration == pytest.approx(1.875 * 0.5 / np.min(TABLE_A2.v_nominal))
    assert fast.duration == pytest.approx(1.875 * 0.5 / np.min(TABLE_A2.v_max))
    assert fast.duration < nom.duration
    with pytest.raises(UnreachableError, match="joint 1"):
        JointTrajectory.for_robot(TABLE_A2, q0, np.r_[3.0, np.zeros(5)])
    with pytest.raises(ConfigError, match="speed"):
        JointTrajectory.for_robot(TABLE_A2, q0, q1, speed="fast")


def test_for_robot_with_the_package_robot():
    robots = pytest.importorskip("compliant.robots")
    robot = robots.rx160()
    lim = limit_arrays(robot)
    np.testing.assert_allclose(lim["v_max"], TABLE_A2.v_max, rtol=1e-12)
    np.testing.assert_allclose(lim["upper"], TABLE_A2.upper, rtol=1e-12)
    traj = JointTrajectory.for_robot(robot, np.zeros(6), np.full(6, 0.3))
    assert traj.duration == pytest.approx(1.875 * 0.3 / np.min(TABLE_A2.v_nominal))


@pytest.mark.parametrize("kwargs,err", [
    (dict(v_max=[1.0, -1.0]), ConfigError),
    (dict(v_max=[1.0, 1.0], duration=0.01), ConfigError),  # shorter than the minimum
    (dict(), ConfigError),  # nothing to time it with
    (dict(v_max=1.0, profile="trapezoid"), ConfigError),  # trapezoid needs a_max
    (dict(v_max=1.0, profile="bang-bang"), ConfigError),
    (dict(v_max=1.0, lower=[0.0, 0.0], upper=[0.0, 1.0]), ConfigError),  # empty range
])
def test_bad_joint_input(kwargs, err):
    with pytest.raises(err):
        JointTrajectory([0.0, 0.0], [1.0, 1.0], **kwargs)


def test_start_outside_range_and_nan():
    with pytest.raises(UnreachableError, match="start"):
        JointTrajectory([2.0], [0.0], v_max=1.0, lower=[-1.0], upper=[1.0])
    with pytest.raises(Exception, match="finite"):
        JointTrajectory([0.0, np.nan], [0.0, 0.0], v_max=1.0)
