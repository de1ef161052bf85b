"""Sun positions for lists of times, and the daylight hours of a period.

Positions come from astral's NOAA solar-position equations
(:func:`astral.sun.zenith_and_azimuth`), evaluated for each tz-aware time;
astral is scalar, and the Python loop takes about 5 µs per time (a year of
8760 hours in about 0.05 s).  Results are unrefracted by default: geometry
(sun patches, sky maps, the Perez model) needs the true direction of the sun,
and Radiance's ``gendaylit`` uses none either.  ``refraction=True`` gives
astral's apparent altitude (+0.01° to +0.6° near the horizon).

Azimuth is in degrees east of north (:mod:`ndfield.units`); altitude in
degrees above the horizon.  Naive datetimes are refused: a time without a
UTC offset is ambiguous.

Public objects
--------------
* :class:`SunPosition` - altitude and azimuth arrays for N times
* :func:`sun_position` - sun positions for a list of tz-aware times
* :func:`standard_offset` - a zone's UTC offset without daylight saving
* :func:`hourly_times` - the mid-hour times of a date range in a time zone
* :func:`daylight_hours` - the mid-hour times whose sun is above the horizon

References
----------
.. [1] NOAA Global Monitoring Laboratory, Solar Calculation Details
   (Meeus, J., Astronomical Algorithms, 1991), as implemented by astral 3.
"""

from __future__ import annotations

import dataclasses
import datetime as dt
from collections.abc import Iterable, Sequence
from zoneinfo import ZoneInfo

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "SunPosition",
    "sun_position",
    "standard_offset",
    "hourly_times",
    "daylight_hours",
]


@dataclasses.dataclass(frozen=True)
class SunPosition:
    """Sun positions for N times.

    Attributes
    ----------
    times : tuple of datetime
        The tz-aware times.
    altitude_deg : ndarray, shape (N,)
        Altitude above the horizon [deg] (negative below it).
    azimuth_deg : ndarray, shape (N,)
        Azimuth [deg east of north], in [0, 360).
    """

    times: tuple[dt.datetime, ...]
    altitude_deg: NDArray[np.float64]
    azimuth_deg: NDArray[np.float64]

    def __len__(self) -> int:
        return len(self.times)

    @property
    def above_horizon(self) -> NDArray[np.bool_]:
        """True where the sun's centre is strictly above the horizon."""
        return self.altitude_deg > 0.0

    @property
    def day_of_year(self) -> NDArray[np.int64]:
        """Day of the year (1 = 1 January) of each time in its own zone."""
        return np.array([t.timetuple().tm_yday for t in self.times], dtype=np.int64)


def _check_aware(times: Iterable[dt.datetime]) -> tuple[dt.datetime, ...]:
    checked = tuple(times)
    for index, time in enumerate(checked):
        if not isinstance(time, dt.datetime):
            raise TypeError(f"time {index} is not a datetime: {time!r}")
        if time.tzinfo is None or time.utcoffset() is None:
            raise ValueError(
                f"time {index} ({time.isoformat()}) has no time zone; "
                "give tz-aware times (e.g. 2026-03-20T12:00:00-05:00)"
            )
    return checked


def sun_position(
    times: Sequence[dt.datetime] | Iterable[dt.datetime],
    latitude_deg: float,
    longitude_deg: float,
    elevation_m: float = 0.0,
    refraction: bool = False,
) -> SunPosition:
    """Sun altitude and azimuth at each of ``times``.

    Parameters
    ----------
    times : sequence of datetime
        Tz-aware times (any zone; each is converted by astral).
    latitude_deg : float
        Site latitude [deg], north positive, within [-90, 90].  astral limits
        it to ±89.8°.
    longitude_deg : float
        Site longitude [deg], **east positive**, within [-180, 180].
    elevation_m : float
        Site elevation [m]; astral uses it only for the horizon dip of
        sunrise and sunset, not for positions.
    refraction : bool
        Add atmospheric refraction to the altitude (astral's model).  Default
        False: true geometric position.

    Returns
    -------
    SunPosition

    Examples
    --------
    >>> t = dt.datetime(2026, 3, 20, 12, 0, tzinfo=dt.timezone(dt.timedelta(hours=-8)))
    >>> p = sun_position([t], 47.6, -122.3)
    >>> round(float(p.altitude_deg[0]), 1), round(float(p.azimuth_deg[0]), 1)
    (42.4, 174.4)
    """
    from astral import Observer
    from astral.sun import zenith_and_azimuth

    if not -90.0 <= latitude_deg <= 90.0:
        raise ValueError(f"latitude_deg must be within [-90, 90], got {latitude_deg}")
    if not -180.0 <= longitude_deg <= 180.0:
        raise ValueError(f"longitude_deg must be within [-180, 180], got {longitude_deg}")
    checked = _check_aware(times)
    observer = Observer(latitude=latitude_deg, longitude=longitude_deg, elevation=elevation_m)
    altitude = np.empty(len(checked))
    azimuth = np.empty(len(checked))
    for i, time in enumerate(checked):
        zenith, az = zenith_and_azimuth(observer, time, with_refraction=refraction)
        altitude[i] = 90.0 - zenith
        azimuth[i] = az
    return SunPosition(times=checked, altitude_deg=altitude, azimuth_deg=np.mod(azimuth, 360.0))


def standard_offset(time_zone: str | dt.tzinfo, year: int) -> dt.timedelta:
    """Standard-time UTC offset of a zone in ``year`` (daylight saving removed).

    >>> standard_offset("America/New_York", 2026)
    datetime.timedelta(days=-1, seconds=68400)
    """
    zone = ZoneInfo(time_zone) if isinstance(time_zone, str) else time_zone
    reference = dt.datetime(year, 1, 1, 12, tzinfo=zone)
    offset = reference.utcoffset()
    if offset is None:
        raise ValueError(f"time zone {time_zone!r} gives no UTC offset")
    return offset - (reference.dst() or dt.timedelta(0))


def hourly_times(
    start: dt.date, end: dt.date, time_zone: str | dt.tzinfo, minute: int = 30
) -> list[dt.datetime]:
    """Hourly times from ``start`` to ``end`` inclusive, at ``minute`` past each hour.

    Times are generated in **standard time** of the zone (its UTC offset on
    1 January, or the fixed offset of a ``datetime.timezone``), as weather
    files are; each carries that fixed offset, so no hour is skipped or
    repeated at daylight-saving changes.

    Parameters
    ----------
    start, end : date
        First and last day (inclusive).
    time_zone : str or tzinfo
        IANA name (e.g. ``"America/New_York"``) or a tzinfo.
    minute : int
        Minute of each hour, 30 for the middle of hour-ending records.

    Returns
    -------
    list of datetime
        24 tz-aware times per day.

    Examples
    --------
    >>> ts = hourly_times(dt.date(2026, 3, 20), dt.date(2026, 3, 20), "America/New_York")
    >>> len(ts), ts[12].isoformat()
    (24, '2026-03-20T12:30:00-05:00')
    """
    if end < start:
        raise ValueError(f"end {end} is before start {start}")
    if not 0 <= minute < 60:
        raise ValueError(f"minute must be within [0, 60), got {minute}")
    zone = ZoneInfo(time_zone) if isinstance(time_zone, str) else time_zone
    offset = standard_offset(zone, start.year)
    fixed = dt.timezone(offset)
    first = dt.datetime(start.year, start.month, start.day, 0, minute, tzinfo=fixed)
    count = ((end - start).days + 1) * 24
    return [first + dt.timedelta(hours=i) for i in range(count)]


def daylight_hours(
    start: dt.date,
    end: dt.date,
    time_zone: str | dt.tzinfo,
    latitude_deg: float,
    longitude_deg: float,
    elevation_m: float = 0.0,
    min_altitude_deg: float = 0.0,
) -> SunPosition:
    """The mid-hour times of a date range at which the sun is above the horizon.

    Polar night gives an empty result and polar day every hour; a sun exactly
    on the horizon (altitude = ``min_altitude_deg``) is excluded.

    Parameters
    ----------
    start, end : date
        First and last day (inclusive), in the zone's standard time.
    time_zone : str or tzinfo
        IANA name or tzinfo of the site.
    latitude_deg, longitude_deg : float
        Site position [deg], longitude east positive.
    elevation_m : float
        Site elevation [m].
    min_altitude_deg : float
        Keep hours whose unrefracted altitude is above this [deg].

    Returns
    -------
    SunPosition
        Only the daylight hours (possibly none).
    """
    times = hourly_times(start, end, time_zone)
    positions = sun_position(times, latitude_deg, longitude_deg, elevation_m)
    keep = np.flatnonzero(positions.altitude_deg > min_altitude_deg)
    return SunPosition(
        times=tuple(positions.times[i] for i in keep),
        altitude_deg=positions.altitude_deg[keep],
        azimuth_deg=positions.azimuth_deg[keep],
    )
