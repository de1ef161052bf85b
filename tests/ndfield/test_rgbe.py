"""Tests for ndfield/io/rgbe.py."""

from __future__ import annotations

import subprocess
from datetime import datetime, timedelta, timezone

import numpy as np
import pytest

from ndfield.io import HdrFormatError, ImageMeta, read_hdr, write_hdr
from ndfield.io.rgbe import float_to_rgbe, rgbe_to_float
from ndfield.units import luminance_cdm2, radiance_from_luminance
from tests.conftest import radiance_env, radiance_tool, requires_radiance


def _assert_rgbe_close(actual, expected, steps=1.0):
    """Each channel within ``steps`` mantissa steps of the pixel's largest channel."""
    step = expected.max(axis=-1, keepdims=True) / 128.0
    assert np.all(np.abs(actual - expected) <= steps * step + 1e-12)


def test_encode_decode_relative_error_below_half_percent():
    rng = np.random.default_rng(1)
    values = 10.0 ** rng.uniform(-30, 30, size=(1000, 3))
    decoded = rgbe_to_float(float_to_rgbe(values)).astype(np.float64)
    peak = values.max(axis=1)
    np.testing.assert_array_less(np.abs(decoded.max(axis=1) - peak) / peak, 0.004)


def test_zero_stays_zero():
    assert rgbe_to_float(float_to_rgbe(np.zeros((2, 3)))).sum() == 0


def test_refuses_nan_inf_negative():
    for bad in (np.nan, np.inf, -1.0):
        with pytest.raises(ValueError):
            float_to_rgbe(np.array([[bad, 0.0, 0.0]]))


def test_sun_and_shadow_round_trip(tmp_path):
    lum = np.full((16, 32), 50.0)
    lum[3, 7] = 1.6e9
    lum[10, 20] = 1e-3
    path = write_hdr(tmp_path / "x.hdr", radiance_from_luminance(lum))
    rgb, meta = read_hdr(path)
    back = luminance_cdm2(rgb)
    np.testing.assert_allclose(back, lum, rtol=0.01)
    assert back.dtype == np.float32


@pytest.mark.parametrize("width", [3, 8, 37, 300])
def test_rle_and_flat_widths_round_trip(tmp_path, width):
    rng = np.random.default_rng(width)
    rgb = rng.uniform(0, 5, size=(5, width, 3)).astype(np.float32)
    rgb[:, : width // 2] = 1.25  # long runs exercise run codes
    path = write_hdr(tmp_path / "w.hdr", rgb)
    back, _ = read_hdr(path)
    _assert_rgbe_close(back, rgb)


def test_rle_actually_compresses(tmp_path):
    rgb = np.ones((64, 128, 3), dtype=np.float32)
    path = write_hdr(tmp_path / "flat.hdr", rgb)
    assert path.stat().st_size < 64 * 128 * 4 / 10


def test_header_round_trip(tmp_path):
    when = datetime(2026, 3, 1, 8, 0, tzinfo=timezone(timedelta(hours=-8)))
    meta = ImageMeta(
        primaries="radiance",
        view="-vta -vh 180 -vv 180",
        capdate=when,
        extra={"NDFIELD_SOURCE": "IMG_0001.JPG"},
    )
    _, back = read_hdr(write_hdr(tmp_path / "m.hdr", np.ones((8, 8, 3)), meta))
    assert back.primaries == "radiance"
    assert back.view == "-vta -vh 180 -vv 180"
    assert back.capdate == when
    assert back.extra["NDFIELD_SOURCE"] == "IMG_0001.JPG"


def test_truncated_file_names_the_file(tmp_path):
    path = write_hdr(tmp_path / "t.hdr", np.random.default_rng(0).uniform(size=(20, 40, 3)))
    cut = tmp_path / "cut.hdr"
    cut.write_bytes(path.read_bytes()[:-100])
    with pytest.raises(HdrFormatError, match="cut.hdr"):
        read_hdr(cut)


def test_not_a_picture(tmp_path):
    bogus = tmp_path / "bogus.hdr"
    bogus.write_bytes(b"hello world\n")
    with pytest.raises(HdrFormatError, match="bogus.hdr"):
        read_hdr(bogus)


def test_exposure_is_divided_out(tmp_path):
    path = write_hdr(tmp_path / "e.hdr", np.full((4, 8, 3), 2.0))
    text = path.read_bytes().replace(b"EXPOSURE=1.000000e+00", b"EXPOSURE=4")
    path.write_bytes(text)
    rgb, meta = read_hdr(path)
    assert meta.exposure == 4.0
    np.testing.assert_allclose(rgb, 0.5, rtol=0.01)


def test_failed_write_leaves_no_file(tmp_path):
    with pytest.raises(ValueError):
        write_hdr(tmp_path / "nan.hdr", np.full((4, 4, 3), np.nan))
    assert list(tmp_path.iterdir()) == []


@requires_radiance
def test_radiance_reads_our_pictures(tmp_path):
    rng = np.random.default_rng(3)
    lum = 10.0 ** rng.uniform(-3, 9.2, size=(12, 40))
    path = write_hdr(
        tmp_path / "r.hdr", radiance_from_luminance(lum), ImageMeta(view="-vta -vh 180 -vv 180")
    )
    env = radiance_env()
    info = subprocess.run(
        [radiance_tool("getinfo"), "-d", str(path)], capture_output=True, text=True, env=env
    )
    assert info.returncode == 0 and "-Y 12 +X 40" in info.stdout
    values = subprocess.run(
        [radiance_tool("pvalue"), "-h", "-H", "-o", "-b", "-d", str(path)],
        capture_output=True,
        text=True,
        env=env,
        check=True,
    )
    radiance_grey = np.array(values.stdout.split(), dtype=float).reshape(12, 40)
    np.testing.assert_allclose(radiance_grey * 179.0, lum, rtol=0.01)


@requires_radiance
def test_we_read_radiance_pictures(tmp_path):
    """pcomb writes RLE pictures; we decode them to the same values."""
    rng = np.random.default_rng(4)
    source = rng.uniform(0, 100, size=(10, 64, 3)).astype(np.float32)
    src = write_hdr(tmp_path / "src.hdr", source)
    out = tmp_path / "pcomb.hdr"
    with open(out, "wb") as handle:
        subprocess.run(
            [radiance_tool("pcomb"), "-s", "2", str(src)],
            stdout=handle,
            env=radiance_env(),
            check=True,
        )
    back, _ = read_hdr(out)
    _assert_rgbe_close(back, 2 * source, steps=2.0)
