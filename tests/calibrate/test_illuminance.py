"""Tests of calibrate.illuminance against closed-form illuminances."""

from __future__ import annotations

import numpy as np
import pytest

from ndfield import geometry as geo
from ndfield.calibrate.illuminance import (
    ev_fisheye_lux,
    ev_panorama_lux,
    luminance_map,
    panorama_ev_weights,
)
from ndfield.geometry import FisheyeLens
from ndfield.units import radiance_from_luminance


@pytest.mark.parametrize("projection", list(geo.PROJECTIONS))
def test_uniform_sky_gives_pi_l(projection):
    lum = np.full((90, 90), 2500.0)
    assert ev_fisheye_lux(lum, FisheyeLens(projection, 180.0)) == pytest.approx(
        np.pi * 2500.0, rel=1e-9
    )


@pytest.mark.parametrize("projection", ["equidistant", "equisolid", "stereographic"])
def test_uniform_sky_wider_than_180_still_pi_l(projection):
    """Pixels behind the view plane (fov 190 deg) add nothing to Ev."""
    lum = np.full((80, 80), 1000.0)
    assert ev_fisheye_lux(lum, FisheyeLens(projection, 190.0)) == pytest.approx(
        np.pi * 1000.0, rel=1e-9
    )


def test_uniform_sky_rgb_input():
    rgb = radiance_from_luminance(np.full((64, 64), 179.0))
    assert ev_fisheye_lux(rgb, primaries="radiance") == pytest.approx(np.pi * 179.0, rel=1e-6)
    assert luminance_map(rgb).shape == (64, 64)


@pytest.mark.parametrize("theta_deg", [0.0, 40.0, 70.0])
def test_small_source_at_known_angle(theta_deg):
    """A 2-degree disc of luminance Ls at angle theta: Ev = Ls * omega * cos(theta)."""
    n = 400
    dirs, valid = geo.fisheye_directions(n)
    axis = geo.camera_basis(0.0, 0.0)
    source = np.cos(np.radians(theta_deg)) * axis[2] + np.sin(np.radians(theta_deg)) * axis[0]
    disc = valid & (np.degrees(np.arccos(np.clip(dirs @ source, -1, 1))) <= 2.0)
    lum = np.where(disc, 1e6, 0.0)
    omega = geo.fisheye_solid_angles(n)[disc].sum()
    assert omega == pytest.approx(2 * np.pi * (1 - np.cos(np.radians(2.0))), rel=0.06)
    expected = 1e6 * omega * np.cos(np.radians(theta_deg))
    assert ev_fisheye_lux(lum) == pytest.approx(expected, rel=2e-3)


def test_nan_and_invalid_pixels_ignored():
    lum = np.full((64, 64), 100.0)
    lum[10, 30] = np.nan
    lum[20, 20] = -5.0
    value = ev_fisheye_lux(lum)
    assert np.isfinite(value) and value < np.pi * 100.0
    assert value == pytest.approx(np.pi * 100.0, rel=1e-2)
    mask = np.zeros((64, 64), bool)
    assert ev_fisheye_lux(lum, valid=mask) == 0.0


@pytest.mark.parametrize("yaw,pitch", [(0.0, 0.0), (123.0, 30.0), (250.0, -60.0), (0.0, 90.0)])
def test_panorama_uniform_gives_pi_l(yaw, pitch):
    pano = np.full((128, 256), 300.0)
    assert ev_panorama_lux(pano, yaw, pitch) == pytest.approx(np.pi * 300.0, rel=1e-3)


def test_panorama_horizontal_illuminance_of_upper_hemisphere():
    pano = np.zeros((64, 128))
    pano[:32] = 1000.0  # sky only
    assert ev_panorama_lux(pano, 0.0, 90.0) == pytest.approx(np.pi * 1000.0, rel=1e-3)
    assert ev_panorama_lux(pano, 0.0, 0.0) == pytest.approx(np.pi * 1000.0 / 2, rel=1e-3)


def test_panorama_point_source_cosine():
    width = 256
    pano = np.zeros((width // 2, width))
    row, col = 40, 60
    pano[row, col] = 1e7
    direction = geo.equirect_directions(width)[row, col]
    omega = geo.equirect_solid_angles(width)[row, col]
    for yaw, pitch in [(0.0, 0.0), (80.0, 20.0)]:
        cos = max(float(direction @ geo.direction_from_angles(yaw, pitch)), 0.0)
        assert ev_panorama_lux(pano, yaw, pitch) == pytest.approx(1e7 * omega * cos, rel=1e-9)


def test_panorama_and_cut_fisheye_agree():
    """Ev of a smooth sky from the panorama and from a fisheye view cut out of it."""
    dirs = geo.equirect_directions(256)
    pano = 2000.0 + 1500.0 * np.maximum(dirs[..., 2], 0) + 800.0 * dirs[..., 0]
    for yaw, pitch in [(90.0, 0.0), (200.0, 25.0)]:
        img, _ = geo.panorama_to_fisheye(pano, yaw, pitch, 160)
        assert ev_fisheye_lux(img) == pytest.approx(ev_panorama_lux(pano, yaw, pitch), rel=5e-3)


def test_panorama_weights_and_shape_check():
    weights = panorama_ev_weights(64, 0.0, 0.0)
    assert weights.sum() == pytest.approx(np.pi, rel=2e-3)
    assert weights.min() >= 0
    with pytest.raises(ValueError, match="width = 2 x height"):
        ev_panorama_lux(np.ones((10, 10)), 0.0)
