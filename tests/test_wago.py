"""WAGO 750 path: ±10 V register format, Modbus TCP frames byte-exact, reader <-> fake coupler."""

import socket
import struct
import time

import numpy as np
import pytest

from compliant.drivers import modbus_tcp as mb
from compliant.drivers.wago import WagoFTReader
from compliant.drivers.wago_analog import (
    LSB_V,
    WrenchScaling,
    is_saturated,
    register_to_volts,
    volts_to_register,
)
from compliant.drivers.wago_fake import FakeWagoCoupler
from compliant.errors import ConfigError, DeviceError, SingularityError
from compliant.plant.faults import parse_faults

GAINS = np.array([50.0, 50.0, 150.0, 5.0, 5.0, 8.0])  # N/V, N·m/V: illustrative config values
W0 = np.array([120.0, -75.5, 420.0, 3.3, -12.0, 0.7])


# ---- register format -------------------------------------------------------------


def test_register_format_table():
    assert LSB_V == 10.0 / 4096
    assert register_to_volts(0x8000) == -10.0
    assert register_to_volts(0x0000) == 0.0
    assert register_to_volts(0x7FF8) == 10.0 - 10.0 / 4096
    assert register_to_volts(0x4000) == 5.0 and register_to_volts(0xC000) == -5.0
    assert register_to_volts(0x0007) == 0.0  # the three low bits are unused
    assert register_to_volts(0x000F) == LSB_V
    assert register_to_volts(0xFFF8) == -LSB_V and register_to_volts(-8) == -LSB_V
    assert volts_to_register(-10.0) == 0x8000 and volts_to_register(10.0) == 0x7FF8
    assert volts_to_register(12.0) == 0x7FF8 and volts_to_register(-15.0) == 0x8000  # saturate
    assert volts_to_register(5.0) == 0x4000 and volts_to_register(-LSB_V) == 0xFFF8
    assert volts_to_register(0.6 * LSB_V) == 0x0008 and volts_to_register(0.4 * LSB_V) == 0
    assert list(is_saturated([0x8000, 0x7FF8, 0x7FF0, 0x0000])) == [True, True, False, False]
    with pytest.raises(ConfigError):
        register_to_volts(0x10000)


def test_quantization_error_is_half_a_step():
    v = np.random.default_rng(0).uniform(-9.99, 9.99, 5000)
    err = register_to_volts(volts_to_register(v)) - v
    assert np.max(np.abs(err)) <= LSB_V / 2 + 1e-12
    assert np.max(np.abs(err)) > 0.45 * LSB_V  # really quantized, not passed through


def test_scaling_gains_and_calibration():
    s = WrenchScaling.from_gains(GAINS)
    assert np.allclose(s.to_wrench(np.ones(6)), GAINS)
    C = np.eye(6) * 40.0 + np.random.default_rng(1).normal(0, 3.0, (6, 6))
    c = WrenchScaling.from_calibration(C)
    v = np.random.default_rng(2).uniform(-5, 5, 6)
    assert np.allclose(c.to_volts(c.to_wrench(v)), v)
    with pytest.raises(SingularityError):
        WrenchScaling(np.ones((6, 6)))
    with pytest.raises(ConfigError, match="non-zero"):
        WrenchScaling.from_gains([1, 1, 0, 1, 1, 1])


# ---- Modbus TCP frames, byte-exact --------------------------------------------------


def test_read_request_byte_exact():
    frame = mb.encode_read_request(0x0102, 1, 4, 0x0000, 6)
    hand = b"\x01\x02" b"\x00\x00" b"\x00\x06" b"\x01" b"\x04" b"\x00\x00" b"\x00\x06"
    assert frame == hand
    assert frame == struct.pack(">HHHBBHH", 0x0102, 0, 6, 1, 4, 0, 6)
    assert mb.decode_read_request(hand) == mb.ReadRequest(0x0102, 1, 4, 0, 6)
    assert mb.encode_read_request(0xFFFF, 0xFF, 3, 0x0010, 2) == bytes.fromhex("ffff0000 0006 ff 03 0010 0002")
    with pytest.raises(ConfigError):
        mb.encode_read_request(1, 1, 5, 0, 6)
    with pytest.raises(ConfigError):
        mb.encode_read_request(1, 1, 4, 0, 126)


def test_read_response_byte_exact():
    regs = (0x8000, 0x7FF8, 0x0000, 0x4000, 0xC000, 0x0001)
    hand = bytes.fromhex("0007 0000 000f 01 04 0c 8000 7ff8 0000 4000 c000 0001")
    assert mb.encode_read_response(7, 1, 4, regs) == hand
    assert len(hand) == 7 + 2 + 12 and struct.unpack(">H", hand[4:6])[0] == 15
    r = mb.decode_read_response(hand)
    assert r == mb.ReadResponse(7, 1, 4, regs)
    assert list(register_to_volts(np.array(r.registers))) == [-10.0, 10 - LSB_V, 0.0, 5.0, -5.0, 0.0]


def test_exception_and_malformed_frames():
    exc = bytes.fromhex("0009 0000 0003 01 84 02")
    assert mb.encode_exception(9, 1, 4, mb.EXC_ILLEGAL_ADDRESS) == exc
    with pytest.raises(mb.ModbusExceptionResponse) as e:
        mb.decode_read_response(exc)
    assert e.value.code == 2 and e.value.function == 4 and e.value.transaction == 9
    bad = {
        "protocol id": bytes.fromhex("0001 0001 0006 01 04 0000 0006"),
        "does not match": bytes.fromhex("0001 0000 0007 01 04 0000 0006"),
    }
    for what, frame in bad.items():
        with pytest.raises(DeviceError, match=what):
            mb.decode_read_request(frame)
    # the answers to unservable requests: (function byte echoed, exception code)
    for frame, fc, code in [
        ("0001 0000 0007 01 04 0000 0006 00", 4, mb.EXC_ILLEGAL_VALUE),  # read PDU of 6 bytes
        ("0001 0000 0004 01 03 0000", 3, mb.EXC_ILLEGAL_VALUE),  # read PDU of 3 bytes
        ("0001 0000 0006 01 00 0000 0006", 0, mb.EXC_ILLEGAL_FUNCTION),
        ("0001 0000 0006 01 80 0000 0006", 0x80, mb.EXC_ILLEGAL_FUNCTION),
        ("0001 0000 0002 01 ff", 0xFF, mb.EXC_ILLEGAL_FUNCTION),
    ]:
        with pytest.raises(mb.ModbusExceptionResponse) as e:
            mb.decode_read_request(bytes.fromhex(frame))
        assert (e.value.function, e.value.code) == (fc, code)
    # a request code with the high bit set is echoed as itself (code | 0x80 == code)
    assert mb.encode_exception(10, 1, 0x80, 1) == bytes.fromhex("000a 0000 0003 01 80 01")
    assert mb.encode_exception(10, 1, 0xFF, 1) == bytes.fromhex("000a 0000 0003 01 ff 01")
    with pytest.raises(ConfigError, match="function"):
        mb.encode_exception(10, 1, 0x100, 1)
    with pytest.raises(DeviceError, match="byte count"):
        mb.decode_read_response(bytes.fromhex("0001 0000 0006 01 04 03 0000 00"))
    with pytest.raises(DeviceError, match="length"):
        mb.frame_length(bytes.fromhex("0001 0000 0000"))
    assert mb.frame_length(bytes.fromhex("0001 0000 0006")) == 12


# ---- fake coupler over a raw socket --------------------------------------------------


def wait_until(pred, timeout=5.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(0.005)
    return False


def _exchange(sock, frame):
    sock.sendall(frame)
    head = sock.recv(6, socket.MSG_WAITALL)
    return head + sock.recv(mb.frame_length(head) - 6, socket.MSG_WAITALL)


def test_fake_coupler_answers_hand_built_frames():
    scaling = WrenchScaling.from_gains(GAINS)
    def src(t):
        return scaling.to_wrench([-10.0, 10.0, 0.0, 5.0, -5.0, 1.0])

    with FakeWagoCoupler(src, scaling, n_registers=8, max_duration_s=10) as dev:
        with socket.create_connection(dev.address, timeout=2.0) as s:
            reply = _exchange(s, bytes.fromhex("0042 0000 0006 01 04 0000 0006"))
            # 1 V = 409.6 steps -> 410 -> 410 << 3 = 0x0CD0
            assert reply == bytes.fromhex("0042 0000 000f 01 04 0c 8000 7ff8 0000 4000 c000 0cd0")
            assert _exchange(s, bytes.fromhex("0043 0000 0006 01 03 0006 0002")) == bytes.fromhex(
                "0043 0000 0007 01 03 04 0000 0000"
            )
            assert _exchange(s, bytes.fromhex("0044 0000 0006 01 04 0006 0003")) == bytes.fromhex(
                "0044 0000 0003 01 84 02"
            )  # past the process image
            assert _exchange(s, bytes.fromhex("0045 0000 0006 01 01 0000 0001")) == bytes.fromhex(
                "0045 0000 0003 01 81 01"
            )  # coils: illegal function
            s.sendall(bytes.fromhex("0046 0000 0000 01"))  # absurd length: connection closed
            assert s.recv(10) == b""
        assert dev.stats()["bad_frames"] == 1 and dev.stats()["exceptions"] == 2


READ = bytes.fromhex("0001 0000 0006 01 04 0000 0006")


def _recv_all(sock):
    """Everything the server sends until it closes (the socket's timeout bounds each wait)."""
    out = b""
    while chunk := sock.recv(4096):
        out += chunk
    return out


def _served(dev, client=None):
    """A valid read still gets its 6 registers (on `client`, or a new connection)."""
    if client is None:
        with socket.create_connection(dev.address, timeout=2.0) as c:
            return _served(dev, c)
    reply = _exchange(client, READ)
    return reply[:2] == READ[:2] and reply[7:9] == b"\x04\x0c" and len(reply) == 9 + 12


def _split_replies(data):
    """Reply frames of a byte stream; every one must be a well-formed Modbus TCP frame."""
    frames = []
    while data:
        n = mb.frame_length(data[:6])
        assert len(data) >= n and data[2:4] == b"\x00\x00"
        frames.append(data[:n])
        data = data[n:]
    return frames


def _check_reply(reply, tid):
    """A reply to the request with transaction `tid`: a read response or an exception PDU."""
    assert struct.unpack(">H", reply[:2])[0] == tid
    try:
        r = mb.decode_read_response(reply)
    except mb.ModbusExceptionResponse as e:
        assert e.code in (mb.EXC_ILLEGAL_FUNCTION, mb.EXC_ILLEGAL_ADDRESS, mb.EXC_ILLEGAL_VALUE)
    else:
        assert 1 <= len(r.registers) <= 6


@pytest.mark.parametrize("fc", [0x80, 0x84, 0xFF])
def test_high_bit_function_codes_get_illegal_function_and_the_server_lives(fc):
    scaling = WrenchScaling.from_gains(GAINS)
    with FakeWagoCoupler(lambda t: W0, scaling, max_duration_s=10) as dev:
        with socket.create_connection(dev.address, timeout=2.0) as a:
            frame = bytes.fromhex("000a 0000 0006 01") + bytes([fc]) + bytes.fromhex("0000 0006")
            assert _exchange(a, frame) == bytes.fromhex("000a 0000 0003 01") + bytes([fc, 0x01])
            assert _served(dev)  # a second client
            assert _served(dev, a)  # and the same connection goes on
        assert dev.alive and dev.error is None
        st = dev.stats()
        assert st["exceptions"] == 1 and st["responses"] == 2 and st["client_errors"] == 0


def test_unframeable_bytes_close_only_their_connection():
    scaling = WrenchScaling.from_gains(GAINS)
    with FakeWagoCoupler(lambda t: W0, scaling, idle_timeout_s=0.3, max_duration_s=10) as dev:
        with socket.create_connection(dev.address, timeout=2.0) as b:
            cases = {
                "length 0": bytes.fromhex("0001 0000 0000 01 04"),
                "length 1": bytes.fromhex("0001 0000 0001 01"),
                "length 65535": bytes.fromhex("0001 0000 ffff 01 04 0000 0006"),
                "protocol id 1": bytes.fromhex("0001 0001 0006 01 04 0000 0006"),
            }
            for what, frame in cases.items():
                with socket.create_connection(dev.address, timeout=2.0) as a:
                    a.sendall(frame)
                    assert _recv_all(a) == b"", what  # closed, no reply
                assert _served(dev, b), what
            assert dev.stats()["bad_frames"] == len(cases)
            # a read PDU of the wrong size is framed: ILLEGAL DATA VALUE
            assert _exchange(b, bytes.fromhex("0007 0000 0007 01 04 0000 0006 00")) == bytes.fromhex(
                "0007 0000 0003 01 84 03"
            )
            assert _served(dev, b)
        # a truncated MBAP header, then silence: the idle timeout closes it
        with socket.create_connection(dev.address, timeout=2.0) as a:
            a.sendall(bytes.fromhex("000a 0000"))
            assert _recv_all(a) == b""
        assert dev.stats()["idle_dropped"] >= 1
        # a truncated header, then the peer hangs up
        with socket.create_connection(dev.address, timeout=2.0) as a:
            a.sendall(bytes.fromhex("000a 00"))
        assert _served(dev)
        assert dev.alive and dev.error is None


def test_an_error_answering_one_client_drops_that_client_not_the_thread():
    scaling = WrenchScaling.from_gains(GAINS)
    with FakeWagoCoupler(lambda t: W0, scaling, max_duration_s=10) as dev:
        answer = dev._answer

        def answer_with_a_bug(frame, t):  # a fault we did not foresee, for tid 0xDEAD only
            if frame[:2] == b"\xde\xad":
                raise RuntimeError("bug while answering")
            return answer(frame, t)

        dev._answer = answer_with_a_bug
        with socket.create_connection(dev.address, timeout=2.0) as a:
            a.sendall(bytes.fromhex("dead 0000 0006 01 04 0000 0006"))
            assert _recv_all(a) == b""
        assert _served(dev)
        assert dev.alive and dev.error is None and dev.stats()["client_errors"] == 1


def test_seeded_fuzz_never_kills_the_server():
    """Random frames, each on its own connection; a valid read on a second one after each."""
    rng = np.random.default_rng(14)
    scaling = WrenchScaling.from_gains(GAINS)
    n_framed = 0
    with FakeWagoCoupler(lambda t: W0, scaling, n_registers=8, max_duration_s=60) as dev:
        with socket.create_connection(dev.address, timeout=2.0) as live:
            for i in range(300):
                kind = i % 3
                tid = int(rng.integers(0, 0x10000))
                if kind == 0:  # junk bytes of any length
                    frame = rng.bytes(int(rng.integers(0, 40)))
                elif kind == 1:  # a well-framed MBAP header around a random PDU
                    pdu = rng.bytes(int(rng.integers(1, 12)))
                    frame = struct.pack(">HHHB", tid, 0, len(pdu) + 1, int(rng.integers(0, 256))) + pdu
                else:  # a read request with random fields (function, address, count)
                    fc, address, count = (int(x) for x in rng.integers(0, [256, 0x10000, 0x10000]))
                    frame = struct.pack(">HHHBBHH", tid, 0, 6, 1, fc, address, count)
                with socket.create_connection(dev.address, timeout=2.0) as a:
                    a.sendall(frame)
                    a.shutdown(socket.SHUT_WR)  # the server answers what is whole, then sees EOF
                    replies = _split_replies(_recv_all(a))
                if kind:  # a whole Modbus frame: exactly one answer, for that transaction
                    assert len(replies) == 1, frame.hex()
                    _check_reply(replies[0], tid)
                    n_framed += 1
                assert _served(dev, live), (i, frame.hex())
        assert dev.alive and dev.error is None
        st = dev.stats()
        assert st["client_errors"] == 0 and st["responses"] >= 300 and n_framed == 200


def test_idle_connections_cannot_lock_a_live_reader_out():
    scaling = WrenchScaling.from_gains(GAINS)
    with FakeWagoCoupler(lambda t: W0, scaling, max_clients=4, idle_timeout_s=0.5, max_duration_s=10) as dev:
        idle = [socket.create_connection(dev.address, timeout=2.0) for _ in range(4)]
        try:
            assert wait_until(lambda: dev.client_count == 4)
            # the table is full: the reader's connection replaces the longest-idle one
            with WagoFTReader(*dev.address, scaling=scaling, timeout_s=0.5) as rd:
                assert rd.read().ok
                assert dev.stats()["evicted"] == 1 and dev.client_count == 4
                assert idle[0].recv(10) == b""  # the first one opened was the longest idle
                # the other three go after idle_timeout_s; the reader, polling, stays
                assert wait_until(lambda: rd.read().ok and dev.stats()["idle_dropped"] == 3)
                assert dev.client_count == 1 and rd.read().ok and rd.stats()["disconnects"] == 0
                for s in idle[1:]:
                    assert s.recv(10) == b""
        finally:
            for s in idle:
                s.close()
    with pytest.raises(ConfigError, match="idle_timeout_s"):
        FakeWagoCoupler(lambda t: W0, scaling, idle_timeout_s=0)
    with pytest.raises(ConfigError, match="max_clients"):
        FakeWagoCoupler(lambda t: W0, scaling, max_clients=0)


def test_liveness_properties():
    scaling = WrenchScaling.from_gains(GAINS)
    dev = FakeWagoCoupler(lambda t: W0, scaling, max_duration_s=10)
    assert not dev.alive and dev.error is None  # not started
    dev.start()
    assert dev.alive and dev.error is None
    dev.close()
    assert not dev.alive and dev.error is None  # stopped normally
    with FakeWagoCoupler(lambda t: W0, scaling, max_duration_s=10) as dev:

        def broken_loop(now):  # a bug in the server loop itself (not in one client's frame)
            raise RuntimeError("loop bug")

        dev._drop_idle = broken_loop
        assert wait_until(lambda: not dev.alive)
        assert isinstance(dev.error, RuntimeError) and "loop bug" in str(dev.error)


# ---- reader <-> fake coupler on loopback ----------------------------------------------


def test_round_trip_within_quantization_gains_and_calibration():
    for scaling in (
        WrenchScaling.from_gains(GAINS),
        WrenchScaling.from_calibration(np.diag(GAINS) + np.random.default_rng(4).normal(0, 2.0, (6, 6))),
    ):
        with FakeWagoCoupler(lambda t: W0, scaling, max_duration_s=10) as dev:
            with WagoFTReader(*dev.address, scaling=scaling, timeout_s=0.5) as rd:
                s = rd.read()
                assert s.ok and s.seq == 1 and s.status == 0
                assert np.all(np.abs(s.wrench - W0) <= scaling.resolution / 2 + 1e-9)
                assert not np.allclose(s.wrench, W0, atol=1e-9, rtol=0)  # quantized
                rd.bias()
                assert np.allclose(rd.read().wrench, 0.0, atol=1e-9)


def test_holding_register_function_code_and_time_varying_source():
    scaling = WrenchScaling.from_gains(GAINS)
    def src(t):
        return np.array([100.0 * np.sin(2 * np.pi * t), 0, 0, 0, 0, 0])

    with FakeWagoCoupler(src, scaling, max_duration_s=10) as dev:
        with WagoFTReader(*dev.address, scaling=scaling, function_code=3, timeout_s=0.5) as rd:
            xs = {round(rd.read().wrench[0], 6) for _ in range(5) if not time.sleep(0.01)}
            assert len(xs) >= 2  # fresh values, not a cached reply
            assert all(abs(x) <= 100.0 + GAINS[0] * LSB_V for x in xs)


def test_timeout_connection_loss_and_reconnect():
    scaling = WrenchScaling.from_gains(GAINS)
    faults = parse_faults(["ft-dropout@0s:0.3s"])
    with FakeWagoCoupler(lambda t: W0, scaling, faults=faults, max_duration_s=10) as dev:
        rd = WagoFTReader(*dev.address, scaling=scaling, timeout_s=0.02, reconnect_interval_s=0.02)
        s = rd.read()
        assert not s.ok and "timeout" in s.reason and np.all(np.isnan(s.wrench))
        assert rd.stats()["timeouts"] == 1
        end = time.monotonic() + 2.0
        while not rd.read().ok and time.monotonic() < end:
            time.sleep(0.005)
        assert rd.read().ok and rd.stats()["reconnects"] >= 1
        dev.disconnect_clients()
        end = time.monotonic() + 2.0
        while dev.client_count and time.monotonic() < end:
            time.sleep(0.005)
        assert dev.client_count == 0
        s = rd.read()
        assert not s.ok and "connection lost" in s.reason and rd.stats()["disconnects"] == 1
        assert rd.read().ok  # first reconnect attempt is immediate
        st = rd.stats()  # every poll is accounted for
        assert st["polls"] == sum(st[k] for k in ("reads", "timeouts", "disconnects", "exceptions", "connect_failures", "offline"))
        rd.close()
        with pytest.raises(DeviceError, match="closed"):
            rd.read()


def test_no_server_and_raise_mode():
    with socket.socket() as probe:  # a port nobody listens on
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    scaling = WrenchScaling.from_gains(GAINS)
    with WagoFTReader("127.0.0.1", port, scaling=scaling, timeout_s=0.02) as rd:
        s = rd.read()
        assert not s.ok and "not connected" in s.reason
        s = rd.read()
        assert not s.ok and "waiting to reconnect" in s.reason  # rate-limited, no blocking
        st = rd.stats()
        assert (st["polls"], st["connect_failures"], st["offline"], st["reads"]) == (2, 1, 1, 0)
    with WagoFTReader("127.0.0.1", port, scaling=scaling, timeout_s=0.02, on_error="raise") as rd:
        with pytest.raises(DeviceError, match="not connected"):
            rd.read()
    with pytest.raises(ConfigError, match="function_code"):
        WagoFTReader(scaling=scaling, function_code=6)
    with pytest.raises(ConfigError, match="WrenchScaling"):
        WagoFTReader(scaling=GAINS)


def test_over_range_channels_are_flagged():
    scaling = WrenchScaling.from_gains(GAINS)
    with FakeWagoCoupler(lambda t: W0, scaling, faults=parse_faults(["ft-nan@0s"]), max_duration_s=10) as dev:
        with WagoFTReader(*dev.address, scaling=scaling, timeout_s=0.5) as rd:
            s = rd.read()
            assert not s.ok and "full scale" in s.reason and rd.stats()["saturated"] == 1
            assert np.allclose(s.wrench, GAINS * (10 - LSB_V))


def test_a_failing_source_is_a_device_failure_exception():
    def broken(t):
        raise RuntimeError("source bug")

    scaling = WrenchScaling.from_gains(GAINS)
    with FakeWagoCoupler(broken, scaling, max_duration_s=10) as dev:
        with WagoFTReader(*dev.address, scaling=scaling, timeout_s=0.5) as rd:
            s = rd.read()
            assert not s.ok and "exception response 4" in s.reason
            assert rd.stats()["exceptions"] == 1 and rd.connected  # the connection stays up
