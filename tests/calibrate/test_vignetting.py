"""Tests of calibrate.vignetting: fits recover known fall-off; profiles round-trip on disk."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ndfield import geometry as geo
from ndfield.calibrate.vignetting import (
    PROFILE_FORMAT,
    VignettingProfile,
    characterise_vignetting_uniform,
    correct_vignetting,
    fit_vignetting_series,
    load_profile,
    load_profiles,
    profile_key,
    save_profile,
    vignetting_correction_map,
)
from ndfield.geometry import FisheyeLens

TRUE_COEF = (1.0, 0.0, -2.0e-5, -4.0e-7, 1.5e-9)  # V(90) = 1 - 0.162 - 0.2916 + 0.0984 = 0.645


def true_v(theta_deg):
    return np.polynomial.polynomial.polyval(np.asarray(theta_deg, float), TRUE_COEF)


def test_fit_series_recovers_known_polynomial():
    theta = np.arange(0.0, 91.0, 7.5)
    lum = 4321.0 * true_v(theta)
    profile = fit_vignetting_series(theta, lum, lens="Test 8mm", f_number=11.0, degree=4)
    assert profile.coefficients[0] == 1.0
    grid = np.linspace(0, 90, 91)
    np.testing.assert_allclose(profile.relative_illumination(grid), true_v(grid), atol=1e-9)
    assert profile.rms_residual < 1e-9
    assert profile.theta_max_deg == 90.0
    assert profile.method == "target series"


def test_fit_series_without_on_axis_sample_is_normalised():
    theta = np.arange(5.0, 86.0, 5.0)
    lum = 800.0 * true_v(theta)
    profile = fit_vignetting_series(theta, lum, lens="Test", f_number=8, degree=4)
    assert profile.relative_illumination(0.0) == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(profile.relative_illumination(theta), true_v(theta), atol=1e-8)


def test_fit_series_noisy_data():
    rng = np.random.default_rng(3)
    theta = np.repeat(np.arange(0.0, 91.0, 5.0), 3)
    lum = 1000.0 * true_v(theta) * (1 + 0.01 * rng.standard_normal(theta.size))
    profile = fit_vignetting_series(theta, lum, lens="Test", f_number=8, degree=4)
    grid = np.linspace(0, 90, 46)
    np.testing.assert_allclose(profile.relative_illumination(grid), true_v(grid), atol=0.02)
    assert 0.003 < profile.rms_residual < 0.02


def test_fit_series_too_few_samples():
    with pytest.raises(ValueError, match="at least 6 valid samples"):
        fit_vignetting_series([0, 30, 60, 90], [1, 0.9, 0.8, 0.6], lens="x", f_number=8)


def test_fit_series_failed_fit_rejected():
    theta = np.arange(0.0, 91.0, 10.0)
    lum = np.clip(1.0 - theta / 85.0, 0.001, None)  # falls to nothing: not a lens
    with pytest.raises(ValueError, match="falls below"):
        fit_vignetting_series(theta, lum, lens="x", f_number=8, degree=1)


def test_fit_series_length_mismatch():
    with pytest.raises(ValueError, match="angles but"):
        fit_vignetting_series([0, 10], [1.0], lens="x", f_number=8)


@pytest.mark.parametrize("projection", ["equidistant", "equisolid"])
def test_uniform_field_recovers_profile_and_correction_flattens(projection):
    n = 200
    dirs, valid = geo.fisheye_directions(n, geo.FisheyeLens(projection))
    theta = np.degrees(np.arccos(np.clip(dirs[..., 1], -1, 1)))
    rng = np.random.default_rng(5)
    captures = []
    for level in (900.0, 1100.0):  # the field's level may differ between captures
        lum = level * true_v(theta) * (1 + 0.02 * rng.standard_normal((n, n)))
        captures.append(np.where(valid, lum, 0.0))
    profile = characterise_vignetting_uniform(
        captures, fisheye=FisheyeLens(projection), lens="Test 8mm", f_number=11, degree=4
    )
    grid = np.linspace(0, 88, 45)
    np.testing.assert_allclose(profile.relative_illumination(grid), true_v(grid), atol=0.01)
    corrected = correct_vignetting(captures[0], profile, FisheyeLens(projection))
    ratio = corrected[valid] / 900.0
    assert abs(np.median(ratio) - 1) < 0.01
    assert corrected.dtype == np.float32


def test_correct_vignetting_rgb_and_map():
    profile = VignettingProfile("L", 8.0, TRUE_COEF, 90.0, 0.0, 10, "target series")
    n = 64
    dirs, valid = geo.fisheye_directions(n)
    theta = np.degrees(np.arccos(np.clip(dirs[..., 1], -1, 1)))
    rgb = np.repeat((2.0 * true_v(theta))[..., None], 3, axis=-1)
    out = correct_vignetting(rgb, profile)
    np.testing.assert_allclose(out[valid], 2.0, rtol=1e-5)
    corr = vignetting_correction_map(profile, n)
    assert np.all(corr[~valid] == 1.0)


def test_correction_map_warns_beyond_measured_range():
    profile = VignettingProfile("L", 8.0, (1.0, -1e-3), 60.0, 0.0, 10, "target series")
    with pytest.warns(UserWarning, match="measured to 60.0 deg"):
        corr = vignetting_correction_map(profile, 32, lens=FisheyeLens("equidistant", 180.0))
    # held at V(60) beyond 60 deg
    assert corr.max() == pytest.approx(1 / 0.94, rel=1e-5)


def test_profiles_round_trip_json(tmp_path):
    path = tmp_path / "profiles" / "vignetting.json"
    a = fit_vignetting_series(
        np.arange(0, 91, 10.0), 100 * true_v(np.arange(0, 91, 10.0)), lens="Sigma 8mm", f_number=11
    )
    b = VignettingProfile("Sigma 8mm", 5.6, (1.0, 0.0, -3e-5), 90.0, 0.01, 12, "uniform field")
    save_profile(path, a)
    save_profile(path, b)
    assert sorted(load_profiles(path)) == ["Sigma 8mm @ f/11", "Sigma 8mm @ f/5.6"]
    back = load_profile(path, "Sigma 8mm", 11)
    assert back == a
    data = json.loads(path.read_text())
    assert data["format"] == PROFILE_FORMAT
    assert not list(path.parent.glob(".*partial"))
    # replacing a profile keeps one entry per key
    save_profile(path, a)
    assert len(load_profiles(path)) == 2


def test_load_profile_missing(tmp_path):
    path = tmp_path / "v.json"
    assert load_profiles(path) == {}
    save_profile(path, VignettingProfile("A", 8.0, (1.0, -1e-4), 90.0, 0.0, 8, "target series"))
    with pytest.raises(KeyError, match="no vignetting profile for 'B @ f/8'.*A @ f/8"):
        load_profile(path, "B", 8)


def test_load_profiles_rejects_other_files(tmp_path):
    path = tmp_path / "v.json"
    path.write_text('{"something": 1}')
    with pytest.raises(ValueError, match="not an ndfield-vignetting-1 file"):
        load_profiles(path)
    path.write_text("not json")
    with pytest.raises(ValueError, match="not a JSON"):
        load_profiles(path)


def test_profile_key_checks():
    assert profile_key(" Sigma 4.5mm ", 8.0) == "Sigma 4.5mm @ f/8"
    with pytest.raises(ValueError):
        profile_key("", 8)
    with pytest.raises(ValueError):
        profile_key("x", 0)
