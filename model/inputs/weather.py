"""Hourly weather files: EnergyPlus EPW, TMY3 CSV and TMY2.

All three formats store **hour-ending** records in **local standard time**:
the record labelled hour 13 holds the energy received from 12:00 to 13:00.
The readers time-stamp each record at the middle of its hour (hour 13 →
12:30), with the file's fixed standard-time UTC offset, which is when the sun
position for that record should be computed.  Daylight saving time is never
applied.

Columns returned (per record): global, direct-normal and diffuse-horizontal
irradiance [W/m²] and, where the file has them, global-horizontal,
direct-normal and diffuse-horizontal illuminance [lux].  Missing values
(EPW 9999 / 999999, negative TMY values) are NaN in memory.

Public objects
--------------
* :class:`WeatherMeta` - station, position, time zone and elevation
* :class:`WeatherData` - the hourly records
* :class:`WeatherFormatError` - a malformed or truncated file (names the line and field)
* :func:`read_weather` - read by extension (.epw, .csv, .tm2)
* :func:`read_epw`, :func:`read_tmy3`, :func:`read_tmy2`

References
----------
.. [1] EnergyPlus Auxiliary Programs, "Weather Converter Program" (EPW data
   dictionary), U.S. Department of Energy.
.. [2] Wilcox, S., Marion, W. (2008). Users Manual for TMY3 Data Sets.
   NREL/TP-581-43156. doi:10.2172/928611
.. [3] Marion, W., Urban, K. (1995). User's Manual for TMY2s. NREL/SP-463-7668.
"""

from __future__ import annotations

import csv
import dataclasses
import datetime as dt
import os
import warnings
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "WeatherFormatError",
    "WeatherMeta",
    "WeatherData",
    "read_weather",
    "read_epw",
    "read_tmy3",
    "read_tmy2",
]


class WeatherFormatError(ValueError):
    """A weather file that cannot be read; the message names the file, line and field."""


@dataclasses.dataclass(frozen=True)
class WeatherMeta:
    """What a weather file says about its station.

    Attributes
    ----------
    path : Path
        The file read.
    file_format : {"epw", "tmy3", "tmy2"}
        Its format.
    station : str
        Station name (and identifier where the file has one).
    latitude_deg : float
        Latitude [deg], north positive.
    longitude_deg : float
        Longitude [deg], **east positive**.
    utc_offset_h : float
        Standard-time offset from UTC [h] (e.g. −5 for US Eastern).
    elevation_m : float
        Station elevation [m].
    """

    path: Path
    file_format: str
    station: str
    latitude_deg: float
    longitude_deg: float
    utc_offset_h: float
    elevation_m: float

    @property
    def tzinfo(self) -> dt.timezone:
        """The fixed standard-time zone of the records."""
        return dt.timezone(dt.timedelta(hours=self.utc_offset_h))


@dataclasses.dataclass(frozen=True)
class WeatherData:
    """Hourly weather records.

    Attributes
    ----------
    meta : WeatherMeta
        Station metadata.
    times : tuple of datetime
        Middle of each record's hour, tz-aware (fixed standard-time offset).
    month, day, hour : ndarray of int, shape (N,)
        The file's own labels; ``hour`` is hour-ending, 1 to 24.
    ghi_wm2, dni_wm2, dhi_wm2 : ndarray, shape (N,)
        Global horizontal, direct normal, diffuse horizontal irradiance [W/m²].
    global_lux, direct_normal_lux, diffuse_lux : ndarray or None
        Global horizontal, direct normal, diffuse horizontal illuminance
        [lux]; None where the format has no such column.
    """

    meta: WeatherMeta
    times: tuple[dt.datetime, ...]
    month: NDArray[np.int64]
    day: NDArray[np.int64]
    hour: NDArray[np.int64]
    ghi_wm2: NDArray[np.float64]
    dni_wm2: NDArray[np.float64]
    dhi_wm2: NDArray[np.float64]
    global_lux: NDArray[np.float64] | None = None
    direct_normal_lux: NDArray[np.float64] | None = None
    diffuse_lux: NDArray[np.float64] | None = None

    def __post_init__(self) -> None:
        _check_physical(self)

    def __len__(self) -> int:
        return len(self.times)

    @property
    def day_of_year(self) -> NDArray[np.int64]:
        """Day of the year of each record (1 = 1 January)."""
        return np.array([t.timetuple().tm_yday for t in self.times], dtype=np.int64)

    def record_index(self, time: dt.datetime) -> int:
        """Index of the record whose hour contains ``time``, ignoring the year.

        Parameters
        ----------
        time : datetime
            Tz-aware time; it is converted to the file's standard time, and
            the record with the same month, day and hour-ending label is
            returned (a typical-year file stands for any year).

        Raises
        ------
        ValueError
            For a naive time or a time the file has no record for.
        """
        if time.tzinfo is None or time.utcoffset() is None:
            raise ValueError(f"time {time.isoformat()} has no time zone")
        local = time.astimezone(self.meta.tzinfo)
        hour_ending = local.hour + 1
        hits = np.flatnonzero(
            (self.month == local.month) & (self.day == local.day) & (self.hour == hour_ending)
        )
        if hits.size == 0:
            raise ValueError(
                f"{self.meta.path}: no record for {local.month:02d}-{local.day:02d} "
                f"hour-ending {hour_ending} (standard time {local.isoformat()})"
            )
        return int(hits[0])

    def select(self, index: slice | NDArray[np.intp] | NDArray[np.bool_]) -> WeatherData:
        """A subset of the records."""
        positions = np.arange(len(self))[index]
        fields = {}
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if field.name == "meta":
                fields["meta"] = value
            elif field.name == "times":
                fields["times"] = tuple(value[i] for i in positions)
            else:
                fields[field.name] = None if value is None else value[positions]
        return WeatherData(**fields)


def _fail(path: Path, line: int, field: str, problem: str) -> WeatherFormatError:
    return WeatherFormatError(f"{path}: line {line}, field {field}: {problem}")


def _number(path: Path, line: int, field: str, text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise _fail(path, line, field, f"not a number: {text.strip()!r}") from None
    if not np.isfinite(value):
        raise _fail(path, line, field, f"not a finite number: {text.strip()!r}")
    return value


def _integer(path: Path, line: int, field: str, text: str, low: int, high: int) -> int:
    value = _number(path, line, field, text)
    if value != int(value) or not low <= value <= high:
        raise _fail(path, line, field, f"expected an integer {low}..{high}, got {text.strip()!r}")
    return int(value)


_IRRADIANCE_KEYS = ("ghi", "dni", "dhi")
_ILLUMINANCE_KEYS = ("global_lux", "direct_normal_lux", "diffuse_lux")


@dataclasses.dataclass
class _HourlyRecords:
    """Hour-ending records as read: file line, date, hour and the six values.

    ``columns`` holds each of :data:`_IRRADIANCE_KEYS` and
    :data:`_ILLUMINANCE_KEYS` as read, before missing-value sentinels.
    """

    path: Path
    lines: list[int] = dataclasses.field(default_factory=list)
    years: list[int] = dataclasses.field(default_factory=list)
    months: list[int] = dataclasses.field(default_factory=list)
    days: list[int] = dataclasses.field(default_factory=list)
    hours: list[int] = dataclasses.field(default_factory=list)
    columns: dict[str, list[float]] = dataclasses.field(
        default_factory=lambda: {k: [] for k in _IRRADIANCE_KEYS + _ILLUMINANCE_KEYS}
    )

    def add(
        self, line: int, date: tuple[int, int, int], hour: int, values: dict[str, float]
    ) -> None:
        """One record: its file line, (year, month, day), hour ending 1-24, values."""
        self.lines.append(line)
        for dest, value in zip((self.years, self.months, self.days), date, strict=True):
            dest.append(value)
        self.hours.append(hour)
        for key, column in self.columns.items():
            column.append(values[key])

    def values(self, key: str, sentinel: float | None) -> NDArray[np.float64]:
        """One column with missing values (negative, or at least ``sentinel``) as NaN."""
        return _missing(self.columns[key], sentinel)

    def times(self, tz: dt.tzinfo, year: int | None) -> tuple[dt.datetime, ...]:
        """Mid-hour times of the hour-ending records; checks the hour sequence."""
        times = []
        hours, lines = self.hours, self.lines
        for i, (line, y, m, d, h) in enumerate(
            zip(lines, self.years, self.months, self.days, hours, strict=True)
        ):
            if i and h != hours[i - 1] % 24 + 1:
                raise _fail(
                    self.path,
                    line,
                    "hour",
                    f"hour {h} does not follow hour {hours[i - 1]} of line "
                    f"{lines[i - 1]} (missing or repeated records)",
                )
            try:
                start = dt.datetime(year if year is not None else y, m, d, tzinfo=tz)
            except ValueError as error:
                raise _fail(
                    self.path, line, "day", f"invalid date {m:02d}-{d:02d}: {error}"
                ) from None
            times.append(start + dt.timedelta(hours=h - 1, minutes=30))
        return tuple(times)

    def weather(
        self,
        meta: WeatherMeta,
        times: tuple[dt.datetime, ...],
        irradiance_wm2: dict[str, NDArray[np.float64]],
        lux: dict[str, NDArray[np.float64]],
    ) -> WeatherData:
        """The records as :class:`WeatherData` with the values given (cleaned)."""
        return WeatherData(
            meta=meta,
            times=times,
            month=np.array(self.months, dtype=np.int64),
            day=np.array(self.days, dtype=np.int64),
            hour=np.array(self.hours, dtype=np.int64),
            ghi_wm2=irradiance_wm2["ghi"],
            dni_wm2=irradiance_wm2["dni"],
            dhi_wm2=irradiance_wm2["dhi"],
            **lux,
        )


def _missing(values: list[float], sentinel: float | None) -> NDArray[np.float64]:
    array = np.array(values, dtype=np.float64)
    bad = array < 0 if sentinel is None else (array >= sentinel) | (array < 0)
    return np.where(bad, np.nan, array)


#: Largest hourly irradiance accepted [W/m²]: DNI cannot exceed the extraterrestrial
#: 1412 W/m², and cloud-enhanced hourly GHI stays well below this.
IRRADIANCE_MAX_WM2 = 1500.0
#: Largest hourly illuminance accepted [lux] (the extraterrestrial E_dn is 138 klx).
ILLUMINANCE_MAX_LUX = 200_000.0


def _check_physical(data: WeatherData) -> None:
    """Refuse values no hour at the ground can have (a typing or unit mistake).

    Missing values (NaN) pass; the message names the file, the record and the column.
    """
    columns = [
        ("ghi_wm2", "GHI", IRRADIANCE_MAX_WM2, "W/m2"),
        ("dni_wm2", "DNI", IRRADIANCE_MAX_WM2, "W/m2"),
        ("dhi_wm2", "DHI", IRRADIANCE_MAX_WM2, "W/m2"),
        ("global_lux", "global illuminance", ILLUMINANCE_MAX_LUX, "lux"),
        ("direct_normal_lux", "direct-normal illuminance", ILLUMINANCE_MAX_LUX, "lux"),
        ("diffuse_lux", "diffuse illuminance", ILLUMINANCE_MAX_LUX, "lux"),
    ]
    for attribute, name, limit, unit in columns:
        values = getattr(data, attribute)
        if values is None:
            continue
        above = np.flatnonzero(values > limit)
        if above.size:
            k = int(above[0])
            raise WeatherFormatError(
                f"{data.meta.path}: record {data.times[k].isoformat()} "
                f"({data.month[k]:02d}-{data.day[k]:02d} hour {data.hour[k]}): {name} "
                f"{values[k]:g} {unit} is above {limit:g} {unit}, more than any hour at the "
                "ground has (a unit or typing mistake?)"
            )


def _same_width(path: Path, line: int, row: list[str], expected: int, what: str) -> None:
    """Every record of a file has the same number of fields (a lost comma shifts columns)."""
    if len(row) != expected:
        raise _fail(
            path, line, f"{len(row) + 1}", f"record has {len(row)} fields, {what} {expected}"
        )


# EPW data dictionary: 0-based field index and name of the columns read.
_EPW_FIELDS = {
    "year": 0,
    "month": 1,
    "day": 2,
    "hour": 3,
    "ghi": 13,
    "dni": 14,
    "dhi": 15,
    "global_lux": 16,
    "direct_normal_lux": 17,
    "diffuse_lux": 18,
}


def read_epw(path: str | os.PathLike[str], year: int | None = None) -> WeatherData:
    """Read an EnergyPlus weather file (.epw).

    Parameters
    ----------
    path : path-like
        The file.
    year : int, optional
        Replace each record's year with this one (typical-year files mix the
        years of their source months); default keeps the file's years.

    Returns
    -------
    WeatherData
        Records time-stamped at the middle of their hour in local standard
        time (hour-ending label 13 → 12:30).

    Raises
    ------
    WeatherFormatError
        Malformed header or record, or fewer records than its DATA PERIODS.
    """
    path = Path(path)
    with open(path, newline="", encoding="latin-1") as handle:
        rows = list(csv.reader(handle))
    if len(rows) < 9:
        raise _fail(path, len(rows) + 1, "header", "an EPW file has 8 header lines and data")
    location = rows[0]
    if not location or location[0].strip().upper() != "LOCATION" or len(location) < 10:
        raise _fail(
            path,
            1,
            "LOCATION",
            "expected 'LOCATION,city,state,country,source,"
            "WMO,latitude,longitude,time zone,elevation'",
        )
    names = ("latitude", "longitude", "time zone", "elevation")
    lat, lon, tz_h, elev = (
        _number(path, 1, f"LOCATION {name}", text)
        for name, text in zip(names, location[6:10], strict=True)
    )
    expected = _epw_expected_records(path, rows)
    records = _epw_records(path, rows)
    epw_tz = dt.timezone(dt.timedelta(hours=tz_h))
    times = records.times(epw_tz, year)
    if expected is not None and len(records.lines) != expected:
        last = records.lines[-1] if records.lines else 8
        raise _fail(
            path,
            last,
            "DATA PERIODS",
            f"file has {len(records.lines)} records but its DATA "
            f"PERIODS line declares {expected} (truncated file?)",
        )
    meta = WeatherMeta(
        path=path,
        file_format="epw",
        station=f"{location[1].strip()} {location[5].strip()}".strip(),
        latitude_deg=lat,
        longitude_deg=lon,
        utc_offset_h=tz_h,
        elevation_m=elev,
    )
    return records.weather(
        meta,
        times,
        {k: records.values(k, 9999.0) for k in _IRRADIANCE_KEYS},
        {k: records.values(k, 999900.0) for k in _ILLUMINANCE_KEYS},
    )


def _epw_records(path: Path, rows: list[list[str]]) -> _HourlyRecords:
    """The data records after the 8 header lines."""
    records = _HourlyRecords(path)
    for row_index, row in enumerate(rows[8:], start=9):
        if not row or (len(row) == 1 and not row[0].strip()):
            continue
        if len(row) < 19:
            raise _fail(
                path,
                row_index,
                f"{len(row) + 1}",
                f"record has {len(row)} fields, an EPW record has 35 (at least 19 are needed)",
            )
        _same_width(path, row_index, row, len(rows[8]), "the first record has")
        date = (
            _integer(path, row_index, "1 (year)", row[0], 1, 9999),
            _integer(path, row_index, "2 (month)", row[1], 1, 12),
            _integer(path, row_index, "3 (day)", row[2], 1, 31),
        )
        hour = _integer(path, row_index, "4 (hour)", row[3], 1, 24)
        values = {
            key: _number(path, row_index, f"{index + 1} ({key})", row[index])
            for key, index in list(_EPW_FIELDS.items())[4:]
        }
        records.add(row_index, date, hour, values)
    return records


def _epw_expected_records(path: Path, rows: list[list[str]]) -> int | None:
    """Record count declared by the DATA PERIODS header line (None if unreadable)."""
    periods = rows[7]
    if not periods or periods[0].strip().upper() != "DATA PERIODS" or len(periods) < 7:
        raise _fail(
            path,
            8,
            "DATA PERIODS",
            "expected 'DATA PERIODS,count,records per hour,name,start weekday,start date,end date'",
        )
    per_hour = _integer(path, 8, "DATA PERIODS records per hour", periods[2], 1, 60)
    if per_hour != 1:
        raise _fail(
            path, 8, "DATA PERIODS", f"{per_hour} records per hour: only hourly files are supported"
        )
    count = _integer(path, 8, "DATA PERIODS count", periods[1], 1, 12)
    leap = len(rows[4]) > 1 and rows[4][1].strip().lower() in ("yes", "y")
    total = 0
    for k in range(count):
        try:
            start_text, end_text = periods[5 + 4 * k], periods[6 + 4 * k]
            start = _month_day(start_text, leap)
            end = _month_day(end_text, leap)
        except (IndexError, ValueError):
            return None
        total += ((end - start).days % (366 if leap else 365) + 1) * 24
    return total


def _month_day(text: str, leap: bool) -> dt.date:
    month, day = (int(part) for part in text.strip().split("/")[:2])
    return dt.date(2000 if leap else 2001, month, day)


def read_tmy3(path: str | os.PathLike[str], year: int | None = None) -> WeatherData:
    """Read a TMY3 CSV file (NSRDB 1991-2005 update).

    Parameters
    ----------
    path : path-like
        The file: a station line, a column-name line, then hourly records
        ``MM/DD/YYYY,HH:MM,...`` with hour-ending times 01:00 to 24:00.
    year : int, optional
        Replace each record's year with this one.

    Returns
    -------
    WeatherData
        Records time-stamped at the middle of their hour in local standard time.

    Raises
    ------
    WeatherFormatError
        Malformed station line, missing column, malformed or missing record.

    Warns
    -----
    UserWarning
        Some TMY3 files (e.g. pvlib's ``723170TYA.CSV``) store illuminance in
        hundreds of lux; when the median stored global efficacy (GHI > 200
        W/m²) is below 10 lm/W, the illuminance columns are multiplied by 100
        (daylight efficacy is 90-130 lm/W).
    """
    path = Path(path)
    with open(path, newline="", encoding="latin-1") as handle:
        rows = list(csv.reader(handle))
    if len(rows) < 3:
        raise _fail(path, len(rows) + 1, "header", "a TMY3 file has 2 header lines and data")
    meta = _tmy3_meta(path, rows[0])
    records = _tmy3_records(path, rows)
    irradiance = {k: records.values(k, None) for k in _IRRADIANCE_KEYS}
    lux = {k: records.values(k, None) for k in _ILLUMINANCE_KEYS}
    lux = _lux_from_hundreds(path, irradiance["ghi"], lux)
    return records.weather(meta, records.times(meta.tzinfo, year), irradiance, lux)


# The TMY3 columns read, by their header names.
_TMY3_COLUMNS = {
    "date": "Date (MM/DD/YYYY)",
    "time": "Time (HH:MM)",
    "ghi": "GHI (W/m^2)",
    "dni": "DNI (W/m^2)",
    "dhi": "DHI (W/m^2)",
    "global_lux": "GH illum (lx)",
    "direct_normal_lux": "DN illum (lx)",
    "diffuse_lux": "DH illum (lx)",
}


def _tmy3_meta(path: Path, station: list[str]) -> WeatherMeta:
    """The station line: 'USAF,name,state,time zone,latitude,longitude,elevation'."""
    if len(station) < 7:
        raise _fail(
            path, 1, "station", "expected 'USAF,name,state,time zone,latitude,longitude,elevation'"
        )
    names = ("time zone", "latitude", "longitude", "elevation")
    tz_h, lat, lon, elev = (
        _number(path, 1, name, text) for name, text in zip(names, station[3:7], strict=True)
    )
    return WeatherMeta(
        path=path,
        file_format="tmy3",
        station=f"{station[1].strip()} {station[0].strip()}".strip(),
        latitude_deg=lat,
        longitude_deg=lon,
        utc_offset_h=tz_h,
        elevation_m=elev,
    )


def _tmy3_records(path: Path, rows: list[list[str]]) -> _HourlyRecords:
    """Every record after the two header lines; a whole year is required."""
    header = [name.strip() for name in rows[1]]
    index = {}
    for key, name in _TMY3_COLUMNS.items():
        if name not in header:
            raise _fail(path, 2, name, "column missing from the header line")
        index[key] = header.index(name)
    records = _HourlyRecords(path)
    for row_index, row in enumerate(rows[2:], start=3):
        if row and not (len(row) == 1 and not row[0].strip()):
            _add_tmy3_record(records, row_index, row, header, index)
    if len(records.lines) not in (8760, 8784):
        last = records.lines[-1] if records.lines else 3
        raise _fail(
            path,
            last,
            "records",
            f"{len(records.lines)} hourly records: a TMY3 file holds one whole year "
            "(8760; truncated?)",
        )
    return records


def _add_tmy3_record(
    records: _HourlyRecords,
    row_index: int,
    row: list[str],
    header: list[str],
    index: dict[str, int],
) -> None:
    """Check and add one record (``row_index`` is its line in the file)."""
    path = records.path
    if len(row) < max(index.values()) + 1:
        raise _fail(
            path,
            row_index,
            f"{len(row) + 1}",
            f"record has {len(row)} fields, the header has {len(header)}",
        )
    _same_width(path, row_index, row, len(header), "the header has")
    date_name, date_text = _TMY3_COLUMNS["date"], row[index["date"]]
    parts = date_text.split("/")
    if len(parts) != 3:
        raise _fail(path, row_index, date_name, f"expected MM/DD/YYYY, got {date_text!r}")
    month = _integer(path, row_index, date_name + " month", parts[0], 1, 12)
    day = _integer(path, row_index, date_name + " day", parts[1], 1, 31)
    year = _integer(path, row_index, date_name + " year", parts[2], 1, 9999)
    hour_text = row[index["time"]].split(":")[0]
    hour = _integer(path, row_index, _TMY3_COLUMNS["time"], hour_text, 1, 24)
    values = {
        key: _number(path, row_index, _TMY3_COLUMNS[key], row[index[key]])
        for key in list(_TMY3_COLUMNS)[2:]
    }
    records.add(row_index, (year, month, day), hour, values)


def _lux_from_hundreds(
    path: Path, ghi_wm2: NDArray[np.float64], lux: dict[str, NDArray[np.float64]]
) -> dict[str, NDArray[np.float64]]:
    """Illuminance columns ×100 when they are stored in hundreds of lux.

    Decided by the median global efficacy of bright hours (GHI > 200 W/m²):
    below 10 lm/W as stored, where daylight is 90-130 lm/W.
    """
    bright = (ghi_wm2 > 200.0) & (lux["global_lux"] > 0.0)
    if np.count_nonzero(bright) < 10:
        return lux
    efficacy = float(np.median(lux["global_lux"][bright] / ghi_wm2[bright]))
    if efficacy >= 10.0:
        return lux
    warnings.warn(
        f"{path}: illuminance columns look like hundreds of lux (median global "
        f"efficacy {efficacy:.2f} lm/W as stored, daylight is 90-130 lm/W); "
        "multiplying them by 100",
        stacklevel=3,
    )
    return {k: v * 100.0 for k, v in lux.items()}


# TMY2 record layout (0-based slices of each data line; the line starts with a blank).
_TMY2_SLICES = {
    "year": (1, 3),
    "month": (3, 5),
    "day": (5, 7),
    "hour": (7, 9),
    "ghi": (17, 21),
    "dni": (23, 27),
    "dhi": (29, 33),
    "global_lux": (35, 39),
    "direct_normal_lux": (41, 45),
    "diffuse_lux": (47, 51),
}


def read_tmy2(path: str | os.PathLike[str], year: int | None = None) -> WeatherData:
    """Read a TMY2 file (.tm2, fixed-width, NSRDB 1961-1990).

    Illuminances are stored in hundreds of lux and returned in lux; two-digit
    years are 19xx.

    Parameters
    ----------
    path : path-like
        The file.
    year : int, optional
        Replace each record's year with this one.

    Returns
    -------
    WeatherData
        Records time-stamped at the middle of their hour in local standard time.
    """
    path = Path(path)
    with open(path, encoding="latin-1") as handle:
        lines_text = handle.read().splitlines()
    if len(lines_text) < 2:
        raise _fail(path, len(lines_text) + 1, "header", "a TMY2 file has a header line and data")
    tokens = lines_text[0].split()
    if len(tokens) < 10:
        raise _fail(path, 1, "header", "expected 'WBAN city state tz N deg min W deg min elev'")
    tz_text, ns, lat_d, lat_m, ew, lon_d, lon_m, elev_text = tokens[-8:]
    if ns not in ("N", "S") or ew not in ("E", "W"):
        raise _fail(path, 1, "header", f"expected N/S and E/W hemispheres, got {ns!r}, {ew!r}")
    lat = _number(path, 1, "latitude", lat_d) + _number(path, 1, "latitude", lat_m) / 60.0
    lon = _number(path, 1, "longitude", lon_d) + _number(path, 1, "longitude", lon_m) / 60.0
    lat = -lat if ns == "S" else lat
    lon = -lon if ew == "W" else lon
    records = _tmy2_records(path, lines_text)
    meta = WeatherMeta(
        path=path,
        file_format="tmy2",
        station=" ".join(tokens[1:-9]) + f" {tokens[0]}",
        latitude_deg=lat,
        longitude_deg=lon,
        utc_offset_h=_number(path, 1, "time zone", tz_text),
        elevation_m=_number(path, 1, "elevation", elev_text),
    )
    return records.weather(
        meta,
        records.times(meta.tzinfo, year),
        {k: records.values(k, None) for k in _IRRADIANCE_KEYS},
        {k: records.values(k, None) * 100.0 for k in _ILLUMINANCE_KEYS},  # hundreds of lux
    )


def _tmy2_records(path: Path, lines_text: list[str]) -> _HourlyRecords:
    """The fixed-width records after the header line."""
    records = _HourlyRecords(path)
    for row_index, text in enumerate(lines_text[1:], start=2):
        if not text.strip():
            continue
        if len(text) < 51:
            raise _fail(
                path,
                row_index,
                "columns",
                f"record has {len(text)} characters, a TMY2 record has 142",
            )
        fields = {k: text[a:b] for k, (a, b) in _TMY2_SLICES.items()}
        date = (
            1900 + _integer(path, row_index, "year", fields["year"], 0, 99),
            _integer(path, row_index, "month", fields["month"], 1, 12),
            _integer(path, row_index, "day", fields["day"], 1, 31),
        )
        hour = _integer(path, row_index, "hour", fields["hour"], 1, 24)
        values = {key: _number(path, row_index, key, fields[key]) for key in list(_TMY2_SLICES)[4:]}
        records.add(row_index, date, hour, values)
    return records


def read_weather(path: str | os.PathLike[str], year: int | None = None) -> WeatherData:
    """Read a weather file by its extension: ``.epw``, ``.csv`` (TMY3), ``.tm2`` (TMY2).

    Parameters
    ----------
    path : path-like
        The file.
    year : int, optional
        Replace each record's year with this one.

    Returns
    -------
    WeatherData
    """
    suffix = Path(path).suffix.lower()
    if suffix == ".epw":
        return read_epw(path, year)
    if suffix == ".csv":
        return read_tmy3(path, year)
    if suffix in (".tm2", ".tmy2"):
        return read_tmy2(path, year)
    raise WeatherFormatError(
        f"{path}: unknown weather file type {suffix!r} (expected .epw, .csv (TMY3) or .tm2 (TMY2))"
    )
