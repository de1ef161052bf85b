"""Tests of ndfield/geometry/remap.py: flux-conserving remapping between panoramas and fisheyes."""

from __future__ import annotations

import numpy as np
import pytest

from ndfield import geometry as geo


def pano_ev(pano, yaw_deg, pitch_deg):
    width = pano.shape[1]
    forward = geo.direction_from_angles(yaw_deg, pitch_deg)
    cos = np.maximum(geo.equirect_directions(width) @ forward, 0.0)
    return float(np.sum(pano * geo.equirect_solid_angles(width) * cos))


def fisheye_ev(img, projection="equidistant", fov_deg=180.0):
    return float(
        np.sum(
            img
            * geo.fisheye_projected_solid_angles(img.shape, geo.FisheyeLens(projection, fov_deg))
        )
    )


def _pano_with_marker(width, az_deg, el_deg, value=1e6, background=10.0):
    pano = np.full((width // 2, width), background, dtype=np.float32)
    x, y = geo.equirect_pixels_from_directions(geo.direction_from_angles(az_deg, el_deg), width)
    pano[int(y), int(x)] = value
    return pano


@pytest.mark.parametrize("yaw,pitch", [(0.0, 0.0), (135.0, 20.0), (300.0, -30.0), (45.0, 90.0)])
def test_view_cut_puts_direction_where_expected(yaw, pitch):
    width = 256
    # marker 25 deg to the right of the view direction, at the same pitch plane
    right, up, forward = geo.camera_basis(yaw, pitch)
    target = np.cos(np.radians(25)) * forward + np.sin(np.radians(25)) * right
    az, el = geo.angles_from_direction(target)
    pano = _pano_with_marker(width, float(az), float(el))
    # the marker's actual direction is its pixel centre
    x, y = geo.equirect_pixels_from_directions(geo.direction_from_angles(az, el), width)
    centre_dir = geo.equirect_directions(width)[int(y), int(x)]
    img, valid = geo.panorama_to_fisheye(pano, yaw, pitch, 129)
    fx, fy, inside = geo.fisheye_pixels_from_directions(
        centre_dir, 129, yaw_deg=yaw, pitch_deg=pitch
    )
    assert inside
    peak = np.unravel_index(np.argmax(img), img.shape)
    assert abs(peak[1] + 0.5 - fx) <= 1.0 and abs(peak[0] + 0.5 - fy) <= 1.0
    assert fx > 64.5 + 10  # right of centre, as seen through the camera
    assert abs(fy - 64.5) < 1.5


def pano_flux(pano):
    return float(np.sum(pano * geo.equirect_solid_angles(pano.shape[1])))


def fisheye_flux(img, projection="equidistant", fov_deg=180.0):
    return float(
        np.sum(img * geo.fisheye_solid_angles(img.shape, geo.FisheyeLens(projection, fov_deg)))
    )


@pytest.mark.parametrize("sun_az,sun_el", [(100.0, 35.0), (7.0, 62.0), (250.0, -5.0)])
def test_shrink_conserves_flux_with_sun_pixel(sun_az, sun_el):
    """Σ L ω (and Ev for a view at the sun) survive shrinking with a one-pixel 1e9 sun."""
    width = 256
    pano = _pano_with_marker(width, sun_az, sun_el, value=1e9, background=100.0)
    small, valid = geo.panorama_resize(pano, 64)
    assert valid.all()
    assert pano_flux(small) == pytest.approx(pano_flux(pano), rel=0.01)
    assert pano_ev(small, sun_az, sun_el) == pytest.approx(pano_ev(pano, sun_az, sun_el), rel=0.01)
    for size in (48, 96):
        img, valid = geo.panorama_to_fisheye(pano, sun_az + 3.0, sun_el - 2.0, size)
        ref = pano_ev(pano, sun_az + 3.0, sun_el - 2.0)
        assert fisheye_ev(img) == pytest.approx(ref, rel=0.01)


@pytest.mark.parametrize("projection", ["equidistant", "equisolid"])
def test_fisheye_to_panorama_shrink_conserves_flux(projection):
    # a fisheye with one 1e9 pixel, shrunk into small panoramas that hold its whole view
    n = 240
    img = np.full((n, n), 200.0, dtype=np.float32)
    img[70, 150] = 1e9
    ref = fisheye_flux(img, projection)
    for width in (64, 128):
        pano, valid = geo.fisheye_to_panorama(
            img, width, geo.FisheyeLens(projection), yaw_deg=30.0, pitch_deg=10.0
        )
        assert pano_flux(pano) == pytest.approx(ref, rel=0.01)
        assert pano.min() >= 0
    # Ev for the camera's own view (sun 40 deg off axis) and for a view at the sun
    for width in (64, 128):
        pano, _ = geo.fisheye_to_panorama(
            img, width, geo.FisheyeLens(projection), yaw_deg=30.0, pitch_deg=10.0
        )
        own = fisheye_ev(img, projection)
        assert pano_ev(pano, 30.0, 10.0) == pytest.approx(own, rel=0.01)
    sun_dir = geo.fisheye_directions(n, geo.FisheyeLens(projection), yaw_deg=30.0, pitch_deg=10.0)[
        0
    ][70, 150]
    az, el = (float(a) for a in geo.angles_from_direction(sun_dir))
    pano, _ = geo.fisheye_to_panorama(
        img, 128, geo.FisheyeLens(projection), yaw_deg=30.0, pitch_deg=10.0
    )
    right, up, forward = geo.camera_basis(30.0, 10.0)
    dirs = geo.fisheye_directions(n, geo.FisheyeLens(projection), yaw_deg=30.0, pitch_deg=10.0)[0]
    omega = geo.fisheye_solid_angles(n, geo.FisheyeLens(projection))
    ref_ev = float(np.sum(img * omega * np.maximum(dirs @ sun_dir, 0.0)))
    assert pano_ev(pano, az, el) == pytest.approx(ref_ev, rel=0.01)


def test_no_negative_output_around_sun():
    pano = _pano_with_marker(128, 10.0, 20.0, value=1e9, background=1.0)
    for out, _ in (
        geo.panorama_to_fisheye(pano, 10.0, 20.0, 200),
        geo.panorama_resize(pano, 512),
        geo.fisheye_to_panorama(
            geo.panorama_to_fisheye(pano, 10.0, 20.0, 200)[0], 256, yaw_deg=10.0, pitch_deg=20.0
        ),
    ):
        assert out.dtype == np.float32
        assert out.min() >= 0


def test_nan_does_not_spread():
    pano = np.full((64, 128, 3), 5.0, dtype=np.float32)
    pano[20, 30] = np.nan
    pano[40, 70] = -3.0  # negative: invalid too
    pano[10, 10] = np.inf
    for out, valid in (
        geo.panorama_to_fisheye(pano, 80.0, 0.0, 96),
        geo.panorama_resize(pano, 32),
        geo.panorama_resize(pano, 256),
    ):
        assert np.all(np.isfinite(out))
        np.testing.assert_allclose(out[valid], 5.0, rtol=1e-5)


def test_invalid_mask_respected():
    pano = np.full((32, 64), 7.0, dtype=np.float32)
    valid = np.ones(pano.shape, dtype=bool)
    valid[:, 32:] = False  # eastern-to-western half unknown
    pano[~valid] = 1e6
    out, out_valid = geo.panorama_resize(pano, 32, valid=valid)
    np.testing.assert_allclose(out[out_valid], 7.0, rtol=1e-6)
    assert 0.4 < out_valid.mean() < 0.6


def test_fisheye_to_panorama_hidden_half_invalid():
    img = np.full((100, 100, 3), 3.0, dtype=np.float32)
    pano, valid = geo.fisheye_to_panorama(img, 128, yaw_deg=0.0, pitch_deg=0.0)
    dirs = geo.equirect_directions(128)
    assert np.all(valid[dirs[..., 1] > 0.05])  # northern half seen
    assert not np.any(valid[dirs[..., 1] < -0.05])  # southern half invalid
    np.testing.assert_allclose(pano[valid], 3.0, rtol=1e-5)
    assert np.all(pano[~valid] == 0)


def test_fisheye_panorama_round_trip_uniform_and_gradient():
    # pano -> fisheye -> pano keeps a smooth field where the fisheye sees
    dirs = geo.equirect_directions(128)
    pano = (100.0 + 50.0 * dirs[..., 2] + 20.0 * dirs[..., 0]).astype(np.float32)
    img, _ = geo.panorama_to_fisheye(pano, 0.0, 90.0, 200, geo.FisheyeLens("equisolid", 180.0))
    back, valid = geo.fisheye_to_panorama(
        img, 128, geo.FisheyeLens("equisolid", 180.0), pitch_deg=90.0
    )
    assert valid[:28].all() and not valid[36:].any()
    np.testing.assert_allclose(back[valid], pano[valid], rtol=0.01)


def test_size_limit():
    with pytest.raises(ValueError, match="32767"):
        geo.resample_conserving_flux(
            np.zeros((1, 32768), np.float32),
            lambda x, y: (x, y, np.ones(x.shape, bool)),
            geo.DestinationGrid((4, 4)),
        )


def test_panorama_shape_checked():
    with pytest.raises(ValueError, match="width = 2 x height"):
        geo.panorama_to_fisheye(np.zeros((10, 30)), 0.0, 0.0, 16)


@pytest.mark.parametrize("projection", ["equidistant", "equisolid"])
def test_fisheye_wider_than_180_to_panorama(projection):
    """A 200-degree lens sees (1 - cos 100°)/2 of the sphere; its pixels land there."""
    img = np.full((120, 120), 10.0, dtype=np.float32)
    pano, valid = geo.fisheye_to_panorama(
        img, 256, geo.FisheyeLens(projection, 200.0), yaw_deg=90.0
    )
    omega = geo.equirect_solid_angles(256)
    seen = float(omega[valid].sum()) / (4 * np.pi)
    assert seen == pytest.approx((1 - np.cos(np.radians(100.0))) / 2, abs=0.01)
    np.testing.assert_allclose(pano[valid], 10.0, rtol=1e-5)
    dirs = geo.equirect_directions(256)
    assert valid[dirs[..., 0] > -0.1].all()  # slightly behind the east-facing lens still seen


@pytest.mark.parametrize("row", [0, 1, 3])
def test_sun_next_to_pole_keeps_flux(row):
    """A zenith sun in the top panorama rows (tropics at noon) keeps its flux."""
    pano = np.full((128, 256), 100.0, dtype=np.float32)
    pano[row, 37] = 1e9
    small, _ = geo.panorama_resize(pano, 64)
    assert pano_flux(small) == pytest.approx(pano_flux(pano), rel=1e-3)
    img, _ = geo.panorama_to_fisheye(pano, 0.0, 90.0, 64)
    assert fisheye_ev(img) == pytest.approx(pano_ev(pano, 0.0, 90.0), rel=0.01)
    assert img.min() >= 0


def test_bright_region_larger_than_splat_limit():
    """Many bright pixels: only the brightest 0.5 % move exactly, the rest interpolate."""
    pano = np.full((64, 128), 10.0, dtype=np.float32)
    pano[10:20, 40:60] = 1e7  # 200 px bright patch (2.4 % of the picture)
    small, valid = geo.panorama_resize(pano, 32)
    assert valid.all() and small.min() >= 0
    assert pano_flux(small) == pytest.approx(pano_flux(pano), rel=0.01)


def test_upsampled_sun_keeps_its_angular_size():
    """Cut into a finer fisheye, a sun pixel is interpolated (not collapsed to a point)."""
    pano = np.full((128, 256), 100.0, dtype=np.float32)
    pano[50, 100] = 1e9
    az, el = (100.5) / 256 * 360, 90 - 50.5 / 128 * 180
    img, _ = geo.panorama_to_fisheye(pano, az, el, 400)
    omega = geo.fisheye_solid_angles(400)
    lit = img > 1e6
    assert omega[lit].sum() >= 0.5 * geo.equirect_solid_angles(256)[50, 100]
    assert fisheye_ev(img) == pytest.approx(pano_ev(pano, az, el), rel=0.01)
