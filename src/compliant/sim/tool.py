"""Robot 1's tool as MuJoCo bodies: F/T transducer split at its gauges, spring plunger, ball.

A rigid tool on robot 1 (`split_rigid_tool`, a scenario's robot1.tool = "rigid") is split at the
gauges the same way, with no plunger: one body from the gauges to its tip ball.

The tool of `compliant.robots.spring_ball_tool()` is one rigid inertial for
the controller's model (thesis eq. 2.26). The plant splits it where physics
does:

- `flange_part`: the transducer's flange side, `tool.sensor_mass`, part of
  link 6 (the gauges do not feel it). [est] A uniform cylinder of the
  transducer's radius from the flange to the gauges, which sit at
  `gauge_fraction` of the transducer height.
- `plunger`: the ball and its holder rod on the spring's slide joint [est].
- `tool_body`: the rest (transducer tool side, spring housing), carved out of
  the rigid tool so that flange part + tool body + plunger is exactly the
  controller's tool inertial at zero deflection.

The spring follows the corrected eq. 2.27 (`spring_length`): `SpringTable`
tabulates its inverse, the axial force at a given deflection, on a uniform
grid so the plant can evaluate it every physics step in plain Python.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ..errors import ConfigError
from ..model.tools import (
    ATI_DELTA_RADIUS,
    SPRING_CLAMP_FORCE,
    SPRING_FREE_LENGTH,
    Tool,
    rigid_tip_radius_max,
    spring_length,
)
from .inertia import Body, combine, cylinder, sphere, subtract

STEEL_DENSITY = 7850.0  # kg/m^3


@dataclass(frozen=True)
class SpringToolModel:
    """Plant-side parameters of the spring-loaded rolling-ball tool (all [est]).

    plunger_mass_kg: ball + holder rod on the slide (a 12.5 mm steel ball is
        0.064 kg; the rod makes up the rest).
    ball_radius_m: radius of the rolling ball; the tip (tool length d_e) is the
        ball's far point on the flange z axis. 12.5 mm rather than 15 mm: the
        controller's rigid tool estimate (`spring_ball_tool`) has too little
        spread along its axis to contain a heavier plunger at its far end
        (the carved-out tool body would violate the triangle inequality).
    damping_nspm: viscous damping of the plunger in its bushing [N s/m];
        15 N s/m gives a damping ratio of about 0.3 with the 0.085 kg plunger
        on the 7.4 kN/m initial stiffness.
    friction: MuJoCo (sliding, torsional, rolling) coefficients of the
        ball on the plate. The ball is a ball-transfer unit that rolls in its
        cup; MuJoCo's ball cannot roll, so a low sliding coefficient (0.02,
        the order of rolling resistance of a ball transfer unit) stands in.
    gauge_fraction: height of the gauges as a fraction of the transducer
        height (0.5: mid-height).
    body_mass_scale: the plant's tool body (everything beyond the gauges but
        the plunger: 0.97 kg by default) relative to what the controller's tool
        model leaves for it, mass and inertia about its centre of mass scaled
        together (1: the model's). The F/T reading carries this body's inertial
        force, which the controller does not compensate; the contact loop's
        stability depends on it (docs/user-guide.md). Below 1 the plant's tool
        is lighter than the controller's model by the difference.
    """

    plunger_mass_kg: float = 0.085
    ball_radius_m: float = 0.0125
    damping_nspm: float = 15.0
    friction: tuple = (0.02, 0.005, 0.0001)
    gauge_fraction: float = 0.5
    body_mass_scale: float = 1.0

    def __post_init__(self):
        for name in ("plunger_mass_kg", "ball_radius_m", "damping_nspm", "body_mass_scale"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ConfigError(f"SpringToolModel.{name} must be a finite number >= 0, got {v}")
        if not (0 < self.ball_radius_m < 0.05):
            raise ConfigError(f"SpringToolModel.ball_radius_m must be in (0, 0.05) m, got {self.ball_radius_m}")
        if self.plunger_mass_kg < self.ball_mass_kg:
            raise ConfigError(
                f"SpringToolModel.plunger_mass_kg = {self.plunger_mass_kg} kg is lighter than its own steel ball "
                f"({self.ball_mass_kg:.3f} kg for radius {self.ball_radius_m} m)"
            )
        if len(self.friction) != 3 or any(not (np.isfinite(f) and f >= 0) for f in self.friction):
            raise ConfigError(f"SpringToolModel.friction must be 3 numbers >= 0 (sliding, torsional, rolling), got {self.friction}")
        if not (0 < self.gauge_fraction < 1):
            raise ConfigError(f"SpringToolModel.gauge_fraction must be in (0, 1), got {self.gauge_fraction}")

    @property
    def ball_mass_kg(self) -> float:
        return STEEL_DENSITY * 4.0 / 3.0 * np.pi * self.ball_radius_m**3


@dataclass(frozen=True)
class ToolParts:
    """The split tool, every body in the flange frame F at zero deflection."""

    flange_part: Body
    tool_body: Body
    plunger: Body
    ball_center_F: np.ndarray  # (3,) [m]
    tip_F: np.ndarray  # (3,) [m], the tip at zero deflection: (0, 0, d_e(0))


def split_tool(tool: Tool, model: SpringToolModel) -> ToolParts:
    """Split a spring tool's rigid inertial into flange part, tool body and plunger (see module doc)."""
    if not tool.spring:
        raise ConfigError(f"split_tool needs a spring tool, got {tool.name!r} (spring=False)")
    L0 = tool.length(0.0)
    h_g = model.gauge_fraction * tool.sensor_height
    flange = cylinder(tool.sensor_mass, ATI_DELTA_RADIUS, 0.0, h_g) if tool.sensor_mass > 0 else None
    r = model.ball_radius_m
    c_ball = np.array([0.0, 0.0, L0 - r])
    ball = sphere(model.ball_mass_kg, r, c_ball)
    rod_m = model.plunger_mass_kg - model.ball_mass_kg
    parts = [ball]
    if rod_m > 1e-9:
        # [est] holder rod: 6 mm radius, 40 mm long, right behind the ball
        parts.append(cylinder(rod_m, 0.006, L0 - 2 * r - 0.04, L0 - 2 * r))
    plunger = combine(*parts)
    total = Body(tool.mass, np.asarray(tool.com_F, float), np.asarray(tool.inertia_com, float))
    known = [plunger] + ([flange] if flange is not None else [])
    body = subtract(total, *known, name=f"tool {tool.name!r} minus flange part and plunger")
    if model.body_mass_scale != 1.0:
        k = model.body_mass_scale
        body = Body(k * body.mass, body.com, k * np.asarray(body.I, float))
    if flange is None:
        flange = Body(0.0, np.zeros(3), np.zeros((3, 3)))
    return ToolParts(flange, body, plunger, c_ball, np.array([0.0, 0.0, L0]))


@dataclass(frozen=True)
class RigidToolParts:
    """A rigid tool split at the transducer's gauges, both bodies in the flange frame F."""

    flange_part: Body
    tool_body: Body  # the rest, tip ball included
    ball_center_F: np.ndarray  # (3,) [m]
    tip_F: np.ndarray  # (3,) [m]: (0, 0, length)


def split_rigid_tool(tool: Tool, tip_radius_m: float, gauge_fraction: float) -> RigidToolParts:
    """A rigid tool (`model.tools.rigid_tool`) as the plant mounts it on robot 1: the transducer's flange side
    (`tool.sensor_mass`, as `split_tool`) on link 6, everything else one rigid body on the gauges, ending in a
    ball of `tip_radius_m` whose far point on the flange z axis is the tip (no slide joint, no spring)."""
    if tool.spring:
        raise ConfigError(f"split_rigid_tool needs a rigid tool, got {tool.name!r} (spring=True)")
    L, r = tool.length(0.0), float(tip_radius_m)
    r_max = rigid_tip_radius_max(L)
    if not (np.isfinite(r) and 0 < r < r_max):
        raise ConfigError(f"rigid tool tip radius {tip_radius_m!r} m is invalid for its length {L:g} m; valid: in (0, {r_max:g}) m "
                          "(half its length, and the ball clear of the F/T transducer)")
    h_g = gauge_fraction * tool.sensor_height
    flange = cylinder(tool.sensor_mass, ATI_DELTA_RADIUS, 0.0, h_g) if tool.sensor_mass > 0 else Body(0.0, np.zeros(3), np.zeros((3, 3)))
    total = Body(tool.mass, np.asarray(tool.com_F, float), np.asarray(tool.inertia_com, float))
    body = subtract(total, flange, name=f"tool {tool.name!r} minus its flange part") if flange.mass > 0 else total
    return RigidToolParts(flange, body, np.array([0.0, 0.0, L - r]), np.array([0.0, 0.0, L]))


class SpringTable:
    """Axial spring force [N] versus deflection [m] of the corrected eq. 2.27, tabulated.

    deflection x = d_e(0) - d_e(f); the table spans 0..travel where travel =
    d_e(0) - d_e(f_clamp) (about 21.9 mm at 109.7 N). Beyond the travel the
    joint range is the hard stop; `force` holds the clamp force there.
    Linear interpolation on `n` uniform points (10 um spacing by default).
    """

    def __init__(self, n: int = 2190):
        self.travel, self.h, self.forces = _table(int(n))
        self.n = len(self.forces)
        self._f = self.forces.tolist()  # plain floats: fast scalar lookups
        self._fmax = self._f[-1]

    def force(self, x: float) -> float:
        """Axial force [N] at deflection x [m] (0 for x <= 0; ValueError for a non-finite x)."""
        if x <= 0.0:
            if x == -math.inf:
                raise ValueError(f"tool spring deflection x = {x:g} m is not finite: the simulation diverged")
            return 0.0
        u = x / self.h
        if not u < self.n - 1:  # the clamp, and NaN / inf (which int() would refuse with a bare message)
            if not math.isfinite(x):
                raise ValueError(f"tool spring deflection x = {x:g} m is not finite: the simulation diverged")
            return self._fmax
        i = int(u)  # <= n - 2 after the clamp above
        f0 = self._f[i]
        return f0 + (u - i) * (self._f[i + 1] - f0)

    def stiffness(self, x: float) -> float:
        """Local dF/dx [N/m] of the table at deflection x."""
        i = min(max(int(x / self.h), 0), self.n - 2)
        return (self._f[i + 1] - self._f[i]) / self.h


@lru_cache(maxsize=4)
def _table(n: int):
    if n < 10:
        raise ConfigError(f"SpringTable needs at least 10 points, got {n}")
    f = np.linspace(0.0, SPRING_CLAMP_FORCE, 20001)
    x = SPRING_FREE_LENGTH - np.array([spring_length(v) if v > 0 else SPRING_FREE_LENGTH for v in f])
    travel = float(x[-1])
    xs = np.linspace(0.0, travel, n)
    forces = np.interp(xs, x, f)
    forces.setflags(write=False)
    return travel, travel / (n - 1), forces
