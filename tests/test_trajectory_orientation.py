"""Orientation interpolation: slerp (angle-axis) and XYZ Euler, checked on SO(3) by finite differences."""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from compliant.errors import ConfigError, ShapeError, SingularityError
from compliant.trajectory import EulerInterp, FixedOrientation, OrientationSlerp, right_jacobian


def rotvec(R):
    return Rotation.from_matrix(R).as_rotvec()


def expm(w):
    return Rotation.from_rotvec(w).as_matrix()


def fd_angular(traj, t, h=1e-5):
    """World angular velocity from log(R(t+h) R(t-h)^T) / 2h and its rate from w(t +- h).

    Both are central differences: O(h^2 |w''|) ~ 1e-10 for these O(1) rad/s motions."""
    Rp, wp, _ = traj.sample_rot(t + h)
    Rm, wm, _ = traj.sample_rot(t - h)
    return rotvec(Rp @ Rm.T) / (2 * h), (wp - wm) / (2 * h)


R0 = Rotation.from_euler("XYZ", [0.3, -0.4, 1.0]).as_matrix()
R1 = Rotation.from_euler("XYZ", [-1.0, 0.5, 2.5]).as_matrix()


def test_slerp_ends_and_geodesic():
    s = OrientationSlerp(R0, R1, 2.0)
    R, w, wd = s.sample(0.0)
    np.testing.assert_allclose(R, R0, atol=1e-15)
    assert not np.any(w) and not np.any(wd)
    R, w, wd = s.sample(2.0)
    np.testing.assert_allclose(R, R1, atol=1e-13)
    assert np.linalg.norm(w) < 1e-13 and np.linalg.norm(wd) < 1e-12
    # geodesic: w is always along the fixed rotation axis, and R(T/2) is the slerp midpoint
    for t in np.linspace(0.1, 1.9, 7):
        w = s.sample(t)[1]
        np.testing.assert_allclose(np.cross(w, s.axis), 0.0, atol=1e-13)
    mid = R0 @ expm(0.5 * rotvec(R0.T @ R1))
    np.testing.assert_allclose(s.sample(1.0)[0], mid, atol=1e-13)
    assert s.angle == pytest.approx(np.linalg.norm(rotvec(R0.T @ R1)))


def test_slerp_angular_rates_match_finite_differences():
    s = OrientationSlerp(R0, R1, 2.0)
    for t in np.linspace(0.05, 1.95, 9):
        _, w, wd = s.sample(t)
        w_fd, wd_fd = fd_angular(s, t)
        np.testing.assert_allclose(w, w_fd, atol=1e-8)
        np.testing.assert_allclose(wd, wd_fd, atol=1e-6)


def test_slerp_min_time_and_hold():
    s = OrientationSlerp(R0, R1, w_max=0.5, wd_max=10.0)
    assert s.duration == pytest.approx(1.875 * s.angle / 0.5)
    assert np.linalg.norm(s.sample(s.duration / 2)[1]) == pytest.approx(0.5, rel=1e-12)
    R, w, _ = s.sample(s.duration + 3.0)
    np.testing.assert_allclose(R, R1, atol=1e-13)
    assert np.linalg.norm(w) < 1e-14


def test_right_jacobian_against_finite_differences():
    rng = np.random.default_rng(5)
    for scale in (1e-4, 0.03, 0.7, 2.9):
        th = rng.normal(size=3)
        th *= scale / np.linalg.norm(th)
        thd = rng.normal(size=3)
        J, Jd = right_jacobian(th, thd)
        h = 1e-6
        # d/dt exp(theta) = exp(theta) [J theta_dot]x
        wb = rotvec(expm(th).T @ expm(th + h * thd)) / h
        np.testing.assert_allclose(J @ thd, wb, atol=1e-5)
        Jp, _ = right_jacobian(th + h * thd)
        Jm, _ = right_jacobian(th - h * thd)
        np.testing.assert_allclose(Jd, (Jp - Jm) / (2 * h), atol=1e-8)


def test_slerp_reseed_with_angular_velocity_is_exact_and_consistent():
    s = OrientationSlerp(R0, R1, 3.0)
    Rm = Rotation.from_euler("XYZ", [0.2, -0.3, 1.1]).as_matrix()
    w0, wd0 = np.array([0.3, -0.2, 0.5]), np.array([0.1, 0.4, -0.3])
    r = s.reseed(Rm, w0, wd0, t0=0.5)
    R, w, wd = r.sample(0.0)
    np.testing.assert_allclose(R, Rm, atol=1e-15)
    np.testing.assert_allclose(w, w0, atol=1e-15)
    np.testing.assert_allclose(wd, wd0, atol=1e-14)
    np.testing.assert_allclose(r.sample(r.duration)[0], R1, atol=1e-12)
    assert r.duration == pytest.approx(2.5)
    # the rotation-vector path is bent here, so this exercises J_r and J_r_dot
    for t in np.linspace(0.05, 2.45, 9):
        _, w, wd = r.sample(t)
        w_fd, wd_fd = fd_angular(r, t)
        np.testing.assert_allclose(w, w_fd, atol=1e-8)
        np.testing.assert_allclose(wd, wd_fd, atol=1e-6)


def test_slerp_reseed_with_own_state_reproduces_the_rest():
    s = OrientationSlerp(R0, R1, 3.0)
    R, w, wd = s.sample(1.2)
    r = s.reseed(R, w, wd, t0=1.2)
    for t in (0.3, 1.0, 1.8):
        for x, y in zip(r.sample(t), s.sample(1.2 + t)):
            np.testing.assert_allclose(x, y, atol=1e-12)


def test_euler_interp_angles_and_rotation():
    x0, x1 = np.array([0.3, -0.4, 1.0]), np.array([-1.0, 0.5, 2.5])
    e = EulerInterp(x0, x1, 2.0)
    x, xd, xdd = e.sample(0.7)
    assert x.shape == (3,)
    R, w, wd = e.sample_rot(0.7)
    # XYZ intrinsic = SciPy upper-case "XYZ" = Rx Ry Rz (eq. 2.6)
    np.testing.assert_allclose(R, Rotation.from_euler("XYZ", x).as_matrix(), atol=1e-14)
    np.testing.assert_allclose(e.sample_rot(0.0)[0], R0, atol=1e-14)
    np.testing.assert_allclose(e.sample_rot(2.0)[0], R1, atol=1e-13)
    for t in np.linspace(0.05, 1.95, 9):
        _, w, wd = e.sample_rot(t)
        w_fd, wd_fd = fd_angular(e, t)
        np.testing.assert_allclose(w, w_fd, atol=1e-8)
        np.testing.assert_allclose(wd, wd_fd, atol=1e-6)
    # Euler interpolation is not the geodesic (thesis parity, not optimality)
    s = OrientationSlerp(R0, R1, 2.0)
    assert np.linalg.norm(rotvec(e.sample_rot(1.0)[0].T @ s.sample(1.0)[0])) > 1e-3


def test_euler_from_rotations_takes_the_short_way():
    Ra = Rotation.from_euler("XYZ", [3.0, 0.1, -3.0]).as_matrix()
    Rb = Rotation.from_euler("XYZ", [-3.0, 0.2, 3.0]).as_matrix()
    e = EulerInterp.from_rotations(Ra, Rb, 1.0)
    d = e.angles.q1 - e.angles.q0
    assert np.all(np.abs(d) < math.pi)
    np.testing.assert_allclose(e.sample_rot(1.0)[0], Rb, atol=1e-13)


def test_euler_reseed_rot_and_singularity():
    e = EulerInterp([0.1, 0.2, 0.3], [0.5, -0.2, 1.0], 2.0)
    Rm = Rotation.from_euler("XYZ", [0.2, 0.1, 0.4]).as_matrix()
    w0 = np.array([0.1, 0.2, -0.1])
    r = e.reseed_rot(Rm, w0, None, t0=0.5)
    R, w, wd = r.sample_rot(0.0)
    np.testing.assert_allclose(R, Rm, atol=1e-14)
    np.testing.assert_allclose(w, w0, atol=1e-14)
    np.testing.assert_allclose(wd, 0.0, atol=1e-13)
    np.testing.assert_allclose(r.sample_rot(r.duration)[0], e.sample_rot(2.0)[0], atol=1e-13)
    locked = Rotation.from_euler("XYZ", [0.2, math.pi / 2, 0.4]).as_matrix()
    with pytest.raises(SingularityError):
        e.reseed_rot(locked, w0, None, t0=0.5)


def test_fixed_orientation_and_bad_input():
    f = FixedOrientation(R0, 1.0)
    R, w, wd = f.sample(5.0)
    np.testing.assert_array_equal(R, R0)
    assert not np.any(w) and not np.any(wd)
    with pytest.raises(ConfigError):
        f.reseed_rot(R1)
    back = f.reseed_rot(R1, t_blend=2.0)
    np.testing.assert_allclose(back.sample(2.0)[0], R0, atol=1e-13)
    with pytest.raises(ShapeError):
        OrientationSlerp(R0, 2 * R1, 1.0)  # not a rotation
    with pytest.raises(ConfigError):
        OrientationSlerp(R0, R1)  # no timing
    with pytest.raises(ConfigError):
        OrientationSlerp(R0, R1, w_max=-1.0)
    with pytest.raises(ConfigError):
        EulerInterp([0, 0, 0], [1, 1, 1], 1.0, seq="xyz")
