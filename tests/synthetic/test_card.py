"""Tests of the synthetic camera card (ndfield/synthetic/card.py) and ``ndfield synth-card``."""

from __future__ import annotations

import argparse
import math
from datetime import datetime, timedelta
from fractions import Fraction

import numpy as np
import pytest
from PIL import Image

from ndfield.cli import main
from ndfield.commands.synth_card import parse_duration
from ndfield.io import read_exr
from ndfield.synthetic.card import (
    DEFAULT_EXPOSURES_S,
    EXPOSURE_TIME_TAG,
    F_NUMBER_TAG,
    FAULTS,
    CardManifest,
    nominal_exposure_s,
    remove_exif_tag,
    truncate_file,
    write_card,
    write_faulty_card,
)
from ndfield.synthetic.scene import fisheye_scene

NOMINAL = ["1/8000", "1/2000", "1/500", "1/125", "1/30", "1/8", "1/2"]
START = datetime(2026, 3, 1, 8, 0)


@pytest.fixture(scope="module")
def jpeg_card(tmp_path_factory):
    out = tmp_path_factory.mktemp("jpeg_card")
    return write_card(out, brackets=2, size_px=64, seed=4, noise=False)


@pytest.fixture(scope="module")
def dng_card(tmp_path_factory):
    out = tmp_path_factory.mktemp("dng_card")
    return write_card(out, brackets=1, size_px=64, seed=5, raw=True, noise=False)


def exif_of(path):
    image = Image.open(path)
    exif = image.getexif()
    return exif, exif.get_ifd(0x8769)


def test_default_bracket_actual_and_nominal():
    assert DEFAULT_EXPOSURES_S == tuple(2.0**-k for k in (13, 11, 9, 7, 5, 3, 1))
    assert [str(nominal_exposure_s(t)) for t in DEFAULT_EXPOSURES_S] == NOMINAL
    assert str(nominal_exposure_s(2.0 ** (-20 / 3))) == "1/100"
    assert str(nominal_exposure_s(2.0)) == "2"
    assert nominal_exposure_s(1e-5) == Fraction(1, 100000)  # off the series: exact


def test_card_layout(jpeg_card):
    root = jpeg_card.root
    names = sorted(p.name for p in (root / "DCIM" / "100NDCAM").iterdir())
    assert names == [f"IMG_{i:04d}.JPG" for i in range(1, 15)]
    assert (root / "truth" / "manifest.json").is_file()
    assert [p.name for p in jpeg_card.brackets[1].files][0] == "IMG_0008.JPG"
    for bracket in jpeg_card.brackets:
        assert bracket.truth_radiance_path.is_file()
        assert bracket.overflow_truth.is_file()
        assert bracket.truth_radiance_path.parent == root / "truth"
    assert not any((root / "DCIM").rglob("*.json"))


def test_exif_read_by_pillow(jpeg_card):
    camera = jpeg_card.camera
    bracket = jpeg_card.brackets[1]
    for path, nominal, moment in zip(bracket.files, NOMINAL, bracket.frame_times, strict=True):
        ifd0, exif = exif_of(path)
        assert ifd0[0x010F] == camera.make and ifd0[0x0110] == camera.model
        assert Fraction(exif[EXPOSURE_TIME_TAG].numerator, exif[EXPOSURE_TIME_TAG].denominator) == (
            Fraction(nominal)
        )
        assert float(exif[F_NUMBER_TAG]) == 11.0
        assert exif[0x8827] == 100
        assert exif[0x9003] == moment.strftime("%Y:%m:%d %H:%M:%S")
        assert exif[0x9291] == f"{moment.microsecond // 10000:02d}"
        assert exif[0xA431] == camera.serial
        assert exif[0xA434] == camera.lens_model


def test_exif_read_by_exifread(jpeg_card):
    exifread = pytest.importorskip("exifread")
    path = jpeg_card.brackets[0].files[3]
    with open(path, "rb") as handle:
        tags = exifread.process_file(handle, details=False)
    assert str(tags["EXIF ExposureTime"]) == "1/125"
    assert str(tags["EXIF FNumber"]) == "11"
    assert str(tags["EXIF ISOSpeedRatings"]) == "100"
    assert str(tags["EXIF DateTimeOriginal"]).startswith("2026:03:01 08:00:0")
    assert str(tags["Image Make"]) == jpeg_card.camera.make
    assert str(tags["Image Model"]) == jpeg_card.camera.model
    assert str(tags["EXIF BodySerialNumber"]) == jpeg_card.camera.serial
    assert str(tags["EXIF LensModel"]) == jpeg_card.camera.lens_model


def test_capture_times(jpeg_card):
    times = [b.capture_time for b in jpeg_card.brackets]
    assert times == [START, START + timedelta(hours=1)]
    for bracket in jpeg_card.brackets:
        assert bracket.capture_time.tzinfo is None
        assert bracket.frame_times[0] == bracket.capture_time
        gaps = np.diff([t.timestamp() for t in bracket.frame_times])
        np.testing.assert_allclose(gaps, np.array(bracket.exposures_s[:-1]) + 0.25, atol=1e-5)


def test_manifest_round_trip(jpeg_card):
    loaded = CardManifest.load(jpeg_card.root)
    assert loaded.camera == jpeg_card.camera
    assert len(loaded.brackets) == 2
    for a, b in zip(loaded.brackets, jpeg_card.brackets, strict=True):
        assert a.files == b.files
        assert a.exposures_s == b.exposures_s
        assert a.nominal_exposures_s == b.nominal_exposures_s
        assert a.capture_time == b.capture_time
        assert a.truth_radiance_path == b.truth_radiance_path
        assert a.radiance_scale == pytest.approx(b.radiance_scale)
        assert a.sun_xy_px == pytest.approx(b.sun_xy_px)
    with pytest.raises(ValueError, match="manifest"):
        CardManifest.load(jpeg_card.root / "DCIM")


def test_truth_radiance_exr(jpeg_card):
    bracket = jpeg_card.brackets[0]
    rgb, meta, planes = read_exr(bracket.truth_radiance_path)
    assert rgb.shape == (64, 64, 3)
    assert meta.capdate == bracket.capture_time and meta.view.startswith("-vta")
    assert set(planes) >= {"valid", "sun", "overflow"}
    lum = 179 * (rgb @ np.array([0.2126, 0.7152, 0.0722], np.float32))
    assert lum.max() > 1e6  # the sun
    assert bool(planes["sun"][np.unravel_index(np.argmax(lum), lum.shape)])


def test_overflow_truth(jpeg_card):
    """Overflow pixels are exactly those at 255 (some channel) in the shortest exposure."""
    bracket = jpeg_card.brackets[0]
    overflow = np.asarray(Image.open(bracket.overflow_truth)) == 255
    assert overflow.any() and overflow.mean() < 0.01
    rgb, _, planes = read_exr(bracket.truth_radiance_path)
    np.testing.assert_array_equal(overflow, planes["overflow"] > 0.5)
    shortest = np.asarray(Image.open(bracket.files[0]))
    assert np.all(shortest[overflow].max(axis=1) >= 250)  # JPEG may shave a level or two
    lum = 179 * (rgb @ np.array([0.2126, 0.7152, 0.0722], np.float32))
    assert lum[overflow].min() > 500_000


def test_jpeg_pixels_follow_known_response(jpeg_card):
    """Noise-free card: decoded JPEGs equal the camera's 8-bit frames up to JPEG error."""
    camera = jpeg_card.camera
    bracket = jpeg_card.brackets[0]
    rgb, _, _ = read_exr(bracket.truth_radiance_path)
    for path, t in zip(bracket.files, bracket.exposures_s, strict=True):
        decoded = np.asarray(Image.open(path)).astype(int)
        expected = camera.expose_8bit(rgb, t, 11.0, 100.0).astype(int)
        error = np.abs(decoded - expected)
        assert np.mean(error) < 1.0 and np.percentile(error, 99) <= 6


def test_dng_rawpy_levels_metadata_and_data(dng_card):
    rawpy = pytest.importorskip("rawpy")
    camera = dng_card.camera
    bracket = dng_card.brackets[0]
    assert [p.suffix for p in bracket.files] == [".DNG"] * 7
    rgb, _, _ = read_exr(bracket.truth_radiance_path)
    for path, t, nominal, moment in zip(
        bracket.files, bracket.exposures_s, NOMINAL, bracket.frame_times, strict=True
    ):
        with rawpy.imread(str(path)) as raw:
            assert raw.raw_image_visible.dtype == np.uint16
            assert raw.raw_image_visible.shape == (64, 64)
            assert list(raw.black_level_per_channel) == [camera.black_level] * 4
            assert raw.white_level == camera.white_level
            assert raw.color_desc == b"RGBG"
            assert raw.raw_pattern.tolist() == [[0, 1], [3, 2]]  # R G / G B
            assert raw.other.shutter_speed == pytest.approx(float(Fraction(nominal)), rel=1e-6)
            assert raw.other.aperture == pytest.approx(11.0)
            assert raw.other.iso_speed == 100.0
            assert raw.other.timestamp == moment.replace(microsecond=0)
            expected = camera.expose_raw(rgb, t, 11.0, 100.0)
            np.testing.assert_array_equal(raw.raw_image_visible, expected)


def test_dng_postprocess_is_linear(dng_card):
    """rawpy's linear decode (no auto-bright, adjust_maximum_thr=0) scales with exposure."""
    rawpy = pytest.importorskip("rawpy")
    bracket = dng_card.brackets[0]
    camera = dng_card.camera
    rgb, _, _ = read_exr(bracket.truth_radiance_path)
    for path, t in zip(bracket.files[1:], bracket.exposures_s[1:], strict=True):
        with rawpy.imread(str(path)) as raw:
            linear = raw.postprocess(
                gamma=(1, 1),
                no_auto_bright=True,
                output_bps=16,
                use_camera_wb=False,
                use_auto_wb=False,
                user_wb=[1, 1, 1, 1],
                output_color=rawpy.ColorSpace.raw,
                adjust_maximum_thr=0.0,
                user_flip=0,
            ).astype(np.float64)
        x = camera.scene_exposure(rgb, t, 11.0, 100.0)
        well_exposed = (x > 0.02) & (x < 0.8)
        ratio = linear[well_exposed] / (65535.0 * x[well_exposed])
        assert np.median(ratio) == pytest.approx(1.0, abs=0.005)


def test_dng_exif_read_by_exifread(dng_card):
    exifread = pytest.importorskip("exifread")
    with open(dng_card.brackets[0].files[2], "rb") as handle:
        tags = exifread.process_file(handle, details=False)
    assert str(tags["EXIF ExposureTime"]) == "1/500"
    assert str(tags["EXIF FNumber"]) == "11"
    assert str(tags["EXIF ISOSpeedRatings"]) == "100"
    assert str(tags["Image Make"]) == dng_card.camera.make
    assert str(tags["EXIF BodySerialNumber"]) == dng_card.camera.serial
    assert str(tags["EXIF LensModel"]) == dng_card.camera.lens_model


def test_raw_plus_jpeg(tmp_path):
    card = write_card(
        tmp_path,
        brackets=1,
        size_px=32,
        raw=True,
        raw_plus_jpeg=True,
        exposures_s=[2.0**-9, 2.0**-7, 2.0**-5],
    )
    bracket = card.brackets[0]
    assert [p.name for p in bracket.files] == [
        "IMG_0001.JPG", "IMG_0001.DNG", "IMG_0002.JPG", "IMG_0002.DNG", "IMG_0003.JPG",
        "IMG_0003.DNG",
    ]  # fmt: skip
    assert len(bracket.raw_files) == len(bracket.jpeg_files) == 3


def test_handheld_shifts(tmp_path):
    card = write_card(tmp_path, brackets=1, size_px=48, handheld=True, noise=False, seed=2)
    bracket = card.brackets[0]
    shifts = np.array(bracket.shifts_px)
    assert shifts.shape == (7, 2)
    assert np.all(shifts[3] == 0) and np.all(np.abs(shifts) <= 2.0)
    assert np.count_nonzero(np.abs(shifts).sum(axis=1)) == 6
    rgb, _, _ = read_exr(bracket.truth_radiance_path)
    for path, t, shift in zip(bracket.files, bracket.exposures_s, bracket.shifts_px, strict=True):
        decoded = np.asarray(Image.open(path)).astype(int)
        expected = card.camera.expose_8bit(rgb, t, 11.0, 100.0, shift_px=shift).astype(int)
        assert np.mean(np.abs(decoded - expected)) < 1.0


def test_exposure_errors(tmp_path):
    """Actual exposure = nominal-series time × factor, while EXIF keeps the nominal value."""
    factors = [1.0, 1.3, 0.8, 1.0, 1.0, 1.5, 1.0]
    card = write_card(tmp_path, brackets=1, size_px=32, exposure_errors=factors, noise=False)
    bracket = card.brackets[0]
    np.testing.assert_allclose(bracket.exposure_factors, factors)
    np.testing.assert_allclose(
        bracket.exposures_s, np.array(DEFAULT_EXPOSURES_S) * np.array(factors)
    )
    _, exif = exif_of(bracket.files[1])
    assert float(exif[EXPOSURE_TIME_TAG]) == pytest.approx(1 / 2000)
    rgb, _, _ = read_exr(bracket.truth_radiance_path)
    decoded = np.asarray(Image.open(bracket.files[1])).astype(int)
    right = card.camera.expose_8bit(rgb, bracket.exposures_s[1], 11.0, 100.0).astype(int)
    wrong = card.camera.expose_8bit(rgb, DEFAULT_EXPOSURES_S[1], 11.0, 100.0).astype(int)
    assert np.mean(np.abs(decoded - right)) < np.mean(np.abs(decoded - wrong))
    jitter = write_card(tmp_path / "j", brackets=1, size_px=16, exposure_jitter=0.1, seed=1)
    assert np.std(np.log(jitter.brackets[0].exposure_factors)) > 0.01


def test_custom_scene_and_settings(tmp_path):
    scene = fisheye_scene(32, sun_lum_cdm2=0.0)
    card = write_card(tmp_path, brackets=2, size_px=32, scene=scene, f_number=8.0, iso=200,
                      exposures_s=[2.0**-10, 2.0**-8], every=timedelta(minutes=10))  # fmt: skip
    bracket = card.brackets[1]
    assert bracket.capture_time == START + timedelta(minutes=10)
    assert bracket.f_number == 8.0 and bracket.iso == 200.0
    assert bracket.radiance_scale == pytest.approx(64.0 / (card.camera.sensitivity * 2.0))
    _, exif = exif_of(bracket.files[0])
    assert float(exif[F_NUMBER_TAG]) == 8.0 and exif[0x8827] == 200
    assert bracket.sun_xy_px is None
    rgb, _, _ = read_exr(bracket.truth_radiance_path)
    np.testing.assert_array_equal(rgb, scene.radiance)


def test_faulty_card(tmp_path):
    card = write_faulty_card(tmp_path, size_px=32)
    faults = [b.fault for b in card.brackets]
    assert faults == [None, *FAULTS, None]
    by_fault = {b.fault: b for b in card.brackets}

    truncated = by_fault["truncated"].fault_files[0]
    assert truncated.stat().st_size < by_fault[None].files[3].stat().st_size
    with pytest.raises(OSError):
        Image.open(truncated).load()

    _, exif = exif_of(by_fault["missing_exposure_time"].fault_files[0])
    assert EXPOSURE_TIME_TAG not in exif and F_NUMBER_TAG in exif
    assert math.isnan(by_fault["missing_exposure_time"].nominal_exposures_s[3])

    _, exif = exif_of(by_fault["mixed_aperture"].fault_files[0])
    assert float(exif[F_NUMBER_TAG]) == 8.0
    assert by_fault["mixed_aperture"].f_numbers == [11.0, 11.0, 11.0, 8.0, 11.0, 11.0, 11.0]

    _, exif = exif_of(by_fault["mixed_iso"].fault_files[0])
    assert exif[0x8827] == 200

    assert len(by_fault["lone_shot"].files) == 1

    unordered = by_fault["unordered"]
    assert sorted(unordered.exposures_s) == list(DEFAULT_EXPOSURES_S)
    assert unordered.exposures_s != sorted(unordered.exposures_s)
    assert unordered.exposures_s[0] == DEFAULT_EXPOSURES_S[3]

    loaded = CardManifest.load(tmp_path)
    assert [b.fault for b in loaded.brackets] == faults
    assert loaded.brackets[1].fault_files == [truncated]


def test_faulty_raw_card_missing_exposure_time(tmp_path):
    rawpy = pytest.importorskip("rawpy")
    card = write_faulty_card(tmp_path, size_px=32, raw=True)
    victim = next(b for b in card.brackets if b.fault == "missing_exposure_time").fault_files[0]
    with rawpy.imread(str(victim)) as raw:
        assert raw.other.shutter_speed == 0.0  # rawpy reports a missing tag as 0
        assert raw.other.aperture == pytest.approx(11.0)


def test_remove_exif_tag_keeps_pixels(tmp_path):
    card = write_card(tmp_path, brackets=1, size_px=16, exposures_s=[2.0**-7])
    path = card.brackets[0].files[0]
    before = np.asarray(Image.open(path))
    remove_exif_tag(path, F_NUMBER_TAG)
    ifd0, exif = exif_of(path)
    assert F_NUMBER_TAG not in exif and EXPOSURE_TIME_TAG in exif
    assert ifd0[0x010F] == card.camera.make
    np.testing.assert_array_equal(np.asarray(Image.open(path)), before)
    not_jpeg = tmp_path / "x.JPG"
    not_jpeg.write_bytes(b"nothing")
    with pytest.raises(ValueError, match="not a JPEG"):
        remove_exif_tag(not_jpeg)


def test_truncate_file(tmp_path):
    path = tmp_path / "f.bin"
    path.write_bytes(bytes(range(100)))
    truncate_file(path, 0.25)
    assert path.read_bytes() == bytes(range(25))
    with pytest.raises(ValueError):
        truncate_file(path, 1.5)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"size_px": 7},
        {"brackets": 0},
        {"exposures_s": []},
        {"exposures_s": [0.01, -1.0]},
        {"f_number": 0.0},
        {"exposure_errors": [1.0]},
        {"raw": True, "size_px": 16},
    ],
)
def test_write_card_rejects_bad_arguments(tmp_path, kwargs):
    with pytest.raises(ValueError):
        write_card(tmp_path, **{"size_px": 16, **kwargs})


def test_write_card_refuses_a_used_card(tmp_path):
    write_card(tmp_path, brackets=1, size_px=16, exposures_s=[0.01])
    with pytest.raises(ValueError, match="already holds files"):
        write_card(tmp_path, brackets=1, size_px=16, exposures_s=[0.01])


def test_synth_card_cli(tmp_path, capsys):
    out = tmp_path / "card"
    code = main(
        ["synth-card", str(out), "--brackets", "2", "--start", "2026-03-01T08:00",
         "--every", "30m", "--size", "32", "--seed", "3", "--raw"]
    )  # fmt: skip
    assert code == 0
    assert "2 brackets, 14 files" in capsys.readouterr().out
    card = CardManifest.load(out)
    assert [b.capture_time for b in card.brackets] == [START, START + timedelta(minutes=30)]
    assert all(p.suffix == ".DNG" for p in card.all_files())
    assert (out / "DCIM" / "100NDCAM" / "IMG_0014.DNG").is_file()


def test_synth_card_cli_errors(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:  # the parser refuses it: a usage error
        main(["synth-card", str(tmp_path / "a"), "--size", "7"])
    assert exit_info.value.code == 2 and "--size" in capsys.readouterr().err
    assert main(["synth-card", str(tmp_path / "b"), "--raw-plus-jpeg"]) == 1
    with pytest.raises(SystemExit):
        main(["synth-card", str(tmp_path / "c"), "--every", "soon"])
    with pytest.raises(SystemExit):
        main(["synth-card", str(tmp_path / "d"), "--start", "2026-03-01T08:00+01:00"])


def test_parse_duration():
    assert parse_duration("1h") == timedelta(hours=1)
    assert parse_duration("1h30m") == timedelta(minutes=90)
    assert parse_duration("45s") == timedelta(seconds=45)
    assert parse_duration("600") == timedelta(minutes=10)
    with pytest.raises(argparse.ArgumentTypeError):
        parse_duration("h")
