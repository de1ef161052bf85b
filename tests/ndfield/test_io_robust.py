"""Readers refuse impossible headers before allocating; writers honour the umask and names."""

from __future__ import annotations

import os
import re
import stat
import struct

import numpy as np
import pytest

from ndfield.io import (
    ExrFormatError,
    HdrFormatError,
    read_exr,
    read_hdr,
    read_image,
    write_exr,
    write_hdr,
    write_image,
)
from ndfield.io.atomic import file_mode, write_bytes_atomic


@pytest.fixture
def umask_022():
    previous = os.umask(0o022)
    yield
    os.umask(previous)


def test_outputs_get_the_mode_the_umask_implies(tmp_path, umask_022):
    assert file_mode() == 0o644
    paths = [
        write_hdr(tmp_path / "a.hdr", np.ones((4, 8, 3))),
        write_exr(tmp_path / "a.exr", np.ones((4, 8, 3))),
    ]
    write_bytes_atomic(tmp_path / "a.json", b"{}")
    paths.append(tmp_path / "a.json")
    for path in paths:
        assert stat.S_IMODE(path.stat().st_mode) == 0o644, path
    os.umask(0o077)
    write_bytes_atomic(tmp_path / "private.json", b"{}")
    assert stat.S_IMODE((tmp_path / "private.json").stat().st_mode) == 0o600


@pytest.mark.parametrize("name", ["sky.png", "sky.jpg", "sky", "sky.hdr.tmp"])
def test_write_image_refuses_extensions_it_cannot_honour(tmp_path, name):
    with pytest.raises(ValueError, match=r"\.hdr, \.pic, \.exr"):
        write_image(tmp_path / name, np.ones((4, 8, 3)))
    assert not list(tmp_path.iterdir())


def test_write_image_into_a_folder_name_is_an_oserror_naming_it(tmp_path):
    (tmp_path / "out.hdr").mkdir()
    with pytest.raises(IsADirectoryError) as info:
        write_image(tmp_path / "out.hdr", np.ones((4, 8, 3)))
    assert info.value.filename == str(tmp_path / "out.hdr")


def _hdr_with_resolution(tmp_path, line: bytes):
    path = write_hdr(tmp_path / "a.hdr", np.ones((16, 16, 3)))
    data = path.read_bytes()
    data = re.sub(rb"-Y 16 \+X 16\n", line + b"\n", data, count=1)
    path.write_bytes(data)
    return path


@pytest.mark.parametrize(
    "line",
    [b"-Y 0 +X 0", b"-Y -5 +X 16", b"-Y 100000 +X 100000", b"-Y 16 +Y 16", b"Y 16 X 16", b"-Y"],
)
def test_hdr_resolution_checked_against_the_file_size(tmp_path, line, monkeypatch):
    path = _hdr_with_resolution(tmp_path, line)

    def no_allocation(*args, **kwargs):
        raise AssertionError("allocated pixels for an impossible header")

    monkeypatch.setattr("ndfield.io.rgbe._decode_scanlines", no_allocation)
    with pytest.raises(HdrFormatError, match=str(path.name)):
        read_hdr(path)


@pytest.mark.parametrize(
    "header",
    [b"EXPOSURE=0", b"EXPOSURE=nan", b"EXPOSURE=-1", b"NDFIELD_CAPTIME=yesterday", b"CAPDATE=x"],
)
def test_hdr_garbage_header_lines(tmp_path, header):
    path = write_hdr(tmp_path / "a.hdr", np.ones((4, 8, 3)))
    data = path.read_bytes().replace(b"FORMAT=", header + b"\nFORMAT=", 1)
    path.write_bytes(data)
    with pytest.raises(HdrFormatError, match="a.hdr"):
        read_hdr(path)


def _exr_with_window(tmp_path, xmax: int, ymax: int):
    path = write_exr(tmp_path / "a.exr", np.ones((16, 16, 3)))
    data = bytearray(path.read_bytes())
    for name in (b"dataWindow\x00box2i\x00", b"displayWindow\x00box2i\x00"):
        at = data.find(name) + len(name) + 4 + 8
        data[at : at + 8] = struct.pack("<2i", xmax, ymax)
    path.write_bytes(bytes(data))
    return path


@pytest.mark.parametrize(("xmax", "ymax"), [(-1, -1), (-5, 15), (99_999, 99_999), (15, 99_999)])
def test_exr_window_checked_before_openexr_allocates(tmp_path, xmax, ymax, monkeypatch):
    path = _exr_with_window(tmp_path, xmax, ymax)

    def no_open(*args, **kwargs):
        raise AssertionError("OpenEXR was asked to read an impossible header")

    monkeypatch.setattr("ndfield.io.exr.OpenEXR.File", no_open)
    with pytest.raises(ExrFormatError, match="a.exr"):
        read_exr(path)


def test_exr_truncated_header(tmp_path):
    path = write_exr(tmp_path / "a.exr", np.ones((4, 4, 3)))
    path.write_bytes(path.read_bytes()[:40])
    with pytest.raises(ExrFormatError, match="a.exr"):
        read_exr(path)


def test_read_image_of_a_folder(tmp_path):
    with pytest.raises(IsADirectoryError):
        read_image(tmp_path)
