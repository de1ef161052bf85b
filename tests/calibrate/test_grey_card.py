"""Tests of calibrate.grey_card: factor, regions, warnings and bad readings."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from ndfield.calibrate.grey_card import (
    BoxRegion,
    CircleRegion,
    GreyCardWarning,
    apply_grey_card,
    grey_card_factor,
    region_mask,
)
from ndfield.units import luminance_cdm2, radiance_from_luminance


def scene(card_cdm2=50.0):
    lum = np.full((40, 60), 5.0)
    lum[10:20, 30:40] = card_cdm2  # the card
    return radiance_from_luminance(lum)


def test_factor_box_region():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        result = grey_card_factor(scene(), BoxRegion(30, 10, 40, 20), 80.0)
    assert result.factor == pytest.approx(1.6, rel=1e-6)
    assert result.image_cdm2 == pytest.approx(50.0, rel=1e-6)
    assert result.n_pixels == 100
    assert result.warnings == ()
    scaled = apply_grey_card(scene(), result)
    assert float(luminance_cdm2(scaled)[15, 35]) == pytest.approx(80.0, rel=1e-5)


def test_factor_circle_region():
    result = grey_card_factor(scene(), CircleRegion(35.0, 15.0, 4.0), 60.0)
    assert result.factor == pytest.approx(1.2, rel=1e-6)
    assert result.n_pixels == int(region_mask(CircleRegion(35.0, 15.0, 4.0), (40, 60)).sum())


def test_factor_out_of_range_warns():
    with pytest.warns(GreyCardWarning, match="outside 0.5-2"):
        result = grey_card_factor(scene(), BoxRegion(30, 10, 40, 20), 500.0)
    assert result.factor == pytest.approx(10.0, rel=1e-6)
    assert len(result.warnings) == 1
    with pytest.warns(GreyCardWarning, match="outside"):
        grey_card_factor(scene(), BoxRegion(30, 10, 40, 20), 20.0)


def test_readings_changed_during_capture_warns():
    with pytest.warns(GreyCardWarning, match="changed by 20 %"):
        result = grey_card_factor(scene(), BoxRegion(30, 10, 40, 20), 50.0, 60.0)
    assert result.meter_cdm2 == pytest.approx(55.0)
    assert result.readings_cdm2 == (50.0, 60.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        grey_card_factor(scene(), BoxRegion(30, 10, 40, 20), 50.0, 54.0)  # 8 %: fine


@pytest.mark.parametrize("reading", [0.0, -3.0, float("nan"), float("inf")])
def test_bad_reading_is_a_clear_error(reading):
    with pytest.raises(ValueError, match="reading"):
        grey_card_factor(scene(), BoxRegion(30, 10, 40, 20), reading)
    with pytest.raises(ValueError, match="after luminance reading"):
        grey_card_factor(scene(), BoxRegion(30, 10, 40, 20), 50.0, reading)


def test_empty_region_and_dark_card():
    with pytest.raises(ValueError, match="holds no pixel"):
        grey_card_factor(scene(), BoxRegion(100, 100, 110, 110), 50.0)
    with pytest.raises(ValueError, match="mean luminance 0"):
        grey_card_factor(scene(card_cdm2=0.0), BoxRegion(30, 10, 40, 20), 50.0)


def test_invalid_pixels_excluded():
    img = scene()
    img[12, 32] = np.nan
    valid = np.ones((40, 60), bool)
    valid[10, 30:40] = False
    img[10, 30:40] = 1e6  # saturated row, marked invalid
    result = grey_card_factor(img, BoxRegion(30, 10, 40, 20), 90.0, valid=valid)
    assert result.factor == pytest.approx(1.8, rel=1e-6)
    assert result.n_pixels == 89


def test_luminance_input_and_apply_checks():
    lum = np.full((8, 8), 10.0)
    result = grey_card_factor(lum, BoxRegion(0, 0, 4, 4), 12.0)
    assert result.factor == pytest.approx(1.2)
    with pytest.raises(ValueError):
        apply_grey_card(lum, 0.0)
    with pytest.raises(TypeError):
        region_mask((0, 0, 1, 1), (8, 8))
