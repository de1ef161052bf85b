"""Tests for model/learn/selection.py."""

from __future__ import annotations

from datetime import date, datetime, timedelta, timezone

import numpy as np
import pytest

from ndfield.model.inputs.conditions import HourConditions
from ndfield.model.learn.selection import SelectionError, select_hours


def _year(step_hours=6):
    zone = timezone(timedelta(hours=-5))
    start = datetime(2026, 1, 1, 0, 30, tzinfo=zone)
    times = [start + timedelta(hours=h) for h in range(0, 8760, step_hours)]
    n = len(times)
    rng = np.random.default_rng(0)
    return HourConditions(
        times,
        rng.uniform(0, 70, n),
        rng.uniform(60, 300, n),
        rng.uniform(0, 900, n),
        rng.uniform(0, 400, n),
    )


def test_month_selects_that_calendar_month():
    hours = _year()
    index = select_hours(hours, "month:3")
    assert {hours.times[i].month for i in index} == {3}
    assert len(index) == 31 * 4


def test_nine_day_set():
    hours = _year()
    index = select_hours(hours, "9day")
    days = {(hours.times[i].month, hours.times[i].day) for i in index}
    assert len(days) == 9 and (6, 21) in days and (12, 22) in days


def test_period_by_dates():
    hours = _year()
    index = select_hours(hours, start=date(2026, 3, 14), end=date(2026, 3, 28))
    assert len(index) == 15 * 4


def test_kmeans_gives_distinct_real_hours():
    hours = _year()
    index = select_hours(hours, "kmeans:50", seed=1)
    assert len(index) == 50 and len(set(index.tolist())) == 50


@pytest.mark.parametrize("spec", ["month:13", "kmeans:x", "fortnight", "month:"])
def test_bad_specs_are_clear_errors(spec):
    with pytest.raises(SelectionError):
        select_hours(_year(), spec)
