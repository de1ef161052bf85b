"""Tests of the synthetic camera model (ndfield/synthetic/camera.py)."""

from __future__ import annotations

import numpy as np
import pytest

from ndfield.synthetic.camera import (
    DEFAULT_SENSITIVITY,
    SyntheticCamera,
    bayer_mosaic_rggb,
    shift_image,
)
from ndfield.synthetic.scene import fisheye_scene, uniform_scene

CAM = SyntheticCamera()


def grey(shape, value):
    return np.full((*shape, 3), value, dtype=np.float32)


def test_inverse_log_response_is_exact_inverse():
    g = CAM.inverse_log_response()
    assert g.shape == (3, 256)
    assert np.all(np.isfinite(g)) and np.all(np.diff(g, axis=1) > 0)
    z = np.arange(1, 256)
    y = CAM.response(np.exp(g[:, 1:]).T)  # (255, 3)
    np.testing.assert_allclose(y * 255.0, np.repeat(z[:, None], 3, axis=1), atol=1e-9)
    np.testing.assert_allclose(g[:, 255], 0.0, atol=1e-12)
    assert (
        CAM.quantise_8bit(np.exp(g[:, 1:]).T[None].astype(np.float32)).squeeze().T.tolist()
        == [list(range(1, 256))] * 3
    )


def test_response_channels_differ_and_cover_ten_stops():
    g = CAM.inverse_log_response()
    assert not np.allclose(g[0], g[2])
    usable_stops = (g[:, 250] - g[:, 5]) / np.log(2)
    assert np.all(usable_stops > 8) and np.all(usable_stops < 12)


def test_quantise_matches_rounding():
    x = np.random.default_rng(1).uniform(0.0, 1.3, size=(300, 300, 3)).astype(np.float32)
    fast = CAM.quantise_8bit(x).astype(int)
    slow = np.rint(255.0 * CAM.response(x)).astype(int)
    differ = fast != slow
    assert differ.mean() < 1e-4  # only float32 ties at level boundaries
    assert np.abs(fast - slow).max() <= 1
    assert fast[x >= 1.0].min() == 255


def test_exposure_formula_and_log_offset():
    """X = L t (S/100) / N² k V; ln X = ln t + ln(L V) + log_exposure_offset."""
    radiance = grey((8, 8), 2.0)
    x = CAM.scene_exposure(radiance, 0.01, 8.0, 200.0)
    v = CAM.vignetting((8, 8))
    np.testing.assert_allclose(
        x[..., 1], 2.0 * 0.01 * 2.0 / 64.0 * DEFAULT_SENSITIVITY * v, rtol=1e-6
    )
    inside = v > 0
    lhs = np.log(x[..., 0][inside])
    rhs = np.log(0.01) + np.log(2.0 * v[inside]) + CAM.log_exposure_offset(8.0, 200.0)
    np.testing.assert_allclose(lhs, rhs, atol=1e-6)
    np.testing.assert_allclose(
        CAM.scene_exposure(radiance, 0.02, 8.0, 200.0), 2 * x, rtol=1e-6
    )  # linear in t


def test_default_saturation_at_850k_cdm2():
    """A grey 850 000 cd/m² just fills the sensor on axis at 2⁻¹³ s, f/11, ISO 100."""
    assert CAM.saturation_radiance(2.0**-13, 11.0, 100.0) == pytest.approx(850_000 / 179.0)
    x = CAM.scene_exposure(grey((64, 64), 850_000 / 179.0), 2.0**-13, 11.0, 100.0)
    assert x[31:33, 31:33].max() == pytest.approx(1.0, abs=1e-3)


def test_vignetting_known_polynomial():
    shape = (65, 65)
    v = CAM.vignetting(shape)
    theta = CAM.off_axis_deg(shape)
    assert v[32, 32] == pytest.approx(1.0)
    inside = theta <= 90
    rho = theta[inside] / 90
    np.testing.assert_allclose(v[inside], 1 - 0.25 * rho**2 - 0.15 * rho**4, rtol=1e-5, atol=1e-6)
    assert np.all(v[~inside] == 0)
    assert CAM.vignetting_at_deg(90.0) == pytest.approx(0.6)
    assert not v.flags.writeable


def test_expose_8bit_noise_free_matches_response():
    scene = fisheye_scene(48)
    z = CAM.expose_8bit(scene.radiance, 2.0**-7, 11.0, 100.0)
    assert z.dtype == np.uint8 and z.shape == (48, 48, 3)
    x = CAM.scene_exposure(scene.radiance, 2.0**-7, 11.0, 100.0)
    expected = np.rint(255 * CAM.response(x))
    assert np.abs(z.astype(int) - expected).max() <= 1
    assert np.all(z[~scene.valid_mask] == 0)


def test_clipping_with_sun():
    """The sun saturates every channel; nothing wraps around or becomes NaN."""
    scene = fisheye_scene(32, sun_xy_px=(20.0, 10.0), sun_fill="nearest")
    z = CAM.expose_8bit(scene.radiance, 2.0**-13, 11.0, 100.0, np.random.default_rng(0))
    assert np.all(z[10, 20] == 255)
    raw = CAM.expose_raw(scene.radiance, 2.0**-13, 11.0, 100.0, np.random.default_rng(0))
    assert raw[10, 20] == CAM.white_level
    assert raw.max() <= CAM.white_level


def test_raw_levels_and_rggb_mosaic():
    shape = (64, 64)
    radiance = np.zeros((*shape, 3), dtype=np.float32)
    radiance[..., 0], radiance[..., 1], radiance[..., 2] = 0.1, 0.2, 0.3
    t = 2.0**-7
    raw = CAM.expose_raw(radiance, t, 11.0, 100.0)
    assert raw.dtype == np.uint16 and raw.shape == shape
    x = CAM.scene_exposure(radiance, t, 11.0, 100.0)
    span = CAM.white_level - CAM.black_level
    expected = np.rint(CAM.black_level + bayer_mosaic_rggb(x) * span)
    np.testing.assert_array_equal(raw, expected.astype(np.uint16))
    # red, green, blue sites hold their channel (centre pixels, V ≈ 1)
    assert raw[32, 32] < raw[32, 33] < raw[33, 33]
    dark = CAM.expose_raw(np.zeros((*shape, 3), np.float32), t, 11.0, 100.0)
    assert np.all(dark == CAM.black_level)


def test_raw_noise_statistics():
    """Flat field at X = 0.25: σ_DN = √(FW X + σ_read²) / FW × (white − black)."""
    x_target = 0.25
    radiance = grey((200, 200), x_target / (2.0**-7 / 121.0 * DEFAULT_SENSITIVITY))
    camera = SyntheticCamera(vignetting_poly=(1.0,), circle_diameter_frac=2.0)
    raw = camera.expose_raw(radiance, 2.0**-7, 11.0, 100.0, np.random.default_rng(5)).astype(float)
    span = camera.white_level - camera.black_level
    assert np.mean(raw) == pytest.approx(camera.black_level + x_target * span, rel=1e-3)
    sigma = np.sqrt(camera.full_well_e * x_target + camera.read_noise_e**2) / camera.full_well_e
    assert np.std(raw) == pytest.approx(sigma * span, rel=0.03)


def test_low_light_noise_unbiased():
    """Few photo-electrons (Poisson branch): the mean stays right, values may go below black."""
    camera = SyntheticCamera(vignetting_poly=(1.0,), circle_diameter_frac=2.0)
    x_target = 5.0 / camera.full_well_e  # 5 e⁻
    radiance = grey((200, 200), x_target / (2.0**-7 / 121.0 * DEFAULT_SENSITIVITY))
    x = camera.add_sensor_noise(
        camera.scene_exposure(radiance, 2.0**-7, 11.0, 100.0), 100.0, np.random.default_rng(3)
    )
    assert np.mean(x) * camera.full_well_e == pytest.approx(5.0, rel=0.02)
    assert np.std(x) * camera.full_well_e == pytest.approx(np.sqrt(5 + 16), rel=0.05)


def test_iso_gain_doubles_signal():
    radiance = grey((16, 16), 1.0)
    a = CAM.scene_exposure(radiance, 0.01, 11.0, 100.0)
    b = CAM.scene_exposure(radiance, 0.01, 11.0, 200.0)
    np.testing.assert_allclose(b, 2 * a, rtol=1e-6)


def test_shift_image_integer_and_subpixel():
    image = np.zeros((9, 9), np.float32)
    image[4, 4] = 8.0
    moved = shift_image(image, 2, -1)
    assert moved[3, 6] == 8.0 and moved.sum() == 8.0
    half = shift_image(image, 0.5, 0.25)
    assert half.sum() == pytest.approx(8.0)
    assert half[4, 4] == pytest.approx(8 * 0.5 * 0.75)
    assert half[5, 5] == pytest.approx(8 * 0.5 * 0.25)
    assert not shift_image(image, 20, 0).any()


def test_handheld_shift_moves_scene_not_lens():
    scene = fisheye_scene(48, colour=False)
    base = CAM.scene_exposure(scene.radiance, 0.01, 11.0, 100.0)
    moved = CAM.scene_exposure(scene.radiance, 0.01, 11.0, 100.0, shift_px=(3.0, 0.0))
    v = CAM.vignetting((48, 48))
    inside = (v > 0) & (np.roll(v, 3, axis=1) > 0)
    inside[:, :3] = False
    expected = np.roll(base[..., 1] / np.where(v > 0, v, 1), 3, axis=1) * v
    np.testing.assert_allclose(moved[..., 1][inside], expected[inside], rtol=1e-5)
    assert not moved[v == 0].any()  # the image circle stays with the camera


def test_all_black_and_all_saturated_frames():
    dark = uniform_scene(32, 1e-4)
    z = CAM.expose_8bit(dark.radiance, 2.0**-13, 11.0, 100.0, np.random.default_rng(0))
    assert np.percentile(z, 99) <= 3  # read noise only, in the steep toe of the curve
    bright = uniform_scene(32, 1e9)
    z = CAM.expose_8bit(bright.radiance, 0.5, 11.0, 100.0, np.random.default_rng(0))
    assert np.all(z[bright.valid_mask] == 255)


@pytest.mark.parametrize(
    "args", [(0.0, 11.0, 100.0), (0.01, 0.0, 100.0), (0.01, 11.0, -1.0), (np.inf, 11.0, 100.0)]
)
def test_rejects_bad_settings(args):
    with pytest.raises(ValueError):
        CAM.expose_8bit(grey((4, 4), 1.0), *args)


def test_rejects_bad_radiance():
    with pytest.raises(ValueError, match="finite"):
        CAM.expose_raw(grey((4, 4), np.nan), 0.01, 11.0, 100.0)
    with pytest.raises(ValueError, match="shape"):
        CAM.expose_raw(np.ones((4, 4)), 0.01, 11.0, 100.0)
    with pytest.raises(ValueError):
        SyntheticCamera(black_level=20000)


def test_camera_dict_round_trip():
    camera = SyntheticCamera(serial="X1", response_gamma=(0.6, 0.7, 0.8))
    assert SyntheticCamera.from_dict(camera.to_dict()) == camera
