"""Via points (thesis 3.1): linear segments with parabolic blends, cubic splines."""

import numpy as np
import pytest

from compliant.errors import ConfigError, ShapeError
from compliant.trajectory import LinearParabolicBlend, SplineTrajectory

POINTS = np.array([[0.0, 0.0, 0.0], [1.0, 2.0, -0.5], [3.0, 1.0, -0.5], [4.0, 4.0, 1.0], [4.5, 4.0, 0.0]])
TIMES = np.array([0.0, 2.0, 4.0, 7.0, 9.0])


def fd_errors(traj, ts, h=1e-5):
    """Max |v - dp/dt| and |a - dv/dt| (central differences; O(h^2) ~ 1e-10 for these O(1) paths)."""
    ev = ea = 0.0
    for t in ts:
        _, v, a = traj.sample(t)
        pp, vp, _ = traj.sample(t + h)
        pm, vm, _ = traj.sample(t - h)
        ev = max(ev, np.max(np.abs(v - (pp - pm) / (2 * h))))
        ea = max(ea, np.max(np.abs(a - (vp - vm) / (2 * h))))
    return ev, ea


def away_from(ts, kinks, margin=1e-4):
    return [t for t in ts if np.min(np.abs(np.asarray(kinks).ravel() - t)) > margin]


def blend_kinks(b):
    return b._ts  # phase start times (M, k): the acceleration jumps there


def test_blend_ends_exact_and_via_points_within_stated_tolerance():
    a_max = np.array([3.0, 3.0, 2.0])
    b = LinearParabolicBlend(POINTS, TIMES, a_max=a_max)
    p, v, a = b.sample(0.0)
    np.testing.assert_array_equal(p, POINTS[0])
    assert not np.any(v)
    p, v, a = b.sample(b.duration)
    np.testing.assert_allclose(p, POINTS[-1], atol=1e-12)
    assert np.max(np.abs(v)) < 1e-12
    assert b.duration == TIMES[-1]
    for k in range(1, len(POINTS) - 1):
        off = np.abs(b.sample(TIMES[k])[0] - POINTS[k])
        # the stated deviation a tb^2 / 8 is exact at the via time, per axis
        np.testing.assert_allclose(off, b.via_deviation[k - 1], atol=1e-12)
        assert np.all(off <= b.tolerance + 1e-12)
    assert 0 < b.tolerance < 0.5


def test_blend_velocity_continuous_and_acceleration_within_limit():
    a_max = np.array([3.0, 3.0, 2.0])
    b = LinearParabolicBlend(POINTS, TIMES, a_max=a_max)
    eps = 1e-9
    for tk in np.unique(blend_kinks(b)):
        if 0 < tk < b.duration:
            np.testing.assert_allclose(b.sample(tk - eps)[1], b.sample(tk + eps)[1], atol=1e-7)
            np.testing.assert_allclose(b.sample(tk - eps)[0], b.sample(tk + eps)[0], atol=1e-7)
    ts = np.linspace(0, b.duration, 9001)
    _, v, a = b.sample_many(ts)
    assert np.all(np.abs(a) <= a_max)
    assert np.max(np.abs(a), axis=0) == pytest.approx(a_max)  # the blends use the limit
    ev, ea = fd_errors(b, away_from(np.linspace(0.01, b.duration - 0.01, 80), blend_kinks(b)))
    assert ev < 1e-8 and ea < 1e-6
    # on the linear part between blends the velocity is the segment velocity
    mid = 0.5 * (TIMES[1] + TIMES[2])
    np.testing.assert_allclose(b.sample(mid)[1], b.segment_velocities[1], atol=1e-12)
    np.testing.assert_allclose(b.segment_velocities[1], (POINTS[2] - POINTS[1]) / 2.0, atol=1e-14)


def test_blend_holds_at_rest_outside():
    b = LinearParabolicBlend(POINTS, TIMES, a_max=3.0)
    for t, p_end in ((-1.0, POINTS[0]), (b.duration, POINTS[-1]), (50.0, POINTS[-1])):
        p, v, a = b.sample(t)
        np.testing.assert_allclose(p, p_end, atol=1e-12)
        assert np.max(np.abs(v)) < 1e-12 and not np.any(a)


def test_blend_timed_by_v_max_respects_and_reaches_it():
    v_max, a_max = np.array([1.0, 1.5, 0.5]), np.array([4.0, 4.0, 4.0])
    b = LinearParabolicBlend(POINTS, v_max=v_max, a_max=a_max)
    _, v, a = b.sample_many(np.linspace(0, b.duration, 20001))
    assert np.all(np.abs(v) <= v_max * (1 + 1e-9))
    assert np.max(np.abs(v) / v_max) > 0.999  # some segment runs at the limit
    assert np.all(np.abs(a) <= a_max)
    np.testing.assert_allclose(b.sample(b.duration)[0], POINTS[-1], atol=1e-12)


def test_two_point_blend_is_a_trapezoid():
    b = LinearParabolicBlend([[0.0], [1.0]], [0.0, 2.0], a_max=2.0)
    tb = 0.5 * (2.0 - np.sqrt(4.0 - 4 * 1.0 / 2.0))
    np.testing.assert_allclose(b.blend_durations[:, 0], [tb, tb])
    assert b.sample(1.0)[0][0] == pytest.approx(0.5, abs=1e-14)
    assert b.sample(2.0)[0][0] == pytest.approx(1.0, abs=1e-14)


@pytest.mark.parametrize("kwargs,match", [
    (dict(times=[0.0, 2.0, 2.0, 5.0, 6.0], a_max=3.0), "strictly increasing"),
    (dict(times=[0.0, 2.0, 1.0, 5.0, 6.0], a_max=3.0), "strictly increasing"),
    (dict(times=TIMES, a_max=0.2), "too short|overlap"),
    (dict(times=TIMES, a_max=-1.0), "a_max"),
    (dict(times=TIMES), "a_max is required"),
    (dict(a_max=1.0), "times or v_max"),
    (dict(times=TIMES, a_max=3.0, v_max=0.1), "above v_max"),
])
def test_blend_bad_input(kwargs, match):
    with pytest.raises(ConfigError, match=match):
        LinearParabolicBlend(POINTS, **kwargs)


def test_spline_passes_through_via_points_with_continuous_velocity():
    s = SplineTrajectory(POINTS, TIMES)
    for k, t in enumerate(TIMES):
        np.testing.assert_allclose(s.sample(t)[0], POINTS[k], atol=1e-12)
    np.testing.assert_allclose(s.sample(0.0)[1], 0.0, atol=1e-12)  # clamped
    np.testing.assert_allclose(s.sample(TIMES[-1])[1], 0.0, atol=1e-12)
    eps = 1e-9
    for t in TIMES[1:-1]:
        for j in (1, 2):  # velocity and acceleration continuous at the knots
            np.testing.assert_allclose(s.sample(t - eps)[j], s.sample(t + eps)[j], atol=1e-6)
    ev, ea = fd_errors(s, away_from(np.linspace(0.01, 8.99, 60), TIMES))
    assert ev < 1e-8 and ea < 1e-6
    p, v, a = s.sample(20.0)
    np.testing.assert_allclose(p, POINTS[-1], atol=1e-12)
    assert np.max(np.abs(v)) < 1e-12


def test_spline_timed_by_limits_attains_them_exactly():
    v_max = np.array([1.0, 1.0, 0.25])
    s = SplineTrajectory(POINTS, v_max=v_max)
    _, v, a = s.sample_many(np.linspace(0, s.duration, 20001))
    ratio = np.max(np.abs(v), axis=0) / v_max
    assert np.max(ratio) <= 1 + 1e-9 and np.max(ratio) > 1 - 1e-6
    np.testing.assert_allclose(np.max(np.abs(v), axis=0), s.peak_velocity, rtol=1e-6)
    s2 = SplineTrajectory(POINTS, a_max=2.0)
    _, _, a2 = s2.sample_many(np.concatenate([s2.times, np.linspace(0, s2.duration, 5001)]))
    assert np.max(np.abs(a2)) == pytest.approx(2.0, rel=1e-9)


def test_spline_end_velocities_and_bc_types():
    s = SplineTrajectory(POINTS[:3, :2], TIMES[:3], v0=[1.0, 0.0], v1=[0.0, -1.0])
    np.testing.assert_allclose(s.sample(0.0)[1], [1.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(s.sample(TIMES[2])[1], [0.0, -1.0], atol=1e-12)
    s = SplineTrajectory(POINTS, TIMES, bc_type="natural")
    np.testing.assert_allclose(s.sample(0.0)[2], 0.0, atol=1e-12)


@pytest.mark.parametrize("args,kwargs,err", [
    ((POINTS, [0, 1, 1, 2, 3]), {}, ConfigError),
    ((POINTS, [0, 1, 2]), {}, ShapeError),
    ((POINTS[:1], [0.0]), {}, ShapeError),
    ((np.array([[0.0, np.nan], [1.0, 1.0]]), [0, 1]), {}, ShapeError),
    ((POINTS,), {}, ConfigError),
    ((POINTS,), dict(v_max=[1.0, 0.0, 1.0]), ConfigError),
    ((np.array([[0.0], [1.0], [1.0]]),), dict(v_max=1.0), ConfigError),  # repeated point, no times
    ((POINTS, TIMES), dict(bc_type="periodic-ish"), ConfigError),
])
def test_spline_bad_input(args, kwargs, err):
    with pytest.raises(err):
        SplineTrajectory(*args, **kwargs)
