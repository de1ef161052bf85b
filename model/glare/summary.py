"""Annual glare summaries per view: class shares, glare autonomy, an EN 17037-style rating.

The summaries are computed from a :class:`~ndfield.model.glare.annual.GlareTable`
(DGP per daylight hour and view) and an occupancy schedule.

Definitions
-----------
* **Occupancy schedule.**  An hour is occupied when its mid-hour time, in the
  schedule's local time, falls on one of the schedule's weekdays and within
  ``[start_hour, end_hour)``.  Default: Monday to Friday, 8:00-18:00, which
  with mid-hour records (8:30 ... 17:30) is 10 hours a day.  Local time is the
  site's IANA zone when one is given (wall-clock time, daylight saving
  included), else the UTC offset the times carry (standard time for weather
  hours).
* **Hours counted.**  Only hours in the table count, i.e. the daylight hours
  of the prediction store.  Occupied night hours have no daylight glare; they
  are left out of the denominators, so shares are of occupied *daylight*
  hours (conservative: a lower autonomy than counting dark hours as free).
* **Class shares.**  The share of hours in each DGP class (imperceptible
  ≤ 0.35 < perceptible ≤ 0.40 < disturbing ≤ 0.45 < intolerable).
* **Glare autonomy** (Jakubiec & Reinhart 2012 [1]_, as annual glare tools
  such as Honeybee/Pollination compute it): the share of occupied hours in
  which a view is free of glare, DGP < 0.40 (the threshold is a parameter).
* **EN 17037-style rating** ([2]_): the DGP level exceeded in no more than 5 %
  of the occupied hours, i.e. the smallest value d with
  ``#(DGP > d) ≤ 0.05 · n``, which is the ``⌈0.95 n⌉``-th smallest DGP.  Rated
  "high" if d ≤ 0.35, "medium" if d ≤ 0.40, "minimum" if d ≤ 0.45, else
  "not met".  The standard asks for the assessment at the occupants'
  positions with the shading in use; this rating applies its criterion to the
  views and hours given, hence "style".

Undefined values (no occupied hour in the table) are NaN in memory and an
empty field in the CSV; nothing non-finite is written.

Public objects
--------------
* :class:`OccupancySchedule`, :func:`parse_schedule`
* :class:`ViewSummary`, :func:`summarize_views`
* :func:`dgp_exceeded_5pct`, :func:`en17037_rating`, :func:`glare_autonomy`
* :func:`write_summary_csv`

References
----------
.. [1] J. A. Jakubiec, C. F. Reinhart, "The 'adaptive zone' - A concept for
   assessing discomfort glare throughout daylit spaces", Lighting Research &
   Technology 44 (2012) 149-170, doi:10.1177/1477153511420097.
.. [2] CEN, EN 17037:2018+A1:2021 "Daylight in buildings", section 5.6 and
   annex A (protection from glare: DGP exceeded in no more than 5 % of the
   usage time: 0.45 minimum, 0.40 medium, 0.35 high).
"""

from __future__ import annotations

import csv
import dataclasses
import math
import os
import re
from collections.abc import Sequence
from datetime import datetime
from pathlib import Path
from zoneinfo import ZoneInfo

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ndfield.io.atomic import atomic_path
from ndfield.model.glare.annual import GlareTable
from ndfield.model.glare.dgp import DGP_CLASS_LIMITS

__all__ = [
    "CLASS_NAMES",
    "OccupancySchedule",
    "parse_schedule",
    "ViewSummary",
    "summarize_views",
    "class_shares",
    "glare_autonomy",
    "dgp_exceeded_5pct",
    "en17037_rating",
    "write_summary_csv",
    "SUMMARY_COLUMNS",
]

#: DGP classes in increasing order.
CLASS_NAMES = ("imperceptible", "perceptible", "disturbing", "intolerable")
_DAY_NAMES = ("mon", "tue", "wed", "thu", "fri", "sat", "sun")


@dataclasses.dataclass(frozen=True)
class OccupancySchedule:
    """Occupied hours: weekdays and a daily time window in local time.

    Attributes
    ----------
    start_hour, end_hour : float
        Daily window ``[start_hour, end_hour)`` [h of local time], 0-24.
    days : tuple of int
        Occupied weekdays, 0 = Monday ... 6 = Sunday.
    time_zone : str, optional
        IANA zone whose wall-clock time the window refers to; default the
        offset each time carries.
    """

    start_hour: float = 8.0
    end_hour: float = 18.0
    days: tuple[int, ...] = (0, 1, 2, 3, 4)
    time_zone: str | None = None

    def __post_init__(self) -> None:
        if not 0.0 <= self.start_hour < self.end_hour <= 24.0:
            raise ValueError(
                f"schedule hours must satisfy 0 <= start < end <= 24, "
                f"got {self.start_hour}-{self.end_hour}"
            )
        if not self.days or any(d not in range(7) for d in self.days):
            raise ValueError(f"schedule days must be 0 (Monday) to 6 (Sunday), got {self.days}")
        if self.time_zone is not None:
            ZoneInfo(self.time_zone)  # raises for an unknown zone

    def occupied(self, times: Sequence[datetime]) -> NDArray[np.bool_]:
        """True for each tz-aware time that falls in the schedule."""
        zone = ZoneInfo(self.time_zone) if self.time_zone else None
        out = np.zeros(len(times), dtype=bool)
        for i, time in enumerate(times):
            if time.tzinfo is None:
                raise ValueError(f"time {time.isoformat()} has no UTC offset")
            local = time.astimezone(zone) if zone is not None else time
            clock = local.hour + local.minute / 60.0 + local.second / 3600.0
            out[i] = local.weekday() in self.days and self.start_hour <= clock < self.end_hour
        return out

    def describe(self) -> str:
        """E.g. ``"mon-fri 08:00-18:00"``."""
        days = sorted(self.days)
        if days == list(range(days[0], days[-1] + 1)) and len(days) > 1:
            day_text = f"{_DAY_NAMES[days[0]]}-{_DAY_NAMES[days[-1]]}"
        else:
            day_text = ",".join(_DAY_NAMES[d] for d in days)

        def clock(h: float) -> str:
            return f"{int(h):02d}:{int(round((h - int(h)) * 60)):02d}"

        zone = f" ({self.time_zone})" if self.time_zone else ""
        return f"{day_text} {clock(self.start_hour)}-{clock(self.end_hour)}{zone}"


def _parse_clock(text: str) -> float:
    match = re.fullmatch(r"(\d{1,2})(?::(\d{2}))?", text.strip())
    if not match:
        raise ValueError(f"{text!r} is not a time of day (H, HH or HH:MM)")
    value = int(match.group(1)) + int(match.group(2) or 0) / 60.0
    if value > 24:
        raise ValueError(f"{text!r} is after 24:00")
    return value


def parse_schedule(text: str, time_zone: str | None = None) -> OccupancySchedule:
    """Parse ``"DAYS START-END"``, e.g. ``"mon-fri 8-18"``, ``"weekdays 8:00-17:30"``.

    DAYS is ``weekdays``, ``all`` (or ``daily``), ``weekend``, a range
    ``mon-fri`` or a list ``mon,wed,fri``; it may be left out (weekdays).

    >>> parse_schedule("mon-sat 7:30-19").describe()
    'mon-sat 07:30-19:00'
    """
    words = text.strip().lower().split()
    if len(words) == 1:
        words = ["weekdays"] + words
    if len(words) != 2:
        raise ValueError(f"schedule {text!r}: expected 'DAYS START-END', e.g. 'mon-fri 8-18'")
    day_text, window = words
    named = {"weekdays": (0, 1, 2, 3, 4), "all": tuple(range(7)), "daily": tuple(range(7))}
    named["weekend"] = (5, 6)
    if day_text in named:
        days = named[day_text]
    else:
        picked: list[int] = []
        for part in day_text.split(","):
            ends = part.split("-")
            try:
                idx = [_DAY_NAMES.index(e[:3]) for e in ends]
            except ValueError:
                raise ValueError(f"schedule {text!r}: unknown day in {part!r}") from None
            if len(idx) == 1:
                picked.append(idx[0])
            elif len(idx) == 2:
                a, b = idx
                picked.extend(range(a, b + 1) if a <= b else [*range(a, 7), *range(0, b + 1)])
            else:
                raise ValueError(f"schedule {text!r}: bad day range {part!r}")
        days = tuple(sorted(set(picked)))
    try:
        start_text, end_text = window.split("-")
        start, end = _parse_clock(start_text), _parse_clock(end_text)
    except ValueError as error:
        raise ValueError(f"schedule {text!r}: {error}") from None
    return OccupancySchedule(start, end, days, time_zone)


def class_shares(dgp: ArrayLike, axis: int = 0) -> NDArray[np.float64]:
    """Share of values in each DGP class along ``axis``; the class axis comes last.

    >>> class_shares([0.2, 0.38, 0.5, 0.6]).tolist()
    [0.25, 0.25, 0.0, 0.5]
    """
    values = np.asarray(dgp, dtype=np.float64)
    idx = np.searchsorted(np.asarray(DGP_CLASS_LIMITS), values, "left")
    n = values.shape[axis]
    counts = np.stack([(idx == k).sum(axis=axis) for k in range(4)], axis=-1)
    if n == 0:
        return np.full(counts.shape, np.nan)
    return counts / n


def glare_autonomy(dgp: ArrayLike, threshold: float = 0.40) -> float:
    """Share of hours with DGP below ``threshold`` (NaN for no hours) [-].

    >>> glare_autonomy([0.2, 0.3, 0.41, 0.5])
    0.5
    """
    values = np.asarray(dgp, dtype=np.float64).ravel()
    if values.size == 0:
        return math.nan
    return float(np.mean(values < threshold))


def dgp_exceeded_5pct(dgp: ArrayLike, share: float = 0.05) -> float:
    """The DGP level exceeded in no more than ``share`` of the hours (NaN for no hours).

    The smallest value d of the series with ``#(DGP > d) ≤ share · n``: the
    ``⌈(1 − share) n⌉``-th smallest value.

    >>> dgp_exceeded_5pct(np.r_[np.full(95, 0.30), np.full(5, 0.50)])
    0.3
    >>> dgp_exceeded_5pct(np.r_[np.full(94, 0.30), np.full(6, 0.50)])
    0.5
    """
    values = np.sort(np.asarray(dgp, dtype=np.float64).ravel())
    n = values.size
    if n == 0:
        return math.nan
    k = max(1, math.ceil((1.0 - share) * n - 1e-9))
    return float(values[k - 1])


def en17037_rating(level: float) -> str:
    """Rating of the DGP level exceeded in 5 % of the hours: high, medium, minimum, not met.

    >>> [en17037_rating(x) for x in (0.30, 0.40, 0.44, 0.46)]
    ['high', 'medium', 'minimum', 'not met']
    """
    if not math.isfinite(level):
        return "n/a"
    if level <= 0.35:
        return "high"
    if level <= 0.40:
        return "medium"
    if level <= 0.45:
        return "minimum"
    return "not met"


@dataclasses.dataclass(frozen=True)
class ViewSummary:
    """Annual glare summary of one view direction.

    Attributes
    ----------
    view : int
    yaw_deg : float
        View azimuth [deg east of north].
    daylight_hours, occupied_hours : int
        Hours in the table, and those occupied.
    daylight_shares, occupied_shares : tuple of 4 float
        Share of hours per class (imperceptible ... intolerable) [-].
    glare_autonomy : float
        Share of occupied hours with DGP < 0.40 (or the chosen threshold) [-].
    dgp_5pct : float
        DGP exceeded in no more than 5 % of the occupied hours [-].
    rating : str
        EN 17037-style rating of ``dgp_5pct``.
    mean_dgp, max_dgp : float
        Over the daylight hours [-].
    """

    view: int
    yaw_deg: float
    daylight_hours: int
    occupied_hours: int
    daylight_shares: tuple[float, float, float, float]
    occupied_shares: tuple[float, float, float, float]
    glare_autonomy: float
    dgp_5pct: float
    rating: str
    mean_dgp: float
    max_dgp: float


def summarize_views(
    table: GlareTable,
    schedule: OccupancySchedule | None = None,
    *,
    autonomy_threshold: float = 0.40,
) -> list[ViewSummary]:
    """Per-view annual summaries of a glare table under an occupancy schedule.

    Parameters
    ----------
    table : GlareTable
        DGP per daylight hour and view.
    schedule : OccupancySchedule, optional
        Default weekdays 8:00-18:00 in the times' own offsets.
    autonomy_threshold : float
        DGP below which an hour counts as free of glare [-].
    """
    schedule = schedule or OccupancySchedule()
    occ = schedule.occupied(table.times)
    out = []
    for v in range(table.n_views):
        all_dgp = table.dgp[:, v]
        occ_dgp = all_dgp[occ]
        level = dgp_exceeded_5pct(occ_dgp)
        out.append(
            ViewSummary(
                view=v,
                yaw_deg=float(table.yaw_deg[v]),
                daylight_hours=int(all_dgp.size),
                occupied_hours=int(occ_dgp.size),
                daylight_shares=tuple(float(x) for x in class_shares(all_dgp)),
                occupied_shares=tuple(float(x) for x in class_shares(occ_dgp)),
                glare_autonomy=glare_autonomy(occ_dgp, autonomy_threshold),
                dgp_5pct=level,
                rating=en17037_rating(level),
                mean_dgp=float(all_dgp.mean()) if all_dgp.size else math.nan,
                max_dgp=float(all_dgp.max()) if all_dgp.size else math.nan,
            )
        )
    return out


#: Columns of ``glare_summary.csv``.
SUMMARY_COLUMNS = (
    ("view", "yaw_deg", "daylight_hours", "occupied_hours")
    + tuple(f"daylight_{c}" for c in CLASS_NAMES)
    + tuple(f"occupied_{c}" for c in CLASS_NAMES)
    + ("glare_autonomy", "dgp_5pct", "en17037_rating", "mean_dgp", "max_dgp")
)


def _fmt(x: float) -> str:
    return f"{x:.4f}" if math.isfinite(x) else ""


def write_summary_csv(summaries: Sequence[ViewSummary], path: str | os.PathLike[str]) -> Path:
    """Write per-view summaries as CSV (shares as fractions; empty where undefined)."""
    out = Path(path)
    with atomic_path(out) as tmp:
        with open(tmp, "w", newline="") as handle:
            writer = csv.writer(handle)
            writer.writerow(SUMMARY_COLUMNS)
            for s in summaries:
                writer.writerow(
                    [s.view, f"{s.yaw_deg:g}", s.daylight_hours, s.occupied_hours]
                    + [_fmt(x) for x in s.daylight_shares]
                    + [_fmt(x) for x in s.occupied_shares]
                    + [_fmt(s.glare_autonomy), _fmt(s.dgp_5pct), s.rating]
                    + [_fmt(s.mean_dgp), _fmt(s.max_dgp)]
                )
    return out
