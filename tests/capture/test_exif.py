"""Tests of :mod:`ndfield.capture.exif` on JPEG/TIFF files with known EXIF."""

from __future__ import annotations

import hashlib
import math
from datetime import datetime

import numpy as np
import pytest

from ndfield.capture.exif import ExifError, exact_exposure_s, file_kind, read_shot
from tests.capture.exif_fixtures import write_tagged_dng, write_tagged_image


def test_read_shot_jpeg_all_tags(tmp_path):
    path = write_tagged_image(tmp_path / "IMG_0001.JPG", subsec="25")
    shot = read_shot(path)
    assert shot.kind == "jpeg"
    assert shot.sha256 == hashlib.sha256(path.read_bytes()).hexdigest()
    assert shot.size_bytes == path.stat().st_size
    assert (shot.make, shot.model, shot.body_serial, shot.lens_model) == (
        "NDcam",
        "Fisheye One",
        "0042",
        "Circular 8mm",
    )
    assert shot.nominal_exposure_s == pytest.approx(1 / 125)
    assert shot.exposure_s == 2.0**-7  # "1/125" is really 2^-7 s
    assert shot.exposure_rounding == "third-stop"
    assert shot.f_number == pytest.approx(11.0)
    assert shot.iso == 100
    assert shot.capture_time == datetime(2026, 3, 1, 8, 0, 0, 250000)
    assert shot.relative_exposure == pytest.approx(2.0**-7 / 121.0)
    assert shot.problems == []
    assert shot.to_json()["relative_exposure"] == pytest.approx(shot.relative_exposure)


def test_read_shot_tiff(tmp_path):
    path = write_tagged_image(tmp_path / "IMG_0002.TIF", exposure=(1, 30))
    shot = read_shot(path)
    assert shot.kind == "tiff"
    assert shot.exposure_s == 2.0**-5


def test_exact_times_off_keeps_recorded_value(tmp_path):
    path = write_tagged_image(tmp_path / "a.jpg", exposure=(1, 30))
    shot = read_shot(path, exact_times=False)
    assert shot.exposure_s == pytest.approx(1 / 30)
    assert shot.exposure_rounding == "none"


def test_exact_exposure_series():
    assert exact_exposure_s(1 / 8000) == pytest.approx(2.0**-13)
    assert exact_exposure_s(1 / 60) == pytest.approx(2.0**-6)
    assert exact_exposure_s(1 / 50) == pytest.approx(2.0 ** (-17 / 3))
    assert exact_exposure_s(30.0) == pytest.approx(32.0)
    assert exact_exposure_s(0.3) == pytest.approx(2.0 ** (-5 / 3))
    assert exact_exposure_s(1 / 120.4) is None  # a phone's measured time is kept as is
    assert exact_exposure_s(0.0) is None
    assert exact_exposure_s(float("nan")) is None
    # every label lies within 1/6 stop of its exact value
    for label in (1 / 6400, 1 / 13, 1.3, 2.5, 13.0):
        exact = exact_exposure_s(label)
        assert abs(math.log2(exact / label)) < 1 / 6


def test_missing_fnumber_manual_lens(tmp_path):
    path = write_tagged_image(tmp_path / "m.jpg", fnumber=None)
    shot = read_shot(path)
    assert shot.f_number is None
    assert shot.relative_exposure is None  # never a division by zero
    assert any("FNumber" in p for p in shot.problems)
    fixed = read_shot(path, f_number=8.0)
    assert fixed.f_number == 8.0 and fixed.f_number_source == "setup"
    assert fixed.problems == []


def test_zero_fnumber_is_missing(tmp_path):
    path = write_tagged_image(tmp_path / "z.jpg", fnumber=(0, 1))
    shot = read_shot(path)
    assert shot.f_number is None and any("FNumber" in p for p in shot.problems)


def test_fnumber_from_apex_aperture_value(tmp_path):
    path = write_tagged_image(tmp_path / "apex.jpg", fnumber=None, aperture_value=7.0)
    shot = read_shot(path)
    assert shot.f_number == pytest.approx(2.0**3.5, rel=1e-3)
    assert shot.f_number_source == "apex"


def test_missing_exposure_time(tmp_path):
    path = write_tagged_image(tmp_path / "noexp.jpg", exposure=None)
    shot = read_shot(path)
    assert shot.exposure_s is None
    assert "missing ExposureTime" in shot.problems
    with pytest.raises(ExifError, match="noexp.jpg: missing ExposureTime") as info:
        shot.require()
    assert info.value.tag == "ExposureTime"


def test_iso_above_65535_from_rei(tmp_path):
    path = write_tagged_image(tmp_path / "hi.jpg", iso=65535, rei=102400)
    shot = read_shot(path)
    assert shot.iso == 102400
    assert any("RecommendedExposureIndex" in n for n in shot.notes)


def test_missing_capture_time(tmp_path):
    path = write_tagged_image(tmp_path / "nodate.jpg", when=None)
    assert "missing DateTimeOriginal" in read_shot(path).problems


def test_not_an_image_raises(tmp_path):
    path = tmp_path / "notes.txt"
    path.write_text("hello")
    with pytest.raises(ExifError, match="notes.txt"):
        read_shot(path)


def test_garbage_jpeg_raises_naming_file(tmp_path):
    path = tmp_path / "IMG_9999.JPG"
    path.write_bytes(b"\xff\xd8\xff\xe0 not really a jpeg")
    with pytest.raises(ExifError, match="IMG_9999.JPG"):
        read_shot(path)


def test_empty_file_raises(tmp_path):
    path = tmp_path / "empty.jpg"
    path.write_bytes(b"")
    with pytest.raises(ExifError, match="empty"):
        read_shot(path)


def test_file_kind():
    assert file_kind("a/IMG_1.JPG") == "jpeg"
    assert file_kind("x.tiff") == "tiff"
    for ext in ("CR2", "CR3", "NEF", "ARW", "RAF", "ORF", "RW2", "DNG"):
        assert file_kind(f"IMG.{ext}") == "raw"
    assert file_kind("MISC/info.xml") is None


def _count_libraw(monkeypatch):
    import ndfield.capture.exif as exif_mod

    calls = []
    real = exif_mod._tags_rawpy

    def counting(data):
        calls.append(len(data))
        return real(data)

    monkeypatch.setattr(exif_mod, "_tags_rawpy", counting)
    return calls


def test_raw_with_complete_exif_is_not_opened_by_libraw(tmp_path, monkeypatch):
    from ndfield.synthetic.card import write_card

    manifest = write_card(tmp_path / "card", brackets=1, size_px=48, raw=True, seed=3)
    path = manifest.brackets[0].files[0]
    calls = _count_libraw(monkeypatch)
    shot = read_shot(path)
    assert calls == []  # LibRaw unpacks the raw data for its metadata: left to the decode
    assert shot.exposure_s and shot.f_number == 11.0 and shot.iso == 100.0
    assert shot.lens_model and shot.capture_time is not None and not shot.problems
    assert "libraw" not in shot.tags


def test_raw_missing_exif_values_fall_back_to_libraw(tmp_path, monkeypatch):
    import ndfield.capture.exif as exif_mod
    from ndfield.synthetic.card import write_card

    manifest = write_card(tmp_path / "card", brackets=1, size_px=48, raw=True, seed=3)
    path = manifest.brackets[0].files[0]
    full = read_shot(path)
    real = exif_mod._tags_exifread
    monkeypatch.setattr(
        exif_mod, "_tags_exifread",
        lambda data: {k: v for k, v in real(data).items() if k != "ExposureTime"},
    )  # fmt: skip
    calls = _count_libraw(monkeypatch)
    shot = read_shot(path)
    assert len(calls) == 1
    assert "exposure time from LibRaw metadata" in shot.notes
    assert shot.exposure_s == full.exposure_s  # 1/8000 s: the same third-stop time
    assert shot.tags["libraw"]["shutter_speed"] > 0
    # a lens-less DNG (no LensModel tag) asks LibRaw too
    calls.clear()
    monkeypatch.setattr(exif_mod, "_tags_exifread", real)
    bare = write_tagged_dng(tmp_path / "bare.dng", np.full((32, 64), 0.2))
    assert read_shot(bare).exposure_s == 2.0**-7 and len(calls) == 1
