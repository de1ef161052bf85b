"""Argument parsing shared by the subcommands.

Every numeric option takes its ``type=`` from here: :class:`Number` checks that
the value is a finite number inside physically justified limits, and
``ndfield.cli.build_parser`` appends those limits to the option's ``--help``
line.  A bad value is a usage error (exit status 2) naming the option, never a
traceback deep inside the library.

Limits
------
* direct-normal irradiance 0..1400 W/m²: the extraterrestrial value is 1361 W/m²
  (1412 W/m² at perihelion) and measured DNI at the ground stays below 1100 W/m²;
* diffuse-horizontal irradiance 0..1000 W/m²: the highest diffuse values recorded
  under broken cloud are about 800 W/m²;
* direct-normal illuminance 0..150 000 lux: the extraterrestrial value is about
  133 000 lux (138 000 lux at perihelion);
* view elevations -90..90°, azimuths -360..360°, latitudes -90..90°,
  longitudes -180..180°;
* calendar years 1900..2100, the range over which the sun-position and
  weather-year code is tested;
* f-numbers 0.5..128 (f/0.5 is the limit for a lens in air), meter readings
  0..10⁶ (the LS-100 reads to 999 900 cd/m², the T-10A to 299 900 lux).
"""

from __future__ import annotations

import argparse
import math
import os
from collections.abc import Callable
from datetime import date, datetime
from pathlib import Path
from typing import Any

__all__ = [
    "Number",
    "DNI_MAX_WM2",
    "DHI_MAX_WM2",
    "EDN_MAX_LUX",
    "YEAR_RANGE",
    "dni_wm2",
    "dhi_wm2",
    "edn_lux",
    "pitch_deg",
    "yaw_deg",
    "fisheye_px",
    "positive_int",
    "year",
    "f_number",
    "seed",
    "timeout_s",
    "meter_value",
    "parse_panorama_size",
    "parse_local_time",
    "hour_irradiance",
    "annotate_limits",
    "radiance_view_option",
    "output_folder",
    "output_file",
    "picture_file",
    "png_file",
]

#: Largest accepted direct-normal irradiance [W/m²].
DNI_MAX_WM2 = 1400.0
#: Largest accepted diffuse-horizontal irradiance [W/m²].
DHI_MAX_WM2 = 1000.0
#: Largest accepted direct-normal illuminance [lux].
EDN_MAX_LUX = 150_000.0
#: Accepted calendar years (inclusive).
YEAR_RANGE = (1900, 2100)


class Number:
    """An argparse ``type=``: a finite int or float inside ``[lo, hi]``.

    Parameters
    ----------
    kind : {int, float}
        Python type of the value.
    lo, hi : float, optional
        Inclusive limits, in the option's unit; ``None`` for no limit.
    unit : str
        Unit shown in messages and ``--help`` (e.g. ``"W/m2"``, ``"deg"``).
    lo_open : bool
        Exclude ``lo`` itself (for strictly positive values).
    even : bool
        Accept only even integers.

    >>> Number(float, 0, 90, "deg")("45")
    45.0
    """

    def __init__(
        self,
        kind: type = float,
        lo: float | None = None,
        hi: float | None = None,
        unit: str = "",
        *,
        lo_open: bool = False,
        even: bool = False,
    ) -> None:
        self.kind, self.lo, self.hi, self.unit = kind, lo, hi, unit
        self.lo_open, self.even = lo_open, even
        self.__name__ = "integer" if kind is int else "number"

    def __call__(self, text: str) -> Any:
        try:
            value = self.kind(text)
        except (TypeError, ValueError):
            raise argparse.ArgumentTypeError(
                f"{text!r} is not {'an integer' if self.kind is int else 'a number'}"
            ) from None
        if not math.isfinite(value):
            raise argparse.ArgumentTypeError(f"{text!r}: must be a finite number")
        below = self.lo is not None and (value <= self.lo if self.lo_open else value < self.lo)
        above = self.hi is not None and value > self.hi
        if below or above or (self.even and value % 2):
            raise argparse.ArgumentTypeError(f"{text!r}: must be {self.describe()}")
        return value

    def describe(self) -> str:
        """The accepted values in words, e.g. ``"0 to 1400 W/m2"``."""
        unit = f" {self.unit}" if self.unit else ""
        even = "an even number " if self.even else ""
        lo, hi = self._text(self.lo), self._text(self.hi)
        if self.lo is not None and self.hi is not None and self.lo_open:
            return f"{even}> {lo} and <= {hi}{unit}"
        if self.lo is not None and self.hi is not None:
            return f"{even}{lo} to {hi}{unit}"
        if self.lo is not None:
            return f"{even}{'>' if self.lo_open else '>='} {lo}{unit}"
        if self.hi is not None:
            return f"{even}<= {hi}{unit}"
        return f"a finite {even or 'number'}{unit}".rstrip()

    def _text(self, limit: float | None) -> str:
        if limit is None:
            return ""
        return f"{int(limit)}" if self.kind is int else f"{limit:g}"

    def __repr__(self) -> str:
        return f"Number({self.describe()})"


dni_wm2 = Number(float, 0.0, DNI_MAX_WM2, "W/m2")
dhi_wm2 = Number(float, 0.0, DHI_MAX_WM2, "W/m2")
edn_lux = Number(float, 0.0, EDN_MAX_LUX, "lux")
pitch_deg = Number(float, -90.0, 90.0, "deg")
yaw_deg = Number(float, -360.0, 360.0, "deg")
fisheye_px = Number(int, 8, 8192, "px")
positive_int = Number(int, 1)
year = Number(int, *YEAR_RANGE)
#: Lens apertures: f/0.5 is the theoretical limit in air, f/128 the smallest stops made.
f_number = Number(float, 0.5, 128.0)
seed = Number(int, 0, 2**32 - 1)
timeout_s = Number(float, 0.0, 600.0, "s", lo_open=True)
#: A meter reading: the LS-100 reads to 999 900 cd/m², the T-10A to 299 900 lux.
meter_value = Number(float, 0.0, 1e6)


def radiance_view_option(text: str) -> str:
    """An argparse ``type=`` for Radiance view options (``--view '-vta -vh 180 -vv 180'``).

    Returns the text unchanged once :func:`ndfield.io.radiance_view.parse_view`
    accepts it; anything Radiance would refuse is a usage error naming the word.
    """
    from ndfield.io.radiance_view import parse_view

    try:
        parse_view(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None
    return text.strip()


def output_folder(text: str) -> str:
    """An argparse ``type=`` for a folder to write into (created when missing).

    Refuses a path naming an existing file, and a folder (or the nearest existing
    parent of a new one) the user cannot write in.
    """
    path = Path(text)
    if path.exists() and not path.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} is a file; a folder is wanted here")
    _check_writable(text, path)
    return text


def output_file(text: str) -> str:
    """An argparse ``type=`` for a file to write (its folder is created when missing)."""
    path = Path(text)
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} is a folder; give a file name")
    if path.parent.exists() and not path.parent.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r}: {path.parent} is a file, not a folder")
    _check_writable(text, path.parent)
    return text


def picture_file(text: str) -> str:
    """An argparse ``type=`` for an output picture: :func:`output_file` with a known extension.

    The extension decides the format (``.hdr``/``.pic`` RGBE, ``.exr`` OpenEXR).
    """
    from ndfield.io import image_format

    checked = output_file(text)
    try:
        image_format(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None
    return checked


def png_file(text: str) -> str:
    """An argparse ``type=`` for an output PNG figure."""
    if Path(text).suffix.lower() != ".png":
        raise argparse.ArgumentTypeError(f"{text!r}: the figure is written as PNG; name it .png")
    return output_file(text)


def _check_writable(text: str, folder: Path) -> None:
    existing = folder
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if existing.exists() and not existing.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r}: {existing} is a file, not a folder")
    if existing.exists() and not os.access(existing, os.W_OK | os.X_OK):
        raise argparse.ArgumentTypeError(f"{text!r}: cannot write in {existing} (read-only)")


def annotate_limits(parser: argparse.ArgumentParser) -> None:
    """Append each :class:`Number` option's limits to its ``--help`` text, recursively."""
    for action in parser._actions:  # noqa: SLF001 (argparse has no public walk)
        if isinstance(action.type, Number) and action.help != argparse.SUPPRESS:
            limits = f"[{action.type.describe()}]"
            action.help = f"{action.help} {limits}" if action.help else limits
        if isinstance(action, argparse._SubParsersAction):  # noqa: SLF001
            for sub in action.choices.values():
                annotate_limits(sub)


def parse_panorama_size(text: str) -> tuple[int, int]:
    """``"128x64"`` -> (128, 64), checking the 2:1 equirectangular shape.

    Raises
    ------
    ndfield.cli.CliError
        For text that is not ``WIDTHxHEIGHT``, not 2:1, or larger than 16384 px.
    """
    from ndfield.cli import CliError

    try:
        width_text, height_text = text.lower().split("x")
        width, height = int(width_text), int(height_text)
    except ValueError:
        raise CliError(f"--size {text!r}: expected WIDTHxHEIGHT, e.g. 128x64") from None
    if height < 2 or width != 2 * height:
        raise CliError(f"--size {text!r}: a panorama needs width = 2 x height")
    if width > 16384:
        raise CliError(f"--size {text!r}: at most 16384x8192 px")
    return width, height


def parse_date_range(args: argparse.Namespace) -> tuple[date | None, date | None]:
    """``--from``/``--to`` (``args.start``, ``args.end``) as dates; None where not given.

    A malformed date, or a start after the end, is a :class:`~ndfield.cli.CliError`.
    """
    from ndfield.cli import CliError

    try:
        start = date.fromisoformat(args.start) if args.start else None
        end = date.fromisoformat(args.end) if args.end else None
    except ValueError as error:
        raise CliError(f"--from/--to: {error}") from None
    if start and end and start > end:
        raise CliError(f"--from {start} is after --to {end}: no hours in between")
    return start, end


def parse_local_time(text: str, localize: Callable[[datetime], datetime]) -> datetime:
    """An ``--time`` value: ISO 8601, localised by ``localize``, year within :data:`YEAR_RANGE`.

    Raises
    ------
    ndfield.cli.CliError
        For text that is not an ISO 8601 time, or a year outside the accepted range.
    """
    from ndfield.cli import CliError

    try:
        when = localize(datetime.fromisoformat(text))
    except (ValueError, OverflowError):
        raise CliError(f"--time {text!r}: not an ISO 8601 time") from None
    lo, hi = YEAR_RANGE
    if not lo <= when.year <= hi:
        raise CliError(f"--time {text!r}: the year must be {lo} to {hi}")
    return when


def hour_irradiance(
    args: argparse.Namespace, site: Any, time: datetime, hint: str = "give --dni and --dhi"
) -> tuple[float, float, str]:
    """DNI and DHI [W/m²] for ``time``: ``--dni``/``--dhi`` or the site's weather record.

    Returns ``(dni, dhi, source)`` where ``source`` says where the values came from.
    """
    import numpy as np

    from ndfield.cli import CliError
    from ndfield.model.inputs.site import SiteError
    from ndfield.model.inputs.weather import WeatherFormatError

    if (args.dni is None) != (args.dhi is None):
        raise CliError("give both --dni and --dhi, or neither (to use the weather file)")
    source = "command line"
    if args.dni is None:
        try:
            weather = site.weather()
            index = weather.record_index(time)
        except (SiteError, WeatherFormatError, ValueError, OSError) as error:
            raise CliError(str(error)) from None
        dni, dhi = float(weather.dni_wm2[index]), float(weather.dhi_wm2[index])
        if not (np.isfinite(dni) and np.isfinite(dhi)):
            raise CliError(
                f"{weather.meta.path}: record {weather.times[index].isoformat()} has missing "
                f"DNI or DHI; {hint}"
            )
        source = f"{weather.meta.path.name} record {weather.times[index].isoformat()}"
    else:
        dni, dhi = args.dni, args.dhi
    if not (0 <= dni <= DNI_MAX_WM2 and 0 <= dhi <= DHI_MAX_WM2):
        raise CliError(
            f"{source}: DNI {dni:g} and DHI {dhi:g} W/m2 must lie within 0 to "
            f"{DNI_MAX_WM2:g} and 0 to {DHI_MAX_WM2:g} W/m2"
        )
    return dni, dhi, source
