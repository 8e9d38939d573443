"""Work-piece surfaces as geometry: each point on its implicit surface, the compliance frame
orthonormal and right-handed with y_C the inward normal (the implicit function's gradient) and x_C
the unit u direction, the partials and frame rates equal to finite differences, bad input one line."""

from __future__ import annotations

import math

import numpy as np
import pytest

from compliant.errors import ConfigError
from compliant.trajectory.surface import Cylinder, Plane, Sphere

SURFACES = [
    ("plate", Plane((0.4, 0.3))),
    ("cylinder r=0.1", Cylinder(0.1, 0.5)),
    ("cylinder r=2", Cylinder(2.0)),
    ("sphere r=0.2", Sphere(0.2)),
    ("sphere r=3", Sphere(3.0)),
]


def implicit(surf, p):
    """(F(p), grad F) with F = 0 on the surface and grad F pointing OUT of the work-piece."""
    if isinstance(surf, Plane):
        return -p[1], np.array([0.0, -1.0, 0.0])
    if isinstance(surf, Cylinder):
        return math.hypot(p[0], p[1]) - surf.radius, np.array([p[0], p[1], 0.0])
    return float(np.linalg.norm(p)) - surf.radius, p.copy()


def chart_points(surf):
    """A grid of (u, v) inside the chart, up to 95 % of its limits."""
    if isinstance(surf, Plane):
        U, V = 0.2, 0.15
    elif isinstance(surf, Cylinder):
        U = 3.0 * surf.radius  # past half a turn: u wraps
        V = 0.25 if surf.length is not None else 1.0
    else:
        U, V = math.pi * surf.radius, surf.radius * surf.max_elevation
    return [(a * U, b * V) for a in (-0.95, -0.4, 0.0, 0.3, 0.95) for b in (-0.95, -0.5, 0.0, 0.6, 0.95)]


def skew_inv(S):
    return np.array([S[2, 1] - S[1, 2], S[0, 2] - S[2, 0], S[1, 0] - S[0, 1]]) / 2.0


@pytest.mark.parametrize("name,surf", SURFACES, ids=[s[0] for s in SURFACES])
def test_point_frame_and_normal(name, surf):
    for u, v in chart_points(surf):
        assert surf.contains(u, v)
        p = surf.point(u, v)
        F, grad = implicit(surf, p)
        assert abs(F) < 1e-15 * max(1.0, getattr(surf, "radius", 1.0)) * 10
        R = surf.frame(u, v)
        assert np.allclose(R.T @ R, np.eye(3), atol=1e-15)
        assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-15)
        x, y, z = R[:, 0], R[:, 1], R[:, 2]
        assert np.allclose(np.cross(x, y), z, atol=1e-15)
        # y_C is the INWARD normal: minus the outward gradient, normalised
        assert np.allclose(y, -grad / np.linalg.norm(grad), atol=1e-15)
        # x_C is the unit u direction and tangent
        pu, pv = surf.derivatives(u, v)[:2]
        assert np.allclose(x, pu / np.linalg.norm(pu), atol=1e-15)
        assert abs(grad @ pu) < 1e-15 * np.linalg.norm(grad) and abs(grad @ pv) < 1e-15 * np.linalg.norm(grad)
        assert np.allclose(surf.normal(u, v), y)


@pytest.mark.parametrize("name,surf", SURFACES, ids=[s[0] for s in SURFACES])
def test_origin_frame_is_P(name, surf):
    """At u = v = 0 every surface has P's axes and the point the tool meets along +y_P."""
    r = getattr(surf, "radius", 0.0)
    assert np.allclose(surf.point(0.0, 0.0), [0.0, -r, 0.0], atol=1e-15)
    assert np.array_equal(surf.frame(0.0, 0.0), np.eye(3))


@pytest.mark.parametrize("name,surf", SURFACES, ids=[s[0] for s in SURFACES])
def test_metric_of_the_chart(name, surf):
    """Plane, cylinder: (u, v) are arc lengths (|p_u| = |p_v| = 1, p_u . p_v = 0);
    sphere: |p_u| = cos(v / r) (u is arc length only on the equator), |p_v| = 1."""
    for u, v in chart_points(surf):
        pu, pv = surf.derivatives(u, v)[:2]
        expect_u = math.cos(v / surf.radius) if isinstance(surf, Sphere) else 1.0
        assert np.linalg.norm(pu) == pytest.approx(expect_u, abs=1e-15)
        assert np.linalg.norm(pv) == pytest.approx(1.0, abs=1e-15)
        assert abs(pu @ pv) < 1e-15
    assert surf.euclidean == (not isinstance(surf, Sphere))


@pytest.mark.parametrize("name,surf", SURFACES, ids=[s[0] for s in SURFACES])
def test_derivatives_against_finite_differences(name, surf):
    h = 1e-5 * getattr(surf, "radius", 0.1)
    for u, v in chart_points(surf):
        pu, pv, puu, puv, pvv = surf.derivatives(u, v)
        fd_u = (surf.point(u + h, v) - surf.point(u - h, v)) / (2 * h)
        fd_v = (surf.point(u, v + h) - surf.point(u, v - h)) / (2 * h)
        assert np.allclose(pu, fd_u, atol=1e-9) and np.allclose(pv, fd_v, atol=1e-9)
        d_u = [(a - b) / (2 * h) for a, b in zip(surf.derivatives(u + h, v), surf.derivatives(u - h, v), strict=True)]
        d_v = [(a - b) / (2 * h) for a, b in zip(surf.derivatives(u, v + h), surf.derivatives(u, v - h), strict=True)]
        assert np.allclose(puu, d_u[0], atol=1e-8)
        assert np.allclose(puv, d_u[1], atol=1e-8) and np.allclose(puv, d_v[0], atol=1e-8)
        assert np.allclose(pvv, d_v[1], atol=1e-8)


@pytest.mark.parametrize("name,surf", SURFACES, ids=[s[0] for s in SURFACES])
def test_frame_rates_against_finite_differences(name, surf):
    """dR/du R^T = skew(W_u), dR/dv R^T = skew(W_v); and the partials of W_u, W_v."""
    h = 1e-5 * getattr(surf, "radius", 0.1)
    for u, v in chart_points(surf):
        R = surf.frame(u, v)
        Wu, Wv = surf.frame_rates(u, v)
        dRu = (surf.frame(u + h, v) - surf.frame(u - h, v)) / (2 * h)
        dRv = (surf.frame(u, v + h) - surf.frame(u, v - h)) / (2 * h)
        assert np.allclose(skew_inv(dRu @ R.T), Wu, atol=1e-8)
        assert np.allclose(skew_inv(dRv @ R.T), Wv, atol=1e-8)
        assert np.allclose(dRu @ R.T + (dRu @ R.T).T, 0.0, atol=1e-8)  # a pure rotation rate
        Wuu, Wuv, Wvu, Wvv = surf.frame_rate_derivatives(u, v)
        fu = [(a - b) / (2 * h) for a, b in zip(surf.frame_rates(u + h, v), surf.frame_rates(u - h, v), strict=True)]
        fv = [(a - b) / (2 * h) for a, b in zip(surf.frame_rates(u, v + h), surf.frame_rates(u, v - h), strict=True)]
        assert np.allclose(Wuu, fu[0], atol=1e-7) and np.allclose(Wvu, fu[1], atol=1e-7)
        assert np.allclose(Wuv, fv[0], atol=1e-7) and np.allclose(Wvv, fv[1], atol=1e-7)


def test_kinematics_is_the_chain_rule():
    """kinematics() equals the time derivatives of point/frame along a (u, v)(t) motion."""
    surf = Sphere(0.3)

    def uv(t):
        return 0.1 * math.sin(t), 0.05 * math.cos(1.3 * t)

    def motion(t):
        return (0.1 * math.sin(t), 0.05 * math.cos(1.3 * t), 0.1 * math.cos(t), -0.065 * math.sin(1.3 * t),
                -0.1 * math.sin(t), -0.0845 * math.cos(1.3 * t))

    h = 1e-5
    for t in (0.0, 0.4, 2.0):
        (p, pd, pdd, w, wd), _ = surf.kinematics(*motion(t))
        assert np.allclose(p, surf.point(*uv(t)), atol=1e-15)
        P = [surf.point(*uv(t + k * h)) for k in (-1, 0, 1)]
        assert np.allclose(pd, (P[2] - P[0]) / (2 * h), atol=1e-10)
        assert np.allclose(pdd, (P[2] - 2 * P[1] + P[0]) / h**2, atol=1e-5)
        Rm, R0, Rp = (surf.frame(*uv(t + k * h)) for k in (-1, 0, 1))
        assert np.allclose(w, skew_inv((Rp - Rm) / (2 * h) @ R0.T), atol=1e-9)
        wm, wp = (np.array(surf.kinematics(*motion(t + k * h))[0][3]) for k in (-1, 1))
        assert np.allclose(wd, (wp - wm) / (2 * h), atol=1e-8)


def test_contains_and_check():
    plate = Plane((0.4, 0.3))
    assert plate.contains(0.2, -0.15) and not plate.contains(0.2001, 0.0)
    assert Plane().contains(1e6, -1e6)
    cyl = Cylinder(0.1, 0.5)
    assert cyl.contains(100.0, 0.25) and not cyl.contains(0.0, 0.2501)
    sph = Sphere(0.2, max_elevation=math.radians(60))
    assert sph.contains(0.0, 0.2 * math.radians(59.9)) and not sph.contains(0.0, 0.2 * math.radians(60.1))
    assert not sph.contains(0.2 * math.pi * 1.001, 0.0)
    with pytest.raises(ConfigError) as e:
        plate.check(0.3, 0.0, "path point")
    msg = str(e.value)
    assert "\n" not in msg and "0.3" in msg and "|u| <= 0.2 m" in msg
    with pytest.raises(ConfigError, match=r"elevation 60 deg; the poles are singular"):
        sph.check(0.0, 0.21, "path point")


@pytest.mark.parametrize("make,words", [
    (lambda: Cylinder(0.0), ["cylinder radius", "> 0", "0.0"]),
    (lambda: Cylinder(-0.1), ["cylinder radius", "> 0", "-0.1"]),
    (lambda: Cylinder(0.1, length=0), ["cylinder length", "> 0"]),
    (lambda: Sphere(float("nan")), ["sphere radius", "finite", "nan"]),
    (lambda: Sphere(-2), ["sphere radius", "-2"]),
    (lambda: Sphere(0.2, max_elevation=math.pi / 2), ["max_elevation", "(0, pi/2)", "1.57"]),
    (lambda: Plane((0.4, -0.3)), ["plane size b", "> 0", "-0.3"]),
    (lambda: Plane((0.4,)), ["pair (a, b)"]),
    (lambda: Sphere("big"), ["sphere radius", "'big'"]),
])
def test_bad_parameters_one_line(make, words):
    with pytest.raises(ConfigError) as e:
        make()
    msg = str(e.value)
    assert "\n" not in msg
    for w in words:
        assert w in msg, (w, msg)
