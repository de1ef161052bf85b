"""Tests of calibrate.overflow: edge cases, the closed form, and agreement with evalglare."""

from __future__ import annotations

import subprocess

import numpy as np
import pytest

from ndfield import geometry as geo
from ndfield.calibrate.illuminance import ev_fisheye_lux
from ndfield.calibrate.overflow import (
    LUM_CAP_CDM2,
    correct_overflow_disc,
    correct_overflow_jakubiec2016,
    correct_overflow_threshold,
    overflow_mask_disc,
    overflow_mask_threshold,
)
from ndfield.geometry import FisheyeLens
from ndfield.io import ImageMeta, read_hdr, write_hdr
from ndfield.units import luminance_cdm2, radiance_from_luminance
from tests.conftest import radiance_env, radiance_tool, requires_radiance

N = 200
SUN_AZ, SUN_EL = 20.0, 25.0  # camera looks north at the horizon


def sun_scene(n=N, background=1000.0, sun=1e5, radius_deg=2.0):
    dirs, valid = geo.fisheye_directions(n)
    axis = geo.direction_from_angles(SUN_AZ, SUN_EL)
    mask = valid & (np.degrees(np.arccos(np.clip(dirs @ axis, -1, 1))) < radius_deg)
    lum = np.where(valid, background, 0.0)
    lum[mask] = sun
    return radiance_from_luminance(lum), mask


def test_no_mask():
    img, _ = sun_scene()
    result = correct_overflow_jakubiec2016(img, None, 5000.0)
    assert result.status == "no_mask" and not result.corrected
    assert "no overflow mask" in result.reason
    np.testing.assert_array_equal(result.image, img)


@pytest.mark.parametrize("reading", [None, float("nan")])
def test_no_reading(reading):
    img, mask = sun_scene()
    result = correct_overflow_jakubiec2016(img, mask, reading)
    assert result.status == "no_reading"
    assert "no illuminance reading" in result.reason
    np.testing.assert_array_equal(result.image, img)
    assert result.ev_image_lux == pytest.approx(ev_fisheye_lux(img))


@pytest.mark.parametrize("reading", [0.0, -10.0, float("inf")])
def test_zero_or_negative_reading_is_an_error(reading):
    img, mask = sun_scene()
    with pytest.raises(ValueError, match="not a usable vertical illuminance"):
        correct_overflow_jakubiec2016(img, mask, reading)


def test_meter_lower_than_image():
    img, mask = sun_scene()
    ev = ev_fisheye_lux(img)
    result = correct_overflow_jakubiec2016(img, mask, 0.8 * ev)
    assert result.status == "not_needed"
    assert "-" not in result.reason.split("(")[1][:1]  # image is above: "+25.0 %"
    assert "+25.0 %" in result.reason
    np.testing.assert_array_equal(result.image, img)


def test_empty_mask():
    img, _ = sun_scene()
    mask = np.zeros((N, N), bool)
    mask[0, 0] = True  # corner, outside the image circle
    result = correct_overflow_jakubiec2016(img, mask, 1e5)
    assert result.status == "empty_mask"
    np.testing.assert_array_equal(result.image, img)


def test_mask_shape_checked():
    img, _ = sun_scene()
    with pytest.raises(ValueError, match="overflow mask has shape"):
        correct_overflow_jakubiec2016(img, np.ones((3, 3), bool), 1e5)


def test_correction_closed_form():
    img, mask = sun_scene()
    lum = luminance_cdm2(img).astype(np.float64)
    weights = geo.fisheye_projected_solid_angles(N)
    ev_img = float(np.sum(lum * weights))
    meter = 3.0 * ev_img
    expected = (meter - ev_img + np.sum(lum[mask] * weights[mask])) / np.sum(weights[mask])
    result = correct_overflow_jakubiec2016(img, mask, meter)
    assert result.status == "corrected" and result.corrected
    assert result.lum_set_cdm2 == pytest.approx(expected, rel=1e-9)
    assert result.ev_corrected_lux == pytest.approx(meter, rel=1e-9)
    assert ev_fisheye_lux(result.image) == pytest.approx(meter, rel=1e-5)
    assert result.n_pixels == int(mask.sum())
    out = luminance_cdm2(result.image)
    np.testing.assert_allclose(out[mask], expected, rtol=1e-5)
    np.testing.assert_array_equal(result.image[~mask], img[~mask])
    assert result.image[mask][:, 0].tolist() == result.image[mask][:, 2].tolist()  # grey


def test_correction_luminance_map_input_and_other_projection():
    img, _ = sun_scene()
    lum = luminance_cdm2(img)
    mask = lum > 5e4
    result = correct_overflow_jakubiec2016(lum, mask, 2e4, FisheyeLens("equisolid", 180.0))
    assert result.image.shape == lum.shape
    assert ev_fisheye_lux(result.image, FisheyeLens("equisolid")) == pytest.approx(2e4, rel=1e-5)


def test_correction_capped():
    img, mask = sun_scene(radius_deg=0.3)
    result = correct_overflow_jakubiec2016(img, mask, 1e9)
    assert result.status == "capped" and result.corrected
    assert result.lum_set_cdm2 == LUM_CAP_CDM2
    assert result.ev_corrected_lux < 1e9
    assert "capped" in result.reason


def test_threshold_and_disc_masks():
    img, mask = sun_scene()
    np.testing.assert_array_equal(overflow_mask_threshold(img, 5e4), mask)
    x, y, _ = geo.fisheye_pixels_from_directions(geo.direction_from_angles(SUN_AZ, SUN_EL), N)
    disc = overflow_mask_disc(N, float(x), float(y), 4.0)
    assert abs(int(disc.sum()) - int(mask.sum())) <= 0.2 * mask.sum()
    assert (disc & mask).sum() >= 0.8 * mask.sum()
    with pytest.raises(ValueError, match="outside the image circle"):
        overflow_mask_disc(N, 0.0, 0.0, 4.0)
    with pytest.raises(ValueError, match="threshold must be positive"):
        overflow_mask_threshold(img, 0.0)
    assert correct_overflow_threshold(img, 5e4, 5e3).method == "threshold"
    assert correct_overflow_disc(img, float(x), float(y), 4.0, 5e3).method == "disc"


# --------------------------------------------------------------------------- evalglare
def _write_vta(path, img):
    write_hdr(
        path, img, ImageMeta(primaries="radiance", view=geo.radiance_view("equidistant", 180))
    )
    return read_hdr(path)[0]  # the RGBE-quantised pixels both tools see


def _evalglare(args, tmp_path):
    result = subprocess.run(
        [radiance_tool("evalglare"), *args],
        env=radiance_env(),
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=120,
    )
    # evalglare 3.06 exits with status 1 after some corrections although it wrote the
    # picture, so check for its report and the output file instead of the status
    assert "change luminance values" in result.stdout, result.stdout + result.stderr
    assert (tmp_path / "out.hdr").exists()
    return result.stdout


@requires_radiance
@pytest.mark.parametrize("meter_factor", [1.5, 4.0])
def test_threshold_agrees_with_evalglare(tmp_path, meter_factor):
    img, _ = sun_scene(n=400)
    img = _write_vta(tmp_path / "in.hdr", img)
    meter = meter_factor * ev_fisheye_lux(img, primaries="radiance")
    _evalglare(["-M", "5e4", f"{meter:.3f}", "out.hdr", "in.hdr"], tmp_path)
    theirs = read_hdr(tmp_path / "out.hdr")[0]
    ours = correct_overflow_threshold(img, 5e4, meter, primaries="radiance")
    assert ours.status == "corrected"
    mask = overflow_mask_threshold(img, 5e4, primaries="radiance")
    lum_theirs = luminance_cdm2(theirs, "radiance")
    assert ev_fisheye_lux(ours.image, primaries="radiance") == pytest.approx(
        ev_fisheye_lux(theirs, primaries="radiance"), rel=0.01
    )
    assert ours.lum_set_cdm2 == pytest.approx(float(np.median(lum_theirs[mask])), rel=0.01)


@requires_radiance
def test_disc_agrees_with_evalglare(tmp_path):
    n = 400
    img, sun_mask = sun_scene(n=n)
    img = _write_vta(tmp_path / "in.hdr", img)
    meter = 2.0 * ev_fisheye_lux(img, primaries="radiance")
    x, y, _ = geo.fisheye_pixels_from_directions(geo.direction_from_angles(SUN_AZ, SUN_EL), n)
    col, row = int(x), int(y)
    angle_deg = 5.0
    _evalglare(
        ["-N", str(col), str(n - 1 - row), f"{np.radians(angle_deg):.6f}", f"{meter:.3f}"]
        + ["out.hdr", "in.hdr"],
        tmp_path,
    )
    theirs = read_hdr(tmp_path / "out.hdr")[0]
    ours = correct_overflow_disc(img, col + 0.5, row + 0.5, angle_deg, meter, primaries="radiance")
    assert ours.status == "corrected"
    lum_theirs = luminance_cdm2(theirs, "radiance")
    disc = overflow_mask_disc(n, col + 0.5, row + 0.5, angle_deg)
    # the same pixels were changed (evalglare's y counts from the bottom row)
    changed = lum_theirs > 2e5
    assert (changed ^ disc).sum() <= 0.02 * disc.sum()
    assert ev_fisheye_lux(ours.image, primaries="radiance") == pytest.approx(
        ev_fisheye_lux(theirs, primaries="radiance"), rel=0.01
    )
    assert ours.lum_set_cdm2 == pytest.approx(float(np.median(lum_theirs[disc])), rel=0.01)
    assert sun_mask.sum() < disc.sum()
