"""Paths in surface coordinates, followed on plane, cylinder and sphere: the thesis circle
reproduced, start/end points, the quintic speed profile (peak speed, duration, surface arc
length), v and a against finite differences of p, omega against finite differences of R_WC,
paths staying on the surface, the stopping polyline's continuous velocity, and bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from compliant.errors import ConfigError, ShapeError
from compliant.spatial import rotx, roty, rotz
from compliant.trajectory import CircleArc
from compliant.trajectory.base import quintic_blend
from compliant.trajectory.surface import Cylinder, Plane, Sphere
from compliant.trajectory.surface_path import (
    SurfaceCircle,
    SurfaceLine,
    SurfacePolyline,
    SurfaceSpline,
    SurfaceTrajectory,
)

CIRCLE_AXES = (np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0]))  # as tasks/phases.py


def pose(R, p):
    X = np.eye(4)
    X[:3, :3], X[:3, 3] = R, p
    return X


X_GENERIC = pose(rotz(0.4) @ roty(-0.7) @ rotx(1.1), [0.5, -0.2, 0.3])


def skew_inv(S):
    return np.array([S[2, 1] - S[1, 2], S[0, 2] - S[2, 0], S[1, 0] - S[0, 1]]) / 2.0


# ---------------------------------------------------------------- the thesis circle


@pytest.mark.parametrize("start_angle", [0.0, 0.7, -2.0, math.pi])
def test_thesis_circle_on_the_plane_reproduces_circle_arc(start_angle):
    """A SurfaceCircle of 0.05 m on a Plane placed at the contact point = the CircleArc that
    tasks/phases.py builds (centre r along -x from the contact point at start angle 0, xz-plane
    of C, peak 0.02 m/s): p, v, a agree to 1e-12 over the whole circle and the held ends."""
    p_contact = np.array([0.61, 0.123, -0.05])
    c = math.cos(start_angle), math.sin(start_angle)
    d = -(c[0] * CIRCLE_AXES[0] + c[1] * CIRCLE_AXES[1])
    ref = CircleArc.from_start(p_contact, d, 0.05, axes=CIRCLE_AXES, peak_speed=0.02)
    tr = SurfaceTrajectory.placed(Plane(), SurfaceCircle.from_start((0.0, 0.0), 0.05, start_angle),
                                  p_contact, peak_speed=0.02)
    assert tr.duration == pytest.approx(ref.duration, rel=1e-15)
    assert tr.duration == pytest.approx(29.452, abs=5e-4)  # thesis 4.2
    assert np.allclose(tr.center, ref.center, atol=1e-15, rtol=0)
    err = 0.0
    for t in np.linspace(-1.0, ref.duration + 1.0, 4001):
        for x, y in zip(ref.sample(t), tr.sample(t), strict=True):
            err = max(err, float(np.max(np.abs(x - y))))
        R, w, wd = tr.sample_rot(t)
        assert np.array_equal(R, np.eye(3)) and not np.any(w) and not np.any(wd)
    assert err < 1e-12


def test_thesis_preload_is_the_depth():
    """tasks/phases.py moves the y reference preload into the plate: depth does the same."""
    p_contact = np.array([0.61, 0.123, -0.05])
    preload = 0.002
    path = SurfaceCircle.from_start((0.0, 0.0), 0.05, 0.0)
    ref = CircleArc.from_start(p_contact, -CIRCLE_AXES[0], 0.05, axes=CIRCLE_AXES, peak_speed=0.02)
    tr = SurfaceTrajectory.placed(Plane(), path, p_contact, peak_speed=0.02, depth=preload)
    for t in np.linspace(0.0, ref.duration, 301):
        p, v, a = ref.sample(t)
        p[1] = p_contact[1] + preload
        q, vq, aq = tr.sample(t)
        assert np.max(np.abs(p - q)) < 1e-12 and np.max(np.abs(v - vq)) < 1e-12 and np.max(np.abs(a - aq)) < 1e-12


# ---------------------------------------------------------------- cases on every surface

CASES = {
    "plane circle": (Plane((0.4, 0.3)), SurfaceCircle((0.02, -0.01), 0.05, 0.3, -1.5 * math.pi)),
    "plane spline": (Plane((0.4, 0.3)), SurfaceSpline([(0, 0), (0.05, 0.02), (0.1, -0.03), (0.12, 0.05)])),
    "cylinder circle": (Cylinder(0.08, 0.4), SurfaceCircle.from_start((0.0, 0.0), 0.05, 0.0)),
    "cylinder helix line": (Cylinder(0.08, 0.4), SurfaceLine((-0.1, -0.1), (0.3, 0.15))),
    "cylinder polyline": (Cylinder(0.08, 0.4), SurfacePolyline([(0, 0), (0.1, 0.0), (0.1, 0.08), (-0.05, 0.02)])),
    "cylinder spline": (Cylinder(0.08, 0.4), SurfaceSpline([(0, 0), (0.1, 0.03), (0.2, -0.05), (0.3, 0.0)])),
    "sphere circle": (Sphere(0.2), SurfaceCircle.from_start((0.0, 0.0), 0.05, 0.4)),
    "sphere circle far": (Sphere(0.2), SurfaceCircle((0.1, 0.15), 0.08, 0.0)),
    "sphere line": (Sphere(0.2), SurfaceLine((-0.2, -0.1), (0.3, 0.2))),
    "sphere polyline": (Sphere(0.2), SurfacePolyline([(0, 0), (0.1, 0.05), (0.15, -0.1)])),
    "sphere spline": (Sphere(0.2), SurfaceSpline([(0, 0), (0.05, 0.08), (0.12, 0.1), (0.2, 0.0)])),
}


def make(name, **kw):
    surf, path = CASES[name]
    kw.setdefault("peak_speed", 0.02)
    return SurfaceTrajectory(surf, path, kw.pop("X_WP", X_GENERIC), **kw)


def surface_length(surf, piece, n=200_000):
    """Independent surface arc length: the chord sum of n points along the piece, mapped onto the surface."""
    sig = np.linspace(0.0, piece.span, n + 1)
    P = np.array([surf.point(*piece.eval(s)[:2]) for s in sig])
    return float(np.sum(np.linalg.norm(np.diff(P, axis=0), axis=1)))


def to_P(tr, p):
    R, o = tr.X_WP[:3, :3], tr.X_WP[:3, 3]
    return R.T @ (p - o)


@pytest.mark.parametrize("name", list(CASES))
def test_start_end_and_speed_profile(name):
    surf, path = CASES[name]
    tr = make(name)
    # start and end at the path's (u, v) ends, in W
    assert np.allclose(tr.start, tr.point_W(*path.start_uv), atol=1e-15)
    assert np.allclose(tr.end, tr.point_W(*path.end_uv), atol=1e-12)
    # length measured on the surface: an independent chord sum
    for piece, L in zip(path.pieces, tr.lengths, strict=True):
        assert L == pytest.approx(surface_length(surf, piece, n=20_000), rel=1e-8)
    # quintic per stroke: T_i = 1.875 L_i / peak, peak at each stroke's mid-time
    assert tr.durations == pytest.approx([1.875 * L / 0.02 for L in tr.lengths], rel=1e-15)
    assert tr.duration == pytest.approx(sum(tr.durations), rel=1e-15)
    t0 = 0.0
    for L, T in zip(tr.lengths, tr.durations, strict=True):
        assert np.linalg.norm(tr.sample(t0 + 0.5 * T)[1]) == pytest.approx(0.02, rel=1e-10)
        # the surface speed IS the profile's s_dot = L h'(x) / T all along the stroke
        for x in np.linspace(0.0, 1.0, 41):
            sd = L * quintic_blend(x)[1] / T
            assert np.linalg.norm(tr.sample(t0 + x * T)[1]) == pytest.approx(sd, rel=1e-10, abs=1e-15)
        t0 += T
    speeds = [np.linalg.norm(tr.sample(t)[1]) for t in np.linspace(0.0, tr.duration, 2001)]
    assert max(speeds) <= 0.02 * (1 + 1e-10)
    # held ends, done()
    for t in (-1.0, 0.0):
        p, v, a = tr.sample(t)
        assert np.allclose(p, tr.start) and not np.any(v) and not np.any(a)
    p, v, a = tr.sample(tr.duration + 5.0)
    assert np.allclose(p, tr.end) and not np.any(v) and not np.any(a)
    assert tr.done(tr.duration) and not tr.done(0.999 * tr.duration)


@pytest.mark.parametrize("name", list(CASES))
@pytest.mark.parametrize("depth", [0.0, 0.003])
def test_v_a_omega_against_finite_differences(name, depth):
    tr = make(name, depth=depth)
    h = 1e-4
    ts = np.linspace(h, tr.duration - h, 97)
    for t in ts:
        f = tr.sample_frame(t)
        fm, fp = tr.sample_frame(t - h), tr.sample_frame(t + h)
        assert np.allclose(f.v, (fp.p - fm.p) / (2 * h), atol=1e-9, rtol=0)
        assert np.allclose(f.a, (fp.v - fm.v) / (2 * h), atol=1e-8, rtol=0)
        assert np.allclose(f.a, (fp.p - 2 * f.p + fm.p) / h**2, atol=1e-6, rtol=0)
        assert np.allclose(f.w, skew_inv((fp.R - fm.R) / (2 * h) @ f.R.T), atol=1e-8, rtol=0)
        assert np.allclose(f.wd, (fp.w - fm.w) / (2 * h), atol=1e-7, rtol=0)
        # R_WC = R_WP R_PC(u, v) and the contact point lies `depth` inside along y_C
        surf = tr.surface
        assert np.allclose(f.R, tr.X_WP[:3, :3] @ surf.frame(*f.uv), atol=1e-15)
        assert np.allclose(f.p - depth * f.R[:, 1], tr.point_W(*f.uv), atol=1e-15)


@pytest.mark.parametrize("name", [n for n in CASES if n.startswith("cylinder")])
def test_paths_on_the_cylinder_stay_on_it(name):
    tr = make(name)
    r = tr.surface.radius
    worst = 0.0
    for t in np.linspace(0.0, tr.duration, 3001):
        q = to_P(tr, tr.sample(t)[0])
        worst = max(worst, abs(math.hypot(q[0], q[1]) - r))
    assert worst < 1e-12
    trd = make(name, depth=0.004)  # pressed in by 4 mm: on the coaxial cylinder r - 4 mm
    for t in np.linspace(0.0, trd.duration, 301):
        q = to_P(trd, trd.sample(t)[0])
        assert abs(math.hypot(q[0], q[1]) - (r - 0.004)) < 1e-12


@pytest.mark.parametrize("name", [n for n in CASES if n.startswith("sphere")])
def test_paths_on_the_sphere_stay_on_it(name):
    tr = make(name)
    for t in np.linspace(0.0, tr.duration, 1001):
        assert abs(np.linalg.norm(to_P(tr, tr.sample(t)[0])) - tr.surface.radius) < 1e-12


@pytest.mark.parametrize("name", ["cylinder polyline", "sphere polyline"])
def test_polyline_stops_at_vertices_with_continuous_velocity(name):
    tr = make(name)
    path = CASES[name][1]
    t_vertex = np.cumsum([0.0, *tr.durations])
    for k, t in enumerate(t_vertex):
        f = tr.sample_frame(t)
        assert np.allclose(f.uv, path.points[k], atol=1e-12)
        for e in (-1e-7, 1e-7):  # both sides of the vertex: v and a tend to 0 (no jump)
            _, v, a = tr.sample(t + e)
            assert np.linalg.norm(v) < 1e-10 and np.linalg.norm(a) < 1e-5
    # dense sampling: no velocity step anywhere (|dv| per 1 ms bounded by max|a| 1 ms)
    ts = np.linspace(0.0, tr.duration, 5001)
    V = np.array([tr.sample(t)[1] for t in ts])
    A = np.array([tr.sample(t)[2] for t in ts])
    dt = ts[1] - ts[0]
    assert np.max(np.linalg.norm(np.diff(V, axis=0), axis=1)) <= 1.01 * np.max(np.linalg.norm(A, axis=1)) * dt


@pytest.mark.parametrize("name", ["plane spline", "cylinder spline", "sphere spline"])
def test_spline_passes_through_its_via_points(name):
    tr = make(name, X_WP=np.eye(4))
    path = CASES[name][1]
    piece = path.pieces[0]
    sig_via = [0.0, *piece.breaks, piece.span]
    for sg, q in zip(sig_via, path.points, strict=True):
        assert np.allclose(piece.eval(sg)[:2], q, atol=1e-15)
    # each via point's sigma is a knot of the sigma(s) table, where the interpolant is exact
    st = tr.strokes[0]
    knots = [st.sigma(s)[0] for s in st._s]
    for sg in sig_via:
        assert min(abs(k - sg) for k in knots) < 1e-15
    # and the sampled motion passes them: within half a sample spacing (<= 0.02 m/s dt in (u, v))
    ts = np.linspace(0.0, tr.duration, 4001)
    uv = np.array([tr.sample_frame(t).uv for t in ts])
    scale = 1.0 / math.cos(0.1 / 0.2) if isinstance(tr.surface, Sphere) else 1.0  # du = ds / cos(v/r)
    for q in path.points:
        assert np.min(np.hypot(*(uv - q).T)) < 0.55 * 0.02 * scale * (ts[1] - ts[0])


def test_timing_by_duration_and_placement():
    surf, path = CASES["sphere polyline"]
    a = SurfaceTrajectory(surf, path, X_GENERIC, duration=12.0)
    assert a.duration == pytest.approx(12.0, rel=1e-14)
    assert a.peak_speed == pytest.approx(1.875 * a.length / 12.0, rel=1e-15)
    R0 = rotz(0.3) @ rotx(-0.2)
    b = SurfaceTrajectory.placed(surf, path, [0.1, 0.2, 0.3], R0, peak_speed=0.02)
    f = b.sample_frame(0.0)
    assert np.allclose(f.p, [0.1, 0.2, 0.3], atol=1e-15) and np.allclose(f.R, R0, atol=1e-15)
    # built once, placed later (at contact): the same numbers, the original left as it was
    c = SurfaceTrajectory(surf, path, peak_speed=0.02)
    d = c.starting_at([0.1, 0.2, 0.3], R0)
    assert d.strokes is c.strokes and np.array_equal(c.X_WP, np.eye(4))
    for t in np.linspace(0.0, b.duration, 51):
        for x, y in zip(b.sample_frame(t)[:6], d.sample_frame(t)[:6], strict=True):
            assert np.array_equal(x, y)


def test_cheap_per_call_no_table_search_on_the_fast_path():
    """Lines and circles on the plane and the cylinder use sigma = s exactly (no table)."""
    for name in ("plane circle", "cylinder circle", "cylinder helix line", "cylinder polyline"):
        assert all(st.table is None for st in make(name).strokes)
    for name in ("plane spline", "sphere circle", "sphere line"):
        assert all(st.table is not None for st in make(name).strokes)


# ---------------------------------------------------------------- bad input


@pytest.mark.parametrize("build,exc,words", [
    (lambda: SurfacePolyline([]), ConfigError, ["polyline points_uv is empty", "at least 2"]),
    (lambda: SurfacePolyline([(0.0, 0.0)]), ConfigError, ["1 point(s)", "at least 2"]),
    (lambda: SurfacePolyline([(0, 0), (0.1, 0), (0.1, 0)]), ConfigError, ["points 1 and 2 coincide"]),
    (lambda: SurfacePolyline([0.0, 1.0, 2.0]), ShapeError, ["(N, 2)", "(3,)"]),
    (lambda: SurfaceSpline([]), ConfigError, ["spline via_uv is empty"]),
    (lambda: SurfaceCircle((0, 0), 0.0), ConfigError, ["circle radius", "> 0", "0.0"]),
    (lambda: SurfaceCircle((0, 0), -0.05), ConfigError, ["circle radius", "-0.05"]),
    (lambda: SurfaceCircle((0, 0), 0.05, sweep=0.0), ConfigError, ["sweep", "non-zero"]),
    (lambda: SurfaceLine((0, 0), (0, 0)), ConfigError, ["coincide"]),
    (lambda: SurfaceLine((0, 0), (0, float("nan"))), ConfigError, ["finite"]),
    (lambda: SurfaceTrajectory(Plane((0.4, 0.3)), SurfaceCircle((0.1, 0.0), 0.15), peak_speed=0.02),
     ConfigError, ["outside the plane", "|u| <= 0.2 m", "0.25"]),
    (lambda: SurfaceTrajectory(Cylinder(0.1, 0.2), SurfaceLine((0, 0), (0, 0.2)), peak_speed=0.02),
     ConfigError, ["outside the cylinder", "|v| <= 0.1 m"]),
    (lambda: SurfaceTrajectory(Sphere(0.2), SurfaceLine((0, 0), (0, 0.3)), peak_speed=0.02),
     ConfigError, ["outside the sphere", "max_elevation", "poles are singular"]),
    (lambda: SurfaceTrajectory(Plane(), SurfaceLine((0, 0), (1, 0))), ConfigError,
     ["exactly one of peak_speed"]),
    (lambda: SurfaceTrajectory(Plane(), SurfaceLine((0, 0), (1, 0)), peak_speed=-1.0), ConfigError,
     ["peak_speed", "> 0", "-1"]),
    (lambda: SurfaceTrajectory(Plane(), SurfaceLine((0, 0), (1, 0)), duration=0.0), ConfigError,
     ["duration", "> 0"]),
    (lambda: SurfaceTrajectory(Plane(), [(0, 0), (1, 0)], peak_speed=1.0), ConfigError,
     ["path must be a SurfaceCircle", "list"]),
    (lambda: SurfaceTrajectory(Plane(), SurfaceLine((0, 0), (1, 0)), np.eye(3), peak_speed=1.0), ShapeError,
     ["X_WP"]),
])
def test_bad_input_one_line(build, exc, words):
    with pytest.raises(exc) as e:
        build()
    msg = str(e.value)
    assert "\n" not in msg
    for w in words:
        assert w in msg, (w, msg)
