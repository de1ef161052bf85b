"""Tests for model/inputs/hour_inputs.py."""

from __future__ import annotations

from datetime import datetime, timedelta, timezone

import numpy as np
import pytest

from ndfield.model.inputs.conditions import HourConditions
from ndfield.model.inputs.hour_inputs import ModelInputs, window_view
from ndfield.model.inputs.room import Box, RoomModel, Window
from ndfield.synthetic.site import RoomRenderer

ROOM = RoomModel(6.0, 8.0, 3.0, 180.0, windows=(Window("front", 1.0, 0.8, 4.0, 1.8, 0.6),))
CAMERA = (3.0, 4.0, 1.2)


def _hours(alt, az, dni, dhi):
    start = datetime(2026, 3, 20, 12, tzinfo=timezone(timedelta(hours=-5)))
    times = [start + timedelta(minutes=i) for i in range(len(alt))]
    return HourConditions(
        times, np.array(alt, float), np.array(az, float), np.array(dni, float), np.array(dhi, float)
    )


def test_window_view_agrees_with_the_renderer():
    view = window_view(ROOM, CAMERA, 32, 16, supersample=3)
    renderer = RoomRenderer(ROOM, CAMERA, width=32, supersample=3)
    np.testing.assert_allclose(view.fraction, renderer.window_fraction, atol=1e-6)
    assert np.all(view.transmittance[view.full_pixels()] == pytest.approx(0.6))


def test_obstruction_box_hides_the_window():
    blocked = RoomModel(
        6.0,
        8.0,
        3.0,
        180.0,
        windows=ROOM.windows,
        boxes=(Box((-5.0, 9.0, 0.0), (16.0, 1.0, 20.0)),),
    )
    assert window_view(blocked, CAMERA, 32, 16).fraction.max() == 0.0


def test_window_sun_illuminance_is_the_beam_on_the_glazing():
    inputs = ModelInputs(ROOM, CAMERA, 32)
    hours = inputs.annotate(_hours([30.0, 30.0], [180.0, 0.0], [700.0, 700.0], [100.0, 100.0]))
    from ndfield.model.inputs.hours import conditions_sky

    edn = conditions_sky(hours, 0.2).direct_normal_lux
    expected = edn[0] * np.cos(np.radians(30.0)) * 0.6  # south sun on a south window
    assert hours.window_sun_lux[0] == pytest.approx(expected, rel=1e-6)
    assert hours.window_sun_lux[1] == 0.0  # north sun: behind the window
    assert hours.window_sky_lux[0] > 0 and np.all(np.isfinite(hours.window_sky_lux))


def test_dark_hour_has_no_window_light():
    inputs = ModelInputs(ROOM, CAMERA, 32)
    hours = inputs.annotate(_hours([10.0], [180.0], [0.0], [0.0]))
    assert hours.window_sky_lux[0] == 0.0 and hours.window_sun_lux[0] == 0.0


def test_inputs_shapes():
    inputs = ModelInputs(ROOM, CAMERA, 32)
    sky, sun = inputs(_hours([20.0, 40.0], [150.0, 200.0], [500.0, 0.0], [100.0, 200.0]))
    assert sky.shape == sun.shape == (2, 16, 32)
    assert sun[1].max() == 0.0 and sun[0].max() > 0


def test_sun_disc_is_apart_from_the_sky_map_and_sun_patch():
    from ndfield.geometry import equirect_solid_angles
    from ndfield.model.inputs.hours import conditions_sky

    inputs = ModelInputs(ROOM, CAMERA, 64)
    hours = _hours([12.0, 12.0], [180.0, 0.0], [700.0, 700.0], [100.0, 100.0])
    sky, sun = inputs(hours)
    disc = inputs.sun_disc(hours)
    edn = conditions_sky(hours, 0.2).direct_normal_lux[0]
    omega = equirect_solid_angles(64)
    # a south sun 12 deg up is seen through the south window: tau E_dn in the disc pixels
    assert (disc[0] * omega).sum() == pytest.approx(0.6 * edn, rel=1e-4)
    assert np.count_nonzero(disc[0]) <= 4 and np.all(disc[1] == 0)  # north sun: hidden
    # neither input holds the disc (sky and sunlit surfaces stay far below it)
    assert sky.max() < 1e5 and sun.max() < 1e5 and disc.max() > 1e6
