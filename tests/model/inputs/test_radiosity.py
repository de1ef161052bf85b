"""Tests for model/inputs/radiosity.py: energy, visibility, obstructions, and Radiance."""

from __future__ import annotations

import dataclasses
import tempfile
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from ndfield.model.inputs.crude_render import CrudeRender
from ndfield.model.inputs.radiosity import (
    form_factors,
    ground_view_weight_sr,
    interior_boxes,
    make_patches,
    radiosity_operator,
    shaded_ground_cdm2,
    sun_irradiance_lux,
    window_transfer,
)
from ndfield.model.inputs.room import Box, RoomModel, Window
from ndfield.model.inputs.sky_perez1993 import sky_parameters_perez1993
from ndfield.synthetic.site import RoomRenderer
from tests.conftest import requires_radiance

DESK = Box((1.0, 3.0, 0.0), (1.5, 0.8, 0.75), reflectance=0.4, name="desk")
CUPBOARD = Box((3.2, 0.0, 0.0), (0.8, 0.6, 2.0), reflectance=0.6, name="cupboard")


def _closed(rho: float = 0.5, boxes=()) -> RoomModel:
    return RoomModel(
        4.0, 5.0, 3.0, walls_reflectance=rho, ceiling_reflectance=rho, floor_reflectance=rho,
        boxes=boxes,
    )  # fmt: skip


def test_furniture_gets_patches_but_not_on_the_floor_it_stands_on():
    room = _closed(boxes=(DESK, CUPBOARD))
    patches = make_patches(room, 0.5)
    names = [f.name for f in patches.faces]
    assert "desk +z" in names and "desk -z" not in names  # the bottom lies on the floor
    assert "cupboard -y" not in names and "cupboard +x" not in names  # against two walls
    assert len(patches.faces) == 6 + 5 + 3


def test_closed_furnished_room_is_an_integrating_sphere():
    """One reflectance everywhere, uniform irradiance E: M = ρE / (1 − ρ), furniture or not
    (patches hidden under the furniture see nothing and only reflect what they get)."""
    grey = tuple(dataclasses.replace(b, reflectance=0.6) for b in (DESK, CUPBOARD))
    room = _closed(0.6, boxes=grey)
    patches = make_patches(room, 0.5)
    form = form_factors(room, patches)
    exitance = radiosity_operator(patches, form) @ np.full(len(patches), 100.0)
    hidden = form.sum(axis=1) == 0
    assert 0 < hidden.sum() < 40
    np.testing.assert_allclose(exitance[~hidden], 0.6 * 100.0 / 0.4, rtol=1e-9)
    np.testing.assert_allclose(exitance[hidden], 0.6 * 100.0, rtol=1e-12)


def test_closed_furnished_room_conserves_energy():
    """Injected flux = absorbed flux (mixed reflectances), to the form factors' reciprocity."""
    room = RoomModel(
        4.0, 5.0, 3.0, walls_reflectance=0.5, ceiling_reflectance=0.8, floor_reflectance=0.2,
        boxes=(DESK, CUPBOARD),
    )  # fmt: skip
    patches = make_patches(room, 0.5)
    solve = radiosity_operator(patches, form_factors(room, patches))
    rho, area = patches.reflectance, patches.area
    e0 = np.where(patches.face == 4, 1000.0, 0.0)  # light injected onto the floor
    exitance = solve @ e0
    irradiance = e0 + np.where(rho > 0, (exitance - rho * e0) / np.maximum(rho, 1e-12), 0.0)
    absorbed = float(np.sum(area * (1.0 - rho) * irradiance))
    injected = float(np.sum(area * e0))
    assert absorbed == pytest.approx(injected, rel=0.03)


def test_a_desk_hides_the_floor_beneath_it():
    room = _closed(boxes=(DESK,))
    patches = make_patches(room, 0.25)
    form = form_factors(room, patches)
    under = (patches.face == 4) & np.all(
        (patches.centre[:, :2] > DESK.lo_m[:2]) & (patches.centre[:, :2] < DESK.hi_m[:2]), axis=1
    )
    assert under.sum() >= 4
    assert np.all(form[under] == 0.0) and np.all(form[:, under] == 0.0)


def test_a_box_crossing_a_wall_is_refused():
    room = RoomModel(4.0, 5.0, 3.0, boxes=(Box((3.5, 1.0, 0.0), (1.0, 1.0, 1.0), name="bench"),))
    with pytest.raises(ValueError, match="bench.*crosses"):
        interior_boxes(room)


WINDOW = Window("front", 1.0, 1.0, 2.0, 1.5, 0.8)
OBSTACLE = Box((1.0317, 6.0, -1.0), (1.0129, 0.5, 3.0213), reflectance=0.0, name="obstacle")
GREY_OBSTACLE = dataclasses.replace(OBSTACLE, reflectance=0.3)


def test_an_obstruction_darkens_exactly_the_patches_that_see_it():
    """Uniform sky and ground, a black box outside: only the patches whose window rays meet it
    lose light, and they lose exactly what those rays carried."""
    open_room = RoomModel(4.0, 5.0, 3.0, 180.0, windows=(WINDOW,), floor_height_m=1.0)
    blocked = RoomModel(4.0, 5.0, 3.0, 180.0, windows=(WINDOW,), boxes=(OBSTACLE,),
                        floor_height_m=1.0)  # fmt: skip
    patches = make_patches(open_room, 0.5)
    free = window_transfer(open_room, patches)
    shaded = window_transfer(blocked, patches)

    def uniform_sky(directions):
        return np.zeros(len(directions), dtype=np.int64)  # one bin: everything outside

    e_free = free.binned(uniform_sky, 1).sum(axis=1)
    e_shaded = shaded.binned(uniform_sky, 1)[:, 0]  # the box's column gets luminance 0
    # independently: does each pair's ray, from its window cell, cross the box?
    d = open_room.to_room(free.direction)
    with np.errstate(divide="ignore"):
        t1 = (OBSTACLE.lo_m - free.cell) / d
        t2 = (OBSTACLE.hi_m - free.cell) / d
    t_in = np.minimum(t1, t2).max(axis=1)
    t_out = np.maximum(t1, t2).min(axis=1)
    meets = (t_in < t_out) & (t_out > 0) & (free.weight > 0)
    sees = np.bincount(free.patch[meets], minlength=len(patches)) > 0
    assert sees.any() and (~sees & (e_free > 0)).any()
    np.testing.assert_array_equal(e_shaded[~sees], e_free[~sees])
    lost = np.bincount(free.patch[meets], free.weight[meets], minlength=len(patches))
    np.testing.assert_allclose(e_shaded[sees], (e_free - lost)[sees], rtol=1e-12)
    assert np.all(e_shaded[sees] < e_free[sees])


def test_an_obstruction_casts_its_shadow_on_the_sun_patch():
    sun = np.array([[0.0, 1.0, 0.5]]) / np.linalg.norm([0.0, 1.0, 0.5])  # room coordinates
    open_room = RoomModel(4.0, 5.0, 3.0, 180.0, windows=(WINDOW,), floor_height_m=1.0)
    blocked = RoomModel(4.0, 5.0, 3.0, 180.0, windows=(WINDOW,), boxes=(OBSTACLE,),
                        floor_height_m=1.0)  # fmt: skip
    xs, ys = np.meshgrid(np.linspace(0.05, 3.95, 40), np.linspace(0.05, 4.95, 50))
    pts = np.stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)], axis=1)
    up = np.tile([0.0, 0.0, 1.0], (len(pts), 1))
    e_open = sun_irradiance_lux(open_room, pts, up, sun, np.array([1e5]))[0]
    e_blocked = sun_irradiance_lux(blocked, pts, up, sun, np.array([1e5]))[0]
    # a floor point's beam crosses the box's plane y = 6 at x_b, z_b
    t = (OBSTACLE.lo_m[1] - pts[:, 1]) / sun[0, 1]
    hit_x = pts[:, 0] + t * sun[0, 0]
    hit_z = pts[:, 2] + t * sun[0, 2]
    lo, hi = OBSTACLE.lo_m, OBSTACLE.hi_m
    in_shadow = (hit_x > lo[0]) & (hit_x < hi[0]) & (hit_z > lo[2]) & (hit_z < hi[2])
    lit = e_open > 0
    assert (lit & in_shadow).any() and (lit & ~in_shadow).any()
    np.testing.assert_array_equal(e_blocked[lit & ~in_shadow], e_open[lit & ~in_shadow])
    assert np.all(e_blocked[lit & in_shadow] == 0.0)


# -- against Radiance ---------------------------------------------------------------------

#: rtrace settings of the furnished-room check (documented in docs/benchmarks.md too).
RTRACE = ("-ab", "4", "-ad", "512", "-as", "128", "-aa", "0.15", "-ar", "64", "-lw", "1e-3")
FURNISHED = RoomModel(
    4.0, 5.0, 3.0, 180.0, windows=(Window("front", 0.5, 0.8, 3.0, 1.6, 0.7),),
    boxes=(DESK, CUPBOARD), floor_height_m=0.5,
)  # fmt: skip
CAMERA = (2.0, 1.5, 1.2)


@requires_radiance
@pytest.mark.radiance
def test_furnished_room_radiosity_matches_rtrace_ab4():
    """Median |log10(ours / rtrace -ab 4)| over room pixels (16 x 8 px, 2 x 2 rays, an overcast
    and a sunny hour pooled) <= 0.1, for the synthetic site and the crude render alike.

    Measured: 0.03-0.055 for both (the spread is rtrace's sampling noise at these settings).
    """
    hours = [
        SimpleNamespace(day_of_year=80, altitude_deg=30.0, azimuth_deg=180.0, dni_wm2=0.0,
                        dhi_wm2=200.0, time="overcast"),
        SimpleNamespace(day_of_year=80, altitude_deg=40.0, azimuth_deg=170.0, dni_wm2=700.0,
                        dhi_wm2=100.0, time="clear"),
    ]  # fmt: skip
    errors = _errors_against_rtrace(FURNISHED, hours)
    median = {
        name: float(np.median(np.abs(np.concatenate(per_hour))))
        for name, per_hour in errors.items()
    }
    print("median |log10 error| against rtrace -ab 4:", median)
    assert sum(len(e) for e in errors["site"]) > 100
    assert max(median.values()) <= 0.1


def _errors_against_rtrace(room: RoomModel, hours: list) -> dict[str, list[np.ndarray]]:
    """log10(ours / rtrace -ab 4) over the room pixels (L >= 1 cd/m² in both) of each hour,
    for the synthetic site and the crude render (16 x 8 px, 2 x 2 rays)."""
    from benchmarks.synth_vs_radiance import RadianceRun

    params = sky_parameters_perez1993(
        [h.dni_wm2 for h in hours], [h.dhi_wm2 for h in hours],
        [h.altitude_deg for h in hours], [h.azimuth_deg for h in hours],
        [h.day_of_year for h in hours], ground_reflectance=room.ground_reflectance,
        normalisation="gendaylit",
    )  # fmt: skip
    renderer = RoomRenderer(room, CAMERA, width=16, supersample=2, patch_m=0.5)
    ours = {
        "site": renderer.render(params).lum_cdm2.reshape(len(hours), -1),
        "crude": CrudeRender(room, CAMERA, 16, supersample=2, patch_m=0.5)
        .render(params)
        .reshape(len(hours), -1),
    }
    room_px = renderer.window_fraction.ravel() <= 1e-6
    errors: dict[str, list[np.ndarray]] = {name: [] for name in ours}
    with tempfile.TemporaryDirectory() as folder:
        run = RadianceRun(room, np.asarray(CAMERA), Path(folder), 16, 2)
        for i, hour in enumerate(hours):
            sky_text, _, k = run.sky(hour)
            theirs = run.trace(sky_text, RTRACE, k)
            for name, lum in ours.items():
                keep = room_px & (lum[i] >= 1.0) & (theirs >= 1.0)
                errors[name].append(np.log10(lum[i][keep]) - np.log10(theirs[keep]))
    return errors


def test_faces_turned_from_the_sun_lose_the_sunlit_ground():
    """South sun: the building's north face (toward the room) sees its own shadow, its south
    face the sunlit ground; with no beam nothing changes."""
    room = RoomModel(4.0, 5.0, 3.0, 180.0, windows=(WINDOW,), boxes=(GREY_OBSTACLE,))
    targets = [(0, 2), (0, 3), (0, 5)]  # -y (north, toward the room), +y (south), +z (roof)
    params = sky_parameters_perez1993([800.0, 0.0], [100.0, 200.0], [40.0, 40.0],
                                      [180.0, 180.0], [80, 80])  # fmt: skip
    weight = ground_view_weight_sr(room, targets)
    np.testing.assert_allclose(weight, [np.pi / 2, np.pi / 2, 0.0])
    correction = shaded_ground_cdm2(room, targets, params, weight)
    beam = params.direct_normal_lux[0] * np.sin(np.radians(40.0))
    ground_sun = params.ground_lum_cdm2[0] * beam / params.global_horizontal_lux[0]
    expected_north = -GREY_OBSTACLE.reflectance * (np.pi / 2) * ground_sun / np.pi
    assert correction[0, 0] == pytest.approx(expected_north) and correction[0, 0] <= 0
    assert correction[0, 1] == 0.0 and correction[0, 2] == 0.0
    assert np.all(correction[1] == 0.0)


#: A south window on the first floor facing a building across a 7 m street, over bright
#: paving (so that the street's shadow weighs).
STREET = RoomModel(
    4.0, 5.0, 3.0, 180.0, windows=(Window("front", 0.5, 0.8, 3.0, 1.6, 0.7),),
    boxes=(Box((-6.0, 12.0, -3.0), (16.0, 6.0, 9.0), reflectance=0.35, name="across"),),
    floor_height_m=3.0, ground_reflectance=0.4,
)  # fmt: skip


@requires_radiance
@pytest.mark.radiance
def test_street_light_matches_rtrace_ab4():
    """Sun behind the room, lighting the facade across the street (clear, dim sky: that
    facade lights the room), and sun behind that building, the street in its shadow:
    median |log10(ours / rtrace -ab 4)| over room pixels <= 0.1 in each hour, for the
    crude render and the synthetic site.  Measured: 0.02-0.03 and 0.04-0.07 (rtrace's
    sampling moves them from run to run); without the facade's reflected sunlight
    the first hour is about half a decade too dark, without the street's shadow the
    second 0.15 too bright."""
    hours = [
        SimpleNamespace(day_of_year=172, altitude_deg=20.0, azimuth_deg=20.0, dni_wm2=700.0,
                        dhi_wm2=40.0, time="sun behind the room"),
        SimpleNamespace(day_of_year=172, altitude_deg=25.0, azimuth_deg=180.0, dni_wm2=700.0,
                        dhi_wm2=60.0, time="sun behind the building"),
    ]  # fmt: skip
    for name, per_hour in _errors_against_rtrace(STREET, hours).items():
        for hour, error in zip(hours, per_hour, strict=True):
            print(hour.time, name, "median log10 error", float(np.median(error)))
            assert error.size > 50
            assert np.median(np.abs(error)) <= 0.1, (hour.time, name)
