"""Site files: where the room is, its weather, its camera and its crude model.

A site file is TOML (read with :mod:`tomllib`); ``docs/site.md`` documents
every key and ``docs/examples/site.toml`` is a complete example::

    name = "Example office"
    latitude = 36.10            # [deg] north positive
    longitude = -79.95          # [deg] EAST positive (west is negative)
    time_zone = "America/New_York"
    elevation = 273.0           # [m]
    weather = "greensboro.epw"  # relative to this file
    ground_reflectance = 0.2

    [camera]
    position = [2.0, 1.5, 1.2]  # [m] room coordinates
    heading = 180.0             # [deg east of north]

    [room]                      # see docs/room-model.md
    width = 4.0
    ...

Public objects
--------------
* :class:`Site` - the parsed file
* :class:`SiteError` - a site file that cannot be used (names the file and key)
* :func:`read_site` - read and check a site file
* :func:`site_from_dict` - the same from an already parsed table
"""

from __future__ import annotations

import dataclasses
import datetime as dt
import math
import os
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any
from zoneinfo import ZoneInfo, ZoneInfoNotFoundError

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10: the tomli backport has the same API
    import tomli as tomllib

if TYPE_CHECKING:
    from ndfield.model.inputs.room import RoomModel
    from ndfield.model.inputs.sun import SunPosition
    from ndfield.model.inputs.weather import WeatherData

__all__ = ["Site", "SiteError", "read_site", "site_from_dict", "SITE_KEYS", "CAMERA_KEYS"]

#: Top-level keys of a site file (``camera`` and ``room`` are tables).
SITE_KEYS = (
    "name",
    "latitude",
    "longitude",
    "time_zone",
    "elevation",
    "weather",
    "ground_reflectance",
    "camera",
    "room",
)

#: Keys of the ``[camera]`` table.
CAMERA_KEYS = ("position", "heading")


class SiteError(ValueError):
    """A site file that cannot be used; the message names the file and the key."""


@dataclasses.dataclass(frozen=True)
class Site:
    """A parsed site file.

    Attributes
    ----------
    path : Path or None
        The file read (None for a site built from a dict).
    name : str
        Free-text name.
    latitude_deg : float
        Latitude [deg], north positive.
    longitude_deg : float
        Longitude [deg], east positive.
    time_zone : str
        IANA time-zone name, e.g. ``"America/New_York"``.
    elevation_m : float
        Elevation above sea level [m].
    weather_path : Path or None
        Absolute path of the weather file (resolved relative to the site file).
    ground_reflectance : float
        Reflectance of the outside ground [-].
    camera_position_m : tuple of 3 float or None
        Camera position in room coordinates [m].
    camera_heading_deg : float
        Azimuth the camera faces [deg east of north].
    room_dict : dict or None
        The raw ``[room]`` table, parsed on demand by :meth:`room`.
    """

    path: Path | None
    name: str
    latitude_deg: float
    longitude_deg: float
    time_zone: str
    elevation_m: float = 0.0
    weather_path: Path | None = None
    ground_reflectance: float = 0.2
    camera_position_m: tuple[float, float, float] | None = None
    camera_heading_deg: float = 0.0
    room_dict: dict[str, Any] | None = None

    @property
    def tzinfo(self) -> ZoneInfo:
        """The site's time zone."""
        return ZoneInfo(self.time_zone)

    @property
    def source(self) -> str:
        """The file name used in messages."""
        return str(self.path) if self.path is not None else "<site>"

    def standard_offset(self, year: int) -> dt.timedelta:
        """The zone's standard-time UTC offset in ``year`` (no daylight saving)."""
        from ndfield.model.inputs.sun import standard_offset

        return standard_offset(self.tzinfo, year)

    def localize(self, time: dt.datetime) -> dt.datetime:
        """Attach the site's zone to a naive ``time``; aware times are returned as they are."""
        if time.tzinfo is None:
            return time.replace(tzinfo=self.tzinfo)
        return time

    def weather(self, year: int | None = None) -> WeatherData:
        """Read the site's weather file.

        Parameters
        ----------
        year : int, optional
            Replace the records' years (see :func:`ndfield.model.inputs.weather.read_weather`).

        Raises
        ------
        SiteError
            If the site names no weather file.

        Warns
        -----
        UserWarning
            If the file's standard-time offset differs from the site zone's,
            or its station is more than 2° from the site.
        """
        from ndfield.model.inputs.weather import read_weather

        if self.weather_path is None:
            raise SiteError(f"{self.source}: key 'weather': the site names no weather file")
        data = read_weather(self.weather_path, year)
        ref_year = data.times[0].year if data.times else 2001
        offset_h = self.standard_offset(ref_year).total_seconds() / 3600.0
        if abs(data.meta.utc_offset_h - offset_h) > 1e-6:
            warnings.warn(
                f"{self.source}: weather file {self.weather_path} is in "
                f"UTC{data.meta.utc_offset_h:+g} but time_zone {self.time_zone!r} "
                f"has standard offset UTC{offset_h:+g}",
                stacklevel=2,
            )
        if (
            abs(data.meta.latitude_deg - self.latitude_deg) > 2.0
            or abs(data.meta.longitude_deg - self.longitude_deg) > 2.0
        ):
            warnings.warn(
                f"{self.source}: weather station ({data.meta.latitude_deg:.2f}, "
                f"{data.meta.longitude_deg:.2f}) is more than 2° from the site "
                f"({self.latitude_deg:.2f}, {self.longitude_deg:.2f})",
                stacklevel=2,
            )
        return data

    def sun_position(self, times: Sequence[dt.datetime], refraction: bool = False) -> SunPosition:
        """Sun positions at the site for tz-aware ``times`` (:mod:`ndfield.model.inputs.sun`)."""
        from ndfield.model.inputs.sun import sun_position

        return sun_position(
            times, self.latitude_deg, self.longitude_deg, self.elevation_m, refraction=refraction
        )

    def room(self) -> RoomModel:
        """The crude room model of the ``[room]`` table.

        Raises
        ------
        SiteError
            If the site has no ``[room]`` table.
        """
        if self.room_dict is None:
            raise SiteError(f"{self.source}: no [room] table (see docs/room-model.md)")
        from ndfield.model.inputs.room import RoomModel

        return RoomModel.from_dict(
            self.room_dict, ground_reflectance=self.ground_reflectance, source=self.source
        )


def _error(source: str, key: str, problem: str) -> SiteError:
    return SiteError(f"{source}: key '{key}': {problem}")


def _float(table: Mapping[str, Any], key: str, source: str, low: float, high: float) -> float:
    value = table[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _error(source, key, f"expected a number, got {value!r}")
    number = float(value)
    if not math.isfinite(number) or not low <= number <= high:
        raise _error(source, key, f"expected a number within [{low:g}, {high:g}], got {value!r}")
    return number


def _check_keys(table: Mapping[str, Any], allowed: Sequence[str], source: str, where: str) -> None:
    for key in table:
        if key not in allowed:
            raise _error(
                source, f"{where}{key}", f"unknown key (expected one of {', '.join(allowed)})"
            )


def site_from_dict(table: Mapping[str, Any], path: str | os.PathLike[str] | None = None) -> Site:
    """Build a :class:`Site` from a parsed site table.

    Parameters
    ----------
    table : mapping
        The TOML document as a dict.
    path : path-like, optional
        The file it came from: relative weather paths are resolved against
        its folder (the current folder when None), and messages name it.

    Returns
    -------
    Site

    Raises
    ------
    SiteError
        A missing, unknown or invalid key (the message names the file and key).

    Examples
    --------
    >>> s = site_from_dict({"latitude": 36.1, "longitude": -79.95,
    ...                     "time_zone": "America/New_York"})
    >>> s.latitude_deg, s.ground_reflectance, s.room_dict is None
    (36.1, 0.2, True)
    """
    file_path = Path(path) if path is not None else None
    source = str(file_path) if file_path is not None else "<site>"
    _check_keys(table, SITE_KEYS, source, "")
    for key in ("latitude", "longitude", "time_zone"):
        if key not in table:
            raise _error(source, key, "missing (required)")
    latitude = _float(table, "latitude", source, -90.0, 90.0)
    longitude = _float(table, "longitude", source, -180.0, 180.0)
    zone = _time_zone(table["time_zone"], source)
    elevation = _float(table, "elevation", source, -500.0, 9000.0) if "elevation" in table else 0.0
    ground = (
        _float(table, "ground_reflectance", source, 0.0, 1.0)
        if "ground_reflectance" in table
        else 0.2
    )
    name = table.get("name", file_path.stem if file_path is not None else "site")
    if not isinstance(name, str):
        raise _error(source, "name", f"expected a string, got {name!r}")
    weather_path = None
    if "weather" in table:
        weather_path = _weather_path(table["weather"], file_path, source)
    position, heading = _camera(table.get("camera", {}), source)
    room = None
    if "room" in table:
        room_table = table["room"]
        if not isinstance(room_table, Mapping):
            raise _error(source, "room", f"expected a table [room], got {room_table!r}")
        room = dict(room_table)
    return Site(
        path=file_path,
        name=name,
        latitude_deg=latitude,
        longitude_deg=longitude,
        time_zone=zone,
        elevation_m=elevation,
        weather_path=weather_path,
        ground_reflectance=ground,
        camera_position_m=position,
        camera_heading_deg=heading,
        room_dict=room,
    )


def _time_zone(zone: object, source: str) -> str:
    """The ``time_zone`` key: an IANA name this machine knows."""
    if not isinstance(zone, str):
        raise _error(source, "time_zone", f"expected an IANA name string, got {zone!r}")
    try:
        ZoneInfo(zone)
    except (ZoneInfoNotFoundError, ValueError):
        raise _error(
            source, "time_zone", f"unknown IANA time zone {zone!r} (e.g. 'America/New_York')"
        ) from None
    return zone


def _weather_path(weather: object, file_path: Path | None, source: str) -> Path:
    """The ``weather`` key: an existing file, relative to the site file's folder."""
    if not isinstance(weather, str) or not weather:
        raise _error(source, "weather", f"expected a file path string, got {weather!r}")
    base = file_path.parent if file_path is not None else Path.cwd()
    weather_path = (base / weather).resolve()
    if not weather_path.is_file():
        raise _error(source, "weather", f"weather file {weather_path} does not exist")
    return weather_path


def _camera(camera: object, source: str) -> tuple[tuple[float, float, float] | None, float]:
    """The ``[camera]`` table: position [m, room frame] (None if not given), heading [deg]."""
    if not isinstance(camera, Mapping):
        raise _error(source, "camera", f"expected a table [camera], got {camera!r}")
    _check_keys(camera, CAMERA_KEYS, source, "camera.")
    position = None
    if "position" in camera:
        value = camera["position"]
        if (
            not isinstance(value, (list, tuple))
            or len(value) != 3
            or any(isinstance(v, bool) or not isinstance(v, (int, float)) for v in value)
            or not all(math.isfinite(float(v)) for v in value)
        ):
            raise _error(source, "camera.position", f"expected [x, y, z] in m, got {value!r}")
        position = (float(value[0]), float(value[1]), float(value[2]))
    heading = 0.0
    if "heading" in camera:
        heading = _float(camera, "heading", source, -360.0, 360.0) % 360.0
    return position, heading


def read_site(path: str | os.PathLike[str]) -> Site:
    """Read and check a site file (TOML).

    Parameters
    ----------
    path : path-like
        The site file.

    Returns
    -------
    Site

    Raises
    ------
    SiteError
        Unreadable file, TOML syntax error, or a missing, unknown or invalid key.
    """
    file_path = Path(path)
    try:
        with open(file_path, "rb") as handle:
            table = tomllib.load(handle)
    except OSError as error:
        raise SiteError(f"{file_path}: cannot read the site file: {error.strerror}") from None
    except tomllib.TOMLDecodeError as error:
        raise SiteError(f"{file_path}: not valid TOML: {error}") from None
    except UnicodeDecodeError as error:
        raise SiteError(f"{file_path}: not UTF-8 text (TOML files are UTF-8): {error}") from None
    return site_from_dict(table, file_path)
