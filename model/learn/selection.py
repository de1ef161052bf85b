"""Which captured (or rendered) hours to train on.

Three ways, as in Liu (2019, ch. 6):

* a continuous period (``month:3`` — a calendar month; or explicit from/to dates);
* several short periods, e.g. the 9-day set around the March equinox and the
  June and December solstices (``9day``) or the 12-day set that adds September
  (``12day``);
* k-means over (sun altitude, sun azimuth, DNI, DHI) for N samples
  (``kmeans:200``), each variable scaled to [0, 1] over its fixed physical
  range first (the public implementations cluster unscaled values, so W/m²
  swamp degrees), keeping the real hour nearest each centroid.
"""

from __future__ import annotations

from datetime import date, datetime

import numpy as np
from numpy.typing import NDArray

from ndfield.model.inputs.conditions import HourConditions
from ndfield.model.learn.dataset import normalised_conditions
from ndfield.model.learn.preprocess import FeatureRanges

__all__ = ["select_hours", "SHORT_SETS", "SelectionError"]

#: Short training sets as (month, first day, last day) in the site's calendar.
SHORT_SETS: dict[str, tuple[tuple[int, int, int], ...]] = {
    "9day": ((3, 19, 21), (6, 20, 22), (12, 20, 22)),
    "12day": ((3, 19, 21), (6, 20, 22), (9, 22, 24), (12, 20, 22)),
    "4day": ((3, 20, 20), (6, 21, 21), (9, 23, 23), (12, 21, 21)),
}


class SelectionError(ValueError):
    """A training-set specification that cannot be satisfied."""


def select_hours(
    conditions: HourConditions,
    spec: str | None = None,
    *,
    start: date | datetime | None = None,
    end: date | datetime | None = None,
    seed: int = 0,
) -> NDArray[np.int64]:
    """Indices of the hours to train on.

    Parameters
    ----------
    conditions : HourConditions
        Candidate hours (tz-aware times; the local calendar of each time is used).
    spec : str, optional
        ``"month:M"``, ``"9day"``, ``"12day"``, ``"4day"`` or ``"kmeans:N"``.
        Without a spec, ``start``/``end`` (inclusive dates) select a period;
        without either, all hours.
    seed : int
        Seed of k-means.
    """
    local_dates = np.array([t.date() for t in conditions.times])
    if spec is None:
        mask = np.ones(len(local_dates), dtype=bool)
        if start is not None:
            mask &= local_dates >= _as_date(start)
        if end is not None:
            mask &= local_dates <= _as_date(end)
        return _nonempty(np.flatnonzero(mask), f"period {start} to {end}")
    name, _, arg = spec.partition(":")
    if name == "month":
        month = _int_arg(spec, arg, 1, 12)
        months = np.array([d.month for d in local_dates])
        return _nonempty(np.flatnonzero(months == month), spec)
    if name in SHORT_SETS:
        mask = np.zeros(len(local_dates), dtype=bool)
        for month, first, last in SHORT_SETS[name]:
            mask |= np.array([d.month == month and first <= d.day <= last for d in local_dates])
        return _nonempty(np.flatnonzero(mask), spec)
    if name == "kmeans":
        count = _int_arg(spec, arg, 1, len(local_dates))
        return _kmeans_hours(conditions, count, seed)
    raise SelectionError(f"unknown training-set specification {spec!r}")


def _kmeans_hours(conditions: HourConditions, count: int, seed: int) -> NDArray[np.int64]:
    from sklearn.cluster import KMeans

    points = normalised_conditions(conditions, FeatureRanges()).astype(np.float64)
    kmeans = KMeans(n_clusters=count, n_init=10, random_state=seed).fit(points)
    chosen: list[int] = []
    taken = np.zeros(len(points), dtype=bool)
    for centre in kmeans.cluster_centers_:
        distance = ((points - centre) ** 2).sum(axis=1)
        distance[taken] = np.inf  # each centroid keeps a different real hour
        best = int(np.argmin(distance))
        taken[best] = True
        chosen.append(best)
    return np.array(sorted(chosen), dtype=np.int64)


def _as_date(value: date | datetime) -> date:
    return value.date() if isinstance(value, datetime) else value


def _int_arg(spec: str, arg: str, low: int, high: int) -> int:
    try:
        value = int(arg)
    except ValueError:
        raise SelectionError(f"{spec!r}: expected an integer after ':'") from None
    if not low <= value <= high:
        raise SelectionError(f"{spec!r}: {value} is outside {low}..{high}")
    return value


def _nonempty(index: NDArray[np.int64], what: str) -> NDArray[np.int64]:
    if index.size == 0:
        raise SelectionError(f"no hours in {what}")
    return index
