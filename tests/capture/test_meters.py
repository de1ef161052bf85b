"""Meter drivers against simulated meters on pseudo-terminals, through real pyserial.

Each test is bounded in time: replies time out after at most 1 s and every
command is tried at most three times.
"""

from __future__ import annotations

import time
from datetime import timezone

import pytest

from ndfield.capture.meters import (
    METER_DRIVERS,
    LS100Meter,
    Meter,
    MeterDisconnectedError,
    MeterProtocolError,
    MeterTimeoutError,
    Reading,
    T10AMeter,
    bcc_t10a,
    decode_t10a_value,
    encode_t10a_value,
    open_meter,
    parse_ls100_reply,
    parse_t10a_reply,
    register_meter,
    t10a_frame,
)
from ndfield.synthetic.meter_sim import SimulatedLS100, SimulatedT10A, simulate

pytest.importorskip("serial")

TIMEOUT_S = 1.0  # generous for a loaded machine; a silent meter costs retries x this
FAST = {"settle_s": 0.0, "min_interval_s": 0.0}


@pytest.fixture
def t10a():
    sim = SimulatedT10A(1234.0).start()
    yield sim
    sim.stop()


@pytest.fixture
def ls100():
    sim = SimulatedLS100(56.78).start()
    yield sim
    sim.stop()


# -- T-10A frames and values -------------------------------------------------------


def test_bcc_known_frames():
    # worked by hand: XOR of the bytes after STX through ETX
    assert bcc_t10a(b"00541   \x03") == "13"
    assert bcc_t10a(b"00100200\x03") == "00"
    assert t10a_frame("00", "54", "1   ") == b"\x0200541   \x0313\r\n"
    assert len(t10a_frame("00", "10", "0200")) == 14


def test_t10a_frame_rejects_bad_fields():
    with pytest.raises(ValueError, match="4-char parameter"):
        t10a_frame("00", "10", "02")


def test_parse_t10a_reply_accepts_lower_case_bcc():
    body = b"0010  20+12343+00000+00000\x03"
    frame = b"\x02" + body + bcc_t10a(body).lower().encode() + b"\r\n"
    assert len(frame) == 32
    reply = parse_t10a_reply(frame, "10")
    assert reply.head == "00" and reply.parameter == "  20"
    assert reply.data[0] == b"+12343"


def test_parse_t10a_reply_rejects_wrong_bcc_length_and_command():
    body = b"0010  20+12343+00000+00000\x03"
    good = b"\x02" + body + bcc_t10a(body).encode() + b"\r\n"
    with pytest.raises(MeterProtocolError, match="checksum"):
        parse_t10a_reply(good[:28] + b"FF" + good[30:], "10")
    with pytest.raises(MeterProtocolError, match="garbled"):
        parse_t10a_reply(good[:20] + b"\r\n", "10")
    short = t10a_frame("00", "54", "    ")
    with pytest.raises(MeterProtocolError, match="answers command"):
        parse_t10a_reply(short, "28")


@pytest.mark.parametrize(
    ("block", "value"),
    [
        (b"+12343", 123.4),
        (b"+12344", 1234.0),
        (b"+29996", 299_900.0),
        (b"+00010", 0.0001),
        (b"-00501", -0.05),
        (b"+99999", 9999e5),
        (b" 50002", 50.0),
        (b"+00000", 0.0),
    ],
)
def test_decode_t10a_value(block, value):
    assert decode_t10a_value(block) == pytest.approx(value, rel=1e-12, abs=1e-12)


def test_decode_t10a_value_blank_and_garbled():
    assert decode_t10a_value(b"      ") is None
    with pytest.raises(MeterProtocolError):
        decode_t10a_value(b"+12a43")
    with pytest.raises(MeterProtocolError):
        decode_t10a_value(b"*12343")


@pytest.mark.parametrize("value", [0.013, 0.5, 7.891, 42.42, 299.9, 1000.0, 54_321.0, 299_900.0])
def test_encode_decode_round_trip(value):
    block = encode_t10a_value(value)
    assert len(block) == 6
    # four significant digits: half a unit of the last digit at most
    assert decode_t10a_value(block) == pytest.approx(value, rel=5e-4)


def test_encode_t10a_value_too_large():
    with pytest.raises(ValueError, match="exceeds"):
        encode_t10a_value(2e9)


# -- T-10A through pyserial ---------------------------------------------------------


def test_t10a_read(t10a):
    with open_meter("t10a", t10a.port, timeout_s=TIMEOUT_S, **FAST) as meter:
        reading = meter.read()
    assert isinstance(reading, Reading)
    assert reading.ok and reading.value == pytest.approx(1234.0)
    assert reading.unit == "lux" and reading.quantity == "ev_lux" and reading.meter == "t10a"
    assert reading.time.tzinfo is not None and reading.time.utcoffset() == timezone.utc.utcoffset(
        None
    )
    assert len(reading.raw) == 32
    # PC mode first, then the measurement command (run, CCF off, auto range)
    assert t10a.requests[0] == t10a_frame("00", "54", "1   ")
    assert t10a.requests[1] == t10a_frame("00", "10", "0200")


def test_t10a_parameters_ccf_range_and_value_change(t10a):
    with T10AMeter(t10a.port, ccf=True, range_code=3, timeout_s=TIMEOUT_S, **FAST) as meter:
        assert meter.read().value == pytest.approx(1234.0)
        t10a.set_value(87.65)
        assert meter.read().value == pytest.approx(87.65)
    assert t10a.last_parameter == "0330"


def test_t10a_wrong_head_times_out(t10a):
    start = time.monotonic()
    with pytest.raises(MeterTimeoutError, match="no answer within 0.3 s after 2 tries"):
        T10AMeter(t10a.port, head=5, timeout_s=0.3, retries=2, **FAST)
    assert time.monotonic() - start < 30  # bounded (no hang)


@pytest.mark.parametrize("fault", ["silence", "garbage", "bad_bcc"])
def test_t10a_recovers_from_one_fault(t10a, fault):
    with open_meter("t10a", t10a.port, timeout_s=TIMEOUT_S, **FAST) as meter:
        meter.read()
        t10a.inject(fault)
        reading = meter.read()
    assert reading.ok and reading.value == pytest.approx(1234.0)


def test_t10a_silent_meter_raises_timeout(t10a):
    with open_meter("t10a", t10a.port, timeout_s=0.4, retries=3, **FAST) as meter:
        meter.read()
        t10a.inject("silence", count=3)
        with pytest.raises(MeterTimeoutError, match="T-10A on .* no answer"):
            meter.read()
        assert meter.read().ok  # the meter answers again


@pytest.mark.parametrize(("fault", "match"), [("bad_bcc", "checksum"), ("garbage", "garbled")])
def test_t10a_persistent_bad_frames_raise(t10a, fault, match):
    with open_meter("t10a", t10a.port, timeout_s=TIMEOUT_S, retries=2, **FAST) as meter:
        meter.read()
        t10a.inject(fault, count=2)
        with pytest.raises(MeterProtocolError, match=match):
            meter.read()


def test_t10a_over_range_is_reported_without_a_number(t10a):
    with open_meter("t10a", t10a.port, timeout_s=TIMEOUT_S, **FAST) as meter:
        meter.read()
        t10a.inject("over_range")
        reading = meter.read()
    assert reading.status == "over_range"
    assert reading.value is None and not reading.ok
    assert b"+99996" in reading.raw  # the simulator sends a bogus number; it is not used


def test_t10a_head_off_and_low_battery(t10a):
    with open_meter("t10a", t10a.port, timeout_s=TIMEOUT_S, **FAST) as meter:
        meter.read()
        t10a.inject("head_off")
        off = meter.read()
        t10a.inject("low_battery")
        low = meter.read()
    assert off.status == "head_off" and off.value is None
    assert low.status == "low_battery" and low.value == pytest.approx(1234.0) and not low.ok


def test_t10a_disconnect_mid_session(t10a):
    meter = open_meter("t10a", t10a.port, timeout_s=TIMEOUT_S, **FAST)
    try:
        assert meter.read().ok
        t10a.inject("disconnect")
        with pytest.raises(MeterDisconnectedError, match="connection was lost"):
            meter.read()
        with pytest.raises(MeterDisconnectedError):
            meter.read()
    finally:
        meter.close()
    assert t10a.disconnected


def test_t10a_settle_and_interval_are_honoured(t10a):
    with T10AMeter(t10a.port, settle_s=0.2, min_interval_s=0.2, timeout_s=TIMEOUT_S) as meter:
        start = time.monotonic()
        meter.read()
        meter.read()
        elapsed = time.monotonic() - start
    assert elapsed >= 0.4  # waits are lower bounds, not timing assertions on speed


# -- LS-100 ----------------------------------------------------------------------


def test_parse_ls100_reply():
    assert parse_ls100_reply(b"OK00,  123.4\r\n") == ("OK00", ["123.4"])
    assert parse_ls100_reply(b"ER10\r\n") == ("ER10", [])
    for bad in (b"OK00,12", b"XX00,1\r\n", b"\x15?\x7f#\r\n", b"OK0#,1\r\n"):
        with pytest.raises(MeterProtocolError):
            parse_ls100_reply(bad)


def test_ls100_read(ls100):
    with open_meter("ls100", ls100.port, timeout_s=TIMEOUT_S) as meter:
        reading = meter.read()
        ls100.set_value(0.1234)
        dark = meter.read()
        ls100.set_value(12345.0)
        bright = meter.read()
    assert reading.ok and reading.value == pytest.approx(56.78)
    assert reading.unit == "cd/m2" and reading.quantity == "grey_cdm2"
    assert dark.value == pytest.approx(0.1234) and bright.value == pytest.approx(12345.0)
    assert ls100.modes == ["04"]
    assert ls100.requests[0] == b"MDS,04\r\n" and ls100.requests[1] == b"MES\r\n"


@pytest.mark.parametrize("fault", ["silence", "garbage", "bad_bcc"])
def test_ls100_recovers_from_one_fault(ls100, fault):
    with LS100Meter(ls100.port, timeout_s=TIMEOUT_S) as meter:
        ls100.inject(fault)
        assert meter.read().value == pytest.approx(56.78)


def test_ls100_silent_meter_raises_timeout(ls100):
    with LS100Meter(ls100.port, timeout_s=0.4, retries=2) as meter:
        ls100.inject("silence", count=2)
        with pytest.raises(MeterTimeoutError, match="LS-100 on .* after 2 tries"):
            meter.read()


def test_ls100_garbled_replies_raise(ls100):
    with LS100Meter(ls100.port, timeout_s=TIMEOUT_S, retries=3) as meter:
        ls100.inject("garbage", count=3)
        with pytest.raises(MeterProtocolError, match="no valid reply after 3 tries"):
            meter.read()


def test_ls100_over_range_and_battery(ls100):
    with LS100Meter(ls100.port, timeout_s=TIMEOUT_S) as meter:
        ls100.inject("over_range")
        over = meter.read()
        ls100.inject("low_battery")
        flat = meter.read()
    assert over.status == "over_range" and over.value is None and over.raw == b"ER10\r\n"
    assert flat.status == "battery_out" and flat.value is None


def test_ls100_disconnect_mid_session(ls100):
    with LS100Meter(ls100.port, timeout_s=TIMEOUT_S) as meter:
        assert meter.read().ok
        ls100.inject("disconnect")
        with pytest.raises(MeterDisconnectedError, match="LS-100 on"):
            meter.read()


# -- interface --------------------------------------------------------------------


def test_open_meter_unknown_kind():
    with pytest.raises(ValueError, match="unknown meter kind 'ls150'"):
        open_meter("ls150", "/dev/null")


def test_open_missing_port():
    with pytest.raises(MeterDisconnectedError, match="cannot open the serial port"):
        open_meter("ls100", "/dev/does-not-exist-ndfield")


def test_register_new_meter_without_changing_callers(t10a):
    @register_meter("test_ls150")
    class FakeLS150(Meter):
        unit = "cd/m2"
        label = "LS-150"

        def _open_port(self) -> None:
            self._serial = object()

        def read(self) -> Reading:
            from datetime import datetime

            return Reading(42.0, self.unit, datetime.now(timezone.utc), "ok", b"", self.kind)

    try:
        with open_meter("TEST_LS150", "usb0") as meter:
            assert meter.read().value == 42.0
    finally:
        METER_DRIVERS.pop("test_ls150")


def test_simulate_factory_and_unknown_fault():
    sim = simulate("ls100", 3.0)
    try:
        with pytest.raises(ValueError, match="unknown fault"):
            sim.inject("smoke")
    finally:
        sim.stop()
    with pytest.raises(ValueError, match="no simulator"):
        simulate("ls150")


def test_cli_meter_read(capsys):
    from ndfield.cli import main

    assert main(["meter", "read", "--kind", "t10a", "--simulate", "--value", "500"]) == 0
    out = capsys.readouterr().out
    assert "ev_lux 500 lux ok" in out
    assert main(["meter", "read", "--kind", "ls100", "--port", "/dev/does-not-exist"]) == 1
    assert "cannot open the serial port" in capsys.readouterr().err


def test_t10a_negative_illuminance_is_not_a_reading(t10a):
    t10a.set_value(-3.5)
    with open_meter("t10a", t10a.port, timeout_s=TIMEOUT_S, **FAST) as meter:
        reading = meter.read()
    assert reading.status == "error" and reading.value is None
    assert "negative illuminance" in reading.message


def test_cli_meter_simulate_prints_port(capsys):
    from ndfield.cli import main

    assert main(["meter", "simulate", "--kind", "t10a", "--seconds", "0.2"]) == 0
    assert capsys.readouterr().out.startswith("/dev/")
