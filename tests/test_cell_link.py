"""Robot link: byte-exact codec, malformed datagrams dropped and counted, the server's session rules.

The server is driven cycle by cycle (`CellServer.cycle`) from a raw UDP
socket on 127.0.0.1: no real-time loop, no timing in the assertions.
"""

import math
import select
import socket
import struct
import threading

import numpy as np
import pytest

from compliant.errors import ConfigError, DeviceError
from compliant.runtime import robot_link as rl
from compliant.runtime.cell_client import UDPCell
from compliant.runtime.plant_rig import parse_ft_url, parse_plant_url
from compliant.runtime.cell_server import CellServer, cell_fingerprint
from compliant.runtime.interfaces import WrenchSample
from compliant.tasks import setup
from compliant.tasks.experiments import load_config

HDR = bytes.fromhex("434C01")  # magic "CL", version 1
ONE, MINUS_2_5, HALF = bytes.fromhex("3FF0000000000000"), bytes.fromhex("C004000000000000"), bytes.fromhex("3FE0000000000000")
ZERO = bytes(8)


# ---- codec, byte-exact against hand-built datagrams --------------------------------------


def test_bye_hello_welcome_byte_exact():
    assert rl.encode(rl.Bye(0x01020304)) == HDR + b"\x06" + b"\x01\x02\x03\x04"
    hello = HDR + b"\x01" + b"\x00\x00\x00\x00" + bytes.fromhex("0123456789ABCDEF") + bytes.fromhex("00000FA0")
    assert rl.encode(rl.Hello(0, 0x0123456789ABCDEF, 4000)) == hello
    assert rl.decode(hello) == rl.Hello(0, 0x0123456789ABCDEF, 4000)
    welcome = HDR + b"\x02" + bytes(4) + bytes.fromhex("FFFFFFFFFFFFFFFF") + bytes.fromhex("00000FA0") + b"\x00\x01" + b"\x06\x06"
    w = rl.decode(welcome)
    assert w == rl.Welcome(0, 2**64 - 1, 4000, 1, 6, 6) and w.truth
    assert rl.encode(w) == welcome and len(welcome) == rl.SIZES[rl.MsgType.WELCOME] == 24


def test_torque_byte_exact():
    tau1 = [1.0, -2.5, 0.0, 0.5, 0.0, 0.0]
    tau2 = [0.0] * 5 + [1.0]
    want = (HDR + b"\x04" + b"\x00\x00\x00\x07" + b"\x00\x00\x00\x2A"
            + ONE + MINUS_2_5 + ZERO + HALF + ZERO + ZERO + ZERO * 5 + ONE)
    assert len(want) == 108 == rl.SIZES[rl.MsgType.TORQUE]
    assert rl.encode(rl.Torque(7, 42, tau1, tau2)) == want
    m = rl.decode(want)
    assert (m.seq, m.answers) == (7, 42) and m.tau1.tolist() == tau1 and m.tau2.tolist() == tau2 and m.finite


def test_state_truth_stats_byte_exact():
    q1 = [1.0, 0.0, 0.0, 0.0, 0.0, -2.5]
    q2 = [0.5] + [0.0] * 5
    want = (HDR + b"\x03" + b"\xFF\xFF\xFF\xFF" + HALF + ONE + ZERO * 4 + MINUS_2_5 + HALF + ZERO * 5
            + b"\x00\x00\x00\x03" + b"\x00\x00\x00\x02" + b"\x00\x00\x00\x01")
    assert len(want) == 124 == rl.SIZES[rl.MsgType.STATE]
    s = rl.decode(want)
    assert (s.seq, s.t, s.held, s.lost, s.flags) == (0xFFFFFFFF, 0.5, 3, 2, rl.FLAG_HELD)
    assert s.q1.tolist() == q1 and s.q2.tolist() == q2
    assert rl.encode(rl.State(0xFFFFFFFF, 0.5, q1, q2, 3, 2, 1)) == want
    R = np.eye(3)
    tr = rl.Truth(9, [0.0, -30.0, 0.0], [1.0, 0.5, 1.0], R, rl.FLAG_PLATE | rl.FLAG_IN_CONTACT)
    b = rl.encode(tr)
    assert len(b) == 132 and b[:8] == HDR + b"\x05" + b"\x00\x00\x00\x09"
    assert b[8 + 8: 8 + 16] == struct.pack(">d", -30.0) and b[-4:] == b"\x00\x00\x00\x03"
    back = rl.decode(b)
    assert back.in_contact and np.array_equal(back.X_WP[:3, 3], [1.0, 0.5, 1.0]) and np.array_equal(back.X_WP[:3, :3], R)
    assert rl.decode(rl.encode(rl.Truth(1, [0, 0, 0], [0, 0, 0], R, 0))).X_WP is None
    st = rl.Stats(5, cycles=10, held=2, late=1, lost=3, dropped_size=4, mujoco_warnings=6, tau1_saturated=(1, 0, 0, 0, 0, 7))
    b = rl.encode(st)
    assert len(b) == 68 and b[8:12] == b"\x00\x00\x00\x0A" and b[-4:] == b"\x00\x00\x00\x07"
    assert rl.decode(b) == st


def test_sequence_numbers_wrap():
    assert rl.seq_newer(0, 0xFFFFFFFF) and rl.seq_diff(0, 0xFFFFFFFF) == 1
    assert rl.seq_diff(0xFFFFFFFF, 0) == -1 and not rl.seq_newer(0xFFFFFFFF, 0)
    assert not rl.seq_newer(5, 5) and rl.seq_newer(5, None)
    assert rl.seq_newer(2**31 - 1 + 5, 5) and not rl.seq_newer(2**31 + 5, 5)
    assert rl.decode(rl.encode(rl.Bye(0xFFFFFFFF))).seq == 0xFFFFFFFF


@pytest.mark.parametrize("bad, kind", [
    (b"", "size"),
    (HDR + b"\x06", "size"),                                  # 7 bytes: shorter than the header
    (HDR + b"\x06" + bytes(4) + b"\x00", "size"),             # BYE with a body byte
    (rl.encode(rl.Torque(1, 1, np.zeros(6), np.zeros(6)))[:-1], "size"),
    (b"CM\x01\x06" + bytes(4), "header"),                    # wrong magic
    (HDR[:2] + b"\x02\x06" + bytes(4), "header"),            # wrong version
    (HDR + b"\x09" + bytes(4), "header"),                     # unknown type
    (HDR + b"\x00" + bytes(4), "header"),
])
def test_malformed_datagrams_are_refused(bad, kind):
    with pytest.raises(rl.MalformedDatagram) as e:
        rl.decode(bad)
    assert e.value.kind == kind and isinstance(e.value, DeviceError)


def test_encode_checks_ranges():
    with pytest.raises(ConfigError, match="seq"):
        rl.encode(rl.Bye(2**32))
    with pytest.raises(ConfigError, match="answers"):
        rl.encode(rl.Torque(0, -1, np.zeros(6), np.zeros(6)))
    with pytest.raises(ConfigError, match="shape"):
        rl.Torque(0, 0, np.zeros(5), np.zeros(6))
    with pytest.raises(ConfigError, match="6 counts"):
        rl.encode(rl.Stats(0, tau1_saturated=(0,)))
    assert not rl.Torque(0, 0, [math.nan] + [0.0] * 5, np.zeros(6)).finite


def test_receiver_drops_and_counts_wrong_size_header_and_sender():
    rx = rl.udp_socket("127.0.0.1", 0)
    peer, other = socket.socket(socket.AF_INET, socket.SOCK_DGRAM), socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    peer.bind(("127.0.0.1", 0))
    other.bind(("127.0.0.1", 0))
    try:
        to = rx.getsockname()
        good = rl.encode(rl.Bye(3))
        for d in (good, good[:-1], good + b"\x00", b"XX" + good[2:], good + bytes(600), good):
            peer.sendto(d, to)
        other.sendto(good, to)
        c = rl.LinkCounters()
        got = []
        for _ in range(50):  # all 7 datagrams are on loopback within a few ms; bounded wait
            select.select([rx], [], [], 0.02)
            got += rl.receive_all(rx, lambda addr, m: addr == peer.getsockname(), c)
            if c.received + c.dropped_size + c.dropped_header + c.dropped_sender == 7:
                break
        assert [m for m, _ in got] == [rl.Bye(3), rl.Bye(3)]
        assert (c.received, c.dropped_size, c.dropped_header, c.dropped_sender) == (2, 3, 1, 1)
    finally:
        for s in (rx, peer, other):
            s.close()


# ---- URLs -------------------------------------------------------------------------------


def test_urls():
    assert parse_plant_url("udp://127.0.0.1:50250") == ("127.0.0.1", 50250)
    assert parse_ft_url("netft://127.0.0.1:49152") == ("netft", "127.0.0.1", 49152)
    assert parse_ft_url("modbus://localhost:1502") == ("modbus", "localhost", 1502)
    for bad, what in [("tcp://127.0.0.1:5", "scheme"), ("udp://127.0.0.1", "port"), ("udp://:5", "host"),
                      ("udp://h:99999", "Port"), ("udp://h:x", "Port"), ("udp://h:0", "port"), ("udp://h:5/x", "path"),
                      ("127.0.0.1:5", "scheme"), ("", "non-empty")]:
        with pytest.raises(ConfigError, match=what):
            parse_plant_url(bad)
    with pytest.raises(ConfigError, match="netft://HOST:PORT or modbus://HOST:PORT"):
        parse_ft_url("rdt://127.0.0.1:49152")


# ---- the server, one cycle at a time ----------------------------------------------------


@pytest.fixture(scope="module")
def cfg():
    return load_config("task1-parallel", None, ["identification.enabled=false"], 0)


class Client:
    """A raw UDP client of the server (the test plays the controller)."""

    def __init__(self, server):
        self.server, self.to = server, server.address
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        self.tx = 0

    def send(self, msg):
        self.sock.sendto(rl.encode(msg), self.to)

    def torque(self, answers, tau1, tau2, tx=None):
        self.send(rl.Torque(self.tx if tx is None else tx, answers, tau1, tau2))
        self.tx = (self.tx if tx is None else tx) + 1

    def cycle(self, k):
        """Let the datagrams sent so far arrive (loopback), run one server tick, return what it sent back."""
        select.select([self.server.sock], [], [], 0.2)
        self.server.cycle(k, k * self.server.T)
        out = []
        while select.select([self.sock], [], [], 0.05)[0]:
            out.append(rl.decode(self.sock.recv(600)))
        return out

    def close(self):
        self.sock.close()


def states(msgs):
    return [m for m in msgs if isinstance(m, rl.State)]


def test_server_session_zoh_late_lost_catchup_and_bye(cfg):
    cell = setup.build_cell(cfg, 0)
    ref = setup.build_cell(cfg, 0)  # the same plant stepped in-process, to check what the server does
    ref.reset()
    server = CellServer(cell, fingerprint=cell_fingerprint(cfg), port=0, ft_port=0)
    c, intruder = Client(server), Client(server)
    try:
        T = server.T
        c.send(rl.Hello(0, 1, 4000))
        out = c.cycle(0)
        w = [m for m in out if isinstance(m, rl.Welcome)][0]
        assert w.fingerprint == cell_fingerprint(cfg) and w.period_us == 4000 and w.truth
        s0, w0 = states(out)[-1], server._wrench.copy()
        assert s0.seq == 0 and s0.t == 0.0 and np.array_equal(s0.q1, ref.read().q1)
        assert any(isinstance(m, rl.Truth) and m.seq == 0 for m in out)
        intruder.send(rl.Hello(0, 1, 4000))
        intruder.torque(0, np.ones(6), np.ones(6))
        assert states(c.cycle(1))[-1].seq == 0  # armed: no torque yet, the plant waits
        assert server.counters.dropped_sender == 2 and cell.t == 0.0

        tau1, tau2 = ref.static_torque(1, ref.home_q1) + 5.0, ref.static_torque(2, ref.home_q2)
        c.torque(0, tau1, tau2)
        s1 = states(c.cycle(2))[-1]
        ref.write(tau1, tau2)
        ref.step()
        assert (s1.seq, s1.t, s1.held, s1.flags) == (1, T, 0, 0)
        assert np.array_equal(s1.q1, ref.read().q1)  # the same physics, bit for bit

        s2 = states(c.cycle(3))[-1]  # no torque for state 1: zero-order hold
        ref.step()
        assert (s2.seq, s2.held, s2.flags) == (2, 1, rl.FLAG_HELD)
        assert np.array_equal(s2.q1, ref.read().q1)

        c.torque(1, tau1, tau2)  # answers state 1 after state 2 went out: late
        c.torque(2, np.full(6, np.nan), tau2)  # non-finite: invalid
        c.torque(9, tau1, tau2)  # a state never sent: invalid
        s3 = states(c.cycle(4))[-1]
        assert s3.held == 2 and server._late == 1 and server.counters.dropped_invalid == 2

        c.torque(3, tau1 - 5.0, tau2, tx=10)  # torque numbers 4..9 never arrived (6; the NaN one is one of them)
        s4 = states(c.cycle(5))[-1]
        ref.step()
        ref.write(tau1 - 5.0, tau2)
        ref.step()
        assert s4.lost == 6 and s4.held == 2 and s4.flags == 0
        assert np.array_equal(s4.q1, ref.read().q1)

        s5 = states(c.cycle(12))[-1]  # the tick came 7 periods late: catch up at most MAX_CATCHUP on the hold
        for _ in range(3):
            ref.step()
        assert s5.seq == 5 and s5.t == pytest.approx(s4.t + 3 * T) and s5.held == 2 + 3
        assert server.lag_periods == 4 and np.array_equal(s5.q1, ref.read().q1)

        bad = rl.encode(rl.Bye(0))
        c.sock.sendto(bad[:-1], c.to)
        c.sock.sendto(b"CM" + bad[2:], c.to)
        c.send(rl.Bye(5))
        out = c.cycle(13)
        st = [m for m in out if isinstance(m, rl.Stats)][0]
        assert (st.cycles, st.held, st.late, st.lost) == (1 + 1 + 2 + 3, 5, 1, 6)
        assert (st.dropped_size, st.dropped_header, st.dropped_sender, st.dropped_invalid) == (1, 1, 2, 2)
        assert server._state == "idle" and server.session_log[-1]["end"] == "bye"
        assert not states(c.cycle(14))  # idle: nothing is sent, the plant rests

        c.send(rl.Hello(0, 1, 4000))  # a second session replays the first from the same seed
        s0b = states(c.cycle(15))[-1]
        assert s0b.seq == 0 and s0b.t == 0.0 and np.array_equal(s0b.q1, s0.q1)
        assert np.array_equal(server._wrench, w0)  # the same sensor noise draw
    finally:
        c.close()
        intruder.close()
        server.close()


def test_server_drives_hold_position_after_the_command_timeout(cfg):
    """A stale torque is held COMMAND_TIMEOUT_S (3 periods) as a ZOH, then the drives hold the joints still."""
    from compliant.runtime.cell_server import COMMAND_TIMEOUT_S

    cell, ref = setup.build_cell(cfg, 0), setup.build_cell(cfg, 0)
    ref.reset()
    # a silent client for 30 ticks of this test's slow stepping must not end the session
    server = CellServer(cell, fingerprint=cell_fingerprint(cfg), port=0, ft_port=0, link_timeout_s=60.0)
    c = Client(server)
    try:
        assert server.command_timeout_periods == round(COMMAND_TIMEOUT_S / server.T) == 3
        c.send(rl.Hello(0, 1, 4000))
        c.cycle(0)
        tau1 = ref.static_torque(1, ref.home_q1) + np.array([0, 0, 0, 0, 0, 2.0])  # spins the wrist up
        tau2 = ref.static_torque(2, ref.home_q2)
        c.torque(0, tau1, tau2)
        c.cycle(1)
        ref.write(tau1, tau2)
        ref.step()
        for k in range(2, 5):  # 3 periods on the held torque: exactly the plain zero-order hold
            s = states(c.cycle(k))[-1]
            ref.step()
            assert np.array_equal(s.q1, ref.read().q1) and server.drive_holds == 0
        for k in range(5, 30):  # then the drives hold where the wrist is; the ZOH reference keeps accelerating
            s = states(c.cycle(k))[-1]
            ref.step()
        assert server.drive_holds == 1 and server.drive_hold_periods == 25
        qd_held = cell.truth().qd1[5]
        assert abs(ref.truth().qd1[5]) > 5.0 * abs(qd_held) and abs(qd_held) < 0.5
        q_hold = server._drive_hold[0].q_ref
        assert np.abs(s.q1 - q_hold).max() < 0.02  # held near where the hold began
        c.torque(29, tau1, tau2)  # a fresh torque: the drives follow the controller again
        c.cycle(30)
        assert server._drive_hold is None and server._stale == 0
        c.send(rl.Bye(1))
        c.cycle(31)
        assert server.session_log[-1]["drive_holds"] == 1 and server.session_log[-1]["drive_hold_periods"] == 25
    finally:
        c.close()
        server.close()


def test_a_fresh_torque_on_a_late_tick_starts_the_command_timeout_after_its_own_period(cfg):
    """A tick that catches up 3 periods applies a fresh torque in the first: 2 are held, not 3."""
    import types

    cell = setup.build_cell(cfg, 0)
    server = CellServer(cell, fingerprint=cell_fingerprint(cfg), port=0, ft_port=0)
    try:
        server._begin(("127.0.0.1", 1), 0.0)
        seen = []
        for fresh, periods in [(True, 3), (False, 1), (False, 1)]:
            if fresh:
                q = cell.read().q1
                server._pending = types.SimpleNamespace(tau1=cell.static_torque(1, q), tau2=None)
            server._step(periods)
            seen.append((server._stale, server.drive_holds))
        # the limit is 3 stale periods: the hold begins on the 4th, the second silent tick
        assert seen == [(2, 0), (3, 0), (4, 1)], seen
    finally:
        server.close()


def test_the_drive_hold_damps_from_its_first_period(cfg, monkeypatch):
    """The hold's velocity estimate starts from the period before it: a spinning wrist is braked at once."""
    import types

    from compliant.sim.hold import JointHold

    def wrist_speed_after_first_hold_period():
        cell = setup.build_cell(cfg, 0)
        server = CellServer(cell, fingerprint=cell_fingerprint(cfg), port=0, ft_port=0)
        try:
            server._begin(("127.0.0.1", 1), 0.0)
            for _ in range(25):  # spin the wrist up on fresh torques (past its stiction)
                spin = cell.static_torque(1, cell.read().q1) + np.array([0, 0, 0, 0, 0, 10.0])
                server._pending = types.SimpleNamespace(tau1=spin, tau2=None)
                server._step(1)
            for _ in range(server.command_timeout_periods + 1):  # stale up to the limit, then the first held
                server._step(1)
            assert server.drive_holds == 1 and server.drive_hold_periods == 1
            return abs(cell.truth().qd1[5]), None
        finally:
            server.close()

    primed, _ = wrist_speed_after_first_hold_period()
    monkeypatch.setattr(JointHold, "prime", lambda self, q: None)  # as before: no velocity on the first call
    unprimed, _ = wrist_speed_after_first_hold_period()
    print(f"wrist speed after the hold's first period: primed {primed:.3f}, unprimed {unprimed:.3f} rad/s")
    assert primed < 0.8 * unprimed


def test_server_command_timeout_is_checked(cfg):
    cell = setup.build_cell(cfg, 0)
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(ConfigError, match="command_timeout_s"):
            CellServer(cell, fingerprint=0, port=0, ft_port=0, command_timeout_s=bad)


# ---- the client -------------------------------------------------------------------------


class StaticFT:
    """A WrenchSensor with a constant wrench and an advancing sample number."""

    def __init__(self):
        self.n = 0

    def read(self):
        self.n += 1
        return WrenchSample(0.0, np.arange(6.0), 0, self.n, True)

    def bias(self):
        pass

    def close(self):
        pass


def next_msg(sock, cls):
    """The next datagram of type `cls` (handshake retries of HELLO may come first); bounded wait."""
    for _ in range(20):
        if select.select([sock], [], [], 0.5)[0]:
            m = rl.decode(sock.recv(600))
            if isinstance(m, cls):
                return m
    raise AssertionError(f"no {cls.__name__} datagram")


def _fake_server(sock, replies, stop):
    """Answer the first HELLO with `replies` (then stay quiet until `stop`)."""
    while not stop.is_set():
        if select.select([sock], [], [], 0.02)[0]:
            data, addr = sock.recvfrom(600)
            if isinstance(rl.decode(data), rl.Hello):
                for r in replies:
                    sock.sendto(rl.encode(r), addr)
                return addr


def _serve(replies):
    sock = rl.udp_socket("127.0.0.1", 0)
    stop = threading.Event()
    box = {}
    th = threading.Thread(target=lambda: box.setdefault("addr", _fake_server(sock, replies, stop)), daemon=True)
    th.start()
    return sock, stop, th, box


def test_client_refuses_another_cell(cfg):
    sock, stop, th, _ = _serve([rl.Welcome(0, 12345, 4000, 1, 6, 6)])
    udp = UDPCell(setup.cell_config(cfg), "127.0.0.1", sock.getsockname()[1], ft=StaticFT(),
                  fingerprint=cell_fingerprint(cfg), connect_timeout_s=1.0)
    try:
        with pytest.raises(ConfigError, match="same experiment"):
            udp.reset()
    finally:
        stop.set()
        th.join(2)
        udp.close()
        sock.close()


def test_client_counts_lost_states_and_answers_the_state_it_used(cfg):
    fp = cell_fingerprint(cfg)
    q = np.zeros(6)
    sock, stop, th, box = _serve([rl.Welcome(0, fp, 4000, 0, 6, 6), rl.State(0, 0.0, q, q)])
    udp = UDPCell(setup.cell_config(cfg), "127.0.0.1", sock.getsockname()[1], ft=StaticFT(), fingerprint=fp,
                  connect_timeout_s=1.0)
    try:
        r0 = udp.reset()
        th.join(2)
        addr = box["addr"]
        assert (r0.seq, r0.lost, r0.ft_seq) == (0, 0, 1) and np.array_equal(r0.wrench, np.arange(6.0))
        assert udp.truth() is None and np.isnan(udp.contact()[0]).all() and udp.plate_pose() is None
        udp.write(np.ones(6), np.zeros(6))
        udp.step()
        sock.sendto(rl.encode(rl.State(2, 0.008, q + 1, q, held=1, lost=1)), addr)  # state 1 never sent: lost
        r = udp.read()  # lockstep (no pacer): waits for the newer state
        assert (r.seq, r.t, r.held, r.lost) == (2, 0.008, 1, 1 + 1) and r.q1[0] == 1.0
        t0 = next_msg(sock, rl.Torque)
        assert (t0.seq, t0.answers) == (0, 0)
        udp.write(2 * np.ones(6))
        t1 = next_msg(sock, rl.Torque)
        assert (t1.seq, t1.answers) == (1, 2) and t1.tau1[0] == 2.0 and t1.tau2.tolist() == [0.0] * 6
        sock.sendto(b"junk", addr)
        sock.sendto(rl.encode(rl.Stats(2, cycles=2)), addr)
        st = udp.finish()  # BYE; the STATS already queued answers it
        assert st.cycles == 2 and udp.link.dropped_size == 1
        assert next_msg(sock, rl.Bye).seq == 2
    finally:
        stop.set()
        udp.close()
        sock.close()


def test_the_tick_grid_is_the_start_of_the_arrivals_cluster():
    """Arrival phases modulo the period: the on-time crowd marks the grid, stragglers and the wrap do not move it."""
    from compliant.runtime.cell_client import grid_phase

    T = 0.004
    on_time = [0.0] * 24 + [0.00005, 0.0001]
    for late in (0.0021, 0.0025, 0.0033):  # one straggler, however late, does not outweigh the crowd
        assert grid_phase(on_time + [late], T) == (pytest.approx(0.0), pytest.approx(late))
    for first_late in (0.0015, 0.0024, 0.0025, 0.0035):  # the phase origin (first arrival) itself late
        phases = [0.0] + [(p - first_late) % T for p in on_time]
        phase, spread = grid_phase(phases, T)
        assert phase == pytest.approx(T - first_late) and spread == pytest.approx(first_late)
    # a crowd that straddles the wrap: 3.9 ms on time, delays carry some past 4 ms
    phase, spread = grid_phase([0.0039, 0.0039, 0.00395, 0.0000, 0.0002], T)
    assert phase == pytest.approx(0.0039) and spread == pytest.approx(0.0003)
    assert grid_phase([0.001], T) == (0.001, 0.0) and grid_phase([0.001, 0.001], T) == (0.001, 0.0)
