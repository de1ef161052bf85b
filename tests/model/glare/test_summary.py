"""Tests for model/glare/summary.py: schedules, class shares, autonomy, EN 17037-style rating."""

from __future__ import annotations

import csv
import math
from datetime import datetime, timedelta, timezone

import numpy as np
import pytest

from ndfield.model.glare.annual import GlareTable
from ndfield.model.glare.summary import (
    OccupancySchedule,
    class_shares,
    dgp_exceeded_5pct,
    en17037_rating,
    glare_autonomy,
    parse_schedule,
    summarize_views,
    write_summary_csv,
)

EST = timezone(timedelta(hours=-5))


def _week(first=datetime(2026, 3, 2, 0, 30, tzinfo=EST)):  # 2 March 2026 is a Monday
    return [first + timedelta(hours=i) for i in range(7 * 24)]


def _table(times, dgp):
    dgp = np.asarray(dgp, float).reshape(len(times), -1)
    return GlareTable(
        hour=np.arange(len(times)),
        times=list(times),
        yaw_deg=np.arange(dgp.shape[1]) * 90.0,
        dgp=dgp,
        ev_lux=np.full(dgp.shape, 1000.0),
        extrapolated=np.zeros(len(times), bool),
    )


def test_default_schedule_is_weekdays_8_to_18():
    occ = OccupancySchedule().occupied(_week())
    assert occ.sum() == 5 * 10
    hours = [t.hour for t, o in zip(_week(), occ, strict=True) if o]
    assert min(hours) == 8 and max(hours) == 17
    assert not occ[5 * 24 :].any()  # Saturday and Sunday


def test_schedule_in_site_zone_follows_daylight_saving():
    # 2026-07-06 is a Monday; 7:30 EST (standard time) is 8:30 EDT on the wall clock.
    t = datetime(2026, 7, 6, 7, 30, tzinfo=EST)
    assert not OccupancySchedule().occupied([t])[0]
    assert OccupancySchedule(time_zone="America/New_York").occupied([t])[0]


@pytest.mark.parametrize(
    ("text", "days", "start", "end"),
    [
        ("mon-fri 8-18", (0, 1, 2, 3, 4), 8.0, 18.0),
        ("weekdays 8:00-17:30", (0, 1, 2, 3, 4), 8.0, 17.5),
        ("all 0-24", tuple(range(7)), 0.0, 24.0),
        ("mon,wed,fri 9-12", (0, 2, 4), 9.0, 12.0),
        ("sat-mon 10-14", (0, 5, 6), 10.0, 14.0),
        ("7-19", (0, 1, 2, 3, 4), 7.0, 19.0),
    ],
)
def test_parse_schedule(text, days, start, end):
    s = parse_schedule(text)
    assert (s.days, s.start_hour, s.end_hour) == (days, start, end)


@pytest.mark.parametrize("text", ["mon-fri", "xyz 8-18", "mon-fri 18-8", "mon-fri 8-25", ""])
def test_parse_schedule_rejects(text):
    with pytest.raises(ValueError):
        parse_schedule(text)


def test_class_shares_boundaries():
    # Values exactly at a limit belong to the lower class.
    shares = class_shares([0.35, 0.40, 0.45, 0.4500001, 0.1])
    np.testing.assert_allclose(shares, [0.4, 0.2, 0.2, 0.2])


def test_exceeded_5pct_on_constructed_series():
    base = np.full(100, 0.30)
    assert dgp_exceeded_5pct(base) == 0.30
    s = base.copy()
    s[:5] = 0.50  # exactly 5 % above: the level is still 0.30
    assert dgp_exceeded_5pct(s) == 0.30
    s[:6] = 0.50  # 6 % above
    assert dgp_exceeded_5pct(s) == 0.50
    ramp = np.linspace(0.0, 0.99, 100)
    level = dgp_exceeded_5pct(ramp)
    assert np.sum(ramp > level) <= 5 and np.sum(ramp >= level) > 5
    assert math.isnan(dgp_exceeded_5pct([]))


@pytest.mark.parametrize(
    ("level", "rating"),
    [
        (0.2, "high"),
        (0.35, "high"),
        (0.351, "medium"),
        (0.40, "medium"),
        (0.45, "minimum"),
        (0.46, "not met"),
        (math.nan, "n/a"),
    ],
)
def test_en17037_rating(level, rating):
    assert en17037_rating(level) == rating


def test_glare_autonomy():
    assert glare_autonomy([0.2, 0.39, 0.40, 0.5]) == 0.5  # DGP < 0.40 is glare-free
    assert glare_autonomy([0.2, 0.3], threshold=0.25) == 0.5
    assert math.isnan(glare_autonomy([]))


def test_summarize_views_known_shares():
    times = _week()
    occ = OccupancySchedule().occupied(times)
    # View 0: intolerable at every occupied hour, imperceptible otherwise.
    # View 1: 0.42 (disturbing) for 2 of the 50 occupied hours, 0.30 elsewhere.
    v0 = np.where(occ, 0.6, 0.2)
    v1 = np.full(len(times), 0.30)
    v1[np.flatnonzero(occ)[:2]] = 0.42
    summary = summarize_views(_table(times, np.stack([v0, v1], 1)))
    s0, s1 = summary
    assert s0.occupied_hours == s1.occupied_hours == 50
    assert s0.daylight_hours == 168
    np.testing.assert_allclose(s0.occupied_shares, [0, 0, 0, 1])
    np.testing.assert_allclose(s0.daylight_shares, [118 / 168, 0, 0, 50 / 168])
    assert s0.glare_autonomy == 0.0 and s0.rating == "not met" and s0.dgp_5pct == 0.6
    np.testing.assert_allclose(s1.occupied_shares, [48 / 50, 0, 2 / 50, 0])
    assert s1.glare_autonomy == pytest.approx(48 / 50)
    assert s1.dgp_5pct == 0.30 and s1.rating == "high"  # 4 % of hours above 0.30
    assert s1.max_dgp == 0.42


def test_summary_csv_without_occupied_hours(tmp_path):
    times = _week()[5 * 24 :]  # the weekend only
    summary = summarize_views(_table(times, np.full(len(times), 0.5)))
    assert summary[0].occupied_hours == 0 and summary[0].rating == "n/a"
    path = write_summary_csv(summary, tmp_path / "glare_summary.csv")
    text = path.read_text()
    assert "nan" not in text.lower()
    row = next(csv.DictReader(text.splitlines()))
    assert row["glare_autonomy"] == "" and row["daylight_intolerable"] == "1.0000"
    assert row["en17037_rating"] == "n/a"
