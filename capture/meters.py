"""Illuminance and luminance meters over a serial port (pyserial).

One small interface, :class:`Meter`, hides each meter's wire protocol: ``read()``
returns a :class:`Reading` (value, unit, UTC time, status and the raw reply) and
``close()`` releases the port.  :func:`open_meter` picks the driver by name from
:data:`METER_DRIVERS`, so a meter whose protocol is not public (Konica Minolta
LS-150/LS-160, vendor SDK only) can be registered later with
:func:`register_meter` without changing any caller.

Drivers
-------
``t10a``
    Konica Minolta T-10 / T-10A illuminance meter through the T-A20 adapter or
    its USB cable.  9600 baud, 7 data bits, even parity, 1 stop bit.  Frames are
    ``STX, head "00", 2-char command, 4-char parameter, ETX, BCC (2 hex), CR LF``
    (14 bytes); the measurement reply carries three 6-character data blocks
    (32 bytes).  The BCC is the XOR of every byte after STX up to and including
    ETX, written as two hexadecimal characters (compared case-insensitively,
    because public implementations differ in case).  Command ``54`` (parameter
    ``"1   "``) switches the meter to PC mode; command ``10`` reads the
    measurement, parameter = hold (``0`` run / ``1`` hold) + CCF + range
    (``0`` auto, ``1``-``5``) + ``"0"``.  A data block is a sign, four digits and
    an exponent digit ``e``: value = digits x 10^(e - 4) [lux].  The reply
    status holds an error digit (space: normal, ``1`` receptor head off,
    ``2``/``3`` EEPROM error, ``5`` over range), the range digit and a battery
    digit (``1``/``3`` low).  The meter refreshes its reading every 500 ms and
    needs about 3 s after the auto range is set (1 s for a fixed range).
``ls100``
    Konica Minolta LS-100 / LS-110 luminance meter.  4800 baud, 7 data bits,
    even parity, 2 stop bits; ASCII commands ending CR LF (``MES`` measure,
    ``MDS,nn`` mode, ``CLE`` clear); replies start ``OKnn`` or ``ERnn`` followed
    by comma-separated fields, without a checksum.

Faults never hang a caller: every read has a timeout, a reply that is missing,
garbled or fails its checksum is retried a bounded number of times, then a
:class:`MeterError` subclass names the meter, port and problem.  An over-range
reading is returned with its status and ``value=None``, never a number.

References
----------
Konica Minolta, *Illuminance Meter T-10A Communication Specifications*.
Konica Minolta, *LS-100/LS-110 Communication Manual* (RS-232C).

Public objects: :class:`Reading`, :class:`Meter`, :class:`T10AMeter`,
:class:`LS100Meter`, :func:`open_meter`, :func:`register_meter`,
:data:`METER_DRIVERS`, :func:`bcc_t10a`, :func:`t10a_frame`,
:func:`decode_t10a_value`, :func:`encode_t10a_value`, :func:`parse_t10a_reply`,
:func:`parse_ls100_reply`, :class:`MeterError`, :class:`MeterTimeoutError`,
:class:`MeterProtocolError`, :class:`MeterDisconnectedError`.
"""

from __future__ import annotations

import math
import re
import time
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import datetime
from typing import Any, ClassVar

from ndfield.provenance import now_utc

__all__ = [
    "Reading",
    "Meter",
    "T10AMeter",
    "LS100Meter",
    "METER_DRIVERS",
    "open_meter",
    "register_meter",
    "bcc_t10a",
    "t10a_frame",
    "decode_t10a_value",
    "encode_t10a_value",
    "parse_t10a_reply",
    "parse_ls100_reply",
    "MeterError",
    "MeterTimeoutError",
    "MeterProtocolError",
    "MeterDisconnectedError",
    "STATUS_OK",
]

STX = 0x02
ETX = 0x03
CRLF = b"\r\n"
T10A_SHORT_LEN = 14
T10A_LONG_LEN = 32

#: Status of a valid reading; every other status comes with ``value=None`` unless
#: the meter still gives a usable number (``low_battery``, ``under_range``).
STATUS_OK = "ok"


class MeterError(Exception):
    """A meter could not deliver a reading (after the bounded retries)."""


class MeterTimeoutError(MeterError):
    """The meter did not answer within the timeout."""


class MeterProtocolError(MeterError):
    """The meter answered with a garbled frame, a wrong checksum or an error code."""


class MeterDisconnectedError(MeterError):
    """The serial port went away (cable pulled, adapter unplugged, meter off)."""


@dataclass(frozen=True)
class Reading:
    """One meter reading.

    Attributes
    ----------
    value : float or None
        Illuminance [lux] or luminance [cd/m²]; ``None`` when the meter reports no
        valid number (over range, head off, EEPROM error...).
    unit : str
        ``"lux"`` or ``"cd/m2"``.
    time : datetime
        Time the reply arrived, tz-aware UTC.
    status : str
        ``"ok"`` or a short code (``"over_range"``, ``"under_range"``,
        ``"head_off"``, ``"eeprom_error"``, ``"low_battery"``, ``"battery_out"``,
        ``"range_warning"``, ``"error"``).
    raw : bytes
        The reply frame exactly as received.
    meter : str
        Driver name (``"t10a"``, ``"ls100"``).
    message : str
        Human-readable explanation of a status other than ``"ok"``.
    """

    value: float | None
    unit: str
    time: datetime
    status: str
    raw: bytes
    meter: str = ""
    message: str = ""

    @property
    def ok(self) -> bool:
        """True when the reading carries a valid number with status ``"ok"``."""
        return self.status == STATUS_OK and self.value is not None

    @property
    def quantity(self) -> str:
        """``"ev_lux"`` for illuminance, ``"grey_cdm2"`` for luminance."""
        return "ev_lux" if self.unit == "lux" else "grey_cdm2"


# ---------------------------------------------------------------------------
# registry


#: Driver classes by name; :func:`open_meter` looks names up here.
METER_DRIVERS: dict[str, type[Meter]] = {}


def register_meter(name: str) -> Callable[[type[Meter]], type[Meter]]:
    """Class decorator adding a :class:`Meter` subclass to :data:`METER_DRIVERS`."""

    def decorate(cls: type[Meter]) -> type[Meter]:
        METER_DRIVERS[name.lower()] = cls
        cls.kind = name.lower()
        return cls

    return decorate


def open_meter(kind: str, port: str, **opts: Any) -> Meter:
    """Open the meter driver ``kind`` on serial ``port``.

    Parameters
    ----------
    kind : str
        Driver name, a key of :data:`METER_DRIVERS` (``"t10a"``, ``"ls100"``).
    port : str
        Serial device (``/dev/ttyUSB0``, ``COM3``, a pseudo-terminal path).
    **opts
        Driver options (``timeout_s`` [s], ``retries``...).

    Returns
    -------
    Meter
        An open meter; use it as a context manager or call ``close()``.
    """
    driver = METER_DRIVERS.get(kind.lower())
    if driver is None:
        known = ", ".join(sorted(METER_DRIVERS))
        raise ValueError(f"unknown meter kind {kind!r}; known kinds: {known}")
    return driver(port, **opts)


# ---------------------------------------------------------------------------
# base class


class Meter(ABC):
    """A meter on a serial port.

    Parameters
    ----------
    port : str
        Serial device path.
    timeout_s : float
        Longest wait for one reply [s].
    retries : int
        Attempts per command before a :class:`MeterError` is raised (>= 1).
    serial_factory : callable, optional
        ``serial_factory(port, **settings)`` returning a pyserial-like object;
        default :class:`serial.Serial`.
    """

    kind: ClassVar[str] = ""
    unit: ClassVar[str] = ""
    label: ClassVar[str] = ""
    #: What to check when the meter does not answer.
    hint: ClassVar[str] = "check that the meter is on and connected"
    #: pyserial settings of the meter's line (baud rate, bits, parity, stop bits).
    line_settings: ClassVar[dict[str, Any]] = {}

    def __init__(
        self,
        port: str,
        *,
        timeout_s: float = 1.0,
        retries: int = 3,
        serial_factory: Callable[..., Any] | None = None,
    ) -> None:
        if timeout_s <= 0:
            raise ValueError(f"timeout_s must be > 0 s, got {timeout_s}")
        if retries < 1:
            raise ValueError(f"retries must be >= 1, got {retries}")
        self.port = port
        self.timeout_s = float(timeout_s)
        self.retries = int(retries)
        self._serial_factory = serial_factory
        self._serial: Any = None
        self._open_port()

    # -- port handling -------------------------------------------------------

    def _open_port(self) -> None:
        import serial

        settings = dict(self.line_settings, timeout=self.timeout_s, write_timeout=self.timeout_s)
        if self._serial_factory is None:
            factory: Callable[..., Any] = serial.Serial
            settings["exclusive"] = True  # a second program on the port garbles both
        else:
            factory = self._serial_factory
        try:
            self._serial = factory(self.port, **settings)
        except _port_errors() as error:
            raise MeterDisconnectedError(
                f"{self.label} on {self.port}: cannot open the serial port ({error}); "
                "check the cable, the adapter and that no other program holds the port"
            ) from error

    def _where(self) -> str:
        return f"{self.label} on {self.port}"

    def _exchange(self, request: bytes, size: int) -> bytes:
        """Write ``request`` and read one reply of at most ``size`` bytes ending CR LF.

        Returns the bytes read (possibly empty after the timeout).  Port errors
        become :class:`MeterDisconnectedError`.
        """
        if self._serial is None:
            raise MeterDisconnectedError(f"{self._where()}: the port is closed")
        try:
            self._serial.reset_input_buffer()
            self._serial.write(request)
            self._serial.flush()
            return bytes(self._serial.read_until(CRLF, size))
        except _port_errors() as error:
            self._drop_port()
            raise MeterDisconnectedError(
                f"{self._where()}: the serial connection was lost ({error}); "
                "check the cable and the meter's power, then open the meter again"
            ) from error

    def _drop_port(self) -> None:
        try:
            if self._serial is not None:
                self._serial.close()
        except Exception:  # noqa: BLE001 - closing a dead port may fail in many ways
            pass
        self._serial = None

    def _transact(self, request: bytes, size: int, parse: Callable[[bytes], Any]) -> Any:
        """Send ``request`` up to ``retries`` times until ``parse(reply)`` succeeds.

        ``parse`` raises :class:`MeterProtocolError` for a garbled reply.  An empty
        reply counts as a timeout.  Disconnects are not retried.
        """
        problems: list[str] = []
        for _attempt in range(self.retries):
            reply = self._exchange(request, size)
            if not reply:
                problems.append(f"no answer within {self.timeout_s:g} s")
                continue
            try:
                return parse(reply)
            except MeterProtocolError as error:
                problems.append(str(error))
                self._settle_after_garbage()
        summary = "; ".join(dict.fromkeys(problems))
        if all(p.startswith("no answer") for p in problems):
            raise MeterTimeoutError(
                f"{self._where()}: no answer within {self.timeout_s:g} s after "
                f"{self.retries} tries; {self.hint}"
            )
        raise MeterProtocolError(
            f"{self._where()}: no valid reply after {self.retries} tries ({summary})"
        )

    def _settle_after_garbage(self) -> None:
        """Let a half-sent frame finish, then drop it before the next attempt."""
        time.sleep(min(0.05, self.timeout_s / 10))
        try:
            self._serial.reset_input_buffer()
        except Exception:  # noqa: BLE001 - the next exchange reports port errors
            pass

    # -- public interface ----------------------------------------------------

    @abstractmethod
    def read(self) -> Reading:
        """Take one reading (bounded time; see the class timeout and retries)."""

    @property
    def is_open(self) -> bool:
        """False once the port was closed or lost (a new meter must be opened)."""
        return self._serial is not None

    def close(self) -> None:
        """Release the serial port (safe to call twice)."""
        self._drop_port()

    def __enter__(self) -> Meter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"{type(self).__name__}(port={self.port!r})"


def _port_errors() -> tuple[type[BaseException], ...]:
    """Exceptions a dying serial port raises (``termios.error`` is no ``OSError``)."""
    import serial

    errors: tuple[type[BaseException], ...] = (serial.SerialException, OSError)
    try:
        import termios
    except ImportError:  # Windows
        return errors
    return (*errors, termios.error)


# ---------------------------------------------------------------------------
# Konica Minolta T-10 / T-10A


def bcc_t10a(body: bytes) -> str:
    """Block check character of a T-10A frame.

    Parameters
    ----------
    body : bytes
        The bytes after STX up to and including ETX.

    Returns
    -------
    str
        XOR of ``body`` as two upper-case hexadecimal characters.

    Examples
    --------
    >>> bcc_t10a(b"00541   \\x03")
    '13'
    """
    value = 0
    for byte in body:
        value ^= byte
    return f"{value:02X}"


def t10a_frame(head: str, command: str, parameter: str) -> bytes:
    """Build a 14-byte T-10A request frame.

    Parameters
    ----------
    head : str
        Receptor head number, two characters (``"00"``; ``"99"`` addresses all).
    command : str
        Two-character command (``"54"`` PC mode, ``"10"`` measurement read).
    parameter : str
        Four-character parameter.

    Examples
    --------
    >>> t10a_frame("00", "54", "1   ")
    b'\\x0200541   \\x0313\\r\\n'
    """
    if len(head) != 2 or len(command) != 2 or len(parameter) != 4:
        raise ValueError(
            f"T-10A frame needs a 2-char head, 2-char command and 4-char parameter, "
            f"got {head!r}, {command!r}, {parameter!r}"
        )
    body = (head + command + parameter).encode("ascii") + bytes([ETX])
    return bytes([STX]) + body + bcc_t10a(body).encode("ascii") + CRLF


_T10A_BLOCK = re.compile(rb"^[+\- =]\d{4}\d$")


def decode_t10a_value(block: bytes | str) -> float | None:
    """Decode one 6-character T-10A data block.

    Parameters
    ----------
    block : bytes or str
        Sign (``+``, ``-``, or a space / ``=`` for a positive value), four digits
        and the exponent digit ``e``.

    Returns
    -------
    float or None
        digits x 10^(e - 4) with the sign [lux]; ``None`` for an all-blank block.

    Examples
    --------
    >>> decode_t10a_value(b"+12343")
    123.4
    >>> decode_t10a_value("-00501")
    -0.05
    """
    raw = block.encode("ascii") if isinstance(block, str) else bytes(block)
    if raw.strip() == b"":
        return None
    if not _T10A_BLOCK.match(raw):
        raise MeterProtocolError(f"T-10A data block {raw!r} is not sign + 4 digits + exponent")
    digits = int(raw[1:5])
    exponent = int(raw[5:6]) - 4
    # round to the block's own decimals so 1234 x 10^-1 prints as 123.4
    value = round(digits * 10.0**exponent, max(0, -exponent))
    return -value if raw[:1] == b"-" else value


def encode_t10a_value(value: float) -> bytes:
    """Encode ``value`` [lux] as a T-10A data block with the finest exponent that fits.

    Raises
    ------
    ValueError
        If ``|value|`` exceeds 9999 x 10^5 or is not finite.

    Examples
    --------
    >>> encode_t10a_value(123.4)
    b'+12343'
    """
    if not math.isfinite(value):
        raise ValueError(f"cannot encode {value} as a T-10A data block")
    sign = b"-" if value < 0 else b"+"
    magnitude = abs(value)
    for exponent in range(10):
        digits = round(magnitude / 10.0 ** (exponent - 4))
        if digits <= 9999:
            return sign + f"{digits:04d}{exponent}".encode("ascii")
    raise ValueError(f"{value} lux exceeds the T-10A data block (9999 x 10^5)")


_T10A_ERRORS = {
    " ": (STATUS_OK, ""),
    "1": ("head_off", "receptor head power is off; restart the T-10A"),
    "2": ("eeprom_error", "EEPROM error 1; restart the T-10A"),
    "3": ("eeprom_error", "EEPROM error 2; restart the T-10A"),
    "5": ("over_range", "measured value is over range"),
}


@dataclass(frozen=True)
class T10AReply:
    """A decoded T-10A reply frame."""

    head: str
    command: str
    parameter: str
    data: tuple[bytes, ...] = field(default_factory=tuple)


def parse_t10a_reply(frame: bytes, command: str) -> T10AReply:
    """Check and split a T-10A reply to ``command``.

    Parameters
    ----------
    frame : bytes
        Bytes received, ending CR LF: 14 bytes for a short reply, 32 for a
        measurement reply.
    command : str
        The command sent; the reply must echo it.

    Raises
    ------
    MeterProtocolError
        Wrong length, framing, command echo or BCC.
    """
    length = T10A_LONG_LEN if command in ("10", "11") else T10A_SHORT_LEN
    if len(frame) != length or frame[0] != STX or not frame.endswith(CRLF):
        raise MeterProtocolError(
            f"garbled T-10A reply {frame!r} (expected a {length}-byte STX ... CR LF frame)"
        )
    etx_at = length - 5
    if frame[etx_at] != ETX:
        raise MeterProtocolError(f"garbled T-10A reply {frame!r} (no ETX at byte {etx_at})")
    body = frame[1 : etx_at + 1]
    received = frame[etx_at + 1 : etx_at + 3].decode("ascii", errors="replace")
    expected = bcc_t10a(body)
    if received.upper() != expected:
        raise MeterProtocolError(
            f"T-10A reply {frame!r} fails its checksum (BCC {received!r}, computed {expected!r})"
        )
    text = body[:-1].decode("ascii", errors="replace")
    if text[2:4] != command:
        raise MeterProtocolError(f"T-10A reply {frame!r} answers command {text[2:4]!r}")
    data = tuple(body[8 + 6 * k : 14 + 6 * k] for k in range(3)) if length == T10A_LONG_LEN else ()
    return T10AReply(head=text[0:2], command=text[2:4], parameter=text[4:8], data=data)


@register_meter("t10a")
class T10AMeter(Meter):
    """Konica Minolta T-10 / T-10A illuminance meter.

    Parameters
    ----------
    port : str
        Serial device of the T-A20 adapter or USB cable.
    head : int
        Receptor head number set on the head's rotary switch (0-29).
    ccf : bool
        Apply the colour correction factor stored in the head.  The parameter
        codes follow the communication specification (``2`` off, ``3`` on); two
        public implementations disagree on this, so check the manual when
        enabling it.
    range_code : int
        0 = auto range, 1-5 = fixed range.
    settle_s : float, optional
        Wait after the first measurement command sets the range [s]; default
        3 s for auto range, 1 s for a fixed range.
    min_interval_s : float
        Shortest time between two readings [s]; the meter refreshes every 0.5 s.
    timeout_s, retries, serial_factory
        See :class:`Meter`.
    """

    unit = "lux"
    label = "T-10A"
    hint = "check that the T-10A is on and connected through the T-A20 adapter or USB"
    line_settings = {"baudrate": 9600, "bytesize": 7, "parity": "E", "stopbits": 1}

    def __init__(
        self,
        port: str,
        *,
        head: int = 0,
        ccf: bool = False,
        range_code: int = 0,
        settle_s: float | None = None,
        min_interval_s: float = 0.5,
        timeout_s: float = 1.0,
        retries: int = 3,
        serial_factory: Callable[..., Any] | None = None,
    ) -> None:
        if not 0 <= head <= 29:
            raise ValueError(f"T-10A receptor head must be 0-29, got {head}")
        if range_code not in range(6):
            raise ValueError(f"T-10A range_code must be 0 (auto) to 5, got {range_code}")
        self.head = f"{head:02d}"
        self.parameter = f"0{'3' if ccf else '2'}{range_code}0"
        self.settle_s = (3.0 if range_code == 0 else 1.0) if settle_s is None else settle_s
        self.min_interval_s = float(min_interval_s)
        self._configured = False
        self._last_read = -math.inf
        super().__init__(port, timeout_s=timeout_s, retries=retries, serial_factory=serial_factory)
        try:
            self._pc_mode()
        except MeterError:
            self.close()
            raise

    def _pc_mode(self) -> None:
        request = t10a_frame(self.head, "54", "1   ")
        self._transact(request, T10A_SHORT_LEN, lambda reply: parse_t10a_reply(reply, "54"))

    def _measure(self) -> tuple[T10AReply, bytes]:
        request = t10a_frame(self.head, "10", self.parameter)

        def parse(reply: bytes) -> tuple[T10AReply, bytes]:
            decoded = parse_t10a_reply(reply, "10")
            if decoded.head != self.head:
                raise MeterProtocolError(
                    f"T-10A reply {reply!r} comes from head {decoded.head}, not {self.head}"
                )
            return decoded, reply

        return self._transact(request, T10A_LONG_LEN, parse)

    def read(self) -> Reading:
        """Read the illuminance [lux] of the receptor head."""
        if not self._configured:
            self._measure()  # sets hold/CCF/range; its value is not yet settled
            time.sleep(self.settle_s)
            self._configured = True
        wait = self._last_read + self.min_interval_s - time.monotonic()
        if wait > 0:
            time.sleep(wait)
        decoded, raw = self._measure()
        self._last_read = time.monotonic()
        return self._to_reading(decoded, raw)

    def _to_reading(self, decoded: T10AReply, raw: bytes) -> Reading:
        when = now_utc()
        error_digit = decoded.parameter[1:2] or " "
        battery_digit = decoded.parameter[3:4]
        status, message = _T10A_ERRORS.get(
            error_digit, ("error", f"unknown T-10A error digit {error_digit!r}")
        )
        if status != STATUS_OK:
            return Reading(None, self.unit, when, status, raw, self.kind, message)
        try:
            value = decode_t10a_value(decoded.data[0])
        except MeterProtocolError as error:
            return Reading(None, self.unit, when, "error", raw, self.kind, str(error))
        if value is None:
            return Reading(None, self.unit, when, "error", raw, self.kind, "blank data block")
        if value < 0:
            message = f"negative illuminance {value} lux in the reply"
            return Reading(None, self.unit, when, "error", raw, self.kind, message)
        if battery_digit in ("1", "3"):
            return Reading(
                value, self.unit, when, "low_battery", raw, self.kind,
                "battery low; replace it and repeat the reading",
            )  # fmt: skip
        return Reading(value, self.unit, when, STATUS_OK, raw, self.kind)


# ---------------------------------------------------------------------------
# Konica Minolta LS-100 / LS-110

#: LS-100 reply codes -> (status, message, value usable).
_LS100_CODES: dict[str, tuple[str, str, bool]] = {
    "OK00": (STATUS_OK, "", True),
    "OK11": ("range_warning", "measuring range warning (OK11)", True),
    "OK12": ("over_range", "luminance over the display range (OK12)", False),
    "OK13": ("under_range", "luminance under the display range (OK13)", True),
    "ER00": ("error", "command error (ER00)", False),
    "ER01": ("error", "setting error (ER01)", False),
    "ER10": ("over_range", "measuring range over (ER10)", False),
    "ER11": ("error", "memory value error (ER11)", False),
    "ER12": ("over_range", "display range over (ER12)", False),
    "ER19": ("over_range", "display range over (ER19)", False),
    "ER20": ("eeprom_error", "EEPROM error, the meter needs repair (ER20)", False),
    "ER30": ("battery_out", "battery exhausted (ER30)", False),
}

_LS100_REPLY = re.compile(r"^(OK|ER)\d\d(,.*)?$")


def parse_ls100_reply(reply: bytes) -> tuple[str, list[str]]:
    """Split an LS-100 reply into its code and comma-separated fields.

    Parameters
    ----------
    reply : bytes
        ASCII reply ending CR LF, e.g. ``b"OK00,  123.4\\r\\n"``.

    Returns
    -------
    code : str
        ``"OK00"``, ``"ER10"``...
    fields : list of str
        The remaining fields, stripped of spaces.

    Raises
    ------
    MeterProtocolError
        Not ASCII, no CR LF, or not ``OKnn``/``ERnn``.

    Examples
    --------
    >>> parse_ls100_reply(b"OK00,  123.4\\r\\n")
    ('OK00', ['123.4'])
    """
    if not reply.endswith(CRLF):
        raise MeterProtocolError(f"garbled LS-100 reply {reply!r} (no CR LF)")
    try:
        text = reply[:-2].decode("ascii")
    except UnicodeDecodeError as error:
        raise MeterProtocolError(f"garbled LS-100 reply {reply!r} (not ASCII)") from error
    if not _LS100_REPLY.match(text):
        raise MeterProtocolError(f"garbled LS-100 reply {reply!r} (expected OKnn or ERnn)")
    parts = text.split(",")
    return parts[0], [part.strip() for part in parts[1:]]


@register_meter("ls100")
class LS100Meter(Meter):
    """Konica Minolta LS-100 / LS-110 luminance meter.

    Parameters
    ----------
    port : str
        Serial device.
    modes : tuple of str
        ``MDS`` mode codes sent once after opening (default ``("04",)``,
        absolute measurement); an empty tuple leaves the meter's modes alone.
    timeout_s, retries, serial_factory
        See :class:`Meter`.  An LS-100 measurement can take up to about a second
        in the dark, so keep ``timeout_s`` >= 1 s on a real meter.
    """

    unit = "cd/m2"
    label = "LS-100"
    hint = "check the cable, and switch the LS-100 on while holding F for RS-232C mode"
    line_settings = {"baudrate": 4800, "bytesize": 7, "parity": "E", "stopbits": 2}

    def __init__(
        self,
        port: str,
        *,
        modes: tuple[str, ...] = ("04",),
        timeout_s: float = 2.0,
        retries: int = 3,
        serial_factory: Callable[..., Any] | None = None,
    ) -> None:
        for mode in modes:
            if not re.fullmatch(r"\d\d", mode):
                raise ValueError(f"LS-100 mode must be two digits, got {mode!r}")
        super().__init__(port, timeout_s=timeout_s, retries=retries, serial_factory=serial_factory)
        try:
            for mode in modes:
                self.command(f"MDS,{mode}")
        except MeterError:
            self.close()
            raise

    def command(self, text: str) -> tuple[str, list[str]]:
        """Send a setting command (``MDS,04``, ``CLE``); raise unless it answers ``OK``."""
        code, fields = self._transact(
            text.encode("ascii") + CRLF, 64, lambda reply: parse_ls100_reply(reply)
        )
        if not code.startswith("OK"):
            status, message, _ = _LS100_CODES.get(code, ("error", code, False))
            raise MeterProtocolError(f"{self._where()}: {text} refused: {message}")
        return code, fields

    def read(self) -> Reading:
        """Measure the luminance [cd/m²] (command ``MES``)."""

        def parse(reply: bytes) -> tuple[str, list[str], bytes]:
            code, fields = parse_ls100_reply(reply)
            if code == "ER00":  # the command arrived garbled: send it again
                raise MeterProtocolError(f"LS-100 did not understand MES ({reply!r})")
            return code, fields, reply

        code, fields, raw = self._transact(b"MES" + CRLF, 64, parse)
        when = now_utc()
        status, message, usable = _LS100_CODES.get(
            code, ("error", f"unknown LS-100 reply code {code}", False)
        )
        if not usable:
            return Reading(None, self.unit, when, status, raw, self.kind, message)
        try:
            value = float(fields[0])
        except (IndexError, ValueError):
            return Reading(
                None, self.unit, when, "error", raw, self.kind, f"no luminance in reply {raw!r}"
            )
        if not math.isfinite(value) or value < 0:  # a luminance is never negative
            return Reading(None, self.unit, when, "error", raw, self.kind, f"bad value {raw!r}")
        return Reading(value, self.unit, when, status, raw, self.kind, message)
