"""Seeded corruptions of serial meter replies: a named error or the true reading.

The T-10A frames carry a block check character and a fixed length, so any
single corrupted, dropped or inserted byte must be caught: the reading is the
true one or none.  LS-100 replies have no checksum; a changed digit cannot be
told from a real reading, so there the suite asks only for no traceback and a
value that is a finite, non-negative number or none.
"""

from __future__ import annotations

import math

import pytest

from ndfield.capture.meters import LS100Meter, MeterError, T10AMeter
from ndfield.synthetic.meter_sim import SimulatedLS100, SimulatedT10A
from tests.robustness.fuzz import mutations

CASES = 120


class _ScriptedPort:
    """A pyserial stand-in whose replies come from ``handler`` (then ``corrupt``)."""

    def __init__(self, handler, corrupt) -> None:  # noqa: ANN001
        self.handler, self.corrupt = handler, corrupt
        self.pending = b""

    def reset_input_buffer(self) -> None:
        self.pending = b""

    def write(self, data: bytes) -> int:
        reply = self.handler(data)
        self.pending = self.corrupt(data, reply) if isinstance(reply, bytes) else b""
        return len(data)

    def flush(self) -> None:
        pass

    def read_until(self, expected: bytes, size: int) -> bytes:
        end = self.pending.find(expected)
        out = self.pending[: size if end < 0 else min(size, end + len(expected))]
        self.pending = b""
        return out

    def close(self) -> None:
        pass


def _read(meter_class, simulator, corrupt, **opts):  # noqa: ANN001
    def factory(port, **settings):  # noqa: ANN001, ARG001
        return _ScriptedPort(simulator._handle, corrupt)  # noqa: SLF001

    with meter_class("fuzz", serial_factory=factory, retries=1, timeout_s=0.01, **opts) as m:
        return m.read()


@pytest.fixture()
def t10a():
    simulator = SimulatedT10A(812.3)
    yield simulator
    simulator.stop()


@pytest.fixture()
def ls100():
    simulator = SimulatedLS100(143.2)
    yield simulator
    simulator.stop()


def test_clean_replies_give_the_true_readings(t10a, ls100):
    reading = _read(T10AMeter, t10a, lambda request, reply: reply, settle_s=0, min_interval_s=0)
    assert reading.ok and reading.value == 812.3
    assert _read(LS100Meter, ls100, lambda request, reply: reply).value == 143.2


@pytest.mark.parametrize("seed", (1, 2))
def test_t10a_corrupt_measurement_replies(t10a, seed):
    outcomes = {"error": 0, "no value": 0, "true": 0}
    for label, _ in mutations(b"x" * 32, seed, CASES):

        def corrupt(request: bytes, reply: bytes, label=label) -> bytes:
            if request[3:5] != b"10":  # PC mode and other short frames pass intact
                return reply
            return dict(mutations(reply, seed, CASES))[label]

        try:
            reading = _read(T10AMeter, t10a, corrupt, settle_s=0, min_interval_s=0)
        except MeterError as error:
            assert "T-10A" in str(error), label
            outcomes["error"] += 1
            continue
        if reading.value is None:
            assert not reading.ok and reading.message, label
            outcomes["no value"] += 1
        else:
            assert reading.value == 812.3, (label, reading)
            outcomes["true"] += 1
    assert outcomes["error"] > CASES // 2, outcomes


@pytest.mark.parametrize("seed", (1, 2))
def test_ls100_corrupt_measurement_replies(ls100, seed):
    for label, _ in mutations(b"x" * 16, seed, CASES):

        def corrupt(request: bytes, reply: bytes, label=label) -> bytes:
            if not request.startswith(b"MES"):
                return reply
            return dict(mutations(reply, seed, CASES))[label]

        try:
            reading = _read(LS100Meter, ls100, corrupt)
        except MeterError as error:
            assert "LS-100" in str(error), label
            continue
        if reading.value is None:
            assert not reading.ok and reading.message, label
        else:
            assert math.isfinite(reading.value) and reading.value >= 0, (label, reading)


@pytest.mark.parametrize(
    "reply",
    [b"OK00, -143.2\r\n", b"OK00,  nan\r\n", b"OK00,  inf\r\n", b"OK00,1e400\r\n", b"OK00,\r\n"],
)
def test_ls100_impossible_values_are_no_reading(ls100, reply):
    reading = _read(LS100Meter, ls100, lambda request, r: reply if request[:3] == b"MES" else r)
    assert reading.value is None and not reading.ok and reading.message
