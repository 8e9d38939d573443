"""A fake WAGO 750 Modbus TCP coupler on loopback.

`FakeWagoCoupler(source, scaling)` is a small threaded TCP server (one
thread, `select`, bound to 127.0.0.1 unless told otherwise, ephemeral port by
default) speaking the frame format of `modbus_tcp.py`. Its input process
image holds `n_registers` registers; registers 0-5 are the six analog
channels, fed from `source(t)` (a wrench [N, N·m] at time t [s] since
`start()`) through the inverse scaling and quantized as a 750-456 module
does (`wago_analog.volts_to_register`). Function codes 3 and 4 both read the
input image from 0x0000 (as a WAGO coupler does, `reference-data.md`); any
other function gets exception 1, a range outside the image exception 2.

We chose a hand-written server over pymodbus's asyncio server: it starts and
stops synchronously from any thread, owns no event loop, and gives the
pymodbus client an independent implementation of the protocol to talk to.

Faults (`runtime.faults`, time since `start()`):
  FTDropout  : requests in the window get no answer (the client times out)
  PacketLoss : each request unanswered with `fraction` (seeded)
  FTNaN      : all analog channels at full scale (0x7FF8, an over-range input)
`disconnect_clients()` closes every connection (a pulled cable, a coupler
reset). A frame whose length field is absurd (outside 2..254) or whose
protocol id is not 0 is counted in `bad_frames` and closes its connection
(the stream cannot be resynchronized, or the peer does not speak Modbus).

Hostile or broken clients cannot stop the server: every well-framed request
with a function other than 3/4 (including 0x80..0xFF, see `modbus_tcp`) gets
ILLEGAL FUNCTION; any exception while answering one client's frame drops that
client (`client_errors`), never the thread. A connection with no traffic for
`idle_timeout_s` is closed (`idle_dropped`), and when all `max_clients` slots
are taken a new connection replaces the longest-idle one (`evicted`) rather
than being refused: a live reader polls every cycle, so it is never the
longest-idle while idle connections hold slots, and it gets in at once instead
of after a timeout. `alive` and `error` tell a supervisor whether the server
thread still runs and, if it died, of what.
"""

from __future__ import annotations

import logging
import select
import socket
import threading
import time
from collections.abc import Callable

import numpy as np

from ..errors import ConfigError, DeviceError
from ..plant.faults import Fault, FTDropout, FTNaN, PacketLoss
from . import modbus_tcp as mb
from .served import ServedThread
from .wago_analog import REG_MAX, WrenchScaling, volts_to_register

log = logging.getLogger(__name__)
IDLE_TIMEOUT_S = 5.0  # [est] our default: a reader polls every 1-4 ms, 5 s of silence is a dead peer


class FakeWagoCoupler(ServedThread):
    """Loopback Modbus TCP coupler. Use as a context manager, or `start()` / `close()`."""

    def __init__(
        self,
        source: Callable[[float], np.ndarray],
        scaling: WrenchScaling,
        *,
        host: str = "127.0.0.1",
        port: int = 0,
        n_registers: int = 6,
        faults: tuple[Fault, ...] = (),
        seed: int = 0,
        max_clients: int = 4,
        idle_timeout_s: float = IDLE_TIMEOUT_S,
        max_duration_s: float = 60.0,
    ):
        if not callable(source):
            raise ConfigError(f"source must be a callable t -> (6,) wrench, got {type(source).__name__}")
        if not isinstance(scaling, WrenchScaling):
            raise ConfigError(f"scaling must be a WrenchScaling, got {type(scaling).__name__}")
        if not isinstance(n_registers, int) or not 6 <= n_registers <= 256:
            raise ConfigError(f"n_registers must be an int in 6..256, got {n_registers!r}")
        if not isinstance(max_clients, int) or not 1 <= max_clients <= 64:
            raise ConfigError(f"max_clients must be an int in 1..64, got {max_clients!r}")
        for name, v in (("idle_timeout_s", idle_timeout_s), ("max_duration_s", max_duration_s)):
            if not (isinstance(v, (int, float)) and np.isfinite(v) and v > 0):
                raise ConfigError(f"{name} must be finite and > 0, got {v!r}")
        self.source, self.scaling = source, scaling
        self.n_registers, self.faults = n_registers, tuple(faults)
        self.max_clients, self.max_duration_s = max_clients, float(max_duration_s)
        self.idle_timeout_s = float(idle_timeout_s)
        self._rng = np.random.default_rng(seed)
        self._listen = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        try:
            self._listen.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            self._listen.bind((host, port))
            self._listen.listen(self.max_clients)
        except OSError as e:
            self._listen.close()
            raise DeviceError(f"FakeWagoCoupler cannot listen on {host}:{port}: {e}") from e
        self._listen.setblocking(False)
        self.address: tuple[str, int] = self._listen.getsockname()
        self._clients: dict[socket.socket, bytearray] = {}
        self._last_seen: dict[socket.socket, float] = {}  # monotonic time of the last bytes in
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._kick = threading.Event()
        self._thread: threading.Thread | None = None
        self._t0 = time.monotonic()
        self._error: BaseException | None = None
        self.connections = self.requests = self.responses = self.exceptions = 0
        self.bad_frames = self.unanswered = 0
        self.client_errors = self.idle_dropped = self.evicted = 0

    # ---- public ---------------------------------------------------------
    def start(self) -> FakeWagoCoupler:
        if self._thread is None:
            self._t0 = time.monotonic()
            self._thread = threading.Thread(target=self._serve, name="FakeWagoCoupler", daemon=True)
            self._thread.start()
        return self

    def close(self) -> None:
        """Stop the thread, close every socket; idempotent."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        self._drop_all()
        self._listen.close()

    def disconnect_clients(self) -> None:
        """Close all client connections at the next loop turn (connection loss)."""
        self._kick.set()

    @property
    def client_count(self) -> int:
        """Open client connections."""
        return len(self._clients)

    def __enter__(self) -> FakeWagoCoupler:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()

    def stats(self) -> dict:
        with self._lock:
            return {
                "connections": self.connections,
                "requests": self.requests,
                "responses": self.responses,
                "exceptions": self.exceptions,
                "bad_frames": self.bad_frames,
                "unanswered": self.unanswered,
                "client_errors": self.client_errors,
                "idle_dropped": self.idle_dropped,
                "evicted": self.evicted,
            }

    # ---- device model -----------------------------------------------------
    def process_image(self, t: float) -> list[int]:
        """Input registers at time t [s]: six quantized channels, then zeros."""
        if any(isinstance(f, FTNaN) and f.active(t) for f in self.faults):
            channels = [REG_MAX] * 6
        else:
            volts = self.scaling.to_volts(np.asarray(self.source(t), dtype=float))
            channels = [int(r) for r in volts_to_register(volts)]
        return channels + [0] * (self.n_registers - 6)

    def _answer(self, frame: bytes, t: float) -> bytes | None:
        """The reply to one whole frame, None for none (faults); DeviceError: not Modbus."""
        with self._lock:
            self.requests += 1
        try:
            req = mb.decode_read_request(frame)
        except mb.ModbusExceptionResponse as e:
            with self._lock:
                self.exceptions += 1
            return mb.encode_exception(e.transaction, frame[6], e.function, e.code)
        lost = any(isinstance(f, FTDropout) and f.active(t) for f in self.faults) or any(
            isinstance(f, PacketLoss) and f.lose(t, self._rng.random()) for f in self.faults
        )
        if lost:
            with self._lock:
                self.unanswered += 1
            return None
        if req.count < 1 or req.count > mb.MAX_READ or req.address + req.count > self.n_registers:
            with self._lock:
                self.exceptions += 1
            code = mb.EXC_ILLEGAL_VALUE if not 1 <= req.count <= mb.MAX_READ else mb.EXC_ILLEGAL_ADDRESS
            return mb.encode_exception(req.transaction, req.unit, req.function, code)
        try:
            regs = self.process_image(t)[req.address : req.address + req.count]
        except Exception:  # a failing source is a device failure, not a dead server
            with self._lock:
                self.exceptions += 1
            return mb.encode_exception(req.transaction, req.unit, req.function, mb.EXC_DEVICE_FAILURE)
        with self._lock:
            self.responses += 1
        return mb.encode_read_response(req.transaction, req.unit, req.function, regs)

    # ---- server loop ------------------------------------------------------
    def _drop(self, s: socket.socket) -> None:
        self._clients.pop(s, None)
        self._last_seen.pop(s, None)
        try:
            s.close()
        except OSError:
            pass

    def _drop_all(self) -> None:
        for s in list(self._clients):
            self._drop(s)

    def _count(self, name: str) -> None:
        with self._lock:
            setattr(self, name, getattr(self, name) + 1)

    def _on_readable(self, s: socket.socket) -> None:
        try:
            data = s.recv(4096)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            data = b""
        if not data:
            self._drop(s)
            return
        self._last_seen[s] = time.monotonic()
        buf = self._clients[s]
        buf += data
        while len(buf) >= 6:
            try:
                n = mb.frame_length(bytes(buf[:6]))
            except DeviceError:
                self._count("bad_frames")
                self._drop(s)
                return
            if len(buf) < n:
                return
            frame = bytes(buf[:n])
            del buf[:n]
            try:
                reply = self._answer(frame, time.monotonic() - self._t0)
            except DeviceError:  # not a Modbus frame (protocol id): this peer is not a Modbus client
                self._count("bad_frames")
                self._drop(s)
                return
            if reply is not None:
                try:
                    s.sendall(reply)
                except OSError:
                    self._drop(s)
                    return

    def _serve_client(self, s: socket.socket) -> None:
        """Answer what one client sent; any failure drops that client, not the server."""
        try:
            self._on_readable(s)
        except Exception as e:  # a bug or a frame we did not foresee: lose one client only
            self._count("client_errors")
            log.warning("FakeWagoCoupler: dropped client after %s: %s", type(e).__name__, e)
            self._drop(s)

    def _accept(self) -> None:
        try:
            conn, _ = self._listen.accept()
        except OSError:
            return
        if len(self._clients) >= self.max_clients:
            # full: the longest-idle connection makes room (see the module docstring)
            self._count("evicted")
            self._drop(min(self._last_seen, key=self._last_seen.__getitem__))
        try:
            conn.setblocking(False)
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        except OSError:
            conn.close()
            return
        self._clients[conn] = bytearray()
        self._last_seen[conn] = time.monotonic()
        self._count("connections")

    def _drop_idle(self, now: float) -> None:
        for s, seen in list(self._last_seen.items()):
            if now - seen > self.idle_timeout_s:
                self._count("idle_dropped")  # before the close a client can see
                self._drop(s)

    def _serve(self) -> None:
        try:
            self._serve_until_stopped()
        except BaseException as e:  # the thread ends: keep why, for `error`
            self._error = e
            log.error("FakeWagoCoupler: server thread died: %r", e)
        finally:
            self._drop_all()

    def _serve_until_stopped(self) -> None:
        t_end = self._t0 + self.max_duration_s
        while not self._stop.is_set() and time.monotonic() < t_end:
            if self._kick.is_set():
                self._kick.clear()
                self._drop_all()
            self._drop_idle(time.monotonic())
            socks = [self._listen, *self._clients]
            try:
                ready, _, _ = select.select(socks, [], [], 0.02)
            except (OSError, ValueError):
                if self._stop.is_set():  # close() shut the listening socket under us
                    return
                raise
            for s in ready:
                if s is self._listen:
                    self._accept()
                elif s in self._clients:
                    self._serve_client(s)
