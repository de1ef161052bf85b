"""Tests for ndfield/io/exr.py."""

from __future__ import annotations

from datetime import datetime, timezone

import numpy as np
import OpenEXR
import pytest

from ndfield.io import ExrFormatError, ImageMeta, read_exr, write_exr
from ndfield.units import radiance_from_luminance


def test_float32_is_exact_for_sun_and_shadow(tmp_path):
    lum = np.full((16, 32), 50.0, dtype=np.float32)
    lum[2, 3] = 1.6e9
    lum[9, 9] = 1e-3
    rgb = radiance_from_luminance(lum)
    mask = np.zeros((16, 32), dtype=np.float32)
    mask[2, 3] = 1
    path = write_exr(tmp_path / "x.exr", rgb, planes={"overflow": mask})
    back, _, planes = read_exr(path)
    assert back.dtype == np.float32
    np.testing.assert_array_equal(back, rgb)
    np.testing.assert_array_equal(planes["overflow"], mask)


def test_channels_are_float_not_half(tmp_path):
    path = write_exr(tmp_path / "f.exr", np.ones((4, 4, 3), dtype=np.float32))
    with OpenEXR.File(str(path), separate_channels=True) as exr_file:
        for channel in exr_file.channels().values():
            assert channel.pixels.dtype == np.float32


def test_metadata_round_trip(tmp_path):
    when = datetime(2026, 3, 1, 16, 0, tzinfo=timezone.utc)
    meta = ImageMeta(view="-vta -vh 180 -vv 180", capdate=when, extra={"NDFIELD_X": "1"})
    _, back, _ = read_exr(write_exr(tmp_path / "m.exr", np.ones((4, 4, 3)), meta))
    assert back.view == meta.view and back.capdate == when and back.extra == {"NDFIELD_X": "1"}


def test_unreadable_file_named(tmp_path):
    bad = tmp_path / "bad.exr"
    bad.write_bytes(b"\x76\x2f\x31\x01garbage")
    with pytest.raises(ExrFormatError, match="bad.exr"):
        read_exr(bad)


def test_refuses_nan(tmp_path):
    with pytest.raises(ValueError):
        write_exr(tmp_path / "n.exr", np.full((2, 2, 3), np.nan))
    assert list(tmp_path.iterdir()) == []
