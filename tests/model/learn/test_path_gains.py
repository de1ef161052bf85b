"""Tests for model/learn/path_gains.py: fitted path gains recover what a crude model got wrong."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ndfield.model.inputs.crude_render import CrudeRender
from ndfield.model.inputs.room import Box, RoomModel, Window
from ndfield.model.inputs.sky_perez1993 import sky_parameters_perez1993
from ndfield.model.learn.crude.path_gains import FITTED_PATHS, fit_path_gains, pixel_surfaces

ROOM = RoomModel(
    4.0, 5.0, 3.0, 180.0, windows=(Window("front", 0.5, 0.8, 3.0, 1.6, 0.7),),
    boxes=(Box((1.0, 3.0, 0.0), (1.5, 0.8, 0.75), reflectance=0.4, name="desk"),),
)  # fmt: skip
CAMERA = (2.0, 1.5, 1.2)


def _month(n_days: int = 12, seed: int = 0):
    """Hourly skies of ``n_days`` days (8 daylight hours each): clear, mixed and overcast."""
    rng = np.random.default_rng(seed)
    hours = np.tile(np.arange(8), n_days)
    day = np.repeat(np.arange(n_days), 8)
    alt = 10.0 + 35.0 * np.sin(np.pi * (hours + 0.5) / 8)
    az = 110.0 + 140.0 * (hours + 0.5) / 8 + day
    clear = rng.uniform(size=n_days)[day]
    dni = 850.0 * clear * np.sin(np.radians(alt)) ** 0.3
    dhi = 60.0 + 250.0 * (1.0 - clear)
    params = sky_parameters_perez1993(dni, dhi, alt, az, 60 + day)
    return params, day


@pytest.fixture(scope="module")
def crude():
    return CrudeRender.for_room(ROOM, CAMERA, 16, patch_m=0.5)


def _usable(parts):
    return parts["sun_disc"] <= 0


def test_known_gains_are_recovered_and_hold_on_other_days(crude, monkeypatch):
    """Gains apart from each other, recovered without the diffuse-bounce prior (a month of
    mixed skies tells the two paths apart)."""
    import ndfield.model.learn.crude.path_gains as path_gains

    monkeypatch.setattr(path_gains, "TIE_H", 0.0)
    params, day = _month()
    parts = crude.components(params)
    truth_gain = {"diffuse": 0.8, "sun_bounce": 1.25, "sun_direct": 0.9}
    captured = sum(truth_gain[k] * parts[k] for k in FITTED_PATHS) + parts["sun_disc"]
    fit = fit_path_gains(parts, captured, _usable(parts), pixel_surfaces(crude), day)
    for key, value in truth_gain.items():
        assert fit.pooled[key] == pytest.approx(value, rel=0.05), key
    others, _ = _month(6, seed=1)
    parts2 = crude.components(others)
    expected = sum(truth_gain[k] * parts2[k] for k in FITTED_PATHS) + parts2["sun_disc"]
    lit = expected > 1.0
    err = np.abs(np.log10(fit.apply(parts2)[lit]) - np.log10(expected[lit]))
    crude_err = np.abs(np.log10(np.maximum(crude.render(others)[lit], 1e-9) / expected[lit]))
    assert np.median(err) < 0.01 < np.median(crude_err)


def test_a_sun_patch_a_few_centimetres_off_is_not_taken_for_a_dark_room(crude):
    """Captures of the room with its window 10 cm lower: the sharp sun keeps a gain near 1
    (the patches' edges are outliers), not the gain 0 a squared relative error would give."""
    params, day = _month()
    parts = crude.components(params)
    shifted = dataclasses.replace(ROOM, windows=(dataclasses.replace(ROOM.windows[0], sill_m=0.7),))
    captured = CrudeRender.for_room(shifted, CAMERA, 16, patch_m=0.5).render(params)
    fit = fit_path_gains(parts, captured, _usable(parts), pixel_surfaces(crude), day)
    assert 0.8 < fit.pooled["sun_direct"] < 1.25
    assert fit.ridge_h in fit.fold_mse and all(np.isfinite(list(fit.fold_mse.values())))


def test_a_path_the_captures_never_show_follows_the_one_sharing_its_glass(crude):
    """Overcast captures only: the sun bounce takes the diffuse light's gain (same glazing,
    same surfaces), the sun patches keep the crude model's."""
    _, day = _month()
    n = len(day)
    params = sky_parameters_perez1993(
        np.zeros(n), np.full(n, 200.0), np.full(n, 30.0), np.full(n, 180.0), 60 + day
    )
    parts = crude.components(params)
    assert parts["sun_direct"].max() == 0.0
    captured = 0.7 * parts["diffuse"]
    faces = pixel_surfaces(crude)
    fit = fit_path_gains(parts, captured, _usable(parts), faces, day)
    assert fit.pooled["diffuse"] == pytest.approx(0.7, rel=0.05)
    room = faces >= 0  # seen through a window, the sun shares the pixel's diffuse gain
    np.testing.assert_allclose(fit.gains["sun_direct"][room], 1.0)
    np.testing.assert_allclose(fit.gains["sun_direct"][~room], fit.gains["diffuse"][~room])
    np.testing.assert_allclose(fit.gains["sun_bounce"], 0.7, rtol=0.03)


def test_diffuse_and_bounce_are_one_factor_where_the_month_cannot_tell_them_apart(crude):
    """Sky and sun light rising together in every hour: the split between the two paths is
    the prior's, one common factor, where alone the ridge would leave them apart."""
    params, day = _month()
    parts = dict(crude.components(params))
    parts["sun_bounce"] = 0.5 * parts["diffuse"]  # the same shape in time, pixel by pixel
    captured = 0.7 * (parts["diffuse"] + parts["sun_bounce"]) + parts["sun_direct"]
    captured = captured + parts["sun_disc"]
    faces = pixel_surfaces(crude)
    fit = fit_path_gains(parts, captured, _usable(parts), faces, day)
    room = faces >= 0
    np.testing.assert_allclose(fit.gains["diffuse"][room], 0.7, rtol=0.03)
    np.testing.assert_allclose(fit.gains["sun_bounce"][room], 0.7, rtol=0.03)
    assert fit.pooled["diffuse"] == pytest.approx(fit.pooled["sun_bounce"], rel=0.02)


def test_a_few_pixels_far_from_the_room_do_not_set_its_pooled_gain(crude):
    """Pixels the crude model shows 20x too bright (a window edge put where the captures see
    a wall) keep their own gain; the room's pooled gain stays that of the other pixels."""
    params, day = _month()
    parts = crude.components(params)
    faces = pixel_surfaces(crude)
    gain = np.full(faces.shape, 0.6)
    rows, cols = np.nonzero(faces >= 0)
    pick = np.random.default_rng(5).choice(len(rows), size=len(rows) // 12, replace=False)
    gain[rows[pick], cols[pick]] = 0.03
    captured = gain[None] * sum(parts[k] for k in FITTED_PATHS) + parts["sun_disc"]
    fit = fit_path_gains(parts, captured, _usable(parts), faces, day)
    assert fit.pooled["diffuse"] == pytest.approx(0.6, rel=0.1)
    assert fit.pooled["sun_bounce"] == pytest.approx(0.6, rel=0.1)
    assert np.median(fit.gains["diffuse"][rows[pick], cols[pick]]) < 0.1


def test_bad_inputs_are_refused(crude):
    params, day = _month(4)
    parts = crude.components(params)
    captured = crude.render(params)
    with pytest.raises(ValueError, match="shape"):
        fit_path_gains(parts, captured[:, :, :8], _usable(parts), pixel_surfaces(crude), day)
    with pytest.raises(ValueError, match="usable"):
        fit_path_gains(parts, captured, np.zeros(captured.shape, bool), pixel_surfaces(crude), day)


def test_one_day_of_captures_takes_the_middle_strength(crude):
    params, day = _month(1)
    parts = crude.components(params)
    captured = 0.8 * crude.render(params)
    fit = fit_path_gains(parts, captured, _usable(parts), pixel_surfaces(crude), day)
    assert fit.fold_mse == {} and fit.ridge_h == 10.0
    assert fit.pooled["diffuse"] == pytest.approx(0.8, rel=0.05)


def test_a_few_hours_calibrated_wrong_do_not_shift_the_gains(crude, monkeypatch):
    """One hour in eight captured 1.8x too bright (a grey card misread): the gains stay
    those of the other hours, where weighting every hour alike shifts them."""
    import ndfield.model.learn.crude.path_gains as path_gains

    params, day = _month()
    parts = crude.components(params)
    truth_gain = {"diffuse": 0.8, "sun_bounce": 0.8, "sun_direct": 0.9}
    captured = sum(truth_gain[k] * parts[k] for k in FITTED_PATHS) + parts["sun_disc"]
    captured[::8] *= 1.8

    def worst_error(fit):
        return max(abs(fit.pooled[k] / v - 1.0) for k, v in truth_gain.items())

    fit = fit_path_gains(parts, captured, _usable(parts), pixel_surfaces(crude), day)
    monkeypatch.setattr(path_gains, "_HOUR_HUBER_DECADES", np.inf)  # every hour alike
    alike = fit_path_gains(parts, captured, _usable(parts), pixel_surfaces(crude), day)
    assert worst_error(fit) < 0.03 < worst_error(alike)  # measured: 1.2 % and 5.7 %


def test_the_sunlit_facade_across_the_street_shares_the_glass_with_the_sky():
    """Captures whose room sun patches are 0.6 as bright as the crude model's and whose
    glass passes 0.8 of what the model says: the room's sun-patch gain falls to 0.6, and
    the facade seen through the window takes the 0.8 of its pixel's diffuse light."""
    across = Box((-6.0, 12.0, -3.0), (16.0, 6.0, 9.0), reflectance=0.35, name="across")
    room = dataclasses.replace(ROOM, boxes=(across,), floor_height_m=3.0)
    street = CrudeRender.for_room(room, CAMERA, 16, patch_m=0.5)
    hours = np.arange(96)
    day = hours // 8
    # even days the sun behind the room, lighting the facade; odd days through the window
    behind = day % 2 == 0
    az = np.where(behind, 0.0, 180.0) - 40.0 + 10.0 * (hours % 8)
    alt = np.where(behind, 15.0, 35.0)
    params = sky_parameters_perez1993(np.full(96, 700.0), np.full(96, 60.0), alt, az, 172 + day)
    parts = street.components(params)
    faces = pixel_surfaces(street)
    outside = faces < 0
    assert (parts["sun_direct"][:, outside] > 0).any()  # the camera sees the sunlit facade
    glass = np.where(outside, 0.8, 1.0)[None]
    scale = np.where(outside, 0.8, 0.6)[None]
    captured = glass * parts["diffuse"] + parts["sun_bounce"] + scale * parts["sun_direct"]
    fit = fit_path_gains(parts, captured + parts["sun_disc"], _usable(parts), faces, day)
    seen = outside & (parts["sun_direct"] > 0).any(axis=0)
    np.testing.assert_allclose(fit.gains["sun_direct"][seen], 0.8, rtol=0.05)
    np.testing.assert_allclose(fit.gains["sun_direct"][outside], fit.gains["diffuse"][outside])
    assert fit.pooled["sun_direct"] == pytest.approx(0.6, rel=0.1)
