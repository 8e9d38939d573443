"""Work-piece surfaces with surface coordinates (u, v) and the compliance frame on them.

Every surface lives in the work-piece frame P and is charted by (u, v) [m].
At ``u = v = 0`` every surface has the same point and frame: the point is
P's origin for the plane and ``(0, -radius, 0)`` for the cylinder and the
sphere, and the compliance frame there has the axes of P. So a tool that
approaches along +y of P meets every surface at u = v = 0 the way the
thesis's tool meets its plate (thesis 4.2: the tool pushes along +y of W).

The compliance frame at (u, v) is ``R_PC = [x_C, y_C, z_C]`` (columns, in P):

* ``x_C``: the unit u direction, ``p_u / |p_u|`` (p_u = d point / du);
* ``y_C``: the INWARD normal, the force axis (the tool pushes along +y_C);
* ``z_C = x_C x y_C``.

Charts (each documented on its class):

=========  =============================================  ======================  =============
surface    point(u, v) in P                               R_PC                    metric
=========  =============================================  ======================  =============
Plane      (u, 0, v)                                      I                       du^2 + dv^2
Cylinder   (r sin(u/r), -r cos(u/r), v), axis z_P         Rz(u/r)                 du^2 + dv^2
Sphere     r (cos b sin l, -cos b cos l, sin b),          Rz(l) Rx(-b)            cos(b)^2 du^2
           l = u/r (azimuth about z_P), b = v/r                                   + dv^2
           (elevation towards +z_P)
=========  =============================================  ======================  =============

On the plane and the cylinder (u, v) are arc lengths everywhere (the metric
is Euclidean, `euclidean` is True). On the sphere u is arc length only along
the equator v = 0 and v is arc length along every meridian; elsewhere a step
du covers ``cos(v/r) du`` on the surface. The sphere's chart is singular at
the poles ``v = +-r pi/2`` (p_u = 0, x_C undefined); `Sphere.contains`
refuses elevations beyond ``max_elevation`` (< pi/2).

Angular velocity of the frame: every R_PC here is a product of rotations
about fixed axes, so ``omega_P = W_u u_dot + W_v v_dot`` with the
`frame_rates` ``(W_u, W_v)``; `frame_rate_derivatives` gives their partials
for the angular acceleration. `kinematics` combines all of it for a motion
(u, v, u_dot, v_dot, u_ddot, v_ddot). One source per surface: its `jet`
(point, partials, frame rates and their partials as rows of one (12, 3)
array, and R_PC); the other methods read their part of it.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ConfigError
from .base import check_positive

_Z3 = (0.0, 0.0, 0.0)


class Surface:
    """Base: a surface in P charted by (u, v) [m]; see the module doc.

    Subclasses give `_jet_rows(u, v)` (the 12 rows of `jet` and the 3 rows
    of R_PC, as float tuples), `contains` and `limits` (a one-line text of
    the chart's valid region, used in errors). `euclidean` is True when
    (u, v) are arc lengths everywhere (metric du^2 + dv^2).
    """

    euclidean: bool = True
    name: str = "surface"

    def _jet_rows(self, u: float, v: float):
        raise NotImplementedError

    def contains(self, u: float, v: float) -> bool:
        raise NotImplementedError

    def limits(self) -> str:
        raise NotImplementedError

    def jet(self, u: float, v: float) -> tuple[np.ndarray, np.ndarray]:
        """``(J (12, 3), R_PC (3, 3))`` at (u, v); J's rows, all in P:
        ``p, p_u, p_v, p_uu, p_uv, p_vv, W_u, W_v, W_u,u, W_u,v, W_v,u, W_v,v``."""
        J, R = self._jet_rows(u, v)
        return np.array(J), np.array(R)

    def point(self, u: float, v: float) -> np.ndarray:
        """Surface point (3,) in P."""
        return np.array(self._jet_rows(u, v)[0][0])

    def frame(self, u: float, v: float) -> np.ndarray:
        """Compliance frame R_PC (3, 3): columns x_C, y_C (inward normal), z_C."""
        return np.array(self._jet_rows(u, v)[1])

    def normal(self, u: float, v: float) -> np.ndarray:
        """Inward unit normal (= y_C) at (u, v), in P."""
        return self.frame(u, v)[:, 1]

    def derivatives(self, u: float, v: float):
        """Partials of `point`: ``(p_u, p_v, p_uu, p_uv, p_vv)``, each (3,) in P."""
        J = self.jet(u, v)[0]
        return tuple(J[i] for i in range(1, 6))

    def frame_rates(self, u: float, v: float):
        """``(W_u, W_v)`` (3,) in P: ``omega_P = W_u u_dot + W_v v_dot`` for the frame R_PC."""
        J = self.jet(u, v)[0]
        return J[6], J[7]

    def frame_rate_derivatives(self, u: float, v: float):
        """Partials of the frame rates: ``(dW_u/du, dW_u/dv, dW_v/du, dW_v/dv)``, each (3,)."""
        J = self.jet(u, v)[0]
        return J[8], J[9], J[10], J[11]

    def check(self, u: float, v: float, what: str = "point") -> None:
        """Raise ConfigError if (u, v) is outside the chart (the message names the valid region)."""
        if not self.contains(u, v):
            raise ConfigError(f"{what} (u, v) = ({u:.6g}, {v:.6g}) m is outside the {self.name}: {self.limits()}")

    def kinematics(self, u, v, ud, vd, udd, vdd):
        """Rows ``(p, p_dot, p_ddot, omega, omega_dot)`` and the rows of R_PC, all in P (float sequences).

        For the motion ``(u, v)(t)`` with first and second time derivatives:
        ``p_dot = p_u u_dot + p_v v_dot``,
        ``p_ddot = p_uu u_dot^2 + 2 p_uv u_dot v_dot + p_vv v_dot^2 + p_u u_ddot + p_v v_ddot``,
        ``omega = W_u u_dot + W_v v_dot``,
        ``omega_dot = W_u u_ddot + W_v v_ddot + (W_u,u u_dot + W_u,v v_dot) u_dot
        + (W_v,u u_dot + W_v,v v_dot) v_dot``.
        """
        J, R = self._jet_rows(u, v)
        uu, uv2, vv = ud * ud, 2.0 * ud * vd, vd * vd
        _, pu, pv, puu, puv, pvv, Wu, Wv, Wuu, Wuv, Wvu, Wvv = J
        # per component on Python floats (each 4 ms control cycle calls this: no small-array NumPy)
        pd = [pu[i] * ud + pv[i] * vd for i in (0, 1, 2)]
        pdd = [puu[i] * uu + puv[i] * uv2 + pvv[i] * vv + pu[i] * udd + pv[i] * vdd for i in (0, 1, 2)]
        w = [Wu[i] * ud + Wv[i] * vd for i in (0, 1, 2)]
        wd = [Wu[i] * udd + Wv[i] * vdd + Wuu[i] * uu + 0.5 * (Wuv[i] + Wvu[i]) * uv2 + Wvv[i] * vv
              for i in (0, 1, 2)]
        return (J[0], pd, pdd, w, wd), R


class Plane(Surface):
    """Flat face of a plate: the point ``(u, 0, v)`` of P, outward normal -y_P.

    The face is P's xz-plane; the tool approaches along +y_P and presses
    along y_C = +y_P; R_PC = I everywhere (the thesis plate, with P = W axes).
    size: ``(a, b)`` [m], the face is ``|u| <= a/2, |v| <= b/2`` (centred on
    P's origin), or None for an unbounded face.
    """

    name = "plane"
    _R = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    _TAIL = ((1.0, 0.0, 0.0), (0.0, 0.0, 1.0)) + ((0.0, 0.0, 0.0),) * 9

    def __init__(self, size=None):
        if size is None:
            self.size = None
        else:
            if len(size) != 2:
                raise ConfigError(f"plane size must be a pair (a, b) of lengths in m, got {size!r}")
            self.size = (check_positive(size[0], None, "plane size a (extent along u)", "m"),
                         check_positive(size[1], None, "plane size b (extent along v)", "m"))

    def _jet_rows(self, u, v):
        return ((float(u), 0.0, float(v)),) + self._TAIL, self._R

    def contains(self, u, v):
        if self.size is None:
            return math.isfinite(u) and math.isfinite(v)
        return abs(u) <= 0.5 * self.size[0] and abs(v) <= 0.5 * self.size[1]

    def limits(self):
        if self.size is None:
            return "any finite u, v"
        return f"|u| <= {0.5 * self.size[0]:g} m, |v| <= {0.5 * self.size[1]:g} m"


class Cylinder(Surface):
    """Outside of a cylinder of `radius` [m] about P's z axis, `length` [m] long.

    ``point(u, v) = (r sin(u/r), -r cos(u/r), v)``: u is the arc length around
    the axis (angle u/r from -y_P, positive towards +x_P), v the position
    along the axis, ``|v| <= length/2``; any u (it wraps every 2 pi r). The
    tool presses from outside: y_C points to the axis. ``R_PC = Rz(u/r)``,
    so at u = v = 0 the frame is P's (point (0, -r, 0), outward normal -y_P).
    length None: an unbounded cylinder.
    """

    name = "cylinder"

    def __init__(self, radius: float, length: float | None = None):
        self.radius = check_positive(radius, None, "cylinder radius", "m")
        self.length = None if length is None else check_positive(length, None, "cylinder length", "m")

    def _jet_rows(self, u, v):
        r = self.radius
        c, s = math.cos(u / r), math.sin(u / r)
        return (((r * s, -r * c, float(v)), (c, s, 0.0), (0.0, 0.0, 1.0), (-s / r, c / r, 0.0), _Z3, _Z3,
                 (0.0, 0.0, 1.0 / r), _Z3, _Z3, _Z3, _Z3, _Z3),
                ((c, -s, 0.0), (s, c, 0.0), (0.0, 0.0, 1.0)))

    def contains(self, u, v):
        if self.length is None:
            return math.isfinite(u) and math.isfinite(v)
        return math.isfinite(u) and abs(v) <= 0.5 * self.length

    def limits(self):
        return "any u, any v" if self.length is None else f"any u, |v| <= {0.5 * self.length:g} m"


class Sphere(Surface):
    """Outside of a sphere of `radius` [m] centred on P's origin.

    Chart (azimuth/elevation scaled by r): ``l = u/r`` about z_P, ``b = v/r``
    towards +z_P, ``point = r (cos b sin l, -cos b cos l, sin b)``, so u and
    v are arc lengths along the two great circles through (0, -r, 0): the
    equator (v = 0) and the meridian u = 0. Off those, v stays the arc length
    along meridians but u is not: the metric is ``cos(b)^2 du^2 + dv^2``
    (paths measure their length with it). ``R_PC = Rz(l) Rx(-b)``:
    x_C = (cos l, sin l, 0) (east), y_C = -point / r (inward), z_C = p_v
    (north), ``omega = (u_dot / r) z_P - (v_dot / r) (cos l, sin l, 0)``.
    Singular at the poles b = +-pi/2; the chart is
    ``|v| <= r max_elevation`` (max_elevation in (0, pi/2) rad, default
    80 deg) and ``|u| <= pi r``.
    """

    name = "sphere"
    euclidean = False

    def __init__(self, radius: float, max_elevation: float = math.radians(80.0)):
        self.radius = check_positive(radius, None, "sphere radius", "m")
        me = float(max_elevation)
        if not (0.0 < me < 0.5 * math.pi):
            raise ConfigError(f"sphere max_elevation must be in (0, pi/2) rad (the poles are singular), "
                              f"got {max_elevation!r}")
        self.max_elevation = me

    def _jet_rows(self, u, v):
        r = self.radius
        cl, sl = math.cos(u / r), math.sin(u / r)
        cb, sb = math.cos(v / r), math.sin(v / r)
        r2 = r * r
        return (((r * cb * sl, -r * cb * cl, r * sb),
                 (cb * cl, cb * sl, 0.0), (-sb * sl, sb * cl, cb),
                 (-cb * sl / r, cb * cl / r, 0.0), (-sb * cl / r, -sb * sl / r, 0.0),
                 (-cb * sl / r, cb * cl / r, -sb / r),
                 (0.0, 0.0, 1.0 / r), (-cl / r, -sl / r, 0.0),
                 _Z3, _Z3, (sl / r2, -cl / r2, 0.0), _Z3),
                # Rz(l) Rx(-b): x = (cl, sl, 0), y = (-sl cb, cl cb, -sb), z = (-sl sb, cl sb, cb)
                ((cl, -sl * cb, -sl * sb), (sl, cl * cb, cl * sb), (0.0, -sb, cb)))

    def contains(self, u, v):
        r = self.radius
        return abs(v) <= r * self.max_elevation and abs(u) <= math.pi * r

    def limits(self):
        r = self.radius
        return (f"|u| <= pi r = {math.pi * r:g} m, |v| <= r max_elevation = {r * self.max_elevation:g} m "
                f"(elevation {math.degrees(self.max_elevation):g} deg; the poles are singular)")
