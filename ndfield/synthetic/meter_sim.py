"""Simulated meters on a pseudo-terminal, for tests and demos.

:class:`SimulatedT10A` and :class:`SimulatedLS100` open a pseudo-terminal pair
(``os.openpty``), publish the slave's path as :attr:`SimulatedMeter.port` and
answer the real request frames from a background thread, so the drivers in
:mod:`ndfield.capture.meters` talk to them through pyserial exactly as they talk
to a meter.  Readings are settable (:meth:`SimulatedMeter.set_value`) and faults
can be injected for the next measurement requests (:meth:`SimulatedMeter.inject`):

``silence``
    no answer;
``garbage``
    bytes that are not a reply frame;
``bad_bcc``
    a well-formed T-10A frame whose checksum is wrong (LS-100: a corrupted reply);
``over_range``
    the meter's over-range status (T-10A error digit ``5`` with a bogus number in
    the data block, LS-100 ``ER10``);
``head_off`` / ``low_battery``
    T-10A status digits ``1`` (receptor head off) / battery ``1`` (low);
``disconnect``
    the pseudo-terminal is closed mid-session, as when a cable is pulled.

Setting commands (T-10A PC mode, LS-100 ``MDS``) are always answered; faults
apply to measurement requests only.

Run ``python -m ndfield.synthetic.meter_sim --kind t10a`` to serve a simulated
meter for a demo: it prints the port path and keeps serving until Ctrl-C.

Public objects: :class:`SimulatedMeter`, :class:`SimulatedT10A`,
:class:`SimulatedLS100`, :data:`SIMULATORS`, :func:`simulate`, :data:`FAULTS`,
:func:`main`.
"""

from __future__ import annotations

import argparse
import math
import os
import select
import sys
import threading
import time
import tty
from collections import deque
from collections.abc import Sequence

from ndfield.capture.meters import (
    CRLF,
    ETX,
    STX,
    bcc_t10a,
    encode_t10a_value,
)

__all__ = [
    "SimulatedMeter",
    "SimulatedT10A",
    "SimulatedLS100",
    "SIMULATORS",
    "FAULTS",
    "simulate",
    "main",
]

#: Fault names accepted by :meth:`SimulatedMeter.inject`.
FAULTS = ("silence", "garbage", "bad_bcc", "over_range", "head_off", "low_battery", "disconnect")

_GARBAGE = b"\x15?\x7f#~%!\r\n"


class SimulatedMeter:
    """Base class: a pseudo-terminal served by a background thread.

    Parameters
    ----------
    value : float
        Reading returned by measurement requests [lux] or [cd/m²].
    reply_delay_s : float
        Delay before each answer [s] (a meter's measuring time).

    Use as a context manager, or call :meth:`start` and :meth:`stop`.
    """

    kind = ""

    def __init__(self, value: float, *, reply_delay_s: float = 0.0) -> None:
        self._value = float(value)
        self.reply_delay_s = float(reply_delay_s)
        self._faults: deque[str] = deque()
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)  # no echo or line editing until a client configures it
        os.set_blocking(self._master, False)  # a client that never reads cannot block us
        self.port = os.ttyname(self._slave)
        self.requests: list[bytes] = []
        self.disconnected = False

    # -- control ---------------------------------------------------------------

    @property
    def value(self) -> float:
        """The reading served [lux] or [cd/m²]."""
        with self._lock:
            return self._value

    def set_value(self, value: float) -> None:
        """Set the reading served by later measurement requests."""
        with self._lock:
            self._value = float(value)

    def inject(self, fault: str, count: int = 1) -> None:
        """Apply ``fault`` to the next ``count`` measurement requests (see :data:`FAULTS`)."""
        if fault not in FAULTS:
            raise ValueError(f"unknown fault {fault!r}; known: {', '.join(FAULTS)}")
        with self._lock:
            self._faults.extend([fault] * count)

    def _next_fault(self) -> str | None:
        with self._lock:
            return self._faults.popleft() if self._faults else None

    def start(self) -> SimulatedMeter:
        """Start serving in a daemon thread; returns ``self``."""
        if self._thread is None:
            self._thread = threading.Thread(
                target=self._serve, name=f"sim-{self.kind}", daemon=True
            )
            self._thread.start()
        return self

    def stop(self) -> None:
        """Stop serving, join the thread and close the pseudo-terminal."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5.0)
        self._close_fds()

    def _close_fds(self) -> None:
        for name in ("_master", "_slave"):
            fd = getattr(self, name)
            if fd is not None:
                try:
                    os.close(fd)
                except OSError:
                    pass
                setattr(self, name, None)

    def __enter__(self) -> SimulatedMeter:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # -- serving ---------------------------------------------------------------

    def _serve(self) -> None:
        pending = b""
        while not self._stop.is_set():
            try:
                ready, _, _ = select.select([self._master], [], [], 0.05)
                if not ready:
                    continue
                chunk = os.read(self._master, 1024)
            except (OSError, ValueError, TypeError):
                return
            pending += chunk
            while b"\n" in pending:
                line, pending = pending.split(b"\n", 1)
                request = line + b"\n"
                self.requests.append(request)
                reply = self._handle(request)
                if reply == "disconnect":
                    self.disconnected = True
                    self._close_fds()
                    return
                if reply:
                    if self.reply_delay_s:
                        time.sleep(self.reply_delay_s)
                    try:
                        os.write(self._master, reply)
                    except BlockingIOError:
                        pass  # the client's input buffer is full: the reply is lost
                    except OSError:
                        return

    def _handle(self, request: bytes) -> bytes | str | None:
        raise NotImplementedError


class SimulatedT10A(SimulatedMeter):
    """A T-10A illuminance meter (9600 baud 7E1 on a real line).

    Parameters
    ----------
    value : float
        Illuminance served [lux].
    head : int
        Receptor head number it answers to.
    reply_delay_s : float
        Delay before each answer [s].
    """

    kind = "t10a"

    def __init__(self, value: float = 1000.0, *, head: int = 0, reply_delay_s: float = 0.0):
        super().__init__(value, reply_delay_s=reply_delay_s)
        self.head = f"{head:02d}"
        self.pc_mode = False
        self.last_parameter = ""

    @staticmethod
    def frame(body_text: str, *, corrupt_bcc: bool = False) -> bytes:
        """Wrap ``body_text`` as STX body ETX BCC CR LF (lower-case hex BCC)."""
        body = body_text.encode("ascii") + bytes([ETX])
        bcc = bcc_t10a(body)
        if corrupt_bcc:
            bcc = f"{int(bcc, 16) ^ 0x5A:02X}"
        return bytes([STX]) + body + bcc.lower().encode("ascii") + CRLF

    def _handle(self, request: bytes) -> bytes | str | None:
        if len(request) != 14 or request[0] != STX or request[9] != ETX:
            return None  # a real meter ignores what it cannot frame
        body = request[1:10]
        if request[10:12].decode("ascii", "replace").upper() != bcc_t10a(body):
            return None
        text = body[:-1].decode("ascii")
        head, command, parameter = text[0:2], text[2:4], text[4:8]
        if head != self.head:
            return None
        if command == "54":
            self.pc_mode = True
            return self.frame(f"{head}54    ")
        if command != "10" or not self.pc_mode:
            return None
        self.last_parameter = parameter
        fault = self._next_fault()
        if fault == "silence":
            return None
        if fault == "garbage":
            return _GARBAGE
        if fault == "disconnect":
            return "disconnect"
        value = self.value
        error_digit, battery_digit = " ", "0"
        if fault == "over_range" or abs(value) > 299_900:
            error_digit = "5"
            value = 999_900.0  # what a broken driver would wrongly report
        elif fault == "head_off":
            error_digit = "1"
        elif fault == "low_battery":
            battery_digit = "1"
        range_digit = str(min(5, max(1, 1 + math.ceil(math.log10(max(abs(value), 1e-3) / 29.99)))))
        data = encode_t10a_value(value).decode("ascii")
        status = f" {error_digit}{range_digit}{battery_digit}"
        return self.frame(f"{head}10{status}{data}+00000+00000", corrupt_bcc=(fault == "bad_bcc"))


def _ls100_text(value: float) -> str:
    """Four significant digits in fixed notation, right-aligned in 7 characters."""
    if value == 0:
        return "  0.000"
    decimals = max(0, 3 - math.floor(math.log10(abs(value))))
    return f"{value:.{decimals}f}".rjust(7)


class SimulatedLS100(SimulatedMeter):
    """An LS-100 luminance meter (4800 baud 7E2 on a real line).

    Parameters
    ----------
    value : float
        Luminance served [cd/m²].
    reply_delay_s : float
        Delay before each answer [s] (the meter's measuring time).
    """

    kind = "ls100"

    def __init__(self, value: float = 100.0, *, reply_delay_s: float = 0.0):
        super().__init__(value, reply_delay_s=reply_delay_s)
        self.modes: list[str] = []

    def _handle(self, request: bytes) -> bytes | str | None:
        try:
            text = request.decode("ascii").strip()
        except UnicodeDecodeError:
            return b"ER00\r\n"
        if text.startswith("MDS,") and len(text) == 6 and text[4:].isdigit():
            self.modes.append(text[4:])
            return b"OK00\r\n"
        if text == "CLE":
            return b"OK00\r\n"
        if text != "MES":
            return b"ER00\r\n"
        fault = self._next_fault()
        if fault == "silence":
            return None
        if fault == "garbage":
            return _GARBAGE
        if fault == "bad_bcc":
            return b"OK0#,  1?3.\x7f\r\n"
        if fault == "disconnect":
            return "disconnect"
        if fault == "over_range" or self.value > 299_900:
            return b"ER10\r\n"
        if fault == "low_battery":
            return b"ER30\r\n"
        return f"OK00,{_ls100_text(self.value)}".encode("ascii") + CRLF


#: Simulator classes by meter kind.
SIMULATORS: dict[str, type[SimulatedMeter]] = {"t10a": SimulatedT10A, "ls100": SimulatedLS100}


def simulate(kind: str, value: float | None = None, **opts: object) -> SimulatedMeter:
    """Start a simulated meter of ``kind`` (``"t10a"`` [lux] or ``"ls100"`` [cd/m²])."""
    cls = SIMULATORS.get(kind.lower())
    if cls is None:
        raise ValueError(f"no simulator for meter kind {kind!r}; known: {', '.join(SIMULATORS)}")
    sim = cls(**opts) if value is None else cls(value, **opts)
    return sim.start()


def main(argv: Sequence[str] | None = None) -> int:
    """Serve a simulated meter until Ctrl-C (or ``--seconds``) and print its port."""
    parser = argparse.ArgumentParser(
        prog="python -m ndfield.synthetic.meter_sim",
        description="Serve a simulated T-10A or LS-100 on a pseudo-terminal.",
    )
    parser.add_argument("--kind", choices=sorted(SIMULATORS), default="t10a")
    parser.add_argument("--value", type=float, help="reading served [lux] or [cd/m2]")
    parser.add_argument("--seconds", type=float, help="stop after this many seconds")
    args = parser.parse_args(argv)
    sim = simulate(args.kind, args.value)
    print(sim.port, flush=True)
    try:
        deadline = math.inf if args.seconds is None else time.monotonic() + args.seconds
        while time.monotonic() < deadline and not sim.disconnected:
            time.sleep(0.1)
    except KeyboardInterrupt:
        pass
    finally:
        sim.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())
