"""Tests of the procedural scene radiance (ndfield/synthetic/scene.py)."""

from __future__ import annotations

import numpy as np
import pytest

from ndfield.geometry import disc_solid_angle_sr
from ndfield.synthetic.scene import (
    FISHEYE_VIEW,
    SUN_LUMINANCE_CDM2,
    equirect_scene,
    fisheye_directions,
    fisheye_pixel_from_direction,
    fisheye_scene,
    uniform_scene,
)
from ndfield.units import (
    SUN_DIAMETER_DEG,
    luminance_cdm2,
    panorama_azimuth_deg,
    panorama_elevation_deg,
)

SUN_SOLID_ANGLE_SR = disc_solid_angle_sr(SUN_DIAMETER_DEG)


def fisheye_pixel_solid_angle_sr(size_px: int) -> np.ndarray:
    """Solid angle of each pixel of an equidistant 180° fisheye: (π/2R)² sinθ/θ."""
    coords = np.arange(size_px, dtype=np.float64)
    radius = size_px / 2.0
    r = np.hypot(coords[None, :] - (size_px - 1) / 2, coords[:, None] - (size_px - 1) / 2)
    theta = r / radius * np.pi / 2
    ratio = np.where(theta > 0, np.sin(theta) / np.where(theta > 0, theta, 1.0), 1.0)
    return (np.pi / 2 / radius) ** 2 * ratio


def test_fisheye_shape_dtype_circle():
    scene = fisheye_scene(96)
    assert scene.radiance.shape == (96, 96, 3)
    assert scene.radiance.dtype == np.float32
    assert np.all(np.isfinite(scene.radiance)) and np.all(scene.radiance >= 0)
    coords = np.arange(96) - 47.5
    inside = np.hypot(coords[None, :], coords[:, None]) <= 48
    np.testing.assert_array_equal(scene.valid_mask, inside)
    assert not scene.radiance[~scene.valid_mask].any()
    assert np.all(scene.radiance[scene.valid_mask].max(axis=1) > 0)
    assert scene.view == FISHEYE_VIEW and scene.projection == "fisheye"


def test_fisheye_luminance_levels():
    """Sun at 1.6e9 cd/m² (sub-pixel, area weighted), light trap near 0.01, window sky ~kcd/m²."""
    scene = fisheye_scene(128)
    lum = scene.luminance_cdm2()[scene.valid_mask]
    assert 0.005 < lum.min() < 0.02
    assert lum.max() > 1e7  # part of a pixel holds the sun
    not_sun = scene.luminance_cdm2()[scene.valid_mask & ~scene.sun_mask]
    assert 5e3 < not_sun.max() < 1e5  # brightest sky near the sun
    assert 20 < np.median(lum) < 500


def test_single_sun_pixel_nearest():
    """sun_fill='nearest' with a sub-pixel disc: exactly one pixel at 1.6e9 cd/m²."""
    scene = fisheye_scene(64, sun_xy_px=(40.0, 22.0), sun_fill="nearest")
    lum = scene.luminance_cdm2()
    assert scene.sun_mask.sum() == 1 and scene.sun_mask[22, 40]
    assert lum[22, 40] == pytest.approx(SUN_LUMINANCE_CDM2, rel=1e-6)
    assert np.sum(lum > 1e6) == 1
    assert scene.sun_xy_px == (40.0, 22.0)


def test_one_pixel_wide_sun():
    """A sun exactly one pixel wide drawn with 'nearest' covers its centre pixel only."""
    size = 128
    one_px_deg = 90.0 / (size / 2)
    scene = fisheye_scene(
        size, sun_xy_px=(63.5 + 10, 63.5 - 20), sun_diameter_deg=one_px_deg, sun_fill="nearest"
    )
    assert 1 <= scene.sun_mask.sum() <= 4
    assert scene.luminance_cdm2().max() == pytest.approx(SUN_LUMINANCE_CDM2, rel=1e-6)


@pytest.mark.parametrize("size_px", [128, 512])
def test_sun_flux_conserved(size_px):
    """Area-weighted disc: Σ (L − background) Ω over the disc = L_sun Ω_sun within 3 %."""
    xy = ((size_px - 1) / 2 + 0.21 * size_px, (size_px - 1) / 2 - 0.13 * size_px)
    with_sun = fisheye_scene(size_px, sun_xy_px=xy)
    faint = fisheye_scene(size_px, sun_xy_px=xy, sun_lum_cdm2=1e-3)
    excess = with_sun.luminance_cdm2().astype(np.float64) - faint.luminance_cdm2()
    omega = fisheye_pixel_solid_angle_sr(size_px)
    flux = np.sum((excess * omega)[with_sun.sun_mask])
    assert flux == pytest.approx(SUN_LUMINANCE_CDM2 * SUN_SOLID_ANGLE_SR, rel=0.03)


def test_sun_direction_round_trip():
    direction, valid = fisheye_directions(np.array([10.3, 50.0]), np.array([20.7, 31.5]), 64)
    assert valid.all()
    np.testing.assert_allclose(np.linalg.norm(direction, axis=-1), 1.0, atol=1e-12)
    xy = fisheye_pixel_from_direction(direction, 64)
    np.testing.assert_allclose(xy, [[10.3, 20.7], [50.0, 31.5]], atol=1e-9)


def test_sun_from_altitude_azimuth_lands_on_window():
    """The default sun (25° up, 15° off the view axis) is seen through the window."""
    scene = fisheye_scene(128)
    assert scene.sun_altitude_deg == 25.0 and scene.sun_azimuth_deg == 195.0
    x, y = scene.sun_xy_px
    theta_expected = np.rad2deg(np.arccos(np.cos(np.deg2rad(25)) * np.cos(np.deg2rad(15))))
    r_px = np.hypot(x - 63.5, y - 63.5)
    assert r_px / 64 * 90 == pytest.approx(theta_expected, abs=1e-6)
    assert y < 63.5  # above the horizon: upper half of the image
    assert x > 63.5  # looking south, west (azimuth > 180°) is on the right


def test_sun_on_image_edge():
    """A sun at 89.5° off-axis stays finite and inside the image circle."""
    scene = fisheye_scene(64, sun_xy_px=(63.5 - 0.3, 31.5))
    assert np.all(np.isfinite(scene.radiance))
    assert scene.sun_mask.any()
    assert np.all(scene.valid_mask[scene.sun_mask])


def test_all_dark_scene():
    scene = fisheye_scene(48, sky_lum_cdm2=1e-3, sun_lum_cdm2=0.0)
    lum = scene.luminance_cdm2()
    assert lum.max() < 1e-2
    assert not scene.sun_mask.any() and scene.sun_xy_px is None
    assert np.all(lum[scene.valid_mask] > 0)


def test_seed_and_grey():
    a, b = fisheye_scene(32, seed=1), fisheye_scene(32, seed=1)
    np.testing.assert_array_equal(a.radiance, b.radiance)
    assert not np.array_equal(a.radiance, fisheye_scene(32, seed=2).radiance)
    grey = fisheye_scene(32, seed=1, colour=False)
    np.testing.assert_array_equal(grey.radiance[..., 0], grey.radiance[..., 2])
    assert not np.array_equal(a.radiance[..., 0], a.radiance[..., 2])
    # the tint keeps the sRGB-weighted luminance
    np.testing.assert_allclose(luminance_cdm2(a.radiance), luminance_cdm2(grey.radiance), rtol=1e-5)


def test_equirect_convention():
    """Sun at azimuth 90° on the horizon sits at column W/4 − ½, row H/2 − ½."""
    width = 128
    pano = equirect_scene(width, sun_altitude_deg=0.0, sun_azimuth_deg=90.0, sun_fill="nearest")
    assert pano.radiance.shape == (64, 128, 3) and pano.valid_mask.all()
    assert pano.sun_xy_px == pytest.approx((31.5, 31.5))
    lum = pano.luminance_cdm2()
    assert lum[31:33, 31:33].max() == pytest.approx(SUN_LUMINANCE_CDM2, rel=1e-6)
    assert pano.sun_xy_px[0] == pytest.approx(
        np.interp(90.0, panorama_azimuth_deg(width), np.arange(width))
    )


def test_equirect_sun_across_the_seam():
    """A sun at azimuth 0.1° straddles the left/right edge; its flux is kept whole."""
    width = 2048
    seam = equirect_scene(width, sun_altitude_deg=10.0, sun_azimuth_deg=0.1, window_azimuth_deg=0)
    inner = equirect_scene(width, sun_altitude_deg=10.0, sun_azimuth_deg=5.0, window_azimuth_deg=0)
    assert seam.sun_mask[:, 0].any() and seam.sun_mask[:, -1].any()

    def disc_flux(scene, faint):
        excess = scene.luminance_cdm2().astype(np.float64) - faint.luminance_cdm2()
        el = np.deg2rad(panorama_elevation_deg(width // 2))
        omega = (2 * np.pi / width) * (np.pi / (width // 2)) * np.cos(el)[:, None]
        return np.sum((excess * omega)[scene.sun_mask])

    kwargs = {"sun_altitude_deg": 10.0, "window_azimuth_deg": 0, "sun_lum_cdm2": 1e-3}
    flux_seam = disc_flux(seam, equirect_scene(width, sun_azimuth_deg=0.1, **kwargs))
    flux_inner = disc_flux(inner, equirect_scene(width, sun_azimuth_deg=5.0, **kwargs))
    assert flux_seam == pytest.approx(SUN_LUMINANCE_CDM2 * SUN_SOLID_ANGLE_SR, rel=0.03)
    assert flux_seam == pytest.approx(flux_inner, rel=0.02)


def test_equirect_window_faces_its_azimuth():
    width = 256
    pano = equirect_scene(width, sun_lum_cdm2=0.0, window_azimuth_deg=180.0)
    lum = pano.luminance_cdm2()
    az = panorama_azimuth_deg(width)
    el = panorama_elevation_deg(width // 2)
    row = int(np.argmin(np.abs(el - 10)))
    south = lum[row, int(np.argmin(np.abs(az - 180)))]
    north = lum[row, int(np.argmin(np.abs(az - 0)))]
    assert south > 2000  # sky through the south window
    assert north < 100  # back wall
    assert np.all(np.isfinite(pano.radiance)) and lum.min() > 0


def test_uniform_scene():
    scene = uniform_scene(16, 179.0)
    assert scene.radiance[scene.valid_mask].min() == 1.0
    assert scene.radiance[~scene.valid_mask].max() == 0.0
    pano = uniform_scene(16, 0.0, projection="equirect")
    assert pano.radiance.shape == (8, 16, 3) and not pano.radiance.any()


@pytest.mark.parametrize(
    "kwargs",
    [
        {"sun_lum_cdm2": -1.0},
        {"sky_lum_cdm2": np.nan},
        {"sun_diameter_deg": 0.0},
        {"sun_fill": "blur"},
        {"size_px": 2},
    ],
)
def test_fisheye_scene_rejects_bad_input(kwargs):
    with pytest.raises(ValueError):
        fisheye_scene(**{"size_px": 16, **kwargs})


def test_equirect_rejects_odd_width():
    with pytest.raises(ValueError, match="even"):
        equirect_scene(33)
