"""Tests for model/learn/crude/room_fit.py: the glazing's fall-off and a building outside,
fitted to captures."""

from __future__ import annotations

import dataclasses
from datetime import datetime, timezone

import numpy as np
import pytest

from ndfield.model.inputs.conditions import HourConditions
from ndfield.model.inputs.crude_render import CrudeRender
from ndfield.model.inputs.room import Box, RoomModel, Window
from ndfield.model.learn.crude.room_fit import (
    CENTRES,
    RoomFit,
    apply_room_fit,
    fit_room,
    outside_boxes,
)

DESK = Box((0.5, 1.0, 0.0), (1.2, 0.7, 0.75), reflectance=0.4, name="desk")
ACROSS = Box((-8.0, 14.0, -3.0), (20.0, 8.0, 10.0), reflectance=0.3, name="building across")
ROOM = RoomModel(
    4.0, 5.0, 2.8, 270.0, windows=(Window("front", 0.5, 0.9, 3.0, 1.5, 0.65, panes=1),),
    boxes=(DESK, ACROSS), floor_height_m=3.0,
)  # fmt: skip
CAMERA = (2.0, 1.5, 1.2)
WIDTH = 32


def _hours() -> tuple[HourConditions, np.ndarray]:
    """Eight afternoons of a west window: clear and hazy, the sun from south-west to west."""
    times, alt, az, dni, dhi = [], [], [], [], []
    for d in range(8):
        for h in range(5):
            times.append(datetime(2021, 3, 1 + d, 13 + h, tzinfo=timezone.utc))
            alt.append(50.0 - 10.0 * h)
            az.append(200.0 + 17.0 * h)
            dni.append(750.0 if d % 3 else 250.0)
            dhi.append(90.0 if d % 3 else 220.0)
    days = np.repeat(np.arange(8), 5)
    return HourConditions(times, np.array(alt), np.array(az), np.array(dni), np.array(dhi)), days


def _captures(
    room: RoomModel, hours: HourConditions, rays: int = 2
) -> tuple[np.ndarray, np.ndarray]:
    """Captures rendered with ``rays`` x ``rays`` rays per pixel, and the usable samples."""
    parts = CrudeRender.for_room(room, CAMERA, WIDTH, supersample=rays).components(hours)
    lum = sum(parts.values())
    return lum.astype(np.float32), (parts["sun_disc"] <= 0) & (lum > 0)


def _top_edge_deg(box: Box) -> float:
    """Elevation of a building's near top edge seen from the camera [deg]."""
    return float(np.degrees(np.arctan2(box.hi_m[2] - CAMERA[2], box.lo_m[1] - CAMERA[1])))


def test_outside_boxes_are_told_from_furniture():
    assert outside_boxes(ROOM) == [(1, 1, 1.0)]  # beyond the front wall, along +y
    behind = dataclasses.replace(ACROSS, origin_m=(-8.0, -12.0, -3.0))
    assert outside_boxes(dataclasses.replace(ROOM, boxes=(behind,))) == [(0, 1, -1.0)]


def test_the_right_model_stands():
    hours, day = _hours()
    captured, usable = _captures(ROOM, hours)
    fit = fit_room(ROOM, CAMERA, WIDTH, hours, captured, usable, day)
    assert fit.changes == () and fit.room == ROOM


def test_glazing_fall_off_and_a_lower_building_are_fitted():
    """A model written by eye: glass without its fall-off, the building 2 m too low."""
    hours, day = _hours()
    captured, usable = _captures(ROOM, hours)
    lower = dataclasses.replace(ACROSS, size_m=(20.0, 8.0, 8.0))
    by_eye = dataclasses.replace(
        ROOM, windows=(dataclasses.replace(ROOM.windows[0], panes=0),), boxes=(DESK, lower)
    )
    fit = fit_room(by_eye, CAMERA, WIDTH, hours, captured, usable, day)
    assert fit.room.windows[0].panes >= 1
    # the captures see the building's top edge: its elevation above the camera is fitted
    # (height and distance trade against each other along it)
    given, fitted = _top_edge_deg(lower), _top_edge_deg(fit.room.boxes[1])
    assert abs(fitted - _top_edge_deg(ACROSS)) < 3.0 < abs(given - _top_edge_deg(ACROSS))
    assert fit.room.boxes[0] == DESK  # furniture is not moved
    assert fit.held_out_mse["fitted"] < 0.5 * fit.held_out_mse["given"]
    assert fit.changes[0] == "glazing panes 0 given, 1 fitted (the fall-off at grazing incidence)"
    assert fit.changes[1].startswith("building across: top 5.0 m given")
    # what the model file keeps gives the same room back from the site file's
    assert apply_room_fit(by_eye, fit.to_dict()) == fit.room


def test_one_day_of_captures_keeps_the_model_as_written():
    hours, day = _hours()
    one = day == 0
    captured, usable = _captures(ROOM, hours)
    lower = dataclasses.replace(ACROSS, size_m=(20.0, 8.0, 8.0))
    by_eye = dataclasses.replace(ROOM, boxes=(DESK, lower))
    index = np.flatnonzero(one)
    fit = fit_room(by_eye, CAMERA, WIDTH, hours.subset(index), captured[one], usable[one], day[one])
    assert fit.room is by_eye and fit.changes == () and fit.held_out_mse == {}


def test_a_fit_for_another_room_is_refused():
    lower = dataclasses.replace(ROOM, boxes=(DESK, dataclasses.replace(ACROSS, size_m=(20, 8, 9))))
    change = ("building across: top 6.0 m given, 7.0 m fitted",)
    fit = RoomFit(ROOM, change, {}, given=lower).to_dict()
    with pytest.raises(ValueError, match="1 windows and 2 boxes"):
        apply_room_fit(dataclasses.replace(ROOM, boxes=(DESK,)), fit)
    assert apply_room_fit(lower, fit) == ROOM  # the site file the model was trained with
    assert apply_room_fit(ROOM, fit) == ROOM  # the fitted values written into the site file
    moved = dataclasses.replace(DESK, origin_m=(0.6, 1.0, 0.0))
    with pytest.raises(ValueError, match="train the model again"):
        apply_room_fit(dataclasses.replace(lower, boxes=(moved, lower.boxes[1])), fit)
    assert apply_room_fit(ROOM, None) is ROOM


def test_the_train_summary_says_what_was_fitted():
    from ndfield.commands.train import _room_fit_lines

    change = "building across: top 7.0 m given, 8.0 m fitted"
    fit = RoomFit(ROOM, (change,), {"given": 2.0e-2, "fitted": 5.0e-3}).to_dict()
    assert _room_fit_lines(fit) == [
        f"crude model fitted: {change}",
        "crude model fitted: held-out log10 MSE 2.00e-02 as given, 5.00e-03 fitted",
    ]
    stood = RoomFit(ROOM, (), {"given": 2.0e-2, "fitted": 2.0e-2}).to_dict()
    assert "predict best" in _room_fit_lines(stood)[0]
    assert "one day" in _room_fit_lines(RoomFit(ROOM, (), {}).to_dict())[0]
    assert _room_fit_lines(None) == []


def test_prediction_renders_the_fitted_room():
    from types import SimpleNamespace

    from ndfield.model.inputs.hour_inputs import ModelInputs
    from ndfield.model.learn.workflow import fitted_inputs

    taller = dataclasses.replace(ACROSS, size_m=(20.0, 8.0, 12.0))
    fitted = dataclasses.replace(ROOM, boxes=(DESK, taller))
    fit = RoomFit(fitted, ("taller",), {}, given=ROOM).to_dict()
    model = SimpleNamespace(info={"room_fit": fit})
    given = ModelInputs(ROOM, CAMERA, 16, ground_reflectance=0.3)
    inputs = fitted_inputs(model, given)
    assert inputs.room == fitted and (inputs.width, inputs.ground_reflectance) == (16, 0.3)
    assert fitted_inputs(SimpleNamespace(info={}), given) is given  # an older model file


def test_captures_sampled_at_pixel_centres_are_rendered_so():
    """Panoramas of one ray per pixel centre (a renderer's, not ndfield's): sun patches
    and the building's corners have hard pixel edges that pixel means blur."""
    hours, day = _hours()
    captured, usable = _captures(ROOM, hours, CENTRES)
    fit = fit_room(ROOM, CAMERA, WIDTH, hours, captured, usable, day)
    assert fit.supersample == CENTRES and fit.room == ROOM
    assert fit.changes[0].startswith("pixels sampled at their centres")
    assert fit.held_out_mse["fitted"] < 0.5 * fit.held_out_mse["given"]
    # the model file carries it to every render of the prediction
    from types import SimpleNamespace

    from ndfield.model.inputs.hour_inputs import ModelInputs
    from ndfield.model.learn.workflow import crude_base, fitted_inputs

    model = SimpleNamespace(info={"room_fit": fit.to_dict()})
    inputs = fitted_inputs(model, ModelInputs(ROOM, CAMERA, WIDTH))
    assert inputs.supersample == CENTRES
    assert crude_base(inputs).render.rays.world.shape[0] == WIDTH * WIDTH // 2


def test_pixel_means_finer_than_the_render_keep_its_sampling():
    """Captures averaged over 4 x 4 rays per pixel are means: the 2 x 2 render stands."""
    hours, day = _hours()
    captured, usable = _captures(ROOM, hours, 4)
    fit = fit_room(ROOM, CAMERA, WIDTH, hours, captured, usable, day)
    assert fit.supersample == 2 and fit.changes == ()
