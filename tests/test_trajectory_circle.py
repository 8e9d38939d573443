"""Task-space lines and circles (thesis 3.1.2; the phase-3 circle of chapter 4)."""

import math

import numpy as np
import pytest

from compliant.errors import ConfigError, ShapeError
from compliant.trajectory import CircleArc, Line, full_circle

X, Y, Z = np.eye(3)


def fd_errors(traj, ts, h=1e-4):
    """Max |v - dp/dt|, |a - dv/dt| by central differences. For the slow thesis circle
    |p'''| ~ 1e-5, so the O(h^2) truncation is ~1e-14 and round-off eps |p| / h ~ 1e-12."""
    ev = ea = 0.0
    for t in ts:
        _, v, a = traj.sample(t)
        pp, vp, _ = traj.sample(t + h)
        pm, vm, _ = traj.sample(t - h)
        ev = max(ev, np.max(np.abs(v - (pp - pm) / (2 * h))))
        ea = max(ea, np.max(np.abs(a - (vp - vm) / (2 * h))))
    return ev, ea


@pytest.fixture
def thesis_circle():
    # contact point somewhere in front of robot 1; circle in the xz-plane of the compliance frame
    contact = np.array([1.2, 0.45, 0.9])
    return contact, CircleArc.from_start(contact, center_direction=X, radius=0.05, axes=(X, Z),
                                         peak_speed=0.02)


def test_thesis_circle_geometry_timing_and_speed(thesis_circle):
    contact, c = thesis_circle
    assert c.duration == pytest.approx(1.875 * 2 * math.pi * 0.05 / 0.02, rel=1e-15)
    assert c.duration == pytest.approx(29.452, abs=5e-4)
    ts = np.linspace(0, c.duration, 6001)
    p, v, a = c.sample_many(ts)
    r = p - c.center
    np.testing.assert_allclose(np.linalg.norm(r, axis=1), 0.05, rtol=1e-13)  # radius 5 cm
    np.testing.assert_allclose(p[:, 1], contact[1], atol=1e-15)  # stays in its xz-plane
    np.testing.assert_allclose(p[0], contact, atol=1e-15)  # starts at the contact point
    np.testing.assert_allclose(p[-1], contact, atol=1e-12)  # a full circle ends there too
    speed = np.linalg.norm(v, axis=1)
    assert speed[0] == 0.0 and speed[-1] < 1e-15 and np.linalg.norm(a[0]) < 1e-15  # at rest
    assert np.linalg.norm(c.sample(c.duration)[2]) < 1e-15
    assert np.max(speed) <= 0.02 * (1 + 1e-12)
    assert np.linalg.norm(c.sample(c.duration / 2)[1]) == pytest.approx(0.02, rel=1e-14)
    # tangential motion: v perpendicular to the radius, and the swept angle is a full turn
    assert np.max(np.abs(np.sum(v * r, axis=1))) < 1e-15
    assert c.length == pytest.approx(2 * math.pi * 0.05)
    assert c.center == pytest.approx(contact + 0.05 * X)


def test_circle_derivatives_match_finite_differences(thesis_circle):
    _, c = thesis_circle
    ev, ea = fd_errors(c, np.linspace(0.1, c.duration - 0.1, 41))
    assert ev < 1e-10 and ea < 1e-10
    fast = CircleArc([0.3, -0.2, 1.0], 0.2, normal=[1.0, 1.0, 1.0], start_angle=0.7, sweep=-2.5,
                     duration=1.5)
    ev, ea = fd_errors(fast, np.linspace(0.01, 1.49, 41), h=1e-5)
    assert ev < 1e-8 and ea < 1e-5  # |p'''| ~ 1e2 here: truncation ~ 2e-9 on v


def test_arc_in_an_arbitrary_plane():
    n = np.array([1.0, 2.0, -0.5])
    c = CircleArc([0.1, 0.2, 0.3], 0.3, normal=n, start_angle=0.4, sweep=1.2, peak_speed=0.5)
    nh = n / np.linalg.norm(n)
    np.testing.assert_allclose(c.normal, nh, atol=1e-15)
    p, v, _ = c.sample_many(np.linspace(0, c.duration, 501))
    np.testing.assert_allclose((p - c.center) @ nh, 0.0, atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(p - c.center, axis=1), 0.3, rtol=1e-14)
    # positive sweep turns counter-clockwise about the normal
    assert np.all(np.cross(p[1:-1] - c.center, v[1:-1]) @ nh > 0)
    ang = math.atan2((c.end - c.center) @ c.w, (c.end - c.center) @ c.u)
    assert ang == pytest.approx(0.4 + 1.2, abs=1e-12)
    assert c.duration == pytest.approx(1.875 * 0.3 * 1.2 / 0.5)


def test_from_start_rejects_out_of_plane_direction_and_keeps_start():
    with pytest.raises(ConfigError, match="not in the circle plane"):
        CircleArc.from_start([0, 0, 0], center_direction=Y, radius=0.05, axes=(X, Z), peak_speed=0.02)
    c = CircleArc.from_start([0, 0, 0], center_direction=-Z, radius=0.05, axes=(X, Z), sweep=-math.pi,
                             peak_speed=0.02)
    np.testing.assert_allclose(c.start, 0.0, atol=1e-15)
    np.testing.assert_allclose(c.end, [0.0, 0.0, -0.1], atol=1e-15)


def test_starting_at_translates_without_changing_timing(thesis_circle):
    _, c = thesis_circle
    moved = c.starting_at([0.0, 0.0, 0.0])
    assert moved.duration == c.duration
    for t in (0.0, 3.0, 17.0):
        p0, v0, a0 = c.sample(t)
        p1, v1, a1 = moved.sample(t)
        np.testing.assert_allclose(p1 - p0, -c.start, atol=1e-15)
        np.testing.assert_allclose(v1, v0, atol=1e-18)


def test_circle_reseed_from_contact_state_rejoins_the_circle(thesis_circle):
    _, c = thesis_circle
    p, v = c.start + np.array([0.0, 0.002, 0.001]), np.array([0.0, 0.01, 0.0])
    r = c.reseed(p, v, t_blend=2.0)
    np.testing.assert_allclose(r.sample(0.0)[0], p, atol=1e-15)
    np.testing.assert_allclose(r.sample(0.0)[1], v, atol=1e-15)
    for t in (2.0, 10.0, c.duration):
        np.testing.assert_allclose(r.sample(t)[0], c.sample(t)[0], atol=1e-15)


def test_full_circle_clockwise():
    c = full_circle([0, 0, 0], 1.0, axes=(X, Y), duration=2.0, clockwise=True)
    assert c.sweep == -2 * math.pi
    assert c.sample(0.5)[0][1] < 0  # first quarter goes towards -y


@pytest.mark.parametrize("kwargs,err", [
    (dict(radius=0.0), ConfigError),
    (dict(radius=-0.05), ConfigError),
    (dict(radius=float("nan")), ConfigError),
    (dict(sweep=0.0), ConfigError),  # zero-length circle
    (dict(peak_speed=0.0), ConfigError),
    (dict(peak_speed=-0.02), ConfigError),
    (dict(peak_speed=None), ConfigError),  # no timing
    (dict(duration=3.0), ConfigError),  # both timings
    (dict(axes=(X, X + 1e-3 * Y)), ConfigError),  # not orthonormal
    (dict(axes=(X, Z), normal=Y), ConfigError),  # both plane descriptions
    (dict(center=[0.0, np.nan, 0.0]), ShapeError),
])
def test_circle_bad_input(kwargs, err):
    args = dict(center=[0, 0, 0], radius=0.05, axes=(X, Z), peak_speed=0.02)
    args.update(kwargs)
    with pytest.raises(err):
        CircleArc(**args)


def test_line_min_time_straight_and_at_rest():
    p0, p1 = np.array([0.5, 0.0, 1.0]), np.array([0.5, 0.4, 1.3])
    line = Line(p0, p1, v_max=0.25, a_max=1.0)
    L = 0.5
    assert line.length == pytest.approx(L)
    assert line.duration == pytest.approx(max(1.875 * L / 0.25, math.sqrt(5.7735026919 * L / 1.0)))
    p, v, a = line.sample_many(np.linspace(0, line.duration, 2001))
    # every point on the segment, speed peak at the limit
    d = p - p0
    np.testing.assert_allclose(np.cross(d, line.direction), 0.0, atol=1e-15)
    assert np.max(np.linalg.norm(v, axis=1)) <= 0.25 * (1 + 1e-12)
    assert np.linalg.norm(line.sample(line.duration / 2)[1]) == pytest.approx(0.25, rel=1e-14)
    np.testing.assert_array_equal(line.sample(-1)[0], p0)
    np.testing.assert_allclose(line.sample(line.duration + 1)[0], p1, atol=1e-15)
    ev, ea = fd_errors(line, np.linspace(0.01, line.duration - 0.01, 31), h=1e-5)
    assert ev < 1e-9 and ea < 1e-7
    with pytest.raises(ConfigError):
        Line(p0, p1)
    with pytest.raises(ConfigError):
        Line(p0, p1, v_max=-1.0)
    assert Line(p0, p0, v_max=1.0).duration == 0.0
