"""Tests of :func:`ndfield.capture.decode.load_frame` (JPEG, TIFF and DNG)."""

from __future__ import annotations

from datetime import datetime

import numpy as np
import pytest
from PIL import Image

from ndfield.capture.decode import DecodeError, load_frame
from ndfield.capture.exif import read_shot
from tests.capture.exif_fixtures import mosaic_rggb, write_tagged_dng, write_tagged_image


def _flat(h=32, w=64, rgb=(0.2, 0.4, 0.1)):
    return np.broadcast_to(np.asarray(rgb, np.float64), (h, w, 3)).copy()


def test_jpeg_decodes_to_uint8_rgb(tmp_path):
    pixels = np.zeros((16, 32, 3), np.uint8)
    pixels[..., 0] = 200  # red: checks RGB (not BGR) order
    path = write_tagged_image(tmp_path / "a.jpg", pixels=pixels)
    frame = load_frame(path, read_shot(path))
    assert frame.pixels.dtype == np.uint8 and frame.pixels.shape == (16, 32, 3)
    assert not frame.linear and frame.saturated is None
    np.testing.assert_array_equal(frame.pixels, np.asarray(Image.open(path).convert("RGB")))
    assert frame.pixels[..., 0].mean() > 190 and frame.pixels[..., 2].mean() < 10


def test_tiff_decodes_exactly(tmp_path):
    rng = np.random.default_rng(1)
    pixels = rng.integers(0, 256, (16, 32, 3), dtype=np.uint8)
    path = write_tagged_image(tmp_path / "a.tif", pixels=pixels)
    np.testing.assert_array_equal(load_frame(path).pixels, pixels)


def test_16bit_tiff_refused_not_truncated_to_8bit(tmp_path):
    import tifffile

    path = tmp_path / "IMG_0003.TIF"
    tifffile.imwrite(path, np.full((16, 32, 3), 40000, np.uint16), photometric="rgb")
    with pytest.raises(DecodeError, match="IMG_0003.TIF: 16-bit TIFF"):
        load_frame(path)


def test_truncated_jpeg_names_file(tmp_path):
    path = write_tagged_image(tmp_path / "IMG_0007.JPG", pixels=np.full((64, 64, 3), 9, np.uint8))
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * 0.7)])
    with pytest.raises(DecodeError, match="IMG_0007.JPG.*truncated"):
        load_frame(path)


def test_corrupt_raw_names_file(tmp_path):
    path = tmp_path / "IMG_0008.CR2"
    path.write_bytes(b"II*\x00" + b"\x00" * 200)
    with pytest.raises(DecodeError, match="IMG_0008.CR2"):
        load_frame(path)
    empty = tmp_path / "IMG_0009.DNG"
    empty.write_bytes(b"")
    with pytest.raises(DecodeError, match="empty"):
        load_frame(empty)


def test_dng_exif(tmp_path):
    path = write_tagged_dng(tmp_path / "IMG_0001.DNG", mosaic_rggb(_flat()), exposure=(1, 30))
    shot = read_shot(path)
    assert shot.kind == "raw" and shot.problems == []
    assert (shot.make, shot.model, shot.body_serial) == ("NDcam", "Raw One", "0042")
    assert shot.exposure_s == 2.0**-5 and shot.f_number == 11.0 and shot.iso == 100
    assert shot.capture_time == datetime(2026, 3, 1, 8, 0, 0)
    libraw = shot.tags["libraw"]  # LibRaw's second opinion
    assert libraw["shutter_speed"] == pytest.approx(1 / 30, rel=1e-6)
    # LibRaw reports 0 ISO (ISO in IFD0) and the epoch (no time it knows): both missing
    assert "iso_speed" not in libraw and "timestamp" not in libraw


def test_dng_without_exposure_time_is_a_problem(tmp_path):
    path = write_tagged_dng(tmp_path / "x.dng", mosaic_rggb(_flat()), exposure=None)
    assert "missing ExposureTime" in read_shot(path).problems


@pytest.mark.parametrize("color", ["srgb", "raw"])
def test_dng_linear_values_and_saturation_mask(tmp_path, color):
    rgb = _flat()
    rgb[11:14, 21:24] = 1.5  # beyond the white level, not aligned to the Bayer cells
    path = write_tagged_dng(tmp_path / "f.dng", mosaic_rggb(rgb))
    frame = load_frame(path, read_shot(path), color=color)
    assert frame.linear and frame.pixels.dtype == np.float32
    assert frame.black_level == 512 and frame.white_level == 16383
    far = np.ones((32, 64), bool)
    far[7:17, 17:27] = False
    # linear, black-subtracted, 1 = white level: 14-bit quantisation only
    np.testing.assert_allclose(frame.pixels[far], np.broadcast_to([0.2, 0.4, 0.1], (far.sum(), 3)),
                               atol=2e-4)  # fmt: skip
    expected = np.zeros((32, 64), bool)
    expected[10:14, 20:24] = True  # every 2x2 Bayer cell with a saturated site
    np.testing.assert_array_equal(frame.saturated, expected)


def test_dng_bright_frame_not_rescaled_by_its_maximum(tmp_path):
    # LibRaw's default adjust_maximum_thr=0.75 would stretch a frame peaking at 0.857
    rgb = _flat(rgb=(0.5, 0.5, 0.5))
    rgb[:, :8] = 0.857
    path = write_tagged_dng(tmp_path / "b.dng", mosaic_rggb(rgb))
    frame = load_frame(path, color="raw")
    assert frame.pixels[:, 10:, 1].mean() == pytest.approx(0.5, abs=1e-3)
    assert frame.pixels[:, :6, 1].mean() == pytest.approx(0.857, abs=1e-3)
    assert not frame.saturated.any()
