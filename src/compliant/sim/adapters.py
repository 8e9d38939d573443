"""The cell behind the runtime's hardware protocols (`compliant.plant.interfaces`).

`CellRobot(cell, 1 | 2)` is a `RobotInterface` and `CellWrenchSensor(cell)`
a `WrenchSensor`, so code written against real hardware runs on the cell
unchanged. They do not advance time: whoever owns the cell calls
`cell.step()` once per control period (the real robots' clock).
"""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError, DeviceError
from ..plant.interfaces import JointState, WrenchSample
from .cell import Cell


class CellRobot:
    """Robot `which` (1 or 2) of a `Cell` as a `RobotInterface` (encoder positions, no velocity)."""

    def __init__(self, cell: Cell, which: int):
        if which not in (1, 2) or (which == 2 and cell.robot2 is None):
            raise ConfigError(f"CellRobot: which must be 1{' or 2' if cell.robot2 is not None else ''}, got {which!r}")
        self.cell = cell
        self.which = which
        self._closed = False

    @property
    def n(self) -> int:
        return self.cell.n1 if self.which == 1 else self.cell.n2

    def read(self) -> JointState:
        self._check()
        r = self.cell.read()
        return JointState(t=r.t, q=r.q1 if self.which == 1 else r.q2, seq=r.seq)

    def write_torque(self, tau) -> None:
        self._check()
        if self.which == 1:
            self.cell.write(tau)
        else:
            self.cell.write(None, tau)

    def close(self) -> None:
        """Torque off (zero torques held) and refuse further commands; idempotent."""
        if not self._closed:
            self.write_torque(np.zeros(self.n))
            self._closed = True

    def _check(self) -> None:
        if self._closed:
            raise DeviceError(f"CellRobot {self.which} is closed; create a new one to command the robot")


class CellWrenchSensor:
    """Robot 1's transducer as a `WrenchSensor`; `bias()` is the device's software bias (tare)."""

    def __init__(self, cell: Cell):
        self.cell = cell
        self._offset = np.zeros(6)
        self._closed = False

    def read(self) -> WrenchSample:
        if self._closed:
            raise DeviceError("CellWrenchSensor is closed")
        r = self.cell.read()
        bad = r.status != 0
        reason = f"saturated channels (status 0x{r.status:x})" if bad else ""
        return WrenchSample(t=r.t, wrench=r.wrench - self._offset, status=r.status, seq=r.seq, ok=not bad, reason=reason)

    def bias(self) -> None:
        """Zero the output at the current load (like the Net F/T's software bias command)."""
        self._offset = np.array(self.cell.read().wrench)

    def close(self) -> None:
        self._closed = True
