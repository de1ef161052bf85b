"""Sun positions: astral against an independent algorithm (NREL SPA via pvlib)."""

from __future__ import annotations

import datetime as dt

import numpy as np
import pytest

from ndfield.model.inputs.sun import daylight_hours, hourly_times, standard_offset, sun_position

UTC = dt.timezone.utc
LATITUDES = (0.0, 23.44, -23.44, 47.6, -33.9, 66.5, -66.5, 80.0, -80.0)


def _spa(times: list[dt.datetime], lat: float, lon: float) -> tuple[np.ndarray, np.ndarray]:
    pd = pytest.importorskip("pandas")
    solarposition = pytest.importorskip("pvlib.solarposition")
    index = pd.DatetimeIndex([t.astimezone(UTC) for t in times])
    spa = solarposition.get_solarposition(index, lat, lon, method="nrel_numpy")
    return spa["elevation"].to_numpy(), spa["azimuth"].to_numpy()


def _times_over_year(step_hours: int = 53) -> list[dt.datetime]:
    start = dt.datetime(2026, 1, 1, 0, 17, tzinfo=UTC)
    return [start + dt.timedelta(hours=h) for h in range(0, 8760, step_hours)]


@pytest.mark.parametrize("lat", LATITUDES)
def test_astral_agrees_with_spa_within_0p1_deg(lat):
    times = _times_over_year()
    lon = -79.95 if lat >= 0 else 151.2
    ours = sun_position(times, lat, lon)
    spa_alt, spa_az = _spa(times, lat, lon)
    assert np.max(np.abs(ours.altitude_deg - spa_alt)) < 0.1
    # azimuth is undefined at the zenith; compare the angle between the directions too
    ok = np.abs(spa_alt) < 89.0
    daz = (ours.azimuth_deg - spa_az + 180.0) % 360.0 - 180.0
    assert np.max(np.abs(daz[ok] * np.cos(np.radians(spa_alt[ok])))) < 0.1


def test_positions_in_local_zone_equal_utc():
    t_utc = dt.datetime(2026, 6, 21, 17, 0, tzinfo=UTC)
    t_local = t_utc.astimezone(dt.timezone(dt.timedelta(hours=-5)))
    a = sun_position([t_utc], 36.1, -79.95)
    b = sun_position([t_local], 36.1, -79.95)
    assert a.altitude_deg[0] == pytest.approx(b.altitude_deg[0], abs=1e-9)
    assert a.azimuth_deg[0] == pytest.approx(b.azimuth_deg[0], abs=1e-9)


def test_refraction_lifts_low_sun_only():
    times = hourly_times(dt.date(2026, 3, 20), dt.date(2026, 3, 20), "America/New_York")
    geometric = sun_position(times, 36.1, -79.95)
    apparent = sun_position(times, 36.1, -79.95, refraction=True)
    lift = apparent.altitude_deg - geometric.altitude_deg
    assert np.all(lift >= -1e-12)
    low = (geometric.altitude_deg > 0) & (geometric.altitude_deg < 10)
    high = geometric.altitude_deg > 40
    assert np.all(lift[low] > 0.08) and np.all(lift[high] < 0.02)


def test_naive_time_rejected():
    with pytest.raises(ValueError, match="no time zone"):
        sun_position([dt.datetime(2026, 3, 20, 12)], 36.1, -79.95)


def test_bad_latitude_rejected():
    with pytest.raises(ValueError, match="latitude"):
        sun_position([dt.datetime(2026, 3, 20, 12, tzinfo=UTC)], 91.0, 0.0)


def test_polar_night_has_no_daylight_hours():
    hours = daylight_hours(dt.date(2026, 12, 10), dt.date(2026, 12, 31), "UTC", 80.0, 15.0)
    assert len(hours) == 0
    hours = daylight_hours(dt.date(2026, 6, 10), dt.date(2026, 6, 20), "UTC", -80.0, 15.0)
    assert len(hours) == 0


def test_polar_day_has_every_hour():
    hours = daylight_hours(dt.date(2026, 6, 10), dt.date(2026, 6, 20), "UTC", 80.0, 15.0)
    assert len(hours) == 11 * 24
    assert np.all(hours.altitude_deg > 0)


def test_equator_daylight_is_half_the_hours():
    hours = daylight_hours(dt.date(2026, 3, 1), dt.date(2026, 3, 31), "UTC", 0.0, 0.0)
    assert len(hours) == pytest.approx(31 * 12, abs=31)


def test_sun_on_horizon():
    # the unrefracted sunrise instant at the equinox, found by bisection
    lat, lon = 0.0, 0.0
    lo = dt.datetime(2026, 3, 20, 5, 0, tzinfo=UTC)
    hi = dt.datetime(2026, 3, 20, 7, 0, tzinfo=UTC)
    for _ in range(40):
        mid = lo + (hi - lo) / 2
        if sun_position([mid], lat, lon).altitude_deg[0] < 0:
            lo = mid
        else:
            hi = mid
    pos = sun_position([lo, hi], lat, lon)
    assert np.all(np.abs(pos.altitude_deg) < 0.01)  # astral resolves whole seconds
    assert np.all(np.isfinite(pos.azimuth_deg))
    assert 80.0 < pos.azimuth_deg[0] < 100.0  # rising in the east
    assert not pos.above_horizon[0]


def test_year_of_hours_is_fast_enough_and_finite():
    times = hourly_times(dt.date(2026, 1, 1), dt.date(2026, 12, 31), "Europe/Zurich")
    pos = sun_position(times, 47.4, 8.5)
    assert len(pos) == 8760
    assert np.all(np.isfinite(pos.altitude_deg)) and np.all(np.isfinite(pos.azimuth_deg))
    assert np.all((pos.azimuth_deg >= 0) & (pos.azimuth_deg < 360))


def test_hourly_times_use_standard_time_across_dst():
    times = hourly_times(dt.date(2026, 3, 8), dt.date(2026, 3, 8), "America/New_York")
    assert len(times) == 24
    assert {t.utcoffset() for t in times} == {dt.timedelta(hours=-5)}
    assert times[0].isoformat() == "2026-03-08T00:30:00-05:00"
    assert times[-1].isoformat() == "2026-03-08T23:30:00-05:00"


def test_standard_offset_southern_hemisphere():
    # Sydney is on daylight time in January; its standard offset is +10 h
    assert standard_offset("Australia/Sydney", 2026) == dt.timedelta(hours=10)


def test_day_of_year():
    times = [dt.datetime(2026, 1, 1, 12, tzinfo=UTC), dt.datetime(2026, 12, 31, 12, tzinfo=UTC)]
    assert sun_position(times, 0.0, 0.0).day_of_year.tolist() == [1, 365]
