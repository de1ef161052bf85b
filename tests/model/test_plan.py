"""Tests for model/plan.py and ``ndfield plan``: month ranking, short periods, schedules."""

from __future__ import annotations

import datetime as dt

import pytest

from ndfield.cli import main
from ndfield.model.plan import (
    SHORT_PERIODS,
    capture_days,
    month_coverage,
    plan_captures,
    plot_sun_path,
)


@pytest.fixture(scope="module")
def seattle():
    return plan_captures(47.6, -122.3, "America/Los_Angeles", 2026, step_min=20, radius_deg=4.0)


def test_equinox_months_cover_more_than_solstice_months(seattle):
    """Liu (2019, fig. 52): equinox months sweep the most of the sun path, solstices the least."""
    cov = {m.month: m.coverage for m in seattle.months}
    for equinox in (3, 4, 9):
        for solstice in (6, 12):
            assert cov[equinox] > cov[solstice] + 0.1
    assert seattle.ranking[0] in (3, 4, 8, 9, 10)
    assert seattle.ranking[-1] == 12
    assert all(0.0 < c < 1.0 for c in cov.values())


def test_short_periods_dates_and_counts(seattle):
    nine = [d.date for d in seattle.short_periods["9-day"]]
    assert nine == [
        dt.date(2026, m, d) for m, a, b in SHORT_PERIODS["9-day"] for d in range(a, b + 1)
    ]
    assert len(seattle.short_periods["12-day"]) == 12
    assert dt.date(2026, 9, 23) in [d.date for d in seattle.short_periods["12-day"]]
    # Seattle: about 16 h of daylight at the June solstice, 8 h at the December one.
    june = next(d for d in seattle.short_periods["9-day"] if d.date == dt.date(2026, 6, 21))
    dec = next(d for d in seattle.short_periods["9-day"] if d.date == dt.date(2026, 12, 21))
    assert len(june.times) == 16 and len(dec.times) == 8
    assert seattle.short_period_captures("9-day") == sum(
        len(d.times) for d in seattle.short_periods["9-day"]
    )


def test_schedule_between_sunrise_and_sunset(seattle):
    assert len(seattle.schedule) == 30 or len(seattle.schedule) == 31
    for day in seattle.schedule:
        assert day.times, day.date
        assert day.sunrise < day.times[0] and day.times[-1] < day.sunset
        assert all(t.minute == 30 for t in day.times)  # mid-hour, standard time
    assert seattle.expected_captures == sum(len(d.times) for d in seattle.schedule)
    assert seattle.expected_captures == seattle.months[seattle.month - 1].daylight_hours


def test_equator_equinox_has_twelve_daylight_hours():
    (day,) = capture_days([dt.date(2026, 3, 20)], 0.0, 0.0, "UTC")
    assert len(day.times) == 12
    assert day.times[0].hour == 6 and day.times[-1].hour == 17


def test_polar_night_has_no_captures():
    (day,) = capture_days([dt.date(2026, 12, 21)], 78.2, 15.6, "Arctic/Longyearbyen")
    assert day.times == () and day.sunrise is None and day.sunset is None
    cov = month_coverage(78.2, 15.6, "Arctic/Longyearbyen", 2026, step_min=30, radius_deg=6.0)
    assert cov[11].coverage == 0.0 and cov[11].daylight_hours == 0


def test_chosen_month(tmp_path):
    plan = plan_captures(
        36.1, -79.95, "America/New_York", 2026, month=6, step_min=30, radius_deg=6.0
    )
    assert plan.month == 6 and plan.schedule[0].date == dt.date(2026, 6, 1)
    png = plot_sun_path(plan, tmp_path / "sun.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_plan_command(tmp_path, capsys):
    png = tmp_path / "sunpath.png"
    code = main(
        ["plan", "--lat", "0", "--lon", "0", "--tz", "UTC", "--year", "2026", "--png", str(png)]
    )
    out = capsys.readouterr().out
    assert code == 0
    assert "Recommended:" in out and "9-day" in out and "12-day" in out
    assert "2026-03-20" in out or "2026-09-20" in out
    assert png.exists()


def test_plan_command_needs_a_site(capsys):
    assert main(["plan", "--lat", "10"]) == 1
    assert "--site" in capsys.readouterr().err
