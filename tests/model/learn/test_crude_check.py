"""Tests for model/learn/crude_check.py: the crude model's guesses against the captures."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ndfield.commands.train import _crude_check_lines
from ndfield.model.inputs.crude_render import CrudeRender
from ndfield.model.inputs.room import Box, RoomModel, Window
from ndfield.model.inputs.sky_perez1993 import sky_parameters_perez1993
from ndfield.model.learn.crude.check import CrudeCheck, check_crude_model

WINDOW = Window("front", 0.5, 0.8, 3.0, 1.6, 0.7, name="south window")
ROOM = RoomModel(
    4.0, 5.0, 3.0, 180.0, walls_reflectance=0.5, floor_reflectance=0.2,
    ceiling_reflectance=0.8, windows=(WINDOW,),
    boxes=(Box((1.0, 3.0, 0.0), (1.5, 0.8, 0.75), reflectance=0.4, name="desk"),),
)  # fmt: skip
CAMERA = (2.0, 1.5, 1.2)
WIDTH = 64


def _hours(n: int = 40, seed: int = 0):
    """Daylight hours from overcast to clear, the sun across the south."""
    rng = np.random.default_rng(seed)
    alt = rng.uniform(10.0, 50.0, n)
    az = rng.uniform(110.0, 250.0, n)
    clear = rng.uniform(size=n)
    return sky_parameters_perez1993(
        800.0 * clear, 60.0 + 250.0 * (1.0 - clear), alt, az, np.full(n, 80)
    )


def _render(room: RoomModel) -> CrudeRender:
    return CrudeRender.for_room(room, CAMERA, WIDTH, patch_m=0.5)


def _check(crude_room: RoomModel, true_room: RoomModel) -> CrudeCheck:
    """The check of ``crude_room`` against captures rendered from ``true_room``."""
    params = _hours()
    crude = _render(crude_room)
    parts = crude.components(params)
    captured = _render(true_room).render(params)
    return check_crude_model(crude, parts, captured, parts["sun_disc"] <= 0)


def _with_window(room: RoomModel, **changes) -> RoomModel:
    return dataclasses.replace(room, windows=(dataclasses.replace(room.windows[0], **changes),))


def test_the_exact_model_is_confirmed_without_a_warning():
    check = _check(ROOM, ROOM)
    (window,) = check.windows
    assert window.transmittance_fitted == pytest.approx(0.7, rel=1e-3)
    assert window.sky_pixels > 10 and window.dark_share == 0.0
    for surface in check.surfaces:
        if surface.reflectance_apparent is not None:
            assert surface.reflectance_apparent == pytest.approx(surface.reflectance_given, 1e-3)
    assert [s.name for s in check.surfaces] == ["walls", "floor", "ceiling", "desk"]
    assert check.warnings == ()


def test_a_guessed_transmittance_is_fitted_from_the_captures():
    """Glazing 0.80 guessed, 0.60 real: the sky through the window says 0.60, and the
    surfaces, lit through the same glass, keep their reflectances."""
    check = _check(_with_window(ROOM, transmittance=0.8), _with_window(ROOM, transmittance=0.6))
    assert check.windows[0].transmittance_fitted == pytest.approx(0.6, rel=0.01)
    floor = next(s for s in check.surfaces if s.name == "floor")
    assert floor.reflectance_apparent == pytest.approx(0.2, rel=0.05)
    assert check.warnings == ()
    assert "0.80 given, 0.60 fitted" in check.windows[0].line()


def test_a_wrong_reflectance_shows_on_its_surface():
    true_room = dataclasses.replace(ROOM, floor_reflectance=0.1)
    check = _check(ROOM, true_room)
    floor = next(s for s in check.surfaces if s.name == "floor")
    assert floor.reflectance_apparent < 0.13
    walls = next(s for s in check.surfaces if s.name == "walls")
    assert walls.reflectance_apparent == pytest.approx(0.5, rel=0.1)


def test_a_window_drawn_in_the_wrong_place_is_a_warning():
    """The real window is 1.5 m to the right and narrower: much of the model's view
    through the glass is wall in the captures."""
    true_room = _with_window(ROOM, offset_m=2.0, width_m=1.5)
    check = _check(ROOM, true_room)
    assert check.windows[0].dark_share > 0.15
    (warning,) = [
        w for w in check.warnings if "pixels that see the sky through 'south window'" in w
    ]
    assert "offset" in warning


def test_a_transmittance_far_off_is_a_warning():
    check = _check(_with_window(ROOM, transmittance=0.8), _with_window(ROOM, transmittance=0.3))
    assert any("check the window's transmittance" in w for w in check.warnings)


def test_the_train_summary_prints_the_findings_and_warnings():
    check = _check(_with_window(ROOM, transmittance=0.8), _with_window(ROOM, transmittance=0.3))
    lines = _crude_check_lines(check.to_dict())
    assert lines[0].startswith("crude model: glazing 'south window': 0.80 given, 0.30 fitted")
    assert lines[1].startswith("crude model: reflectances: walls 0.50 given")
    assert any(line.startswith("warning: the captures see the sky") for line in lines)
    assert CrudeCheck.from_dict(check.to_dict()) == check
    assert _crude_check_lines(None) == []


def test_furniture_the_model_lacks_is_found_from_its_missing_sun_patches():
    """The real room has a cabinet where the crude model's floor takes the sun: the warning
    says where, and the model without it is otherwise confirmed."""
    cabinet = Box((0.8, 2.4, 0.0), (2.4, 1.0, 0.75), reflectance=0.3, name="cabinet")
    check = _check(ROOM, dataclasses.replace(ROOM, boxes=(*ROOM.boxes, cabinet)))
    patches = check.sun_patches
    assert patches.missing > 0.1 * patches.pixels and patches.regions
    region = patches.regions[0]
    (x0, y0, _), (x1, y1, _) = region["lo_m"], region["hi_m"]
    assert x0 < 3.2 and x1 > 0.8 and y0 < 3.4 and y1 > 2.4  # overlaps the cabinet's footprint
    (warning,) = [w for w in check.warnings if "[[room.boxes]]" in w]
    assert f"x {x0:.1f}-{x1:.1f} m" in warning
    assert _check(ROOM, ROOM).sun_patches.regions == []
