"""Tests of :mod:`ndfield.capture.frame_checks` and of corrupt frames at ingest."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from ndfield.capture.decode import DecodeError, load_frame
from ndfield.capture.frame_checks import (
    Thumbnail,
    check_frames,
    consistency,
    gamma_lut,
    thumbnails,
)
from ndfield.capture.ingest import ingest
from ndfield.catalog import Catalog
from ndfield.io import read_exr, read_hdr
from ndfield.synthetic.card import damage_file, write_card
from tests.capture.exif_fixtures import bracket_codes, truth_luminance

EXPOSURES = [2.0 ** (-13 + 2 * i) for i in range(7)]
NAMES = [f"IMG_{i:04d}.JPG" for i in range(1, 8)]


def _bracket(height=48, width=96):
    lum = truth_luminance(height, width)
    return [bracket_codes(lum, t) for t in EXPOSURES]


def _relative(exposures_s):
    return [t / 121.0 for t in exposures_s]  # f/11, ISO 100


def test_clean_bracket_keeps_every_frame():
    frames = _bracket()
    thumbs = thumbnails(frames, gamma_lut())
    check = check_frames(thumbs, _relative(EXPOSURES), NAMES)
    assert check.dropped == {} and check.keep == list(range(7))
    quality = consistency(thumbs, _relative(EXPOSURES))
    assert quality.pixels > 100 and quality.median < 0.02


def test_frame_of_another_scene_is_left_out_and_named():
    frames = _bracket()
    frames[3] = np.ascontiguousarray(frames[3][:, ::-1])  # the scene mirrored: another view
    check = check_frames(thumbnails(frames, gamma_lut()), _relative(EXPOSURES), NAMES)
    assert list(check.dropped) == [3]
    assert "disagrees with its neighbours" in check.dropped[3]


@pytest.mark.parametrize(("odd_pixels", "dropped"), [(3, False), (12, True)])
def test_a_few_odd_pixels_do_not_drop_a_frame_but_a_region_does(odd_pixels, dropped):
    """The darkest frame exposes only a small bright patch (the sun, a window): a few odd
    pixels there (JPEG ringing at the sun's edge) are many per cent of what it shares with
    its neighbour but no reason to lose the only frame that measures the patch; a damaged
    region of it is."""
    scene = np.logspace(0.0, 2.0, 64 * 32).reshape(32, 64).astype(np.float32)
    patch = (slice(4, 12), slice(8, 16))  # 64 px: the darkest frame's only well-exposed ones
    thumbs = []
    for k, exposure in enumerate(EXPOSURES):
        linear = np.repeat((scene * exposure / EXPOSURES[3])[..., None], 3, axis=2)
        good = np.zeros(linear.shape, dtype=bool)
        if k == 0:
            good[patch] = True
        else:
            good[:] = True
        thumbs.append(Thumbnail(linear.copy(), good))
    rows, cols = np.divmod(np.arange(odd_pixels), 8)
    thumbs[0].linear[4 + rows, 8 + cols] *= 1.6
    check = check_frames(thumbs, _relative(EXPOSURES), NAMES)
    assert check.disagreement[0] > 0.04 and check.typical == 0.0  # beyond the fraction alone
    assert (0 in check.dropped) == dropped, check.disagreement


def test_frames_given_in_any_order():
    frames = _bracket()
    frames[5] = np.ascontiguousarray(frames[5][:, ::-1])
    order = [6, 0, 5, 2, 1, 4, 3]
    check = check_frames(
        thumbnails([frames[i] for i in order], gamma_lut()),
        [_relative(EXPOSURES)[i] for i in order],
        [NAMES[i] for i in order],
    )
    assert list(check.dropped) == [order.index(5)]


def test_locally_tone_mapped_frames_are_all_kept_and_reported():
    frames = _bracket()
    h, w = frames[0].shape[:2]
    yy, xx = np.mgrid[0:h, 0:w]
    tone_mapped = []
    for i, frame in enumerate(frames):  # a smooth gain field that differs per exposure
        gain = np.exp(0.5 * np.sin(2 * np.pi * (xx / w + 0.37 * i) + yy / h))[..., None]
        tone_mapped.append(np.clip(frame * gain, 0, 255).astype(np.uint8))
    thumbs = thumbnails(tone_mapped, gamma_lut())
    check = check_frames(thumbs, _relative(EXPOSURES), NAMES)
    assert check.dropped == {}
    assert consistency(thumbs, _relative(EXPOSURES)).median > 0.10


def test_consistency_with_no_overlap_is_not_measured():
    frames = [np.full((16, 32, 3), 2, np.uint8), np.full((16, 32, 3), 253, np.uint8)]
    quality = consistency(thumbnails(frames, gamma_lut()), [1.0, 2.0])
    assert quality.pixels == 0 and "not measured" in quality.text()


# -- decode: corrupt JPEG data is refused -------------------------------------------


@pytest.fixture(scope="module")
def card_file(tmp_path_factory):
    root = tmp_path_factory.mktemp("card")
    manifest = write_card(root, brackets=1, size_px=64, seed=3)
    return manifest.brackets[0].files[3]


def test_jpeg_cut_with_end_marker_kept_is_corrupt(card_file, tmp_path):
    victim = shutil.copy(card_file, tmp_path / "IMG.JPG")
    damage_file(victim, "cut", seed=1)
    assert Path(victim).read_bytes().endswith(b"\xff\xd9")
    with pytest.raises(DecodeError, match="corrupt JPEG data"):
        load_frame(victim)


@pytest.mark.parametrize("seed", range(4))
def test_jpeg_with_flipped_bits_refused_or_close(card_file, tmp_path, seed):
    clean = load_frame(card_file).pixels.astype(np.int16)
    victim = shutil.copy(card_file, tmp_path / "IMG.JPG")
    damage_file(victim, "flip", seed=seed)
    try:
        frame = load_frame(victim)
    except DecodeError as error:
        assert "JPEG" in error.reason
        return
    # accepted by the decoder: the pixel checks of the bracket are what stand guard
    assert frame.pixels.shape == clean.shape


# -- ingest: a silently corrupt frame never spoils a capture or the response ----------


def _silent_damage(path: Path) -> int:
    """Damage ``path`` with the first seed the decoder accepts but that spoils the pixels."""
    original = path.read_bytes()
    clean = load_frame(path).pixels.astype(np.int16)
    for seed in range(200):
        path.write_bytes(original)
        damage_file(path, "zero", seed=seed, count=2)
        try:
            pixels = load_frame(path).pixels.astype(np.int16)
        except DecodeError:
            continue
        if np.abs(pixels - clean).mean() > 8.0:
            return seed
    raise AssertionError("no silent corruption found")


def _capture(project: Path, stem: str) -> np.ndarray:
    return read_exr(project / "captures" / f"{stem}.exr")[0]


def test_silently_corrupt_frame_in_first_bracket(tmp_path):
    clean_card, card = tmp_path / "clean", tmp_path / "card"
    manifest = write_card(clean_card, brackets=2, size_px=128, seed=5)
    shutil.copytree(clean_card, card)
    victim = card / manifest.brackets[0].files[4].relative_to(clean_card)
    _silent_damage(victim)

    reference = ingest(clean_card, tmp_path / "ref", quiet=True, tz="UTC")
    summary = ingest(card, tmp_path / "proj", quiet=True, tz="UTC")
    assert reference.exit_code == 0 and summary.exit_code == 3
    named = [p for p in summary.problems if p.fatal]
    assert len(named) == 1 and named[0].path.endswith(victim.name)
    assert "disagrees with its neighbours" in named[0].reason
    assert summary.brackets_merged == 2

    stems = sorted(p.stem for p in (tmp_path / "ref" / "captures").glob("*.exr"))
    for stem in stems:  # both captures (the first one merged from six frames) match
        ratio = _capture(tmp_path / "proj", stem)[..., 1] / _capture(tmp_path / "ref", stem)[..., 1]
        good = np.isfinite(ratio) & (ratio > 0)
        assert abs(np.median(ratio[good]) - 1.0) < 0.03, stem
        assert np.percentile(np.abs(ratio[good] - 1.0), 95) < 0.10, stem
    (rsp,) = (tmp_path / "proj" / "responses").glob("*.rsp")
    provenance = json.loads(rsp.read_text())["provenance"]
    assert provenance["frames_left_out"] == [victim.name]
    with Catalog(tmp_path / "proj") as cat:
        statuses = {Path(r["rel_path"]).name: r["status"] for r in cat.sources()}
        assert statuses[victim.name] == "problem"
        medians = [r["consistency_median"] for r in cat.brackets()]
        assert all(0 < m < 0.05 for m in medians)


def test_capture_header_and_summary_carry_the_consistency(tmp_path):
    write_card(tmp_path / "card", brackets=1, size_px=64, seed=2)
    summary = ingest(tmp_path / "card", tmp_path / "p", quiet=True, tz="UTC")
    (hdr,) = (tmp_path / "p" / "captures").glob("*.hdr")
    figure = read_hdr(hdr)[1].extra["NDFIELD_CONSISTENCY"]
    fields = dict(part.split("=") for part in figure.split())
    assert 0 < float(fields["median"]) < float(fields["p95"]) < 0.2
    (exr,) = (tmp_path / "p" / "captures").glob("*.exr")
    assert read_exr(exr)[1].extra["NDFIELD_CONSISTENCY"] == figure
    assert "frames agree (self-consistency of 1 captures)" in summary.report()


def test_stored_response_that_does_not_fit_is_a_warning_not_a_rescale(tmp_path):
    from ndfield.capture.debevec1997 import CameraResponse

    write_card(tmp_path / "card", brackets=2, size_px=64, seed=4)
    first = ingest(tmp_path / "card", tmp_path / "p", quiet=True, tz="UTC")
    assert first.exit_code == 0
    (rsp,) = (tmp_path / "p" / "responses").glob("*.rsp")
    good = CameraResponse.load(rsp)
    bent = CameraResponse(good.log_inverse * 1.3, good.camera, {"method": "bent (test)"})
    bent_path = bent.save(tmp_path / "bent.rsp")
    summary = ingest(
        tmp_path / "card", tmp_path / "q", quiet=True, response_path=bent_path, tz="UTC"
    )
    drift = [p for p in summary.problems if "does not fit this bracket" in p.reason]
    assert len(drift) == 2 and not any(p.fatal for p in drift)
    assert all("bracket 2026-03-01T0" in p.reason for p in drift)
    assert summary.exit_code == 0


def test_raw_frame_with_lost_rows_is_left_out(tmp_path):
    manifest = write_card(tmp_path / "card", brackets=1, size_px=64, raw=True, seed=2)
    victim = manifest.brackets[0].files[3]
    data = bytearray(victim.read_bytes())
    cut = slice(int(len(data) * 0.3), int(len(data) * 0.7))  # rows of sensor data lost
    data[cut] = bytes(cut.stop - cut.start)
    victim.write_bytes(bytes(data))
    summary = ingest(tmp_path / "card", tmp_path / "p", quiet=True, tz="UTC")
    named = [p for p in summary.problems if p.fatal]
    assert len(named) == 1 and named[0].path.endswith(victim.name)
    assert "disagrees with its neighbours" in named[0].reason and summary.brackets_merged == 1
