"""Tests for model/inputs/glazing.py: Fresnel panes, Radiance's glass, and rooms that use them."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from ndfield.model.inputs.crude_render import CrudeRender
from ndfield.model.inputs.glazing import (
    glazing_transmittance,
    pane_transmittance,
    radiance_glass_transmissivity,
)
from ndfield.model.inputs.room import RoomModel, RoomModelError, Window, room_to_radiance
from ndfield.model.inputs.sky_perez1993 import sky_parameters_perez1993
from tests.conftest import requires_radiance

COS = np.cos(np.radians([0.0, 20.0, 40.0, 60.0, 70.0, 80.0, 89.0]))


@pytest.mark.parametrize("panes", [1, 2, 3])
@pytest.mark.parametrize("tau", [0.2, 0.6, 0.8])
def test_transmittance_is_the_given_one_at_normal_incidence_and_falls_to_zero(panes, tau):
    t = glazing_transmittance(tau, COS, panes)
    assert t[0] == pytest.approx(tau, rel=1e-9)
    assert np.all(np.diff(t) < 0)
    assert glazing_transmittance(tau, 0.0, panes) == 0.0
    assert np.all(glazing_transmittance(tau, -COS, panes) == t)  # either side


def test_more_panes_fall_faster_and_zero_panes_never_fall():
    one, two = glazing_transmittance(0.6, COS, 1), glazing_transmittance(0.6, COS, 2)
    # at grazing angles (a tinted single pane loses more to its longer path near normal)
    assert np.all(two[3:] / two[0] < one[3:] / one[0])
    np.testing.assert_array_equal(glazing_transmittance(0.6, COS, 0), 0.6)
    # clear glass keeps ~0.9 of its normal transmittance at 60° and about half at 80°
    clear = glazing_transmittance(0.86, COS, 1) / 0.86
    assert clear[3] == pytest.approx(0.91, abs=0.02) and clear[5] == pytest.approx(0.5, abs=0.07)


def test_clearer_than_glass_keeps_the_clearest_shape():
    clear = glazing_transmittance(0.918, COS, 1)  # (1 - r) / (1 + r): no absorption at all
    beyond = glazing_transmittance(0.97, COS, 1)
    np.testing.assert_allclose(beyond / 0.97, clear / 0.918, atol=2e-3)
    assert beyond[0] == pytest.approx(0.97)


def test_one_pane_is_radiance_glass_at_normal_incidence():
    for tau in (0.3, 0.6, 0.88):
        t0 = radiance_glass_transmissivity(tau)
        assert pane_transmittance(tau, 1) == pytest.approx(tau, rel=1e-9)
        assert glazing_transmittance(tau, 1.0, 1) == pytest.approx(tau)
        assert 0 < t0 < 1


def test_bad_values_are_refused():
    with pytest.raises(ValueError, match="panes"):
        glazing_transmittance(0.6, COS, 4)
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        glazing_transmittance(1.2, COS, 1)
    base = {"width": 4, "depth": 5, "height": 3}
    window = {"wall": "front", "offset": 0.5, "sill": 0.8, "width": 2, "height": 1.5}
    for bad in (1.5, -1, True, 9):
        with pytest.raises(RoomModelError, match="panes"):
            RoomModel.from_dict({**base, "windows": [{**window, "panes": bad}]}, source="s.toml")
    room = RoomModel.from_dict({**base, "windows": [{**window, "panes": 2}]}, source="s")
    assert room.windows[0].panes == 2


@requires_radiance
@pytest.mark.radiance
@pytest.mark.parametrize(("panes", "rtol"), [(1, 5e-3), (2, 0.1)])
def test_transmittance_matches_radiance_glass_at_every_angle(panes, rtol):
    """A pane (or two, 12 mm apart) of Radiance ``glass`` in front of a uniform glow hemisphere:
    what rtrace -ab 0 sees through it at each angle is our transmittance, within 0.5 % for one
    pane.  Two panes differ by up to 7 % at 65-85°: we follow each polarisation through the
    stack, Radiance's glass returns unpolarised light from each pane."""
    from benchmarks.glazing import ANGLES_DEG, TAU_NORMAL, radiance_transmittance

    ours = glazing_transmittance(TAU_NORMAL, np.cos(np.radians(ANGLES_DEG)), panes)
    np.testing.assert_allclose(ours, radiance_transmittance(panes), rtol=rtol)


ROOM = RoomModel(
    4.0, 5.0, 3.0, 180.0, windows=(Window("front", 0.5, 0.8, 3.0, 1.6, 0.7, panes=1),),
)  # fmt: skip
PARAMS = sky_parameters_perez1993(
    [0.0, 700.0], [150.0, 80.0], [30.0, 60.0], [180.0, 200.0], [80, 170]
)  # fmt: skip


def test_a_pane_darkens_the_room_most_where_the_light_comes_in_steeply():
    """Same room with a constant glazing and with one pane: every pixel darkens, by less than
    the constant would say at 0° and by more where the sun shines in at 60° altitude."""
    constant = dataclasses.replace(ROOM, windows=(dataclasses.replace(ROOM.windows[0], panes=0),))
    camera = (2.0, 1.5, 1.2)
    pane = CrudeRender(ROOM, camera, 16, patch_m=0.5).render(PARAMS)
    flat = CrudeRender(constant, camera, 16, patch_m=0.5).render(PARAMS)
    lit = flat > 1.0
    ratio = pane[lit] / flat[lit]
    assert ratio.max() <= 1.0 + 1e-6 and ratio.min() > 0.5
    sunny = (pane[1] / np.maximum(flat[1], 1e-9))[flat[1] > 1.0]
    assert np.median(sunny) < np.median((pane[0] / np.maximum(flat[0], 1e-9))[flat[0] > 1.0])


def test_operator_stays_exact_with_panes():
    crude = CrudeRender(ROOM, (2.0, 1.5, 1.2), 16, patch_m=0.5)
    fast, slow = crude.render(PARAMS).astype(np.float64), crude.render_direct(PARAMS)
    floor = 1e-3 * slow.reshape(2, -1).max(axis=1)[:, None, None]
    assert (np.abs(fast - slow) / np.maximum(np.abs(slow), floor)).max() < 1e-5


def test_radiance_scene_has_glass_panes():
    one = room_to_radiance(ROOM)
    assert "void glass" in one and "void trans" not in one
    two = dataclasses.replace(ROOM, windows=(dataclasses.replace(ROOM.windows[0], panes=2),))
    text = room_to_radiance(two)
    assert text.count("_pane1") == 1 and text.count(" glass ") == 1
