"""Meter readings in the project catalog, and their matching to brackets by time.

Readings live in the table ``meter_readings`` of the project's SQLite catalog
``PROJECT/catalog.sqlite`` (WAL mode; the table is created with ``CREATE TABLE
IF NOT EXISTS`` next to the catalog's own tables).  Every reading is committed
the moment it arrives, so a crash, a pulled cable or a flat laptop battery
loses nothing already read.

* :func:`log_readings` reads an illuminance meter (vertical eye illuminance Ev
  [lux], T-10A) and a luminance meter (grey card [cd/m²], LS-100) before and
  after each bracket while the researcher shoots: Enter before the bracket,
  Enter after it; or at a fixed interval.
* :func:`import_readings_csv` adds readings typed in by hand (columns ``time``
  ISO 8601 with UTC offset, ``kind`` ``ev_lux``/``grey_cdm2``, ``value``,
  ``phase`` ``before``/``after``, ``note``).
* :func:`match_readings` pairs the readings with bracket capture times and
  returns, per bracket, the mean Ev and grey-card luminance before and after
  and their relative change, flagging brackets where the light changed by more
  than 10 % while the bracket was shot (Liu 2019 reads both meters before and
  after every capture to detect changing light).

Times are tz-aware UTC everywhere; naive times are refused, never guessed.

References
----------
Liu, X. (2019). *Machine learning for HDR field captures and daylight glare
prediction* (dissertation).  See ``/work/shared/METHOD.md``.

Public objects: :class:`MeterRecord`, :class:`BracketReadings`,
:class:`MeterCsvError`, :data:`CATALOG_NAME`, :data:`KINDS`, :data:`PHASES`,
:func:`open_readings_db`, :func:`add_reading`, :func:`load_readings`,
:func:`parse_readings_csv`, :func:`import_readings_csv`, :func:`log_readings`,
:func:`match_readings`.
"""

from __future__ import annotations

import csv
import math
import os
import sqlite3
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from datetime import datetime, timedelta, timezone
from pathlib import Path
from typing import Any

from ndfield.capture.meters import MeterError, Reading, open_meter

__all__ = [
    "MeterRecord",
    "BracketReadings",
    "MeterCsvError",
    "CATALOG_NAME",
    "KINDS",
    "PHASES",
    "open_readings_db",
    "add_reading",
    "load_readings",
    "parse_readings_csv",
    "import_readings_csv",
    "log_readings",
    "match_readings",
]

#: File name of the project catalog inside the project folder.
CATALOG_NAME = "catalog.sqlite"
#: Quantities: vertical illuminance at the lens [lux], grey-card luminance [cd/m²].
KINDS = ("ev_lux", "grey_cdm2")
#: When a reading was taken relative to its bracket.
PHASES = ("before", "after")

_SCHEMA = """
CREATE TABLE IF NOT EXISTS meter_readings (
    reading_id INTEGER PRIMARY KEY AUTOINCREMENT,
    time_utc TEXT NOT NULL,
    kind TEXT NOT NULL CHECK (kind IN ('ev_lux', 'grey_cdm2')),
    value REAL,
    status TEXT NOT NULL DEFAULT 'ok',
    phase TEXT CHECK (phase IS NULL OR phase IN ('before', 'after')),
    bracket_no INTEGER,
    session TEXT,
    meter TEXT NOT NULL DEFAULT '',
    port TEXT NOT NULL DEFAULT '',
    source TEXT NOT NULL DEFAULT 'serial',
    raw TEXT NOT NULL DEFAULT '',
    note TEXT NOT NULL DEFAULT ''
);
CREATE INDEX IF NOT EXISTS meter_readings_time ON meter_readings(time_utc);
"""


class MeterCsvError(ValueError):
    """A hand-typed readings CSV has bad lines (all of them are named)."""


@dataclass(frozen=True)
class MeterRecord:
    """One stored meter reading.

    Attributes
    ----------
    time : datetime
        When the reading was taken, tz-aware UTC.
    kind : str
        ``"ev_lux"`` (illuminance [lux]) or ``"grey_cdm2"`` (luminance [cd/m²]).
    value : float or None
        The reading [lux] or [cd/m²]; ``None`` when the meter gave no valid number.
    phase : str or None
        ``"before"``, ``"after"`` or ``None`` (interval logging).
    status : str
        ``"ok"`` or the meter's status (``"over_range"``, ``"error"``...).
    note, bracket_no, session, meter, port, source, raw
        Provenance: free text, bracket counter of the logging session, session
        start time, driver name, serial port, ``"serial"`` or ``"csv:<file>"``,
        the raw reply.
    reading_id : int or None
        Row id once stored.
    """

    time: datetime
    kind: str
    value: float | None
    phase: str | None = None
    status: str = "ok"
    note: str = ""
    bracket_no: int | None = None
    session: str | None = None
    meter: str = ""
    port: str = ""
    source: str = "serial"
    raw: str = ""
    reading_id: int | None = None

    @property
    def ok(self) -> bool:
        """True when the record holds a valid number with status ``"ok"``."""
        return self.status == "ok" and self.value is not None


# ---------------------------------------------------------------------------
# storage


def open_readings_db(project: str | os.PathLike[str]) -> sqlite3.Connection:
    """Open ``PROJECT/catalog.sqlite`` (WAL mode) and make sure ``meter_readings`` exists.

    Parameters
    ----------
    project : path
        Project folder; it must exist.

    Returns
    -------
    sqlite3.Connection
        Connection in autocommit-per-statement use: :func:`add_reading` commits
        each row.
    """
    folder = Path(project)
    if not folder.is_dir():
        raise FileNotFoundError(f"project folder {folder} does not exist")
    conn = sqlite3.connect(folder / CATALOG_NAME, timeout=30.0)
    conn.execute("PRAGMA journal_mode=WAL")
    conn.execute("PRAGMA synchronous=FULL")
    conn.executescript(_SCHEMA)
    conn.commit()
    return conn


def _utc_text(when: datetime) -> str:
    if when.tzinfo is None or when.utcoffset() is None:
        raise ValueError(f"time {when!r} has no time zone; give UTC or an offset")
    return when.astimezone(timezone.utc).isoformat(timespec="microseconds")


def add_reading(
    conn: sqlite3.Connection, record: MeterRecord, *, skip_duplicate: bool = False
) -> int:
    """Insert ``record`` and commit at once; return its row id (0 if skipped).

    Parameters
    ----------
    conn : sqlite3.Connection
        From :func:`open_readings_db`.
    record : MeterRecord
        The reading; ``value`` must be finite or ``None``.
    skip_duplicate : bool
        Skip a row equal in time, kind, value and phase to one from the same source; all
        CSV files count as one source (``csv:<file name>``), so readings re-imported
        from a renamed or copied file are recognised by their content, not its name.
    """
    if record.kind not in KINDS:
        raise ValueError(f"reading kind must be one of {KINDS}, got {record.kind!r}")
    if record.phase is not None and record.phase not in PHASES:
        raise ValueError(f"reading phase must be one of {PHASES} or None, got {record.phase!r}")
    if record.value is not None and not math.isfinite(record.value):
        raise ValueError(f"reading value {record.value} is not finite")
    row = (
        _utc_text(record.time),
        record.kind,
        record.value,
        record.status,
        record.phase,
        record.bracket_no,
        record.session,
        record.meter,
        record.port,
        record.source,
        record.raw,
        record.note,
    )
    with conn:
        if skip_duplicate:
            found = conn.execute(
                "SELECT 1 FROM meter_readings WHERE time_utc = ? AND kind = ? AND value IS ? "
                "AND phase IS ? AND (source = ? OR (? LIKE 'csv:%' AND source LIKE 'csv:%'))",
                (row[0], row[1], row[2], row[4], row[9], row[9]),
            ).fetchone()
            if found:
                return 0
        cursor = conn.execute(
            "INSERT INTO meter_readings (time_utc, kind, value, status, phase, bracket_no, "
            "session, meter, port, source, raw, note) VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
            row,
        )
    return int(cursor.lastrowid)


def load_readings(
    project: str | os.PathLike[str] | sqlite3.Connection, *, kind: str | None = None
) -> list[MeterRecord]:
    """All stored readings (optionally of one ``kind``), oldest first."""
    conn = project if isinstance(project, sqlite3.Connection) else open_readings_db(project)
    try:
        query = (
            "SELECT reading_id, time_utc, kind, value, status, phase, bracket_no, session, "
            "meter, port, source, raw, note FROM meter_readings"
        )
        args: tuple[Any, ...] = ()
        if kind is not None:
            query += " WHERE kind = ?"
            args = (kind,)
        rows = conn.execute(query + " ORDER BY time_utc, reading_id", args).fetchall()
    finally:
        if conn is not project:
            conn.close()
    return [
        MeterRecord(
            time=datetime.fromisoformat(r[1]),
            kind=r[2],
            value=r[3],
            status=r[4],
            phase=r[5],
            bracket_no=r[6],
            session=r[7],
            meter=r[8],
            port=r[9],
            source=r[10],
            raw=r[11],
            note=r[12],
            reading_id=r[0],
        )
        for r in rows
    ]


# ---------------------------------------------------------------------------
# CSV typed by hand


def _parse_time(text: str) -> datetime:
    text = text.strip()
    if text.endswith(("Z", "z")):
        text = text[:-1] + "+00:00"
    when = datetime.fromisoformat(text)
    if when.tzinfo is None:
        raise ValueError(f"time {text!r} has no UTC offset (write e.g. 2026-06-21T12:00:00+02:00)")
    return when.astimezone(timezone.utc)


def parse_readings_csv(path: str | os.PathLike[str]) -> list[MeterRecord]:
    """Read hand-typed readings.

    Parameters
    ----------
    path : path
        CSV with columns ``time, kind, value, phase[, note]``: ISO 8601 time
        with a UTC offset, ``ev_lux`` [lux] or ``grey_cdm2`` [cd/m²], a finite
        value >= 0, ``before``/``after`` (or empty).  An optional header row
        starting with ``time``, blank lines and lines starting with ``#`` are
        skipped.

    Returns
    -------
    list of MeterRecord
        With ``source="csv:<file name>"``.

    Raises
    ------
    MeterCsvError
        Naming every bad line by its line number and problem.
    """
    path = Path(path)
    records: list[MeterRecord] = []
    problems: list[str] = []
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as error:
        raise MeterCsvError(f"{path}: cannot read the readings CSV ({error})") from error
    for line_no, row in enumerate(csv.reader(text.splitlines()), start=1):
        cells = [cell.strip() for cell in row]
        if not cells or all(not c for c in cells) or cells[0].startswith("#"):
            continue
        if line_no == 1 and cells[0].lower() == "time":
            continue
        if len(cells) not in (4, 5):
            problems.append(
                f"line {line_no}: expected 4 or 5 columns (time, kind, value, phase, note), "
                f"found {len(cells)}"
            )
            continue
        time_text, kind, value_text, phase = cells[:4]
        note = cells[4] if len(cells) == 5 else ""
        try:
            when = _parse_time(time_text)
        except ValueError as error:
            problems.append(f"line {line_no}: bad time {time_text!r} ({error})")
            continue
        if kind not in KINDS:
            problems.append(f"line {line_no}: kind {kind!r} is not one of {', '.join(KINDS)}")
            continue
        try:
            value = float(value_text)
        except ValueError:
            problems.append(f"line {line_no}: value {value_text!r} is not a number")
            continue
        if not math.isfinite(value) or value < 0:
            problems.append(f"line {line_no}: value {value_text!r} must be finite and >= 0")
            continue
        phase_value = phase.lower() or None
        if phase_value is not None and phase_value not in PHASES:
            problems.append(f"line {line_no}: phase {phase!r} is not 'before' or 'after'")
            continue
        records.append(
            MeterRecord(
                time=when,
                kind=kind,
                value=value,
                phase=phase_value,
                note=note,
                source=f"csv:{path.name}",
            )
        )
    if problems:
        raise MeterCsvError(
            f"{path}: {len(problems)} bad line(s), nothing imported:\n  " + "\n  ".join(problems)
        )
    return records


def import_readings_csv(
    project: str | os.PathLike[str], path: str | os.PathLike[str]
) -> tuple[int, int]:
    """Import a hand-typed readings CSV into the project catalog.

    Returns
    -------
    added, skipped : int
        Rows added, and rows skipped because the same readings were imported before
        (from this file or any other, renamed or not).
    """
    records = parse_readings_csv(path)
    conn = open_readings_db(project)
    try:
        added = sum(1 for record in records if add_reading(conn, record, skip_duplicate=True))
    finally:
        conn.close()
    return added, len(records) - added


# ---------------------------------------------------------------------------
# logging from serial meters


class _MeterSlot:
    """One meter of the logging session; reopens its port once per read after a loss."""

    def __init__(
        self,
        quantity: str,
        kind: str,
        port: str,
        opts: Mapping[str, Any],
        opener: Callable[..., Any],
    ):
        self.quantity, self.kind, self.port = quantity, kind, port
        self.opts = dict(opts)
        self.opener = opener
        self.meter = opener(kind, port, **self.opts)

    def read(self) -> Reading:
        if self.meter is None:
            self.meter = self.opener(self.kind, self.port, **self.opts)
        try:
            return self.meter.read()
        except MeterError:
            if not self.meter.is_open:  # port lost: reopen at the next read
                self.close()
            raise

    def close(self) -> None:
        if self.meter is not None:
            self.meter.close()
            self.meter = None


def log_readings(
    project: str | os.PathLike[str],
    illuminance_port: str | None = None,
    luminance_port: str | None = None,
    *,
    illuminance_kind: str = "t10a",
    luminance_kind: str = "ls100",
    interval_s: float | None = None,
    count: int | None = None,
    meter_opts: Mapping[str, Mapping[str, Any]] | None = None,
    prompt: Callable[[str], str] = input,
    echo: Callable[[str], None] = print,
    opener: Callable[..., Any] = open_meter,
    sleep: Callable[[float], None] = time.sleep,
) -> list[MeterRecord]:
    """Record meter readings into ``PROJECT/catalog.sqlite`` while the researcher shoots.

    Parameters
    ----------
    project : path
        Project folder.
    illuminance_port, luminance_port : str, optional
        Serial ports of the illuminance meter (Ev at the lens [lux]) and the
        luminance meter (grey card [cd/m²]); at least one.
    illuminance_kind, luminance_kind : str
        Driver names (see :data:`ndfield.capture.meters.METER_DRIVERS`).
    interval_s : float, optional
        Fixed-interval mode: read every ``interval_s`` seconds (phase ``None``).
        Default: interactive mode, Enter before and Enter after each bracket
        (anything typed before Enter is stored as a note; ``q`` stops).
    count : int, optional
        Stop after this many brackets (interactive) or rounds (interval);
        default: until ``q``, end of input or Ctrl-C.
    meter_opts : mapping, optional
        Driver options by meter kind, e.g. ``{"t10a": {"timeout_s": 1.0}}``.
    prompt, echo, opener, sleep : callable
        Keyboard input, output, meter factory and sleep; replaceable in tests.

    Returns
    -------
    list of MeterRecord
        Every record stored (also those whose read failed, with status
        ``"error"`` and ``value=None``), each committed when it was read.
    """
    if illuminance_port is None and luminance_port is None:
        raise ValueError("log_readings needs an illuminance port, a luminance port, or both")
    if interval_s is not None and not interval_s > 0:
        raise ValueError(f"interval_s must be > 0 s, got {interval_s}")
    if count is not None and count < 1:
        raise ValueError(f"count must be >= 1, got {count}")
    opts = meter_opts or {}
    conn = open_readings_db(project)
    slots: list[_MeterSlot] = []
    stored: list[MeterRecord] = []
    session = datetime.now(timezone.utc).isoformat(timespec="seconds")
    try:
        for quantity, kind, port in (
            ("ev_lux", illuminance_kind, illuminance_port),
            ("grey_cdm2", luminance_kind, luminance_port),
        ):
            if port is not None:
                slots.append(_MeterSlot(quantity, kind, port, opts.get(kind, {}), opener))

        def read_all(phase: str | None, bracket_no: int | None, note: str) -> None:
            for slot in slots:
                record = _read_slot(slot, phase, bracket_no, session, note)
                record_id = add_reading(conn, record)
                stored.append(_with_id(record, record_id))
                echo(_describe(record))

        if interval_s is not None:
            _interval_loop(read_all, interval_s, count, sleep)
        else:
            _interactive_loop(read_all, count, prompt)
    finally:
        for slot in slots:
            slot.close()
        conn.close()
    return stored


def _interactive_loop(
    read_all: Callable[[str | None, int | None, str], None],
    count: int | None,
    prompt: Callable[[str], str],
) -> None:
    bracket_no = 1
    while count is None or bracket_no <= count:
        for phase in PHASES:
            try:
                answer = prompt(
                    f"bracket {bracket_no}: Enter = read the meters {phase.upper()} the "
                    "bracket (q = stop) "
                )
            except EOFError:
                return
            if answer.strip().lower() in ("q", "quit", "exit"):
                return
            read_all(phase, bracket_no, answer.strip())
        bracket_no += 1


def _interval_loop(
    read_all: Callable[[str | None, int | None, str], None],
    interval_s: float,
    count: int | None,
    sleep: Callable[[float], None],
) -> None:
    rounds = 0
    next_at = time.monotonic()
    while count is None or rounds < count:
        read_all(None, None, "")
        rounds += 1
        if count is not None and rounds >= count:
            return
        next_at += interval_s
        sleep(max(0.0, next_at - time.monotonic()))


def _read_slot(
    slot: _MeterSlot, phase: str | None, bracket_no: int | None, session: str, note: str
) -> MeterRecord:
    common = {
        "kind": slot.quantity,
        "phase": phase,
        "bracket_no": bracket_no,
        "session": session,
        "meter": slot.kind,
        "port": slot.port,
    }
    try:
        reading = slot.read()
    except MeterError as error:
        message = f"{error}" + (f" | {note}" if note else "")
        return MeterRecord(
            time=datetime.now(timezone.utc), value=None, status="error", note=message, **common
        )
    message = " | ".join(part for part in (reading.message, note) if part)
    return MeterRecord(
        time=reading.time,
        value=reading.value,
        status=reading.status,
        note=message,
        raw=repr(bytes(reading.raw))[2:-1],  # printable: \x02...\x03..\r\n
        **common,
    )


def _with_id(record: MeterRecord, reading_id: int) -> MeterRecord:
    return MeterRecord(**{**record.__dict__, "reading_id": reading_id})


def _describe(record: MeterRecord) -> str:
    unit = "lux" if record.kind == "ev_lux" else "cd/m2"
    where = f"bracket {record.bracket_no} {record.phase}" if record.phase else "reading"
    stamp = record.time.isoformat(timespec="seconds")
    if record.ok:
        return f"{stamp} {where}: {record.kind} = {record.value:g} {unit}"
    return f"{stamp} {where}: {record.kind} {record.status.upper()} ({record.note})"


# ---------------------------------------------------------------------------
# matching to brackets


@dataclass(frozen=True)
class BracketReadings:
    """Meter readings matched to one bracket.

    Attributes
    ----------
    start, end : datetime
        The bracket's first and last exposure times, UTC.
    ev_before_lux, ev_after_lux : float or None
        Mean illuminance read before / after the bracket [lux].
    ev_lux : float or None
        Mean of the before and after means (or the one available) [lux].
    ev_change : float or None
        (after - before) / before, dimensionless; ``None`` without both.
    grey_before_cdm2, grey_after_cdm2, grey_cdm2, grey_change
        The same for the grey-card luminance [cd/m²].
    unstable : bool
        True when ``|ev_change|`` or ``|grey_change|`` exceeds ``max_change`` (or
        a reading rose from 0).
    counts : dict
        Number of readings used, by ``"<kind>_<phase>"``.
    reading_ids : tuple of int
        Ids of the stored readings used.
    """

    start: datetime
    end: datetime
    ev_before_lux: float | None
    ev_after_lux: float | None
    ev_lux: float | None
    ev_change: float | None
    grey_before_cdm2: float | None
    grey_after_cdm2: float | None
    grey_cdm2: float | None
    grey_change: float | None
    unstable: bool
    counts: dict[str, int] = field(default_factory=dict)
    reading_ids: tuple[int, ...] = ()


def _as_span(
    item: datetime | tuple[datetime, datetime], offset: timedelta
) -> tuple[datetime, datetime]:
    start, end = item if isinstance(item, tuple) else (item, item)
    for when in (start, end):
        if not isinstance(when, datetime) or when.tzinfo is None or when.utcoffset() is None:
            raise ValueError(f"capture time {when!r} must be a tz-aware datetime")
    if end < start:
        raise ValueError(f"capture ends ({end}) before it starts ({start})")
    return (start + offset).astimezone(timezone.utc), (end + offset).astimezone(timezone.utc)


def _mean(values: list[float]) -> float | None:
    return sum(values) / len(values) if values else None


def _change(before: float | None, after: float | None) -> float | None:
    if before is None or after is None or before <= 0:
        return None
    return (after - before) / before


def _unstable(before: float | None, after: float | None, max_change: float) -> bool:
    if before is None or after is None:
        return False
    if before <= 0:  # from darkness: any light at all is a change
        return after > before
    return abs(after - before) / before > max_change


def match_readings(
    readings: Iterable[MeterRecord],
    capture_times: Sequence[datetime | tuple[datetime, datetime]],
    *,
    max_gap_s: float = 60.0,
    max_change: float = 0.10,
    clock_offset_s: float = 0.0,
) -> list[BracketReadings]:
    """Pair before/after meter readings with brackets by time.

    A reading counts as *before* a bracket when it was taken at most
    ``max_gap_s`` before the bracket's first exposure and after the previous
    bracket's last exposure; *after* likewise on the other side.  Readings
    labelled ``before`` are never used as *after* readings and vice versa;
    unlabelled (interval) readings may serve both neighbours.  Only readings
    with status ``"ok"`` are used.

    Parameters
    ----------
    readings : iterable of MeterRecord
        E.g. :func:`load_readings`.
    capture_times : sequence of datetime or (datetime, datetime)
        Per bracket, its time or its (first, last) exposure times; tz-aware.
    max_gap_s : float
        Longest time between a reading and its bracket [s].
    max_change : float
        Relative change between before and after that flags a bracket as
        unstable (default 0.10 = 10 %).
    clock_offset_s : float
        Added to the capture times to put the camera clock on UTC [s].

    Returns
    -------
    list of BracketReadings
        One per capture time, in the given order.

    Examples
    --------
    >>> from datetime import datetime, timezone
    >>> t = datetime(2026, 6, 21, 12, 0, tzinfo=timezone.utc)
    >>> rs = [MeterRecord(t - timedelta(seconds=20), "ev_lux", 1000.0, "before"),
    ...       MeterRecord(t + timedelta(seconds=40), "ev_lux", 1200.0, "after")]
    >>> m = match_readings(rs, [(t, t + timedelta(seconds=10))])[0]
    >>> m.ev_lux, round(m.ev_change, 3), m.unstable
    (1100.0, 0.2, True)
    """
    if not max_gap_s > 0:
        raise ValueError(f"max_gap_s must be > 0 s, got {max_gap_s}")
    offset = timedelta(seconds=clock_offset_s)
    spans = [_as_span(item, offset) for item in capture_times]
    usable = sorted((r for r in readings if r.ok and r.kind in KINDS), key=lambda r: r.time)
    gap = timedelta(seconds=max_gap_s)
    order = sorted(range(len(spans)), key=lambda i: spans[i][0])
    results: dict[int, BracketReadings] = {}
    for position, index in enumerate(order):
        start, end = spans[index]
        previous_end = spans[order[position - 1]][1] if position > 0 else None
        next_start = spans[order[position + 1]][0] if position + 1 < len(order) else None
        lo = start - gap if previous_end is None else max(start - gap, previous_end)
        hi = end + gap if next_start is None else min(end + gap, next_start)
        chosen: dict[str, list[MeterRecord]] = {}
        for record in usable:
            if lo <= record.time <= start and record.phase in (None, "before"):
                chosen.setdefault(f"{record.kind}_before", []).append(record)
            elif end <= record.time <= hi and record.phase in (None, "after"):
                chosen.setdefault(f"{record.kind}_after", []).append(record)

        def mean_of(key: str, chosen: dict[str, list[MeterRecord]] = chosen) -> float | None:
            return _mean([float(r.value) for r in chosen.get(key, [])])

        ev_b, ev_a = mean_of("ev_lux_before"), mean_of("ev_lux_after")
        grey_b, grey_a = mean_of("grey_cdm2_before"), mean_of("grey_cdm2_after")
        ev_change, grey_change = _change(ev_b, ev_a), _change(grey_b, grey_a)
        unstable = any(
            _unstable(before, after, max_change)
            for before, after in ((ev_b, ev_a), (grey_b, grey_a))
        )
        results[index] = BracketReadings(
            start=start,
            end=end,
            ev_before_lux=ev_b,
            ev_after_lux=ev_a,
            ev_lux=_mean([v for v in (ev_b, ev_a) if v is not None]),
            ev_change=ev_change,
            grey_before_cdm2=grey_b,
            grey_after_cdm2=grey_a,
            grey_cdm2=_mean([v for v in (grey_b, grey_a) if v is not None]),
            grey_change=grey_change,
            unstable=unstable,
            counts={key: len(value) for key, value in sorted(chosen.items())},
            reading_ids=tuple(
                r.reading_id for group in chosen.values() for r in group if r.reading_id is not None
            ),
        )
    return [results[i] for i in range(len(spans))]
