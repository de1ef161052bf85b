"""Tests for model/learn/preprocess.py."""

from __future__ import annotations

import numpy as np
import pytest

from ndfield.model.learn.preprocess import FeatureRanges, LuminanceTransform, choose_gamma


@pytest.mark.parametrize("gamma", [1.0, 1.5, 3.7])
def test_round_trip_from_zero_to_the_sun(gamma):
    transform = LuminanceTransform(gamma=gamma)
    lum = np.array([0.0, 2e-3, 0.01, 1.0, 250.0, 8.5e5, 1.6e9])
    back = transform.inverse(transform.forward(lum))
    assert back[0] == 0.0
    np.testing.assert_allclose(back[1:], lum[1:], rtol=2e-5)


def test_forward_is_bounded_and_finite():
    transform = LuminanceTransform(gamma=1.5)
    y = transform.forward([np.nan, -5.0, 0.0, np.inf, 1e12])
    assert np.all(np.isfinite(y)) and y.min() >= 0 and y.max() <= 1


def test_inverse_clips_out_of_range_predictions():
    transform = LuminanceTransform(gamma=1.5)
    assert transform.inverse([-0.2])[0] == 0.0
    assert transform.inverse([1.3])[0] == pytest.approx(1.6e9, rel=1e-5)


def test_choose_gamma_centres_the_mean():
    rng = np.random.default_rng(0)
    lum = 10 ** rng.normal(1.5, 1.0, size=5000)
    gamma = choose_gamma(lum)
    assert LuminanceTransform(gamma=gamma).forward(lum).mean() == pytest.approx(0.5, abs=1e-3)


def test_choose_gamma_all_black_returns_bound():
    assert choose_gamma(np.zeros(10)) == 20.0


def test_feature_ranges_are_fixed_not_data_driven():
    ranges = FeatureRanges()
    np.testing.assert_allclose(ranges.scale([0, 683.5, 1367], ranges.dni_wm2), [0, 0.5, 1])
    assert ranges.scale([2000], ranges.dni_wm2)[0] == 1.0
