"""WAGO 750 Modbus TCP reader of the F/T controller's analog outputs (the thesis's path).

The ATI F/T controller's analog outputs go into a WAGO 750-456 (±10 V)
terminal; the coupler serves them as input registers over Modbus TCP (thesis
§1.3; `reference-data.md`). `WagoFTReader` reads the six channels with
pymodbus's synchronous TCP client, decodes them (`wago_analog`) and maps volts
to the wrench `F_S_S` [N, N·m] through a `WrenchScaling` (per-channel gains,
or raw gauge volts through a 6 x 6 calibration matrix). It implements
`WrenchSensor`.

Failures never block the control loop for more than `timeout_s`:
- a timeout, a lost connection or an exception response gives a sample with
  `ok=False`, a NaN wrench and the reason (`on_error="raise"`: DeviceError);
- after a failure the connection is closed; the next read reconnects at once,
  later attempts at most every `reconnect_interval_s` (reads in between
  return `ok=False`, "disconnected", without touching the network);
- a channel at a full-scale code (0x8000 or 0x7FF8) is over range: the values
  are returned with `ok=False`.

`stats()` accounts for every poll: `polls` = `reads` (successful, saturated
ones included) + `timeouts` + `disconnects` + `exceptions` +
`connect_failures` (a connect that failed; pymodbus uses `timeout_s` for the
connect too) + `offline` (polls while waiting to reconnect). A failed
reconnect leaves the sensor without samples for `reconnect_interval_s`.

`seq` counts successful reads; `status` is 0 (the analog path has no status
word). `bias()` is a local software bias (the bus carries no bias command).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable

import numpy as np
from pymodbus.client import ModbusTcpClient
from pymodbus.exceptions import ModbusException, ModbusIOException

from ..errors import ConfigError, DeviceError
from ..plant.interfaces import WrenchSample
from . import modbus_tcp as mb
from .wago_analog import WrenchScaling, is_saturated, register_to_volts

MODBUS_PORT = 502


class WagoFTReader:
    """Six analog channels of a WAGO 750 coupler as a wrench sensor.

    host, port           : the coupler (Modbus TCP port 502)
    scaling              : `WrenchScaling.from_gains(...)` or `.from_calibration(...)`
    unit_id              : Modbus unit id (couplers usually ignore it)
    function_code        : 4 (read input registers) or 3 (holding; WAGO maps both)
    address              : first register of the six channels (0x0000)
    timeout_s            : per request (default 2 ms: half a 250 Hz cycle, our choice)
    reconnect_interval_s : minimum time between reconnect attempts after the first
    bias_samples         : good reads averaged by `bias()`
    on_error             : "flag" (sample with ok=False) or "raise" (DeviceError)
    """

    def __init__(
        self,
        host: str = "127.0.0.1",
        port: int = MODBUS_PORT,
        *,
        scaling: WrenchScaling,
        unit_id: int = 1,
        function_code: int = mb.FC_READ_INPUT,
        address: int = 0x0000,
        timeout_s: float = 0.002,
        reconnect_interval_s: float = 0.5,
        bias_samples: int = 10,
        on_error: str = "flag",
        clock: Callable[[], float] = time.monotonic,
        quiet: bool = True,
    ):
        if not isinstance(scaling, WrenchScaling):
            raise ConfigError(
                f"scaling must be a WrenchScaling (from_gains or from_calibration), "
                f"got {type(scaling).__name__}"
            )
        if function_code not in mb.READ_FUNCTIONS:
            raise ConfigError(f"function_code {function_code!r} is invalid; valid: {mb.READ_FUNCTIONS}")
        mb.encode_read_request(0, unit_id, function_code, address, 6)  # validates unit, address
        for name, v in (("timeout_s", timeout_s), ("reconnect_interval_s", reconnect_interval_s)):
            if not (np.isfinite(v) and v > 0):
                raise ConfigError(f"{name} must be finite and > 0, got {v!r}")
        if on_error not in ("flag", "raise"):
            raise ConfigError(f"on_error {on_error!r} is invalid; valid: 'flag', 'raise'")
        if not isinstance(bias_samples, int) or bias_samples < 1:
            raise ConfigError(f"bias_samples must be an int >= 1, got {bias_samples!r}")
        if not isinstance(port, int) or not 0 < port < 65536:
            raise ConfigError(f"port must be an int in 1..65535, got {port!r}")
        if quiet:  # pymodbus logs every failed connect; our counters carry that
            logging.getLogger("pymodbus").setLevel(logging.CRITICAL)
        self.host, self.port, self.scaling = host, port, scaling
        self.unit_id, self.function_code, self.address = unit_id, function_code, address
        self.timeout_s, self.reconnect_interval_s = float(timeout_s), float(reconnect_interval_s)
        self.bias_samples, self.on_error, self.clock = bias_samples, on_error, clock
        self._client = ModbusTcpClient(host, port=port, timeout=self.timeout_s, retries=0)
        self._offset = np.zeros(6)
        self._seq = 0
        self._connected = self._ever_connected = False
        self._next_attempt = 0.0  # monotonic time of the next allowed connect
        self._closed = False
        self.polls = self.reads = self.timeouts = self.disconnects = self.exceptions = 0
        self.reconnects = self.saturated = self.connect_failures = self.offline = 0

    # ---- connection -------------------------------------------------------
    def connect(self) -> bool:
        """Open the TCP connection; True on success (failures are counted, not raised)."""
        if self._closed:
            raise DeviceError("WagoFTReader is closed")
        self._next_attempt = time.monotonic() + self.reconnect_interval_s
        self._connected = bool(self._client.connect())
        self.connect_failures += not self._connected
        return self._connected

    def _lose_connection(self) -> None:
        self._client.close()
        if self._connected:
            self._next_attempt = 0.0  # first reconnect attempt is immediate
        self._connected = False

    @property
    def connected(self) -> bool:
        return self._connected

    # ---- reading ------------------------------------------------------------
    def _fail(self, t: float, reason: str) -> WrenchSample:
        if self.on_error == "raise":
            raise DeviceError(f"WAGO {self.host}:{self.port}: {reason}")
        return WrenchSample(t=t, wrench=np.full(6, np.nan), status=0, seq=self._seq, ok=False, reason=reason)

    def read_registers(self) -> tuple[int, ...] | str:
        """The six raw registers, or a failure reason (connection handled here)."""
        if self._closed:
            raise DeviceError("WagoFTReader is closed")
        self.polls += 1
        if not self._connected:
            if time.monotonic() < self._next_attempt:
                self.offline += 1
                return "disconnected (waiting to reconnect)"
            was = self._ever_connected
            if not self.connect():
                return "disconnected (reconnect failed)" if was else "not connected (connect failed)"
            self._ever_connected = True
            self.reconnects += int(was)
        read = (
            self._client.read_input_registers
            if self.function_code == mb.FC_READ_INPUT
            else self._client.read_holding_registers
        )
        try:
            r = read(self.address, count=6, device_id=self.unit_id)
        except ModbusException as e:
            if isinstance(e, ModbusIOException):  # pymodbus: no response in time
                self.timeouts += 1
                reason = f"timeout: no Modbus response within {self.timeout_s * 1e3:.1f} ms"
            else:
                self.disconnects += 1
                reason = f"connection lost: {e}"
            self._lose_connection()
            return reason
        if r.isError():
            self.exceptions += 1
            return f"Modbus exception response {getattr(r, 'exception_code', '?')}"
        regs = tuple(int(x) for x in r.registers)
        if len(regs) != 6:
            self.exceptions += 1
            return f"Modbus response carried {len(regs)} registers, expected 6"
        return regs

    def read(self) -> WrenchSample:
        """Newest wrench `F_S_S` [N, N·m] minus the local bias."""
        regs = self.read_registers()
        t = float(self.clock())
        if isinstance(regs, str):
            return self._fail(t, regs)
        self.reads += 1
        self._seq += 1
        wrench = self.scaling.to_wrench(register_to_volts(np.array(regs))) - self._offset
        sat = is_saturated(np.array(regs))
        if np.any(sat):
            self.saturated += 1
            channels = [int(i) for i in np.flatnonzero(sat)]
            return WrenchSample(t, wrench, 0, self._seq, False, f"channel(s) {channels} at full scale")
        return WrenchSample(t=t, wrench=wrench, status=0, seq=self._seq, ok=True)

    def bias(self) -> None:
        """Average `bias_samples` good reads and subtract them from later reads."""
        self._offset = np.zeros(6)
        acc, n, tries = np.zeros(6), 0, 0
        while n < self.bias_samples:
            tries += 1
            if tries > 10 * self.bias_samples:
                raise DeviceError(
                    f"WAGO {self.host}:{self.port}: bias got {n} of {self.bias_samples} good reads"
                )
            s = self.read() if self.on_error == "flag" else self._read_flagging()
            if s.ok:
                acc += s.wrench
                n += 1
        self._offset = acc / n

    def _read_flagging(self) -> WrenchSample:
        try:
            return self.read()
        except DeviceError as e:
            return WrenchSample(self.clock(), np.full(6, np.nan), 0, self._seq, False, str(e))

    def stats(self) -> dict:
        return {
            "polls": self.polls,
            "reads": self.reads,
            "timeouts": self.timeouts,
            "disconnects": self.disconnects,
            "exceptions": self.exceptions,
            "connect_failures": self.connect_failures,
            "offline": self.offline,
            "reconnects": self.reconnects,
            "saturated": self.saturated,
        }

    def close(self) -> None:
        """Close the connection; idempotent."""
        if not self._closed:
            self._closed = True
            self._client.close()
            self._connected = False

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
