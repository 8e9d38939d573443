"""Model parameters: the nominal set and perturbed copies for a plant that differs from the model.

Nominal (what `compliant.robots.rx160()` / `rx160l()` build, with
`attach_nominal`):

- link inertials: the CAD values of reference-data.md [src], in DH frames
  (`robot.links`), plus the tool on the last body;
- armature (motor and gear inertia, joint side): `ARMATURE_EST` in
  `compliant.robots.rx160` [est];
- friction: `NOMINAL_FRICTION` [est] (friction.py);
- balancer: `NOMINAL_BALANCER` [est] (balancer.py).

`perturbed(...)` builds a new Robot with the same DH table (or, for a URDF
arm, the same joints: `Robot.from_chain`), limits, base and tool, whose links
have scaled masses and shifted centres of mass, and whose friction, armature
and balancer are changed: the simulated plant can then differ from the
controller's model, as a real robot does.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from .balancer import NOMINAL_BALANCER, Balancer
from .friction import NOMINAL_FRICTION, FrictionModel
from .robot import LinkInertial, Robot


def attach_nominal(robot: Robot, friction: bool = True, balancer: bool = True) -> Robot:
    """Set robot.friction and robot.balancer to the nominal models of the RX160 family.

    The family is recognised by the robot's name ("RX160", "RX160L"); other
    robots keep None (no friction, no spring: `rne` and `accel` skip them).
    Returns the robot.
    """
    key = robot.name.lower().split()[0] if robot.name else ""
    if key not in NOMINAL_BALANCER:
        return robot
    if friction:
        if robot.n != NOMINAL_FRICTION.n:
            raise ConfigError(f"{robot.name}: nominal friction is for {NOMINAL_FRICTION.n} joints, robot has {robot.n}")
        robot.friction = FrictionModel(NOMINAL_FRICTION)
    if balancer:
        robot.balancer = Balancer(NOMINAL_BALANCER[key], n=robot.n, joint=1)
    return robot


@dataclass(frozen=True)
class Perturbation:
    """What `perturbed` applied (for logs): per-link mass factors, COM shifts [m] (DH or joint frames), friction factors."""

    seed: int | None
    mass_factor: np.ndarray  # (n,)
    com_shift: np.ndarray  # (n, 3)
    friction_factor: np.ndarray  # (n,)
    armature_factor: float
    balancer_factor: float


def _per_link(x, n: int, name: str) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    try:
        a = np.broadcast_to(a, (n,)).copy()
    except ValueError:
        raise ConfigError(f"{name} must be a number or shape ({n},), got shape {a.shape}") from None
    if not np.all(np.isfinite(a)):
        raise ConfigError(f"{name} must be finite, got {a}")
    return a


def _spread(rng, spread: float, n: int, name: str) -> np.ndarray:
    if not (np.isfinite(spread) and 0.0 <= spread < 1.0):
        raise ConfigError(f"{name} must be in [0, 1), got {spread}")
    return 1.0 + rng.uniform(-spread, spread, n) if spread > 0 else np.ones(n)


def perturbed(
    source,
    mass_scale=1.0,
    mass_spread: float = 0.0,
    com_shift_m=0.0,
    friction_scale=1.0,
    friction_spread: float = 0.0,
    armature_scale: float = 1.0,
    balancer_scale: float = 1.0,
    seed: int | None = 0,
    return_report: bool = False,
):
    """A new Robot like `source` (a Robot, or a factory such as `rx160`) with changed dynamics.

    mass_scale: number or (n,) multiplying link masses; mass_spread: each link
      mass is further multiplied by a uniform random factor in [1 - s, 1 + s].
      Rotational inertia about the COM scales with the mass (same shape).
    com_shift_m: number -> each link's COM moves by that distance [m] in a
      random direction; (n, 3) array -> those shifts, DH frame of each link
      (joint frame for a URDF arm: the frame of `robot.links`).
    friction_scale / friction_spread: the same for Coulomb, static and viscous
      friction (Stribeck velocity, exponent and wrist coupling kept).
    armature_scale: multiplies the armature; balancer_scale: k and F0.
    seed: the random draws are reproducible for a given seed.
    The tool, DH table (or the URDF arm's joints and visuals), limits, base
    placement and tool length are kept.
    """
    base = source if isinstance(source, Robot) else source()
    if not isinstance(base, Robot):
        raise ConfigError(f"perturbed() needs a Robot or a factory returning one, got {type(base).__name__}")
    if base.links is None:
        raise ConfigError(f"perturbed() needs a robot with link inertials (robot.links); {base.name} has none")
    n = base.n
    rng = np.random.default_rng(seed)
    mass_f = _per_link(mass_scale, n, "mass_scale") * _spread(rng, mass_spread, n, "mass_spread")
    if np.any(mass_f <= 0):
        raise ConfigError(f"mass factors must be > 0, got {mass_f}")
    shift = np.asarray(com_shift_m, dtype=float)
    if shift.ndim == 0:
        if not (np.isfinite(shift) and shift >= 0):
            raise ConfigError(f"com_shift_m must be a distance >= 0 m or an ({n}, 3) array, got {com_shift_m}")
        d = rng.normal(size=(n, 3))
        shift = float(shift) * d / np.linalg.norm(d, axis=1, keepdims=True)
    elif shift.shape != (n, 3) or not np.all(np.isfinite(shift)):
        raise ConfigError(f"com_shift_m must be a distance >= 0 m or a finite ({n}, 3) array, got shape {shift.shape}")
    fric_f = _per_link(friction_scale, n, "friction_scale") * _spread(rng, friction_spread, n, "friction_spread")
    for name, v in (("armature_scale", armature_scale), ("balancer_scale", balancer_scale)):
        if not (np.isfinite(v) and v >= 0):
            raise ConfigError(f"{name} must be finite and >= 0, got {v}")

    links = tuple(
        LinkInertial(L.mass * f, np.asarray(L.com, float) + s, np.asarray(L.inertia, float) * f)
        for L, f, s in zip(base.links, mass_f, shift)
    )
    if base.dh is not None:
        robot = Robot.from_dh(
            base.name,
            base.dh,
            links,
            base.limits,
            X_WB=base.X_WB,
            tool=base.tool,
            sensor_mount_rad=base.sensor_mount_rad,
            armature=base.armature * armature_scale,
        )
    else:  # a URDF arm: the same joints (base placement included), new bodies
        robot = Robot.from_chain(base.name, base.model, links, base.limits, X_WB=base.X_WB, tool=base.tool,
                                 sensor_mount_rad=base.sensor_mount_rad, armature=base.armature * armature_scale)
        robot.visuals = base.visuals
    robot.set_tool_length(base.tool_length)
    if base.friction is not None:
        robot.friction = base.friction.with_params(base.friction.params.scaled(fric_f))
    if base.balancer is not None:
        robot.balancer = base.balancer.scaled(balancer_scale)
    if return_report:
        return robot, Perturbation(seed, mass_f, shift, fric_f, float(armature_scale), float(balancer_scale))
    return robot


def parameter_summary(robot: Robot) -> dict:
    """The dynamic parameters of a robot as plain lists/floats (for logs and reports), with their sources."""
    urdf = robot.dh is None
    out = {
        "name": robot.name,
        "links": None
        if robot.links is None
        else [{"mass_kg": float(L.mass), "com_m": np.asarray(L.com, float).tolist(), "inertia_kgm2": np.asarray(L.inertia, float).tolist()} for L in robot.links],
        "links_source": "the URDF's inertials, joint frames" if urdf
        else "CAD inertials of the ROS-Industrial xacros [src], DH frames",
        "armature_kgm2": robot.armature.tolist(),
        "armature_source": "[est] none in a URDF" if urdf else "[est] reference-data.md ranges",
        "tool": None if robot.tool is None else {"name": robot.tool.name, "mass_kg": float(robot.tool.mass), "com_F_m": np.asarray(robot.tool.com_F, float).tolist()},
        "friction": None,
        "balancer": None,
    }
    if robot.friction is not None:
        p = robot.friction.params
        out["friction"] = {
            "coulomb_Nm": p.coulomb.tolist(),
            "static_Nm": p.static.tolist(),
            "stribeck_velocity_rad_s": p.stribeck_velocity.tolist(),
            "stribeck_exponent": p.stribeck_exponent.tolist(),
            "viscous_Nms_rad": p.viscous.tolist(),
            "coupling56": p.coupling56,
            "smooth": robot.friction.smooth,
            "source": "[est] the RX160's per N m of torque limit (sources.estimated_friction)" if urdf
            else "[est] reference-data.md scaled ranges",
        }
    if robot.balancer is not None:
        p = robot.balancer.params
        out["balancer"] = {
            "a_m": p.a, "b_m": p.b, "theta0_rad": p.theta0, "k_N_m": p.k, "F0_N": p.F0, "L0_m": p.L0,
            "source": "[est] sized by size_balancer() on the nominal model",
        }
    return out
