"""Typed, validated configuration of the simulated cell (design principle 7).

Every error names the bad key and what is valid. Rates (design principle 5):
the physics step `timestep_s` (1-5 kHz) and the control period
`control_period_s` (250 Hz default, thesis 4.1) are separate; the control
period must be a whole number of physics steps.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import ConfigError
from .geometry import CellGeometry
from .sensors import EncoderConfig, FTSensorConfig
from .tool import SpringToolModel
from .workpiece import WorkpieceModel

PLATE_MODES = ("held", "fixed", "none")


@dataclass(frozen=True)
class CellConfig:
    """Configuration of `Cell` (SI units).

    timestep_s: physics step (0.2-1 ms: 1-5 kHz).
    control_period_s: control period, a whole multiple of timestep_s (thesis: 4 ms).
    gravity, friction, balancer, torque_limits: switch plant effects (all on by default).
    plate: the work-piece's mounting: "held" by robot 2 through the soft pad,
        "fixed" to the world at its rest pose (no robot 2 needed), or "none".
    workpiece: its shape (`WorkpieceModel`: the geometry's plate by default, a
        cylinder or a sphere) and, when fixed, its pose.
    robot2: include robot 2 (required for plate = "held").
    contact_timeconst_s: MuJoCo solref time constant of the ball-plate
        contact; None means 2 * timestep_s, the stiffest MuJoCo allows
        (values below that raise). contact_dampratio: its damping ratio.
    hold_kp [1/s^2], hold_kd [1/s]: joint computed-torque gains of the simple
        robot-2 hold (`Cell.hold_robot2`), as the task schema's robot2.kp/kd:
        6 or 7 numbers, one per joint (`Cell.joint_hold` spreads 6 over a
        7-joint arm: arm gains on joints 1-4, wrist gains on 5-7).
    tip_radius_m: radius of the tip ball of a rigid tool on robot 1 (`tool.split_rigid_tool`; the
        spring tool's ball is `tool.ball_radius_m`); its contact takes `tool.friction`.
    backend: the physics substeps in C ("auto": when `compliant._plant` is
        built for this MuJoCo; "compiled": required; "python"), `sim.substeps`.
        Not a plant parameter: the two agree to round-off.
    """

    timestep_s: float = 0.001
    control_period_s: float = 0.004
    gravity: bool = True
    friction: bool = True
    balancer: bool = True
    torque_limits: bool = True
    plate: str = "held"
    robot2: bool = True
    contact_timeconst_s: float | None = None
    contact_dampratio: float = 1.0
    hold_kp: tuple = (2500.0, 2500.0, 2500.0, 900.0, 900.0, 900.0)
    hold_kd: tuple = (100.0, 100.0, 100.0, 60.0, 60.0, 60.0)
    geometry: CellGeometry = field(default_factory=CellGeometry)
    tool: SpringToolModel = field(default_factory=SpringToolModel)
    ft: FTSensorConfig = field(default_factory=FTSensorConfig)
    encoder: EncoderConfig = field(default_factory=EncoderConfig)
    backend: str = "auto"
    workpiece: WorkpieceModel = field(default_factory=WorkpieceModel)
    tip_radius_m: float = 0.0125

    def __post_init__(self):
        dt = self.timestep_s
        if not (isinstance(dt, (int, float)) and np.isfinite(dt) and 0.0002 <= dt <= 0.001):
            raise ConfigError(f"CellConfig.timestep_s = {dt!r} is invalid; valid: a number in [0.0002, 0.001] s (physics at 1-5 kHz)")
        T = self.control_period_s
        if not (isinstance(T, (int, float)) and np.isfinite(T) and T >= dt):
            raise ConfigError(f"CellConfig.control_period_s = {T!r} is invalid; valid: a whole multiple of timestep_s = {dt} s")
        n = T / dt
        if abs(n - round(n)) > 1e-6:
            raise ConfigError(
                f"CellConfig.control_period_s = {T} s is not a whole number of physics steps "
                f"(timestep_s = {dt} s gives {n:.4f}); valid: k * timestep_s for an integer k >= 1"
            )
        if self.plate not in PLATE_MODES:
            raise ConfigError(f"CellConfig.plate = {self.plate!r} is invalid; valid: one of {PLATE_MODES}")
        if self.plate == "held" and not self.robot2:
            raise ConfigError("CellConfig.plate = 'held' needs robot2 = True; use plate = 'fixed' for a cell without robot 2")
        tc = self.contact_timeconst_s
        if tc is not None and not (np.isfinite(tc) and tc >= 2 * dt - 1e-12):
            raise ConfigError(
                f"CellConfig.contact_timeconst_s = {tc!r} is invalid; "
                f"valid: None or a number >= 2 * timestep_s = {2 * dt} s (MuJoCo stability)"
            )
        if not (np.isfinite(self.contact_dampratio) and self.contact_dampratio > 0):
            raise ConfigError(f"CellConfig.contact_dampratio = {self.contact_dampratio!r} is invalid; valid: a number > 0")
        for name in ("hold_kp", "hold_kd"):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.shape not in ((6,), (7,)) or not np.all(np.isfinite(v)) or np.any(v < 0):
                raise ConfigError(f"CellConfig.{name} = {getattr(self, name)!r} is invalid; valid: 6 or 7 numbers >= 0")
            object.__setattr__(self, name, tuple(float(x) for x in v))
        if self.backend not in ("auto", "compiled", "python"):
            raise ConfigError(f"CellConfig.backend = {self.backend!r} is invalid; valid: auto, compiled, python")
        for name, cls in (("geometry", CellGeometry), ("tool", SpringToolModel), ("ft", FTSensorConfig), ("encoder", EncoderConfig),
                          ("workpiece", WorkpieceModel)):
            if not isinstance(getattr(self, name), cls):
                raise ConfigError(f"CellConfig.{name} must be a {cls.__name__}, got {type(getattr(self, name)).__name__}")

    @property
    def substeps(self) -> int:
        """Physics steps per control period."""
        return int(round(self.control_period_s / self.timestep_s))

    @property
    def contact_timeconst(self) -> float:
        return 2.0 * self.timestep_s if self.contact_timeconst_s is None else float(self.contact_timeconst_s)
