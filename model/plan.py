"""Capture planning: which month to capture, alternative short periods, the hourly schedule.

Liu (2019, ch. 6) found that the sun position matters most for how well a
month of captures predicts the year: months around the equinoxes, whose
daily sun paths spread over much of the sun-path diagram, predict best;
months around the solstices, whose paths stay close together, worst.  The
alternatives are the 9-day set (Mar 19-21, Jun 20-22, Dec 20-22) and the
12-day set that adds Sep 22-24.

Sun-path coverage of a month
----------------------------
The coverage of a month is the share of the *area* of the year's sun-path
band on the sky that the month's sun positions sweep, as in Liu's figure 52.
Sun positions are sampled every ``step_min`` minutes (default 10) with astral
(:mod:`ndfield.model.inputs.sun`); the sky above the horizon is sampled by a
near-uniform (Fibonacci) lattice of directions, so every lattice point stands
for the same solid angle; a point belongs to a period's area when a daylight
sun position of that period lies within ``radius_deg`` (angular distance,
default 3°) of it.  Coverage = (points in the month's area) / (points in the
year's area).  Area is used, not the share of the year's sun *hours* near
the month's positions: the sun dwells near the solstice declinations for
months, so a time-weighted share would favour May-August, while the spread
of daily paths that makes a month representative (equinox months sweep about
12° of declination, solstice months under 2°) is what the area measures.
Angular distance avoids the distortion of (altitude, azimuth) degrees near
the zenith.  Months are ranked by coverage.

Schedule
--------
Captures are planned hourly at the mid-hour times of the weather records
(hh:30 standard time, as :func:`ndfield.model.inputs.sun.daylight_hours` gives them)
whose sun is above the horizon; they are listed in local wall-clock time
(daylight saving included) with the day's sunrise and sunset.

Public objects
--------------
* :class:`MonthCoverage`, :func:`month_coverage`
* :class:`CaptureDay`, :func:`capture_days`
* :class:`CapturePlan`, :func:`plan_captures`
* :func:`format_plan`, :func:`plot_sun_path`
* :data:`SHORT_PERIODS`

References
----------
.. [1] Y. Liu, "Computing Long-term Daylighting Simulations from High Dynamic
   Range Imagery Using Deep Neural Networks", PhD dissertation, University of
   Washington, 2019, ch. 6 (figures 51-52, table 4).
"""

from __future__ import annotations

import calendar
import dataclasses
import datetime as dt
import os
from pathlib import Path
from zoneinfo import ZoneInfo

import numpy as np
from numpy.typing import NDArray

from ndfield.geometry import direction_from_angles
from ndfield.io.atomic import atomic_path
from ndfield.model.inputs.sun import daylight_hours, hourly_times, standard_offset, sun_position

__all__ = [
    "SHORT_PERIODS",
    "MonthCoverage",
    "month_coverage",
    "CaptureDay",
    "capture_days",
    "CapturePlan",
    "plan_captures",
    "format_plan",
    "plot_sun_path",
]

#: The short capture periods of Liu (2019, table 4) as (month, first day, last day).
SHORT_PERIODS: dict[str, tuple[tuple[int, int, int], ...]] = {
    "9-day": ((3, 19, 21), (6, 20, 22), (12, 20, 22)),
    "12-day": ((3, 19, 21), (6, 20, 22), (9, 22, 24), (12, 20, 22)),
}


@dataclasses.dataclass(frozen=True)
class MonthCoverage:
    """Sun-path coverage of one calendar month.

    Attributes
    ----------
    month : int
        1-12.
    coverage : float
        Fraction of the year's daylight sun positions within the radius of the
        month's positions [-].
    daylight_hours : int
        Hourly captures the month allows (mid-hour times with the sun up).
    """

    month: int
    coverage: float
    daylight_hours: int


def _unit_vectors(alt_deg: NDArray[np.float64], az_deg: NDArray[np.float64]) -> NDArray:
    return direction_from_angles(az_deg, alt_deg)


def _sampled_positions(
    year: int, time_zone: str, latitude_deg: float, longitude_deg: float, step_min: int
) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]:
    """Months, altitudes and azimuths of the year's daylight sun every ``step_min`` minutes."""
    if step_min < 1 or 60 % step_min:
        raise ValueError(f"step_min must divide 60, got {step_min}")
    offset = standard_offset(ZoneInfo(time_zone), year)
    first = dt.datetime(year, 1, 1, tzinfo=dt.timezone(offset))
    days = 366 if calendar.isleap(year) else 365
    n = days * 24 * 60 // step_min
    times = [first + dt.timedelta(minutes=step_min * (i + 0.5)) for i in range(n)]
    pos = sun_position(times, latitude_deg, longitude_deg)
    up = pos.altitude_deg > 0.0
    months = np.array([t.month for t in times], dtype=np.int64)
    return months[up], pos.altitude_deg[up], pos.azimuth_deg[up]


def _sky_lattice(n_points: int) -> NDArray[np.float64]:
    """Near-uniform directions on the upper hemisphere (Fibonacci lattice), (n, 3)."""
    i = np.arange(n_points) + 0.5
    z = i / n_points  # uniform in z = sin(altitude): equal solid angle per point
    phi = i * np.pi * (3.0 - np.sqrt(5.0))
    r = np.sqrt(1.0 - z * z)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=-1)


def month_coverage(
    latitude_deg: float,
    longitude_deg: float,
    time_zone: str,
    year: int,
    *,
    radius_deg: float = 3.0,
    step_min: int = 10,
    n_sky_points: int = 40000,
) -> list[MonthCoverage]:
    """Sun-path area coverage of each calendar month, January to December.

    Parameters
    ----------
    latitude_deg, longitude_deg : float
        Site position [deg], longitude east positive.
    time_zone : str
        IANA zone of the site.
    year : int
        Calendar year.
    radius_deg : float
        Angular distance within which a sun position covers a sky point [deg];
        keep it above the spacing of successive samples (15°/h · ``step_min``/60).
    step_min : int
        Sampling step of the sun positions [min].
    n_sky_points : int
        Sky lattice points on the hemisphere (40000: about 0.7° apart).

    Returns
    -------
    list of MonthCoverage
        Twelve entries (coverage 0 for a month without daylight).
    """
    from scipy.spatial import cKDTree

    if not radius_deg > 0:
        raise ValueError(f"radius_deg must be positive, got {radius_deg}")
    months, alt, az = _sampled_positions(year, time_zone, latitude_deg, longitude_deg, step_min)
    if months.size == 0:
        raise ValueError(f"the sun never rises at latitude {latitude_deg} in {year}")
    sun = _unit_vectors(alt, az)
    sky = _sky_lattice(n_sky_points)
    chord = 2.0 * np.sin(np.radians(radius_deg) / 2.0)
    dist, _ = cKDTree(sun).query(sky, k=1, distance_upper_bound=chord)
    in_year = np.isfinite(dist)
    year_points = sky[in_year]
    n_year = int(in_year.sum())
    out = []
    for m in range(1, 13):
        sel = months == m
        hours = len(_month_capture_times(year, m, time_zone, latitude_deg, longitude_deg))
        if not sel.any() or n_year == 0:
            out.append(MonthCoverage(m, 0.0, hours))
            continue
        d_m, _ = cKDTree(sun[sel]).query(year_points, k=1, distance_upper_bound=chord)
        out.append(MonthCoverage(m, float(np.isfinite(d_m).sum() / n_year), hours))
    return out


def _month_capture_times(
    year: int, month: int, time_zone: str, latitude_deg: float, longitude_deg: float
) -> tuple[dt.datetime, ...]:
    last = calendar.monthrange(year, month)[1]
    return daylight_hours(
        dt.date(year, month, 1), dt.date(year, month, last), time_zone, latitude_deg, longitude_deg
    ).times


@dataclasses.dataclass(frozen=True)
class CaptureDay:
    """One day of captures.

    Attributes
    ----------
    date : date
    sunrise, sunset : datetime or None
        Local times (None where the sun does not rise or set that day).
    times : tuple of datetime
        Hourly capture times (mid-hour, sun above the horizon), local time.
    """

    date: dt.date
    sunrise: dt.datetime | None
    sunset: dt.datetime | None
    times: tuple[dt.datetime, ...]


def capture_days(
    days: list[dt.date], latitude_deg: float, longitude_deg: float, time_zone: str
) -> list[CaptureDay]:
    """Sunrise, sunset and hourly capture times of each of ``days`` (local time)."""
    from astral import Observer
    from astral.sun import sunrise, sunset

    zone = ZoneInfo(time_zone)
    observer = Observer(latitude=latitude_deg, longitude=longitude_deg)
    out = []
    for day in days:
        times = hourly_times(day, day, zone)
        pos = sun_position(times, latitude_deg, longitude_deg)
        local = tuple(
            t.astimezone(zone) for t, a in zip(times, pos.altitude_deg, strict=True) if a > 0
        )
        try:
            rise = sunrise(observer, day, tzinfo=zone)
        except ValueError:
            rise = None
        try:
            down = sunset(observer, day, tzinfo=zone)
        except ValueError:
            down = None
        out.append(CaptureDay(day, rise, down, local))
    return out


@dataclasses.dataclass(frozen=True)
class CapturePlan:
    """A capture plan for one site.

    Attributes
    ----------
    latitude_deg, longitude_deg : float
    time_zone : str
    year : int
    months : list of MonthCoverage
        Calendar order.
    ranking : list of int
        Months from the best coverage to the worst.
    month : int
        The month chosen (the best, unless one was asked for).
    schedule : list of CaptureDay
        Every day of the chosen month.
    short_periods : dict of str to list of CaptureDay
        The 9-day and 12-day alternatives.
    radius_deg : float
    """

    latitude_deg: float
    longitude_deg: float
    time_zone: str
    year: int
    months: list[MonthCoverage]
    ranking: list[int]
    month: int
    schedule: list[CaptureDay]
    short_periods: dict[str, list[CaptureDay]]
    radius_deg: float

    @property
    def expected_captures(self) -> int:
        """Hourly captures in the chosen month."""
        return sum(len(d.times) for d in self.schedule)

    def short_period_captures(self, name: str) -> int:
        """Hourly captures of a short period (``"9-day"`` or ``"12-day"``)."""
        return sum(len(d.times) for d in self.short_periods[name])


def plan_captures(
    latitude_deg: float,
    longitude_deg: float,
    time_zone: str,
    year: int | None = None,
    *,
    month: int | None = None,
    radius_deg: float = 3.0,
    step_min: int = 10,
) -> CapturePlan:
    """Rank the months by sun-path coverage and schedule the captures.

    Parameters
    ----------
    latitude_deg, longitude_deg : float
        Site position [deg], longitude east positive.
    time_zone : str
        IANA zone of the site.
    year : int, optional
        Calendar year of the captures (default: this year).
    month : int, optional
        Schedule this month instead of the best-ranked one.
    radius_deg, step_min
        See :func:`month_coverage`.
    """
    ZoneInfo(time_zone)
    year = dt.date.today().year if year is None else int(year)
    months = month_coverage(
        latitude_deg, longitude_deg, time_zone, year, radius_deg=radius_deg, step_min=step_min
    )
    ranking = sorted(range(1, 13), key=lambda m: (-months[m - 1].coverage, m))
    chosen = ranking[0] if month is None else int(month)
    if not 1 <= chosen <= 12:
        raise ValueError(f"month must be 1-12, got {month}")
    last = calendar.monthrange(year, chosen)[1]
    days = [dt.date(year, chosen, d) for d in range(1, last + 1)]
    schedule = capture_days(days, latitude_deg, longitude_deg, time_zone)
    short = {}
    for name, periods in SHORT_PERIODS.items():
        dates = [dt.date(year, m, d) for m, a, b in periods for d in range(a, b + 1)]
        short[name] = capture_days(dates, latitude_deg, longitude_deg, time_zone)
    return CapturePlan(
        latitude_deg=float(latitude_deg),
        longitude_deg=float(longitude_deg),
        time_zone=time_zone,
        year=year,
        months=months,
        ranking=ranking,
        month=chosen,
        schedule=schedule,
        short_periods=short,
        radius_deg=float(radius_deg),
    )


def _clock(time: dt.datetime | None) -> str:
    return time.strftime("%H:%M") if time is not None else "  -  "


def _day_lines(days: list[CaptureDay]) -> list[str]:
    lines = [f"  {'date':<10}  {'sunrise':>7}  {'sunset':>6}  {'n':>2}  capture times (local)"]
    for d in days:
        clock = " ".join(t.strftime("%H:%M") for t in d.times) or "(no daylight)"
        lines.append(
            f"  {d.date.isoformat():<10}  {_clock(d.sunrise):>7}  {_clock(d.sunset):>6}  "
            f"{len(d.times):>2}  {clock}"
        )
    return lines


def format_plan(plan: CapturePlan) -> str:
    """The plan as a plain-text report (month ranking, alternatives, schedule)."""
    name = calendar.month_name
    lines = [
        f"Capture plan for {plan.latitude_deg:.4f}°, {plan.longitude_deg:.4f}° "
        f"({plan.time_zone}), {plan.year}",
        "",
        "Months ranked by sun-path coverage (share of the area of the year's sun-path "
        f"band on the sky swept by the month, positions widened by {plan.radius_deg:g}°):",
        f"  {'rank':>4}  {'month':<10} {'coverage':>8}  {'captures':>8}",
    ]
    for rank, m in enumerate(plan.ranking, start=1):
        mc = plan.months[m - 1]
        lines.append(
            f"  {rank:>4}  {name[m]:<10} {100 * mc.coverage:>7.1f}%  {mc.daylight_hours:>8}"
        )
    lines += [
        "",
        f"Recommended: {name[plan.month]} {plan.year}, hourly from sunrise to sunset: "
        f"{plan.expected_captures} captures over {len(plan.schedule)} days.",
        "Alternatives (Liu 2019):",
    ]
    for key in plan.short_periods:
        periods = SHORT_PERIODS[key]
        text = ", ".join(f"{name[m][:3]} {a}-{b}" for m, a, b in periods)
        lines.append(f"  {key:<7} {text}: {plan.short_period_captures(key)} captures")
    lines += ["", f"Schedule, {name[plan.month]} {plan.year}:"]
    lines += _day_lines(plan.schedule)
    for key, days in plan.short_periods.items():
        lines += ["", f"Schedule, {key} alternative:"]
        lines += _day_lines(days)
    return "\n".join(lines) + "\n"


def plot_sun_path(plan: CapturePlan, path: str | os.PathLike[str], step_min: int = 60) -> Path:
    """Sun-path PNG: the year's daylight positions in grey, the chosen month in colour."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    months, alt, az = _sampled_positions(
        plan.year, plan.time_zone, plan.latitude_deg, plan.longitude_deg, step_min
    )
    fig, (ax, bar) = plt.subplots(
        1, 2, figsize=(10, 4.6), gridspec_kw={"width_ratios": [2.2, 1]}, layout="constrained"
    )
    ax.scatter(az, alt, s=3, c="0.78", label="year (hourly, mid-hour)", linewidths=0)
    sel = months == plan.month
    ax.scatter(az[sel], alt[sel], s=6, c="tab:orange", label=calendar.month_name[plan.month])
    short = [t for d in plan.short_periods["12-day"] for t in d.times]
    if short:
        pos = sun_position(short, plan.latitude_deg, plan.longitude_deg)
        ax.scatter(
            pos.azimuth_deg,
            pos.altitude_deg,
            s=10,
            marker="x",
            c="tab:blue",
            label="12-day set (hourly)",
            linewidths=0.8,
        )
    ax.set_xlim(0, 360)
    ax.set_xticks(range(0, 361, 45))
    ax.set_ylim(0, 90)
    ax.set_xlabel("sun azimuth [deg east of north]")
    ax.set_ylabel("sun altitude [deg]")
    ax.set_title(f"Sun path, {plan.latitude_deg:.2f}°, {plan.longitude_deg:.2f}° ({plan.year})")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize=8, markerscale=2)
    cov = [100 * plan.months[m - 1].coverage for m in range(1, 13)]
    colours = ["tab:orange" if m == plan.month else "0.6" for m in range(1, 13)]
    bar.bar(range(1, 13), cov, color=colours)
    bar.set_xticks(
        range(1, 13), [calendar.month_abbr[m] for m in range(1, 13)], fontsize=8, rotation=45
    )
    bar.set_ylabel("share of the year's sun-path area [%]")
    bar.set_title("Sun-path coverage per month")
    bar.set_ylim(0, 100)
    bar.grid(axis="y", alpha=0.3)
    out = Path(path)
    with atomic_path(out) as tmp:
        fig.savefig(tmp, format="png", dpi=110)
    plt.close(fig)
    return out
