"""Differential kinematics against finite differences (thesis 2.2.3, 2.2.4)."""

import math

import numpy as np
import pytest

from compliant import kinematics as K
from compliant.errors import ConfigError, ShapeError, SingularityError
from compliant.robots import Robot, rx160, rx160l
from compliant.robots.urdf import rx160_urdf
from compliant.spatial import EULER_SETS, log3, rate_map

H = 1e-6  # central-difference step [rad]
RNG = np.random.default_rng(42)


def assert_rel(A, B, rel=1e-6):
    """|A - B| <= rel * max|B| elementwise (relative agreement at the matrix's scale)."""
    A, B = np.asarray(A), np.asarray(B)
    np.testing.assert_allclose(A, B, rtol=0, atol=rel * max(np.abs(B).max(), 1e-12))


def random_q(robot, k):
    return RNG.uniform(robot.limits.lower * 0.9, robot.limits.upper * 0.9, size=(k, robot.n))


def fd_twist_jacobian(pose, q, h=H):
    """(6, n) from a pose function: linear part d p / dq, angular part log(R(q+h) R(q-h)^T) / 2h."""
    cols = []
    for i in range(len(q)):
        dq = np.zeros(len(q))
        dq[i] = h
        Xp, Xm = pose(q + dq), pose(q - dq)
        cols.append(np.concatenate([(Xp[:3, 3] - Xm[:3, 3]) / (2 * h), log3(Xp[:3, :3] @ Xm[:3, :3].T) / (2 * h)]))
    return np.array(cols).T


@pytest.mark.parametrize("make", [rx160, rx160l])
@pytest.mark.parametrize("frame", ["tip", "flange", "sensor", "wrist"])
def test_jacob0_matches_finite_differences(make, frame):
    robot = make()
    for q in random_q(robot, 5):
        assert_rel(robot.jacob0(q, frame), fd_twist_jacobian(lambda x: robot.fkine(x, frame), q))


@pytest.mark.parametrize("link", [1, 2, 3, 4, 6])
def test_jacobian_point_matches_finite_differences(link):
    robot = rx160()
    p_link = np.array([0.12, -0.05, 0.3])

    def pose(q):
        T = robot.fkine(q, f"link{link}").copy()
        T[:3, 3] = T[:3, :3] @ p_link + T[:3, 3]  # the point, with the link's orientation
        return T

    for q in random_q(robot, 4):
        J = robot.jacobian_point(q, link, p_link)
        assert_rel(J, fd_twist_jacobian(pose, q))
        assert np.all(J[:, link:] == 0)  # eq. 2.33-2.34: joints after the link do not move it


@pytest.mark.parametrize("seq", ["XYZ", "ZYZ", "ZYX"])
def test_analytic_jacobian_is_derivative_of_pose_vector(seq):
    robot = rx160()
    for q in random_q(robot, 5):
        J_fd = np.zeros((6, 6))
        for i in range(6):
            dq = np.zeros(6)
            dq[i] = H
            d = K.pose_vector(robot, q + dq, seq) - K.pose_vector(robot, q - dq, seq)
            d[3:] = np.remainder(d[3:] + np.pi, 2 * np.pi) - np.pi  # angle wrap
            J_fd[:, i] = d / (2 * H)
        J_A = K.analytic_jacobian(robot, q, seq)
        assert_rel(J_A, J_fd)
        x = K.pose_vector(robot, q, seq)
        assert_rel(rate_map(x, seq) @ J_A, robot.jacob0(q))  # eq. 2.36 read backwards


@pytest.mark.parametrize("frame", ["tip", "wrist"])
def test_jdot_qd_matches_finite_difference_of_J_qd(frame):
    robot = rx160l()
    for q in random_q(robot, 5):
        qd = RNG.normal(size=6)
        fd = (robot.jacob0(q + H * qd, frame) - robot.jacob0(q - H * qd, frame)) @ qd / (2 * H)
        assert_rel(robot.jdot_qd(q, qd, frame), fd)


@pytest.mark.parametrize("seq", ["XYZ", "YZX", "XZX"])
def test_analytic_jdot_qd_matches_finite_difference(seq):
    robot = rx160()
    for q in random_q(robot, 5):
        qd = RNG.normal(size=6)
        fd = (K.analytic_jacobian(robot, q + H * qd, seq) - K.analytic_jacobian(robot, q - H * qd, seq)) @ qd / (2 * H)
        st = K.analytic_state(robot, q, qd, seq)
        assert_rel(st.JA_dot_qd, fd)
        np.testing.assert_allclose(st.JA_dot_qd, K.analytic_jdot_qd(robot, q, qd, seq), atol=1e-14)
        np.testing.assert_allclose(st.xd, K.analytic_jacobian(robot, q, seq) @ qd, atol=1e-14)
        np.testing.assert_allclose(st.x, K.pose_vector(robot, q, seq), atol=1e-14)


def test_analytic_jacobian_raises_at_euler_singularity():
    robot = rx160()
    # q = 0: the tip frame is world-aligned; q5 = pi/2 pitches it by 90 deg about y -> XYZ at gimbal lock
    q = np.array([0.0, 0.0, 0.0, 0.0, np.pi / 2, 0.0])
    R = robot.fkine(q)[:3, :3]
    assert abs(abs(R[0, 2]) - 1.0) < 1e-12  # |sin theta| = 1 for XYZ
    with pytest.raises(SingularityError, match="gimbal lock"):
        K.analytic_jacobian(robot, q, "XYZ")
    K.analytic_jacobian(robot, q, "ZYZ")  # another set is regular there
    with pytest.raises(ConfigError, match="unknown Euler set 'xyz'"):
        K.analytic_jacobian(robot, q, "xyz")
    with pytest.raises(ConfigError, match="valid intrinsic sets"):
        K.pose_vector(robot, q, "ABC")
    assert set(EULER_SETS) >= {"XYZ", "ZYZ"}


def test_inverse_differential_kinematics_round_trip():
    robot = rx160()
    for q in random_q(robot, 10):
        if K.singularities(robot, q, 0.1, 0.1, 0.1).any:
            continue
        qd = RNG.normal(size=6)
        v = robot.jacob0(q) @ qd
        np.testing.assert_allclose(K.inverse_diff_kinematics(robot, q, v), qd, atol=1e-9)  # eq. 2.41
        xd = K.analytic_jacobian(robot, q, "XYZ") @ qd
        np.testing.assert_allclose(K.inverse_diff_kinematics(robot, q, xd, seq="XYZ"), qd, atol=1e-9)
        qdd = RNG.normal(size=6)
        a = robot.jacob0(q) @ qdd + robot.jdot_qd(q, qd)  # eq. 2.38
        np.testing.assert_allclose(K.inverse_diff_kinematics_acc(robot, q, qd, a), qdd, atol=1e-9)  # eq. 2.43
        st = K.analytic_state(robot, q, qd, "XYZ")
        xdd = st.J_A @ qdd + st.JA_dot_qd  # eq. 2.39
        np.testing.assert_allclose(K.inverse_diff_kinematics_acc(robot, q, qd, xdd, seq="XYZ"), qdd, atol=1e-9)
    with pytest.raises(ShapeError, match=r"v_e must have shape \(6,\)"):
        K.inverse_diff_kinematics(robot, np.zeros(6), np.zeros(3))


def test_dls_inverse_bounded_near_singularity():
    robot = rx160()
    damping, threshold = 0.05, 0.05
    bound = max(1 / threshold, 1 / (2 * damping))
    norms_exact = []
    for q5 in (0.3, 1e-2, 1e-4, 1e-8, 0.0):
        J = robot.jacob0(np.array([0.2, -0.3, 1.0, 0.4, q5, 0.1]))
        Jd = K.dls_inverse(J, damping, threshold)
        assert np.linalg.norm(Jd, 2) <= bound * (1 + 1e-12)
        if q5 > 0:
            norms_exact.append(np.linalg.norm(np.linalg.inv(J), 2))
    assert norms_exact[-1] > 1e6  # the exact inverse blows up; the DLS one does not
    J = robot.jacob0(np.array([0.2, -0.3, 1.0, 0.4, 0.8, 0.1]))
    assert np.linalg.svd(J, compute_uv=False)[-1] > threshold
    np.testing.assert_allclose(K.dls_inverse(J, damping, threshold), np.linalg.inv(J), atol=1e-10)  # undamped away
    np.testing.assert_allclose(K.dls_inverse(J[:5], 0.0), np.linalg.pinv(J[:5]), atol=1e-10)  # damping 0: pseudo-inverse
    with pytest.raises(ShapeError, match="2-D"):
        K.dls_inverse(np.zeros(6))
    with pytest.raises(ConfigError, match="damping"):
        K.dls_inverse(J, damping=-1.0)


def test_manipulability():
    robot = rx160()
    q = np.array([0.2, -0.3, 1.0, 0.4, 0.8, 0.1])
    J = robot.jacob0(q)
    assert K.manipulability(J) == pytest.approx(abs(np.linalg.det(J)), rel=1e-10)
    assert K.manipulability(J[:4]) == pytest.approx(math.sqrt(np.linalg.det(J[:4] @ J[:4].T)), rel=1e-10)
    q[4] = 0.0
    assert K.manipulability(robot.jacob0(q)) < 1e-12


def test_singularity_detection_at_constructed_configurations():
    robot = rx160()
    regular = K.singularities(robot, np.array([0.2, -0.3, 1.0, 0.4, 0.8, 0.1]))
    assert not regular.any and regular.names == ()
    # wrist: q5 = 0 aligns axes 4 and 6
    r = K.singularities(robot, np.array([0.2, -0.3, 1.0, 0.4, 0.0, 0.1]))
    assert r.names == ("wrist",) and r.wrist_measure < 1e-15
    # elbow: q3 = 0 puts the forearm in line with the upper arm
    q = np.array([0.2, -0.3, 0.0, 0.4, 0.8, 0.1])
    r = K.singularities(robot, q)
    assert r.names == ("elbow",) and r.elbow_measure < 1e-15
    p2, p3, pw = (robot.fkine(q, f)[:3, 3] for f in ("link2", "link3", "wrist"))
    assert np.linalg.norm(np.cross(p3 - p2, pw - p3)) < 1e-12  # collinear: the arm is stretched
    # shoulder: wrist centre on the axis of joint 1
    a2, a3, d4, q3 = 0.15, 0.825, 0.625, 1.2
    A, B = a3 + d4 * math.cos(q3), d4 * math.sin(q3)
    q2 = -math.asin(a2 / math.hypot(A, B)) - math.atan2(B, A)
    q = np.array([0.3, q2, q3, 0.5, 0.7, -0.2])
    r = K.singularities(robot, q)
    assert r.names == ("shoulder",) and r.shoulder_distance < 1e-12
    # the measure is the distance: compare with the planar geometry of Table 2.1
    q[1] += 0.004
    x = a2 + a3 * math.sin(q[1]) + d4 * math.sin(q[1] + q3)
    r = K.singularities(robot, q)
    assert r.shoulder_distance == pytest.approx(abs(x), rel=1e-9) and r.shoulder == (abs(x) < 1e-2)
    assert K.singularities(robot, q, shoulder_tol=1e-3).names == ()
    # each singular configuration drops the rank of J
    for qs in ([0.2, -0.3, 1.0, 0.4, 0.0, 0.1], [0.2, -0.3, 0.0, 0.4, 0.8, 0.1], [0.3, q2, q3, 0.5, 0.7, -0.2]):
        assert np.linalg.svd(robot.jacob0(np.array(qs)), compute_uv=False)[-1] < 1e-9


def test_singularities_needs_the_family_shape(tmp_path):
    path = tmp_path / "offset-wrist.urdf"  # the RX160 with axis 5 moved 5 cm off axis 4: no spherical wrist
    path.write_text(rx160_urdf("rx160").replace('<origin xyz="0 0 0.625" rpy="0 0 0"/><parent link="link_4"/>',
                                                '<origin xyz="0.05 0 0.625" rpy="0 0 0"/><parent link="link_4"/>'))
    with pytest.raises(ConfigError, match="no spherical wrist"):
        K.singularities(Robot.from_urdf(str(path)), np.zeros(6))
