"""End-effectors: robot 1's spring-loaded rolling-ball tool, robot 2's gripper.

The tool length is the distance from the flange (DH frame 6) to the tip along
the flange z axis; it includes the F/T transducer (eq. 2.26).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import ConfigError

# Table 2.2 magnitudes of the identified polynomial, p1 multiplies f^6.
SPRING_POLY = (2.015e-13, 7.036e-11, 9.407e-09, 5.66e-07, 1.201e-05, 0.000136)
SPRING_FREE_LENGTH = 0.216  # m, no axial load (eq. 2.27)
SPRING_SOLID_LENGTH = 0.194  # m, fully compressed (eq. 2.27)
SPRING_MAX_FORCE = 110.0  # N, end of the identified range
# The corrected polynomial decreases monotonically up to ~108 N and is flat
# after (a fit artefact, thesis-errata.md); we clamp the force there.
SPRING_CLAMP_FORCE = None  # computed below as the minimum of d_e on (0, 110]


def _poly_length(f):
    p1, p2, p3, p4, p5, p6 = SPRING_POLY
    # Corrected eq. 2.27: the signs alternate (thesis-errata.md).
    return SPRING_FREE_LENGTH + f * (-p6 + f * (p5 + f * (-p4 + f * (p3 + f * (-p2 + f * p1)))))


def _poly_slope(f):
    p1, p2, p3, p4, p5, p6 = SPRING_POLY
    return -p6 + f * (2 * p5 + f * (-3 * p4 + f * (4 * p3 + f * (-5 * p2 + f * 6 * p1))))


def _find_clamp() -> float:
    fs = np.linspace(0.0, SPRING_MAX_FORCE, 110001)
    return float(fs[np.argmin(_poly_length(fs))])


SPRING_CLAMP_FORCE = _find_clamp()


def spring_length(f: float) -> float:
    """Corrected eq. 2.27: tool length d_e(f) [m] under axial compressive force f [N].

    f <= 0: 0.216 m (the spring is locked at full extension under tension).
    0 < f <= f_clamp (~108 N): the identified polynomial with alternating signs.
    f > f_clamp: the polynomial's minimum (~0.1941 m), continuous with the
    solid length 0.194 m of the thesis's third branch.
    """
    if f <= 0.0:
        return SPRING_FREE_LENGTH
    if f >= SPRING_CLAMP_FORCE:
        return float(_poly_length(SPRING_CLAMP_FORCE))
    return float(_poly_length(f))


def spring_compliance(f: float) -> float:
    """d(d_e)/df [m/N] (negative: the tool shortens as force grows); 0 outside (0, f_clamp)."""
    if f <= 0.0 or f >= SPRING_CLAMP_FORCE:
        return 0.0
    return float(_poly_slope(f))


def spring_force(deflection: float) -> float:
    """Inverse of eq. 2.27: axial force [N] that shortens the tool by `deflection` [m].

    Monotone bisection on (0, f_clamp); 0 for deflection <= 0, f_clamp at or
    beyond full travel (the plant adds the hard stop separately).
    """
    if deflection <= 0.0:
        return 0.0
    target = SPRING_FREE_LENGTH - deflection
    if target <= _poly_length(SPRING_CLAMP_FORCE):
        return SPRING_CLAMP_FORCE
    lo, hi = 0.0, SPRING_CLAMP_FORCE
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if _poly_length(mid) > target:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


@dataclass(frozen=True)
class Tool:
    """An end-effector on the flange.

    mass [kg] and com_F [m] (centre of mass in the flange frame) include the
    F/T transducer when the tool carries one; inertia_com [kg m^2] about the
    centre of mass, flange axes. `spring` tools change length with the axial
    force (eq. 2.27); rigid tools have `length0`.
    """

    name: str
    length0: float
    mass: float
    com_F: np.ndarray
    inertia_com: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))
    spring: bool = False
    sensor_height: float = 0.0  # m, flange to F/T sensor frame origin (0: no sensor)
    sensor_mass: float = 0.0  # kg, part of `mass` that sits below the sensing element

    def length(self, f_z: float = 0.0) -> float:
        """Flange-to-tip distance [m] for axial compressive force f_z [N]."""
        return spring_length(f_z) if self.spring else self.length0


def _cylinder_inertia(m, r, h):
    ixx = m * (3 * r * r + h * h) / 12.0
    return np.diag([ixx, ixx, 0.5 * m * r * r])


# ATI Delta SI-660-60: 0.913 kg, 94.5 mm diameter, 33.3 mm high (Table B.2).
ATI_DELTA_MASS = 0.913
ATI_DELTA_HEIGHT = 0.0333
ATI_DELTA_RADIUS = 0.0945 / 2


def rigid_tip_radius_max(length_m: float) -> float:
    """The largest tip-ball radius [m] a rigid tool of `length_m` takes (exclusive): half its length, and the
    ball clear of the F/T transducer (its centre past the transducer's far face, so the rod has a length)."""
    return min(0.5 * length_m, length_m - ATI_DELTA_HEIGHT)


def spring_ball_tool() -> Tool:
    """Robot 1's tool: ATI Delta transducer, then the spring-loaded rolling ball.

    [est] The spring mechanism and ball holder: 0.60 kg, a 30 mm radius
    cylinder whose centre of mass sits 0.10 m from the flange. The thesis
    gives only the total length (eq. 2.27); the mass is an estimate, and the
    tool identification at start-up measures it (Appendix D).
    """
    m_s, m_t = ATI_DELTA_MASS, 0.60
    z_s, z_t = ATI_DELTA_HEIGHT / 2, 0.10
    m = m_s + m_t
    z = (m_s * z_s + m_t * z_t) / m
    I = _cylinder_inertia(m_s, ATI_DELTA_RADIUS, ATI_DELTA_HEIGHT) + np.diag([1, 1, 0]) * m_s * (z_s - z) ** 2
    I = I + _cylinder_inertia(m_t, 0.03, 0.15) + np.diag([1, 1, 0]) * m_t * (z_t - z) ** 2
    return Tool(
        name="spring-ball",
        length0=SPRING_FREE_LENGTH,
        mass=m,
        com_F=np.array([0.0, 0.0, z]),
        inertia_com=I,
        spring=True,
        sensor_height=ATI_DELTA_HEIGHT,
        sensor_mass=m_s / 2,  # [est] half the transducer lies on the flange side of the gauges
    )


def rigid_tool(length: float, mass: float, name: str = "rigid") -> Tool:
    """A rigid tool of `length` [m] flange to tip and `mass` [kg], shaped like the thesis's gripper [est]:

    centre of mass at 41 % of the length (the gripper's 0.08 m of 0.195 m), a solid cylinder of
    radius 0.05 m over 82 % of it, the ATI transducer at the flange (robot 2's F/T sensor).
    """
    L, m = float(length), float(mass)
    if not (np.isfinite(L) and L > 0 and np.isfinite(m) and m > 0):
        raise ConfigError(f"rigid tool: length {length!r} m and mass {mass!r} kg must both be finite and > 0")
    return Tool(name=name, length0=L, mass=m, com_F=np.array([0.0, 0.0, 0.41 * L]),
                inertia_com=_cylinder_inertia(m, 0.05, 0.82 * L), spring=False,
                sensor_height=ATI_DELTA_HEIGHT, sensor_mass=min(ATI_DELTA_MASS / 2, m))


def rigid_probe_tool(length: float, mass: float, name: str = "rigid") -> Tool:
    """Robot 1's rigid tool: the ATI Delta transducer at the flange, then a rigid rod to the tip (no spring).

    `length` [m] flange to tip (the transducer's 33.3 mm included), `mass` [kg] with the transducer
    (more than its 0.913 kg). [est] The rod: a solid cylinder of radius 0.03 m (the spring tool's
    housing) from the transducer to the tip, holding the rest of the mass; the tip ball's mass is in it.
    Built like `spring_ball_tool`, so the plant can split it at the gauges (`sim.tool.split_rigid_tool`).
    """
    L, m = float(length), float(mass)
    if not (np.isfinite(L) and L > ATI_DELTA_HEIGHT and np.isfinite(m) and m > ATI_DELTA_MASS):
        raise ConfigError(f"rigid tool: length {length!r} m must exceed the transducer's {ATI_DELTA_HEIGHT} m and "
                          f"mass {mass!r} kg its {ATI_DELTA_MASS} kg")
    m_s, m_t = ATI_DELTA_MASS, m - ATI_DELTA_MASS
    z_s, z_t = ATI_DELTA_HEIGHT / 2, 0.5 * (ATI_DELTA_HEIGHT + L)
    z = (m_s * z_s + m_t * z_t) / m
    I = _cylinder_inertia(m_s, ATI_DELTA_RADIUS, ATI_DELTA_HEIGHT) + np.diag([1, 1, 0]) * m_s * (z_s - z) ** 2
    I = I + _cylinder_inertia(m_t, 0.03, L - ATI_DELTA_HEIGHT) + np.diag([1, 1, 0]) * m_t * (z_t - z) ** 2
    return Tool(name=name, length0=L, mass=m, com_F=np.array([0.0, 0.0, z]), inertia_com=I, spring=False,
                sensor_height=ATI_DELTA_HEIGHT, sensor_mass=m_s / 2)


def gripper_tool() -> Tool:
    """Robot 2's gripper, 0.195 m flange to grip point (eq. 2.26).

    [est] 2.0 kg with its F/T transducer, centre of mass 0.08 m from the flange.
    """
    m = 2.0
    return Tool(
        name="gripper",
        length0=0.195,
        mass=m,
        com_F=np.array([0.0, 0.0, 0.08]),
        inertia_com=_cylinder_inertia(m, 0.05, 0.16),
        spring=False,
        sensor_height=ATI_DELTA_HEIGHT,
        sensor_mass=ATI_DELTA_MASS / 2,
    )
