"""The robot link: a small binary UDP protocol between a controller and a (simulated) robot cell.

Pure encode/decode plus a draining receiver; no policy. `compliant serve-cell`
(`runtime.cell_server`) speaks it as the robot controller, `runtime.cell_client`
as the controller's plant proxy. Robot 1's F/T transducer is NOT on this link:
it is served separately as a Net F/T (RDT) or a WAGO coupler (Modbus TCP).

Every datagram is big-endian (network order), one message, fixed size per type:

header, 8 bytes : uint16 magic = 0x434C ("CL"), uint8 version = 1,
                  uint8 type, uint32 seq
types and bodies (seq meaning in brackets; STATE and TORQUE numbers count
the datagrams of their sender, +1 each, so a gap is a lost datagram):
  1 HELLO   c->s  uint64 fingerprint, uint32 period_us        [0]          20 B
  2 WELCOME s->c  uint64 fingerprint, uint32 period_us,
                  uint16 flags (bit 0: truth channel on),
                  uint8 n1, uint8 n2                           [0]          24 B
  3 STATE   s->c  float64 t [s], 6 x float64 q1, 6 x float64 q2 [rad],
                  uint32 held (plant periods run on a held torque so far),
                  uint32 lost (TORQUE datagrams lost so far: gaps in their numbers),
                  uint32 flags (bit 0: the last period ran on a held torque)
                                                               [state seq] 124 B
  4 TORQUE  c->s  uint32 answers (the state seq it answers),
                  6 x float64 tau1, 6 x float64 tau2 [N m]    [torque seq] 108 B
  5 TRUTH   s->c  SIM-ONLY ground truth of the state with the same seq:
                  3 x float64 contact force on the ball in W [N],
                  3 x float64 plate origin in W [m], 9 x float64 plate
                  rotation in W (row-major), uint32 flags (bit 0: in
                  contact, bit 1: plate present)               [state seq] 132 B
  6 BYE     c->s  (empty)                                      [last state seq] 8 B
  7 STATS   s->c  uint32 cycles, held, late, lost, dropped_size,
                  dropped_header, dropped_sender, dropped_invalid,
                  mujoco_warnings, 6 x uint32 tau1 saturations per joint
                                                               [last state seq] 68 B

`seq` is uint32 and wraps (`seq_newer`). A receiver drops (and counts)
datagrams of the wrong size for their type ("size"), with a wrong magic,
version or type ("header"), from any address but its peer ("sender"), and
messages whose values are unusable, e.g. non-finite torques ("invalid").
Nothing received is evaluated beyond `struct.unpack`.
"""

from __future__ import annotations

import math
import socket
import struct
from dataclasses import dataclass, field
from enum import IntEnum
from typing import Callable

import numpy as np

from ..errors import ConfigError, DeviceError

MAGIC = 0x434C  # "CL"
VERSION = 1
HEADER = struct.Struct(">HBBI")
HEADER_SIZE = HEADER.size  # 8
UINT32_MOD = 2**32
MAX_DATAGRAM = 512  # larger than any message: a longer datagram is truncated on receive and dropped as "size"


class MsgType(IntEnum):
    HELLO = 1
    WELCOME = 2
    STATE = 3
    TORQUE = 4
    TRUTH = 5
    BYE = 6
    STATS = 7


FLAG_TRUTH = 0x1  # WELCOME: the server sends the sim-only TRUTH messages
FLAG_HELD = 0x1  # STATE: the step that produced this state ran on a held (ZOH) torque
FLAG_IN_CONTACT = 0x1  # TRUTH
FLAG_PLATE = 0x2  # TRUTH

_BODIES = {
    MsgType.HELLO: struct.Struct(">QI"),
    MsgType.WELCOME: struct.Struct(">QIHBB"),
    MsgType.STATE: struct.Struct(">13d3I"),
    MsgType.TORQUE: struct.Struct(">I12d"),
    MsgType.TRUTH: struct.Struct(">15dI"),
    MsgType.BYE: struct.Struct(">"),
    MsgType.STATS: struct.Struct(">15I"),
}
SIZES = {t: HEADER_SIZE + s.size for t, s in _BODIES.items()}
STATS_FIELDS = ("cycles", "held", "late", "lost", "dropped_size", "dropped_header", "dropped_sender",
                "dropped_invalid", "mujoco_warnings")


# ----------------------------------------------------------------------------- messages


def _arr(x, n: int, name: str) -> np.ndarray:
    a = np.array(x, dtype=float)
    if a.shape != (n,):
        raise ConfigError(f"{name} must have shape ({n},), got {a.shape}")
    a.flags.writeable = False
    return a


@dataclass(frozen=True)
class Hello:
    seq: int
    fingerprint: int
    period_us: int


@dataclass(frozen=True)
class Welcome:
    seq: int
    fingerprint: int
    period_us: int
    flags: int
    n1: int
    n2: int

    @property
    def truth(self) -> bool:
        return bool(self.flags & FLAG_TRUTH)


@dataclass(frozen=True)
class State:
    """Joint state of both robots at the control instant `t` [s] (plant clock), encoder q [rad]."""

    seq: int
    t: float
    q1: np.ndarray
    q2: np.ndarray
    held: int = 0
    lost: int = 0
    flags: int = 0

    def __post_init__(self):
        object.__setattr__(self, "q1", _arr(self.q1, 6, "State.q1"))
        object.__setattr__(self, "q2", _arr(self.q2, 6, "State.q2"))


@dataclass(frozen=True)
class Torque:
    """Joint torques [N m] for the period that follows state `answers`; `seq` numbers the torque datagrams."""

    seq: int
    answers: int
    tau1: np.ndarray
    tau2: np.ndarray

    def __post_init__(self):
        object.__setattr__(self, "tau1", _arr(self.tau1, 6, "Torque.tau1"))
        object.__setattr__(self, "tau2", _arr(self.tau2, 6, "Torque.tau2"))

    @property
    def finite(self) -> bool:
        return math.isfinite(float(self.tau1.sum() + self.tau2.sum()))


@dataclass(frozen=True)
class Truth:
    """SIM-ONLY ground truth (no real cell has it): contact force [N] on the ball, plate pose, in W."""

    seq: int
    contact_force_W: np.ndarray
    plate_p: np.ndarray
    plate_R: np.ndarray  # (3, 3)
    flags: int = 0

    def __post_init__(self):
        object.__setattr__(self, "contact_force_W", _arr(self.contact_force_W, 3, "Truth.contact_force_W"))
        object.__setattr__(self, "plate_p", _arr(self.plate_p, 3, "Truth.plate_p"))
        R = np.array(self.plate_R, dtype=float)
        if R.shape != (3, 3):
            raise ConfigError(f"Truth.plate_R must have shape (3, 3), got {R.shape}")
        R.flags.writeable = False
        object.__setattr__(self, "plate_R", R)

    @property
    def X_WP(self) -> np.ndarray | None:
        """(4, 4) plate pose in W, or None when the cell has no plate."""
        if not self.flags & FLAG_PLATE:
            return None
        X = np.eye(4)
        X[:3, :3], X[:3, 3] = self.plate_R, self.plate_p
        return X

    @property
    def in_contact(self) -> bool:
        return bool(self.flags & FLAG_IN_CONTACT)


@dataclass(frozen=True)
class Bye:
    seq: int


@dataclass(frozen=True)
class Stats:
    """Server counters of one session (see the module docstring)."""

    seq: int
    cycles: int = 0
    held: int = 0
    late: int = 0
    lost: int = 0
    dropped_size: int = 0
    dropped_header: int = 0
    dropped_sender: int = 0
    dropped_invalid: int = 0
    mujoco_warnings: int = 0
    tau1_saturated: tuple = (0,) * 6

    def as_dict(self) -> dict:
        d = {k: int(getattr(self, k)) for k in STATS_FIELDS}
        d["tau1_saturated"] = [int(v) for v in self.tau1_saturated]
        return d


Message = Hello | Welcome | State | Torque | Truth | Bye | Stats
_TYPES = {Hello: MsgType.HELLO, Welcome: MsgType.WELCOME, State: MsgType.STATE, Torque: MsgType.TORQUE,
          Truth: MsgType.TRUTH, Bye: MsgType.BYE, Stats: MsgType.STATS}


# ----------------------------------------------------------------------------- codec


def _u(x, bits: int, name: str) -> int:
    if isinstance(x, bool) or not isinstance(x, (int, np.integer)) or not 0 <= int(x) < (1 << bits):
        raise ConfigError(f"{name} must be an integer in [0, 2**{bits}), got {x!r}")
    return int(x)


def _fields(msg) -> tuple:
    if isinstance(msg, Hello):
        return _u(msg.fingerprint, 64, "fingerprint"), _u(msg.period_us, 32, "period_us")
    if isinstance(msg, Welcome):
        return (_u(msg.fingerprint, 64, "fingerprint"), _u(msg.period_us, 32, "period_us"),
                _u(msg.flags, 16, "flags"), _u(msg.n1, 8, "n1"), _u(msg.n2, 8, "n2"))
    if isinstance(msg, State):
        return (float(msg.t), *msg.q1, *msg.q2, _u(msg.held, 32, "held"), _u(msg.lost, 32, "lost"),
                _u(msg.flags, 32, "flags"))
    if isinstance(msg, Torque):
        return (_u(msg.answers, 32, "answers"), *msg.tau1, *msg.tau2)
    if isinstance(msg, Truth):
        return (*msg.contact_force_W, *msg.plate_p, *msg.plate_R.ravel(), _u(msg.flags, 32, "flags"))
    if isinstance(msg, Bye):
        return ()
    return (*(_u(getattr(msg, k), 32, k) for k in STATS_FIELDS),
            *(_u(v, 32, "tau1_saturated") for v in msg.tau1_saturated))


def encode(msg: Message) -> bytes:
    """The datagram of one message (big-endian, fixed size per type)."""
    t = _TYPES.get(type(msg))
    if t is None:
        raise ConfigError(f"cannot encode {type(msg).__name__}; valid: {', '.join(c.__name__ for c in _TYPES)}")
    if isinstance(msg, Stats) and len(msg.tau1_saturated) != 6:
        raise ConfigError(f"Stats.tau1_saturated must hold 6 counts, got {msg.tau1_saturated!r}")
    return HEADER.pack(MAGIC, VERSION, int(t), _u(msg.seq, 32, "seq")) + _BODIES[t].pack(*_fields(msg))


class MalformedDatagram(DeviceError):
    """A datagram that is not a message of this protocol; `kind` is "size" or "header"."""

    def __init__(self, kind: str, message: str):
        super().__init__(message)
        self.kind = kind


def decode(data: bytes) -> Message:
    """Parse one datagram; MalformedDatagram (kind "header" or "size") when it is not a valid message."""
    if len(data) < HEADER_SIZE:
        raise MalformedDatagram("size", f"robot-link datagram of {len(data)} bytes is shorter than the {HEADER_SIZE}-byte header")
    magic, version, mtype, seq = HEADER.unpack_from(data)
    if magic != MAGIC:
        raise MalformedDatagram("header", f"robot-link magic 0x{magic:04X} != 0x{MAGIC:04X}")
    if version != VERSION:
        raise MalformedDatagram("header", f"robot-link version {version} is not {VERSION}")
    if mtype not in SIZES:
        raise MalformedDatagram("header", f"robot-link message type {mtype} is unknown; valid: {sorted(int(t) for t in SIZES)}")
    t = MsgType(mtype)
    if len(data) != SIZES[t]:
        raise MalformedDatagram("size", f"robot-link {t.name} must be {SIZES[t]} bytes, got {len(data)}")
    v = _BODIES[t].unpack_from(data, HEADER_SIZE)
    if t is MsgType.HELLO:
        return Hello(seq, *v)
    if t is MsgType.WELCOME:
        return Welcome(seq, *v)
    if t is MsgType.STATE:
        return State(seq, v[0], v[1:7], v[7:13], v[13], v[14], v[15])
    if t is MsgType.TORQUE:
        return Torque(seq, v[0], v[1:7], v[7:13])
    if t is MsgType.TRUTH:
        return Truth(seq, v[0:3], v[3:6], np.reshape(v[6:15], (3, 3)), v[15])
    if t is MsgType.BYE:
        return Bye(seq)
    return Stats(seq, *v[:9], tau1_saturated=tuple(v[9:]))


def seq_newer(a: int, b: int | None) -> bool:
    """True when uint32 sequence number `a` comes after `b` (modulo 2**32; None: always)."""
    if b is None:
        return True
    d = (int(a) - int(b)) % UINT32_MOD
    return 0 < d < 2**31


def seq_diff(a: int, b: int) -> int:
    """Signed distance a - b of two uint32 sequence numbers, in (-2**31, 2**31]."""
    d = (int(a) - int(b)) % UINT32_MOD
    return d - UINT32_MOD if d > 2**31 else d


# ----------------------------------------------------------------------------- receiving


@dataclass
class LinkCounters:
    """What a receiver saw: messages accepted and datagrams dropped, by cause."""

    received: int = 0
    dropped_size: int = 0
    dropped_header: int = 0
    dropped_sender: int = 0
    dropped_invalid: int = 0
    by_type: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        return {"received": self.received, "dropped_size": self.dropped_size,
                "dropped_header": self.dropped_header, "dropped_sender": self.dropped_sender,
                "dropped_invalid": self.dropped_invalid}


def receive_all(sock: socket.socket, accept: Callable[[tuple, Message], bool], counters: LinkCounters,
                limit: int = 1000) -> list[tuple[Message, tuple]]:
    """Drain a non-blocking UDP socket: the valid messages, in arrival order, with their sender.

    `accept(addr, msg)` says whether the sender may send this message (False:
    dropped as "sender"). At most `limit` datagrams per call (a flood cannot
    hold the control cycle).
    """
    out = []
    for _ in range(limit):
        try:
            data, addr = sock.recvfrom(MAX_DATAGRAM)
        except (BlockingIOError, InterruptedError):
            break
        except ConnectionRefusedError:  # ICMP port unreachable from an earlier send: the peer is not up (yet)
            continue
        except OSError as e:
            raise DeviceError(f"robot link: receive failed: {e}") from e
        try:
            msg = decode(data)
        except MalformedDatagram as e:
            if e.kind == "size":
                counters.dropped_size += 1
            else:
                counters.dropped_header += 1
            continue
        if not accept(addr, msg):
            counters.dropped_sender += 1
            continue
        counters.received += 1
        name = type(msg).__name__
        counters.by_type[name] = counters.by_type.get(name, 0) + 1
        out.append((msg, addr))
    return out


def udp_socket(host: str, port: int) -> socket.socket:
    """A non-blocking UDP socket bound to (host, port) (port 0: ephemeral); DeviceError if it cannot bind."""
    if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port < 65536:
        raise ConfigError(f"port must be an int in 0..65535 (0: ephemeral), got {port!r}")
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        s.bind((host, port))
    except OSError as e:
        s.close()
        raise DeviceError(f"robot link cannot bind udp://{host}:{port}: {e}") from e
    s.setblocking(False)
    return s
