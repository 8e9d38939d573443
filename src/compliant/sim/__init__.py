"""The simulated work cell (thesis 4.1): MuJoCo scene from the robot descriptions, sensors, plant interface.

    from compliant.sim import Cell, CellConfig
    cell = Cell(CellConfig(), seed=0)      # RX160 + spring tool + F/T, RX160L holding the plate
    cell.hold_robot2()
    r = cell.read(); cell.write(tau1); cell.step()

Modules: `config` (CellConfig), `geometry` (CellGeometry, home poses, IK),
`scene` (MJCF generation with MjSpec), `tool` (spring tool split and table),
`plate` (plate and pad), `workpiece` (plate, cylinder or sphere), `sensors` (encoders, F/T), `forces` (per-step
friction correction and spring), `hold` (robot-2 joint hold), `cell` (Cell).
"""

from .cell import Cell, Reading, Truth
from .config import CellConfig
from .geometry import (
    TASK1_INCLINE_DEG,
    TASK2_PIVOT_DISTANCE_M,
    CellGeometry,
    home_q1,
    home_q2,
    pivot_distance_for_travel,
    solve_ik,
)
from .hold import JointHold
from .plate import PadModel, PlateModel
from .scene import arm_spec, build_scene
from .sensors import FT_RANGE, FT_RESOLUTION, EncoderConfig, Encoders, FTSample, FTSensor, FTSensorConfig
from .tool import SpringTable, SpringToolModel, split_tool
from .workpiece import WorkpieceModel

__all__ = [
    "FT_RANGE",
    "FT_RESOLUTION",
    "TASK1_INCLINE_DEG",
    "TASK2_PIVOT_DISTANCE_M",
    "Cell",
    "CellConfig",
    "CellGeometry",
    "EncoderConfig",
    "Encoders",
    "FTSample",
    "FTSensor",
    "FTSensorConfig",
    "JointHold",
    "PadModel",
    "PlateModel",
    "Reading",
    "SpringTable",
    "SpringToolModel",
    "Truth",
    "WorkpieceModel",
    "arm_spec",
    "build_scene",
    "home_q1",
    "home_q2",
    "pivot_distance_for_travel",
    "solve_ik",
    "split_tool",
]
