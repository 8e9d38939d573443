"""ATI Net F/T Raw Data Transfer (RDT) protocol: pure encode/decode, no sockets.

Protocol facts (`reference-data.md`, "ATI Net F/T, RDT over UDP"; [src]
public Net F/T drivers such as ROS `netft_rdt_driver`), all big-endian:

request, 8 bytes   : uint16 header = 0x1234, uint16 command, uint32 sample_count
                     (0 = endless). Commands: 0x0000 stop, 0x0002 start
                     real-time streaming, 0x0003 start buffered streaming,
                     0x0042 set software bias.
record, 36 bytes   : uint32 rdt_sequence, uint32 ft_sequence, uint32 status,
                     int32 Fx, Fy, Fz, Tx, Ty, Tz in counts.
                     force = counts / counts_per_force [N],
                     torque = counts / counts_per_torque [N·m]
                     (device configuration `cfgcpf`, `cfgcpt`).

`rdt_sequence` counts datagrams sent (it reveals lost and reordered
datagrams, modulo 2**32); `ft_sequence` counts the device's internal samples;
`status != 0` is a fault or a latched threshold. A buffered-mode datagram
carries several 36-byte records back to back (`decode_records`).
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError, DeviceError

RDT_PORT = 49152
RDT_HEADER = 0x1234
CMD_STOP = 0x0000
CMD_START_REALTIME = 0x0002
CMD_START_BUFFERED = 0x0003
CMD_SET_BIAS = 0x0042
COMMANDS = {
    CMD_STOP: "stop",
    CMD_START_REALTIME: "start real-time",
    CMD_START_BUFFERED: "start buffered",
    CMD_SET_BIAS: "set software bias",
}

REQUEST = struct.Struct(">HHI")  # 8 bytes
RECORD = struct.Struct(">III6i")  # 36 bytes
REQUEST_SIZE = REQUEST.size
RECORD_SIZE = RECORD.size
INT32_MIN, INT32_MAX = -(2**31), 2**31 - 1
UINT32_MOD = 2**32


@dataclass(frozen=True)
class RDTRequest:
    command: int
    sample_count: int = 0


@dataclass(frozen=True)
class RDTRecord:
    """One decoded record; `counts` = (Fx, Fy, Fz, Tx, Ty, Tz) as int32 counts."""

    rdt_sequence: int
    ft_sequence: int
    status: int
    counts: tuple[int, int, int, int, int, int]


def _uint32(x, name: str) -> int:
    if not isinstance(x, (int, np.integer)) or not 0 <= int(x) < UINT32_MOD:
        raise ConfigError(f"{name} must be an integer in [0, 2**32), got {x!r}")
    return int(x)


def encode_request(command: int, sample_count: int = 0) -> bytes:
    """The 8-byte RDT request for `command` (one of `COMMANDS`)."""
    if command not in COMMANDS:
        valid = ", ".join(f"0x{c:04X} ({n})" for c, n in COMMANDS.items())
        raise ConfigError(f"RDT command {command!r} is unknown; valid: {valid}")
    return REQUEST.pack(RDT_HEADER, command, _uint32(sample_count, "sample_count"))


def decode_request(data: bytes) -> RDTRequest:
    """Parse a request; DeviceError for wrong size, header or command."""
    if len(data) != REQUEST_SIZE:
        raise DeviceError(f"RDT request must be {REQUEST_SIZE} bytes, got {len(data)}")
    header, command, count = REQUEST.unpack(data)
    if header != RDT_HEADER:
        raise DeviceError(f"RDT request header 0x{header:04X} != 0x{RDT_HEADER:04X}")
    if command not in COMMANDS:
        raise DeviceError(f"RDT request command 0x{command:04X} is unknown")
    return RDTRequest(command=command, sample_count=count)


def encode_record(rec: RDTRecord) -> bytes:
    """The 36-byte record; sequence and status must fit uint32, counts int32."""
    counts = tuple(int(c) for c in rec.counts)
    if len(counts) != 6 or not all(INT32_MIN <= c <= INT32_MAX for c in counts):
        raise ConfigError(f"RDT counts must be 6 int32 values, got {rec.counts!r}")
    return RECORD.pack(
        _uint32(rec.rdt_sequence, "rdt_sequence"),
        _uint32(rec.ft_sequence, "ft_sequence"),
        _uint32(rec.status, "status"),
        *counts,
    )


def decode_record(data: bytes) -> RDTRecord:
    """Parse one 36-byte record; DeviceError for any other size."""
    if len(data) != RECORD_SIZE:
        raise DeviceError(f"RDT record must be {RECORD_SIZE} bytes, got {len(data)}")
    v = RECORD.unpack(data)
    return RDTRecord(rdt_sequence=v[0], ft_sequence=v[1], status=v[2], counts=tuple(v[3:]))


def decode_records(data: bytes) -> list[RDTRecord]:
    """Parse a datagram of k >= 1 records (buffered mode); DeviceError otherwise."""
    if len(data) == 0 or len(data) % RECORD_SIZE:
        raise DeviceError(
            f"RDT datagram must be a positive multiple of {RECORD_SIZE} bytes, got {len(data)}"
        )
    return [decode_record(data[i : i + RECORD_SIZE]) for i in range(0, len(data), RECORD_SIZE)]


def _check_scale(counts_per_force: float, counts_per_torque: float) -> None:
    for name, v in (("counts_per_force", counts_per_force), ("counts_per_torque", counts_per_torque)):
        if not (np.isfinite(v) and v > 0):
            raise ConfigError(f"{name} must be finite and > 0, got {v!r}")


def counts_to_wrench(counts, counts_per_force: float, counts_per_torque: float) -> np.ndarray:
    """(6,) wrench [N, N·m] from RDT counts: F = counts / cpf, T = counts / cpt."""
    _check_scale(counts_per_force, counts_per_torque)
    c = np.asarray(counts, dtype=float)
    return np.concatenate((c[:3] / counts_per_force, c[3:6] / counts_per_torque))


def wrench_to_counts(wrench, counts_per_force: float, counts_per_torque: float) -> tuple[int, ...]:
    """Counts a device would report for `wrench` [N, N·m]: rounded, saturated to int32.

    Non-finite components saturate (NaN -> INT32_MAX): a device has no NaN.
    """
    _check_scale(counts_per_force, counts_per_torque)
    w = np.asarray(wrench, dtype=float)
    if w.shape != (6,):
        raise ConfigError(f"wrench must have shape (6,), got {w.shape}")
    scaled = np.concatenate((w[:3] * counts_per_force, w[3:] * counts_per_torque))
    scaled = np.where(np.isnan(scaled), INT32_MAX, scaled)
    return tuple(int(x) for x in np.clip(np.rint(scaled), INT32_MIN, INT32_MAX))


def is_saturated(counts) -> bool:
    """True when a channel sits at an int32 limit (saturated, no valid value)."""
    return any(c in (INT32_MIN, INT32_MAX) for c in counts)


@dataclass
class SequenceTracker:
    """Classifies `rdt_sequence` numbers, modulo 2**32 (0xFFFFFFFF -> 0 is +1).

    For each sequence number `update` returns one of
      "first"     : first number after construction or `reset()`
      "next"      : last + 1
      "gap"       : last + d, 1 < d < 2**31; `d - 1` datagrams counted `lost`
      "duplicate" : equal to the last; drop it
      "late"      : at most `late_window` behind the last (reordered); drop it
                    (it was counted lost when the gap was seen, so
                    `lost - late` is the net loss)
      "resync"    : further behind (device restarted its counter); accepted as
                    the new reference
    """

    late_window: int = 1024
    last: int | None = None
    received: int = 0
    lost: int = 0
    late: int = 0
    duplicates: int = 0
    resyncs: int = 0

    def reset(self) -> None:
        self.last = None

    def update(self, seq: int) -> str:
        seq = int(seq) % UINT32_MOD
        if self.last is None:
            self.last, self.received = seq, self.received + 1
            return "first"
        d = (seq - self.last) % UINT32_MOD
        if d == 0:
            self.duplicates += 1
            return "duplicate"
        if d < 2**31:
            self.received += 1
            self.lost += d - 1
            self.last = seq
            return "next" if d == 1 else "gap"
        if UINT32_MOD - d <= self.late_window:
            self.late += 1
            return "late"
        self.resyncs += 1
        self.received += 1
        self.last = seq
        return "resync"

    def as_dict(self) -> dict:
        return {
            "received": self.received,
            "lost": self.lost,
            "late": self.late,
            "duplicates": self.duplicates,
            "resyncs": self.resyncs,
        }
