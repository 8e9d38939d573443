"""Paths in a surface's (u, v) chart and the compliance-frame trajectory along them.

Paths (in surface coordinates, metres; see `compliant.trajectory.surface`):

* `SurfaceCircle(center_uv, radius, start_angle, sweep)`: ``(u, v) = c + r (cos th, sin th)``,
  th from `start_angle` over `sweep` (signed, 2 pi = full circle counter-clockwise from +u
  towards +v); `SurfaceCircle.from_start` puts its start point at a given (u, v).
* `SurfaceLine(start_uv, end_uv)`: the straight (u, v) segment.
* `SurfacePolyline(points_uv)`: straight segments that STOP at every vertex
  (each segment is its own rest-to-rest stroke: velocity and acceleration are
  zero at the vertices, so both stay continuous; no corner blending).
* `SurfaceSpline(via_uv)`: a cubic spline through the via points (the
  `via.SplineTrajectory` not-a-knot spline in the chord-length parameter),
  followed in one stroke.

A path is a list of strokes ("pieces"); each piece is a curve ``c(sigma)`` in
(u, v) with its own parameter sigma in ``[0, piece.span]``.

`SurfaceTrajectory(surface, path, X_WP, peak_speed | duration, depth)` drives
every stroke with the rest-to-rest quintic on its SURFACE arc length s,

    s(t) = L h(t / T),  h = 10 x^3 - 15 x^4 + 6 x^5,  T = 1.875 L / peak_speed,

(`circle.CircleArc` drives its angle the same way), one stroke after the
other, all at the same peak speed. The surface arc length of a piece is
``L = int |p_u u' + p_v v'| dsigma``. Where it equals sigma (lines and
circles, whose sigma is their (u, v) arc length, on the plane and the
cylinder, whose metric is Euclidean) sigma = s exactly. Elsewhere (any path
on the sphere, splines anywhere) sigma(s) is precomputed once: s at knots
by 5-point Gauss-Legendre quadrature, and sigma(s) between them as the
quintic Hermite interpolant of the exact sigma, d sigma/ds = 1/|p'| and
d^2 sigma/ds^2 = -(p' . p'')/|p'|^4 at the knots (p' = dp/dsigma); an
interval is halved until the speed residual |(d sigma/ds) |p'| - 1| is below
SPEED_TOL = 1e-12 at three points of it. The reference uses that interpolant
and its derivatives, so p, v, a are exact derivatives of one another and the
surface speed matches the profile to ~1e-12 relative
(tests/test_surface_path.py). Tabulating takes a few hundred intervals and
a fraction of a second: build the trajectory ahead of the run and place it
with `starting_at` (no re-tabulation). The path is checked against the
surface's chart at 129 evenly spread points of every stroke (ends included)
and at every table knot, not continuously.

The sample at time t (`sample_frame`) is the world-frame reference: contact
point p, v, a (3,) [m, m/s, m/s^2] ON the surface, moved `depth` [m] along
y_C into it (impedance preload); R_WC (3, 3), the compliance frame there
(`surface` doc: x_C the u direction, y_C the inward normal = force axis);
w and wd (3,), its angular velocity and acceleration in W.
"""

from __future__ import annotations

import copy
import math
from bisect import bisect_right
from typing import NamedTuple

import numpy as np

from ..errors import ConfigError, ShapeError
from ..spatial import check_rot, check_transform
from .base import VectorTrajectory, _quintic_tail, check_duration, check_positive, check_time, quintic_blend
from .polynomial import QUINTIC_PEAK_VELOCITY
from .surface import Surface
from .via import SplineTrajectory

#: sigma(s) tables: relative speed error bound (checked at 3 points per interval), starting
#: intervals per spline segment (or per stroke), and the most halvings of one interval.
SPEED_TOL = 1e-12
INITIAL_INTERVALS = 8
MAX_REFINEMENTS = 24
#: Intervals per stroke whose ends are checked against the surface's chart (and every table knot).
CHECK_POINTS = 128
_GL_X, _GL_W = np.polynomial.legendre.leggauss(5)


def _uv(x, name: str) -> tuple[float, float]:
    a = np.asarray(x, dtype=float)
    if a.shape != (2,):
        raise ShapeError(f"{name} must be a (u, v) pair in m, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ConfigError(f"{name} must be finite, got {a}")
    return float(a[0]), float(a[1])


def _uv_points(points, name: str, n_min: int) -> np.ndarray:
    P = np.asarray(points, dtype=float)
    if P.size == 0:
        raise ConfigError(f"{name} is empty: give at least {n_min} (u, v) points")
    if P.ndim != 2 or P.shape[1] != 2:
        raise ShapeError(f"{name} must be an (N, 2) array of (u, v) points in m, got shape {P.shape}")
    if P.shape[0] < n_min:
        raise ConfigError(f"{name} has {P.shape[0]} point(s): give at least {n_min}")
    if not np.all(np.isfinite(P)):
        raise ConfigError(f"{name} must be finite (no NaN or inf)")
    d = np.hypot(*np.diff(P, axis=0).T)
    same = np.flatnonzero(d == 0.0)
    if same.size:
        i = int(same[0])
        raise ConfigError(f"{name}: points {i} and {i + 1} coincide at (u, v) = {tuple(P[i])}; remove the repeat")
    return P


class _Line:
    """Piece: straight (u, v) segment, sigma = its (u, v) arc length."""

    unit_speed = True

    def __init__(self, a, b):
        self.a = a
        du, dv = b[0] - a[0], b[1] - a[1]
        self.span = math.hypot(du, dv)
        self.e = (du / self.span, dv / self.span)
        self.breaks = ()

    def eval(self, s):
        (u0, v0), (eu, ev) = self.a, self.e
        return u0 + s * eu, v0 + s * ev, eu, ev, 0.0, 0.0


class SurfaceLine:
    """Straight segment from `start_uv` to `end_uv` [m] in (u, v): one stroke."""

    def __init__(self, start_uv, end_uv):
        a, b = _uv(start_uv, "line start_uv"), _uv(end_uv, "line end_uv")
        if a == b:
            raise ConfigError(f"line start and end coincide at (u, v) = {a}: give two different points")
        self.pieces = [_Line(a, b)]
        self.start_uv, self.end_uv = a, b
        self.center_uv = None


class SurfacePolyline:
    """Straight segments through `points_uv` (N >= 2, (N, 2) [m]), stopping at every vertex.

    Each segment is one rest-to-rest stroke (velocity and acceleration zero at
    each vertex: continuous, no jump); corners are not blended.
    """

    def __init__(self, points_uv):
        P = _uv_points(points_uv, "polyline points_uv", 2)
        self.points = P
        pts = [(float(p[0]), float(p[1])) for p in P]
        self.pieces = [_Line(pts[i], pts[i + 1]) for i in range(len(pts) - 1)]
        self.start_uv, self.end_uv = pts[0], pts[-1]
        self.center_uv = None


class _Arc:
    """Piece: circular (u, v) arc, sigma = its (u, v) arc length."""

    unit_speed = True

    def __init__(self, c, r, th0, sweep):
        self.c, self.r, self.th0 = c, r, th0
        self.dir = 1.0 if sweep > 0 else -1.0
        self.span = r * abs(sweep)
        self.breaks = ()

    def eval(self, s):
        r, d = self.r, self.dir
        th = self.th0 + d * s / r
        c, sn = math.cos(th), math.sin(th)
        return self.c[0] + r * c, self.c[1] + r * sn, -d * sn, d * c, -c / r, -sn / r


class SurfaceCircle:
    """Circle (or arc) of `radius` [m] about `center_uv` in (u, v).

    Starts at angle `start_angle` [rad] (from +u towards +v) and turns by
    `sweep` [rad] (signed, non-zero; 2 pi a full circle counter-clockwise).
    On the plane this is `circle.CircleArc` in the xz-plane of C with
    u = x_C, w = z_C.
    """

    def __init__(self, center_uv, radius: float, start_angle: float = 0.0, sweep: float = 2 * math.pi):
        c = _uv(center_uv, "circle center_uv")
        r = float(radius)
        if not (math.isfinite(r) and r > 0.0):
            raise ConfigError(f"circle radius must be finite and > 0 m, got {radius!r}")
        th0, sw = float(start_angle), float(sweep)
        if not (math.isfinite(th0) and math.isfinite(sw)) or sw == 0.0:
            raise ConfigError(f"circle start_angle must be finite and sweep finite and non-zero, "
                              f"got {start_angle!r}, {sweep!r}")
        self.center_uv, self.radius, self.start_angle, self.sweep = c, r, th0, sw
        arc = _Arc(c, r, th0, sw)
        self.pieces = [arc]
        self.start_uv = arc.eval(0.0)[:2]
        self.end_uv = arc.eval(arc.span)[:2]

    @classmethod
    def from_start(cls, start_uv, radius: float, start_angle: float = 0.0,
                   sweep: float = 2 * math.pi) -> SurfaceCircle:
        """The circle whose point at `start_angle` is `start_uv`: centre ``start - r (cos, sin)``.

        With start_uv = (0, 0) and start_angle 0 the centre is `radius` along -u
        (the thesis circle from the contact point, tasks/phases.py).
        """
        s = _uv(start_uv, "circle start_uv")
        r = float(radius)
        th = float(start_angle)
        return cls((s[0] - r * math.cos(th), s[1] - r * math.sin(th)), radius, th, sweep)


class _Spline:
    """Piece: cubic spline in (u, v); sigma = cumulative chord length (not arc length)."""

    unit_speed = False

    def __init__(self, P):
        sig = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(P, axis=0).T))])
        self.spline = SplineTrajectory(P, times=sig, bc_type="not-a-knot")
        self.span = float(sig[-1])
        self.breaks = tuple(float(x) for x in sig[1:-1])
        self._eval = self.spline._eval

    def eval(self, s):
        c, d, dd = self._eval(s)
        return float(c[0]), float(c[1]), float(d[0]), float(d[1]), float(dd[0]), float(dd[1])


class SurfaceSpline:
    """Cubic spline through `via_uv` ((N, 2), N >= 2, [m]), passing exactly through each point.

    One stroke from rest to rest (the speed profile runs along the whole
    spline); not-a-knot end conditions in the chord-length parameter (two
    points give a straight line, three a parabola).
    """

    def __init__(self, via_uv):
        P = _uv_points(via_uv, "spline via_uv", 2)
        self.points = P
        self.pieces = [_Spline(P)]
        self.start_uv = (float(P[0, 0]), float(P[0, 1]))
        self.end_uv = (float(P[-1, 0]), float(P[-1, 1]))
        self.center_uv = None


class SurfaceSample(NamedTuple):
    """World-frame reference at one instant (see the module doc)."""

    p: np.ndarray  # (3,) contact point on the surface (+ depth along y_C) [m]
    v: np.ndarray  # (3,) [m/s]
    a: np.ndarray  # (3,) [m/s^2]
    R: np.ndarray  # (3, 3) R_WC
    w: np.ndarray  # (3,) angular velocity of C in W [rad/s]
    wd: np.ndarray  # (3,) its rate [rad/s^2]
    uv: tuple  # (u, v) [m] of the contact point


class _Stroke:
    """One piece on one surface: its surface length L and the map s -> sigma (module doc)."""

    def __init__(self, piece, surface: Surface):
        self.piece = piece
        knots = [piece.span * i / CHECK_POINTS for i in range(CHECK_POINTS + 1)]
        if piece.unit_speed and surface.euclidean:
            self.length = piece.span
            self.table = None
        else:
            knots += self._build_table(surface)
        for sg in knots:
            u, v = piece.eval(sg)[:2]
            surface.check(u, v, "path point")

    def _build_table(self, surface) -> list[float]:
        """Adaptive table: halve every interval whose speed residual |sigma'(s) |p'(sigma)| - 1|
        exceeds SPEED_TOL at x = 0.276, 0.5, 0.724 of it (where the derivative error of a quintic
        Hermite peaks); starts from INITIAL_INTERVALS per spline segment. Returns the knots."""
        piece = self.piece
        jet = surface._jet_rows
        scale = piece.span

        def gd(sg):  # |dp/dsigma| and its sigma-derivative (p' . p'') / |p'|
            u, v, du, dv, ddu, ddv = piece.eval(sg)
            _, pu, pv, puu, puv, pvv = jet(u, v)[0][:6]
            d1 = [pu[i] * du + pv[i] * dv for i in range(3)]
            d2 = [puu[i] * du * du + 2.0 * puv[i] * du * dv + pvv[i] * dv * dv + pu[i] * ddu + pv[i] * ddv
                  for i in range(3)]
            g = math.sqrt(d1[0] * d1[0] + d1[1] * d1[1] + d1[2] * d1[2])
            if not g > 1e-9:
                raise ConfigError(f"the path stops on the surface (|dp/dsigma| = {g:.3g}) at sigma = "
                                  f"{sg:.6g} m of {scale:.6g} m: spread the via points")
            return g, (d1[0] * d2[0] + d1[1] * d2[1] + d1[2] * d2[2]) / g

        def interval(a, b, ga, gb):
            h = 0.5 * (b - a)
            H = h * sum(w * gd(a + h * (1.0 + x))[0] for x, w in zip(_GL_X, _GL_W, strict=True))
            d0, d1 = H / ga[0], H / gb[0]
            e0, e1 = -ga[1] / ga[0] ** 3 * H * H, -gb[1] / gb[0] ** 3 * H * H  # d/ds (1/g) = -g' / g^3
            c3, c4, c5 = _quintic_tail(a, d0, e0, b, d1, e1, 1.0)
            return (a, b, ga, gb, H, (a, d0, 0.5 * e0, c3, c4, c5))

        def residual(iv):
            c0, c1, c2, c3, c4, c5 = iv[5]
            worst = 0.0
            for x in (0.276, 0.5, 0.724):
                sg = c0 + x * (c1 + x * (c2 + x * (c3 + x * (c4 + x * c5))))
                d = (c1 + x * (2 * c2 + x * (3 * c3 + x * (4 * c4 + x * 5 * c5)))) / iv[4]
                worst = max(worst, abs(d * gd(sg)[0] - 1.0))
            return worst

        edges = [0.0, *piece.breaks, piece.span]
        todo = []
        for a, b in zip(edges[:-1], edges[1:], strict=True):
            ks = [a + (b - a) * i / INITIAL_INTERVALS for i in range(INITIAL_INTERVALS)] + [b]
            gs = [gd(k) for k in ks]
            todo += [interval(ks[i], ks[i + 1], gs[i], gs[i + 1]) for i in range(INITIAL_INTERVALS)]
        done = []
        for _ in range(MAX_REFINEMENTS):
            nxt = []
            for iv in todo:
                if residual(iv) <= SPEED_TOL:
                    done.append(iv)
                    continue
                a, b, ga, gb = iv[:4]
                m = 0.5 * (a + b)
                gm = gd(m)
                nxt += [interval(a, m, ga, gm), interval(m, b, gm, gb)]
            todo = nxt
            if not todo:
                break
        else:
            raise ConfigError(f"could not tabulate the path's arc length to {SPEED_TOL:g} in {MAX_REFINEMENTS} "
                              "halvings (a kink or near-cusp in the path?): smooth the via points")
        done.sort(key=lambda iv: iv[0])
        s = [0.0]
        for iv in done:
            s.append(s[-1] + iv[4])
        self.table = [(*iv[5], s0, iv[4]) for iv, s0 in zip(done, s, strict=False)]
        self._s = s
        self._last = len(done) - 1
        self.length = s[-1]
        return [iv[0] for iv in done] + [piece.span]

    def s_at_breaks(self) -> list[float]:
        """Surface arc length s [m] at the piece's inner breaks (a spline's via points)."""
        if self.table is None:
            return list(self.piece.breaks)
        starts = [row[0] for row in self.table]  # sigma where each table interval begins (the breaks among them)
        return [self._s[starts.index(b)] for b in self.piece.breaks]

    def sigma(self, s):
        """sigma(s) and its first two derivatives in s."""
        if self.table is None:
            return s, 1.0, 0.0
        i = min(max(bisect_right(self._s, s) - 1, 0), self._last)
        c0, c1, c2, c3, c4, c5, s0, H = self.table[i]
        x = (s - s0) / H
        sg = c0 + x * (c1 + x * (c2 + x * (c3 + x * (c4 + x * c5))))
        d = (c1 + x * (2 * c2 + x * (3 * c3 + x * (4 * c4 + x * 5 * c5)))) / H
        dd = (2 * c2 + x * (6 * c3 + x * (12 * c4 + x * 20 * c5))) / (H * H)
        return sg, d, dd


def _quintic_inverse(y: float) -> float:
    """x in [0, 1] with h(x) = y for the quintic blend h (monotone), by bisection to round-off."""
    if y <= 0.0:
        return 0.0
    if y >= 1.0:
        return 1.0
    lo, hi = 0.0, 1.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if quintic_blend(mid)[0] < y:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _pose_for_start(surface, path, p_start, R_WC_start) -> np.ndarray:
    """X_WP with the path's start at `p_start` and the compliance frame `R_WC_start` (default I) there."""
    u0, v0 = path.start_uv
    R0 = np.eye(3) if R_WC_start is None else check_rot(R_WC_start, "R_WC_start")
    p0 = np.asarray(p_start, dtype=float)
    if p0.shape != (3,) or not np.all(np.isfinite(p0)):
        raise ShapeError(f"p_start must be a finite (3,) point in m, got {p_start!r}")
    R_WP = R0 @ surface.frame(u0, v0).T
    X = np.eye(4)
    X[:3, :3] = R_WP
    X[:3, 3] = p0 - R_WP @ surface.point(u0, v0)
    return X


class SurfaceTrajectory(VectorTrajectory):
    """A path on a surface, followed with the rest-to-rest quintic speed profile (module doc).

    surface: a `surface.Surface` in the work-piece frame P; path: a
    SurfaceCircle, SurfaceLine, SurfacePolyline or SurfaceSpline; X_WP (4, 4):
    the pose of P in W. Timing: exactly one of `peak_speed` [m/s] (every
    stroke peaks at it; ``T_i = 1.875 L_i / peak_speed``) or `duration` [s]
    (the total; the peak speed follows). depth [m]: the reference is moved
    this far along y_C into the surface (>= 0 presses).

    ``sample(t) -> (p, v, a)`` (the vector-trajectory contract, dim 3),
    ``sample_rot(t) -> (R_WC, w, wd)``, ``sample_frame(t) -> SurfaceSample``
    (everything at once). Attributes: ``duration``, ``length`` (surface arc
    length, m), ``lengths`` (per stroke), ``peak_speed``, ``start``, ``end``
    (world points, with depth), ``center`` (world point of a circle's centre
    on the surface, else None), ``X_WP``.
    """

    dim = 3

    def __init__(self, surface: Surface, path, X_WP=None, peak_speed: float | None = None,
                 duration: float | None = None, depth: float = 0.0):
        if not isinstance(surface, Surface):
            raise ConfigError(f"surface must be a Plane, Cylinder or Sphere, got {type(surface).__name__}")
        if not getattr(path, "pieces", None):
            raise ConfigError(f"path must be a SurfaceCircle, SurfaceLine, SurfacePolyline or SurfaceSpline, "
                              f"got {type(path).__name__}")
        self.surface, self.path = surface, path
        d = float(depth)
        if not math.isfinite(d):
            raise ConfigError(f"depth must be finite [m], got {depth!r}")
        self.depth = d
        self.strokes = [_Stroke(pc, surface) for pc in path.pieces]
        self.lengths = [st.length for st in self.strokes]
        self.length = float(sum(self.lengths))
        if (peak_speed is None) == (duration is None):
            raise ConfigError("give exactly one of peak_speed [m/s] or duration [s]")
        if peak_speed is not None:
            self.peak_speed = float(check_positive(peak_speed, 1, "peak_speed")[0])
        else:
            self.peak_speed = QUINTIC_PEAK_VELOCITY * self.length / check_duration(duration)
        self.durations = [QUINTIC_PEAK_VELOCITY * L / self.peak_speed for L in self.lengths]
        self._t0 = [0.0]
        for T in self.durations[:-1]:
            self._t0.append(self._t0[-1] + T)
        self.duration = self._t0[-1] + self.durations[-1]
        self._set_pose(np.eye(4) if X_WP is None else X_WP)

    def check_times(self, max_step: float) -> np.ndarray:
        """Times [s] at which to check the path (reach, limits): the ends of every stroke (a polyline's
        vertices), every spline via point, and between them points at most `max_step` [m] of surface arc
        length apart, evenly in arc length; increasing, 0 and `duration` included."""
        ds = check_positive(max_step, None, "max_step", "m")
        out = []
        for st, t0, T in zip(self.strokes, self._t0, self.durations, strict=True):
            L = st.length
            marks = [0.0, *st.s_at_breaks(), L]
            for a, b in zip(marks[:-1], marks[1:], strict=True):
                m = max(1, math.ceil((b - a) / ds))
                out += [t0 + T * _quintic_inverse((a + (b - a) * k / m) / L) for k in range(m)]
        out.append(self.duration)
        return np.array(out)

    def _set_pose(self, X_WP) -> None:
        self.X_WP = check_transform(X_WP, "work-piece pose X_WP")
        self._R = self.X_WP[:3, :3].copy()
        self._o = self.X_WP[:3, 3].copy()
        self._RT = self._R.T.copy()
        self.start = self.sample_frame(0.0).p
        self.end = self.sample_frame(self.duration).p
        c = getattr(self.path, "center_uv", None)
        self.center = None if c is None else self.point_W(*c)

    def with_pose(self, X_WP) -> SurfaceTrajectory:
        """The same path and timing on the work-piece moved to `X_WP` (4, 4); no re-tabulation."""
        out = copy.copy(self)
        out._set_pose(X_WP)
        return out

    def starting_at(self, p_start, R_WC_start=None) -> SurfaceTrajectory:
        """The same trajectory with X_WP chosen so that it starts at `p_start` (see `placed`).

        Cheap (no re-tabulation): build the trajectory once ahead of the run,
        then place it on the contact point when contact is made.
        """
        return self.with_pose(_pose_for_start(self.surface, self.path, p_start, R_WC_start))

    @classmethod
    def placed(cls, surface: Surface, path, p_start, R_WC_start=None, **kw) -> SurfaceTrajectory:
        """The trajectory with X_WP chosen so that the path starts at `p_start` (3,) [m] in W.

        The compliance frame at the start is `R_WC_start` (default I: C's axes
        are W's there, as on the thesis plate):
        ``R_WP = R_WC_start R_PC(start)^T``, ``p_WP = p_start - R_WP point(start)``.
        (`depth` shifts the reference from p_start along y_C.)
        """
        return cls(surface, path, _pose_for_start(surface, path, p_start, R_WC_start), **kw)

    def point_W(self, u: float, v: float) -> np.ndarray:
        """World point of the surface point (u, v) (no depth)."""
        return self._R @ self.surface.point(u, v) + self._o

    def done(self, t: float) -> bool:
        return float(t) >= self.duration

    def _uv_motion(self, t):
        i = min(max(bisect_right(self._t0, t) - 1, 0), len(self.strokes) - 1)
        st, T = self.strokes[i], self.durations[i]
        x = (t - self._t0[i]) / T
        x = 0.0 if x < 0.0 else (1.0 if x > 1.0 else x)
        h, dh, ddh = quintic_blend(x)
        L = st.length
        s, sd, sdd = L * h, L * dh / T, L * ddh / (T * T)
        sg, sg1, sg2 = st.sigma(s)
        u, v, du, dv, ddu, ddv = st.piece.eval(sg)
        sgd = sg1 * sd
        sgdd = sg2 * sd * sd + sg1 * sdd
        return u, v, du * sgd, dv * sgd, ddu * sgd * sgd + du * sgdd, ddv * sgd * sgd + dv * sgdd

    def sample_frame(self, t) -> SurfaceSample:
        """Everything at time `t` [s] (end values held outside [0, duration])."""
        t = min(max(check_time(t), 0.0), self.duration)
        u, v, ud, vd, udd, vdd = self._uv_motion(t)
        (p, pd, pdd, w, wd), Rc = self.surface.kinematics(u, v, ud, vd, udd, vdd)  # in P
        d = self.depth
        if d != 0.0:
            # p + d y_C;  y_C' = w x y_C;  y_C'' = wd x y_C + w x (w x y_C)
            y = (Rc[0][1], Rc[1][1], Rc[2][1])
            wy = _cross(w, y)
            ya = _cross(wd, y)
            wwy = _cross(w, wy)
            p = [p[i] + d * y[i] for i in (0, 1, 2)]
            pd = [pd[i] + d * wy[i] for i in (0, 1, 2)]
            pdd = [pdd[i] + d * (ya[i] + wwy[i]) for i in (0, 1, 2)]
        # one product maps all to W: rows p, pd, pdd, w, wd and x_C, y_C, z_C (R_WC = R_WP R_PC)
        (x0, y0, z0), (x1, y1, z1), (x2, y2, z2) = Rc
        out = np.array((*p, *pd, *pdd, *w, *wd, x0, x1, x2, y0, y1, y2, z0, z1, z2)).reshape(8, 3) @ self._RT
        out[0] += self._o
        return SurfaceSample(out[0], out[1], out[2], out[5:].T.copy(), out[3], out[4], (u, v))

    def _eval(self, t):
        f = self.sample_frame(t)
        return f.p, f.v, f.a

    def sample_rot(self, t):
        """``(R_WC, w, wd)`` at time `t` [s]: the compliance frame and its rates in W."""
        f = self.sample_frame(t)
        return f.R, f.w, f.wd
