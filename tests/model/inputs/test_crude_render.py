"""Tests for model/inputs/crude_render.py: the operator is exact, fast, and fits the glazing."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ndfield.model.inputs.crude_render import CrudeRender, fit_glazing_transmittance
from ndfield.model.inputs.room import Box, RoomModel, Window
from ndfield.model.inputs.sky_perez1993 import sky_parameters_perez1993
from ndfield.synthetic.site import RoomRenderer

ROOM = RoomModel(
    4.0, 5.0, 3.0, 180.0,
    windows=(Window("front", 0.5, 0.8, 3.0, 1.6, 0.7), Window("left", 1.0, 1.0, 1.5, 1.2, 0.6)),
    boxes=(
        Box((1.0, 3.0, 0.0), (1.5, 0.8, 0.75), reflectance=0.4, name="desk"),
        Box((-2.0, 8.0, -0.5), (8.0, 1.0, 3.5), reflectance=0.3, name="building opposite"),
    ),
    floor_height_m=0.5,
)  # fmt: skip
CAMERA = (2.0, 1.5, 1.2)
PARAMS = sky_parameters_perez1993(
    [0.0, 700.0, 300.0, 0.0], [150.0, 80.0, 200.0, 0.0], [30.0, 35.0, 50.0, -4.0],
    [180.0, 170.0, 230.0, 90.0], [80, 100, 170, 200],
)  # fmt: skip


@pytest.fixture(scope="module")
def crude():
    return CrudeRender.for_room(ROOM, CAMERA, 16, patch_m=0.5)


@pytest.fixture(scope="module")
def crude32():
    return CrudeRender.for_room(ROOM, CAMERA, 32, patch_m=0.5)


@pytest.mark.parametrize("window_view", ["perez", "patches"])
def test_operator_equals_direct_rendering(window_view):
    """The precomputed operator and the per-hour solve agree to 1e-5 (relative to each pixel,
    floored at 1e-3 of the brightest pixel of the hour)."""
    crude = CrudeRender(ROOM, CAMERA, 16, patch_m=0.5, window_view=window_view)
    fast = crude.render(PARAMS).astype(np.float64)
    slow = crude.render_direct(PARAMS)
    assert fast.shape == slow.shape == (4, 8, 16)
    floor = 1e-3 * slow.reshape(4, -1).max(axis=1)[:, None, None]
    rel = np.abs(fast - slow) / np.maximum(np.abs(slow), np.maximum(floor, 1e-9))
    assert rel.max() < 1e-5
    assert slow[1].max() > slow[0].max() > 0 and slow[3].max() == 0.0


def test_window_views_differ_only_through_the_windows():
    perez = CrudeRender(ROOM, CAMERA, 16, patch_m=0.5).render(PARAMS)
    patches = CrudeRender(ROOM, CAMERA, 16, patch_m=0.5, window_view="patches").render(PARAMS)
    renderer = RoomRenderer(ROOM, CAMERA, 16, supersample=2, patch_m=0.5)
    room_px = renderer.window_fraction == 0
    np.testing.assert_allclose(perez[:, room_px], patches[:, room_px], rtol=1e-5)
    assert np.abs(perez[:3, ~room_px] - patches[:3, ~room_px]).max() > 1.0


def test_crude_render_of_the_exact_room_is_the_synthetic_site(crude):
    """Same room, same physics: only the sky's discretisation (145 patches vs a 2.8° map)
    differs in the interreflected light."""
    truth = RoomRenderer(ROOM, CAMERA, 16, supersample=2, patch_m=0.5).render(PARAMS).lum_cdm2
    ours = crude.render(PARAMS)
    lit = (truth[:3] > 1.0) & (ours[:3] > 1.0)
    err = np.abs(np.log10(ours[:3][lit]) - np.log10(truth[:3][lit]))
    assert np.median(err) < 0.01 and np.percentile(err, 95) < 0.05


def test_render_accepts_hour_conditions(crude):
    from datetime import datetime, timezone

    from ndfield.model.inputs.conditions import HourConditions

    t = datetime(2026, 3, 21, 12, tzinfo=timezone.utc)
    hours = HourConditions([t], np.array([35.0]), np.array([170.0]), np.array([700.0]),
                           np.array([80.0]))  # fmt: skip
    out = crude.render(hours)
    assert out.shape == (1, 8, 16) and out.dtype == np.float32 and out.max() > 100.0


def test_the_sky_is_one_matrix_product(crude):
    """Without sun (DNI 0) and with the patch window view, an hour is D_sky · s exactly."""
    cloudy = PARAMS.select(np.array([0]))
    flat = CrudeRender(ROOM, CAMERA, 16, patch_m=0.5, window_view="patches")
    expected = flat.sky_vector(cloudy).astype(np.float32) @ flat.d_sky.T
    np.testing.assert_allclose(flat.render(cloudy).reshape(1, -1), expected, rtol=1e-6)
    assert flat.d_sky.shape == (16 * 8, 146)


def test_bad_inputs_are_refused():
    with pytest.raises(ValueError, match="inside the box"):
        CrudeRender(ROOM, (1.5, 3.2, 0.5), 16)
    with pytest.raises(ValueError, match="window_view"):
        CrudeRender(ROOM, CAMERA, 16, window_view="exact")
    with pytest.raises(ValueError, match="width"):
        CrudeRender(ROOM, CAMERA, 15)


# -- the glazing fitted to captures ----------------------------------------------------------


def _with_transmittance(room: RoomModel, scale: float) -> RoomModel:
    windows = tuple(
        dataclasses.replace(w, transmittance=w.transmittance * scale) for w in room.windows
    )
    return dataclasses.replace(room, windows=windows)


@pytest.mark.parametrize("pixels", ["window", "room", "all"])
def test_fitted_transmittance_recovers_the_true_glazing(crude32, pixels):
    """Captures of the room with glazing 0.8 × the crude model's (0.7 -> 0.56), rendered by the
    synthetic site; the crude model guesses 0.7: the fit finds 0.56."""
    truth_room = _with_transmittance(ROOM, 0.8)
    hours = PARAMS.select(np.arange(3))
    captures = RoomRenderer(truth_room, CAMERA, 32, supersample=2, patch_m=0.5).render(hours)
    fit = fit_glazing_transmittance(crude32, hours, captures.lum_cdm2, pixels=pixels)
    assert fit.transmittance(0.7) == pytest.approx(0.56, rel=0.02)
    assert fit.pixels > 10 and fit.rms_log10 < 0.05


def test_fitted_reflectance_scale_sees_a_brighter_room(crude32):
    brighter = dataclasses.replace(
        _with_transmittance(ROOM, 0.9),
        walls_reflectance=0.6, floor_reflectance=0.3, ceiling_reflectance=0.85,
    )  # fmt: skip
    hours = PARAMS.select(np.array([0, 2]))  # diffuse-dominated hours
    captures = RoomRenderer(brighter, CAMERA, 32, supersample=2, patch_m=0.5).render(hours)
    fit = fit_glazing_transmittance(crude32, hours, captures.lum_cdm2, pixels="all",
                                    fit_reflectance=True)  # fmt: skip
    assert fit.transmittance_scale == pytest.approx(0.9, rel=0.02)
    assert fit.reflectance_scale > 1.1


def test_fit_refuses_bad_captures(crude32):
    hours = PARAMS.select(np.arange(2))
    with pytest.raises(ValueError, match="shape"):
        fit_glazing_transmittance(crude32, hours, np.ones((2, 4, 8)))
    with pytest.raises(ValueError, match="no window pixel"):
        fit_glazing_transmittance(crude32, hours, np.zeros((2, 16, 32)))
    with pytest.raises(ValueError, match="fit_reflectance"):
        fit_glazing_transmittance(crude32, hours, np.ones((2, 16, 32)), fit_reflectance=True)
