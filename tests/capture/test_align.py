"""Tests for capture/align.py: bitmap alignment with a shift limit."""

from __future__ import annotations

import numpy as np
import pytest

from ndfield.capture.align import (
    AlignmentError,
    align_mtb,
    apply_shifts,
    measure_shifts,
    proxy_8bit,
)
from tests.capture import bracket_synth as bs


def _scene(size=300, seed=0):
    rng = np.random.default_rng(seed)
    blocks = np.exp(rng.uniform(-3, 2, (size // 10, size // 10)))
    return np.repeat(np.kron(blocks, np.ones((10, 10)))[..., None], 3, axis=2)


def _crop(radiance, dy, dx, size=256, at=20):
    return radiance[at + dy : at + dy + size, at + dx : at + dx + size]


def test_align_recovers_shifts_across_exposures():
    radiance = _scene()
    offsets = [(3, -2), (0, 0), (-4, 5)]
    exposures = [0.1, 0.4, 1.6]
    pairs = zip(offsets, exposures, strict=True)
    frames = [bs.expose(_crop(radiance, dy, dx), h) for (dy, dx), h in pairs]
    shifts = align_mtb(frames)
    assert shifts.tolist() == [list(o) for o in offsets]
    shifted, valid = apply_shifts(frames, shifts)
    ok = valid[0]
    reference = bs.expose(_crop(radiance, 0, 0), 0.1)
    assert np.array_equal(shifted[0][ok], reference[ok])


def test_align_linear_frames():
    radiance = _scene(seed=1)
    frames = [bs.expose_linear(_crop(radiance, dy, 0), h) for dy, h in [(0, 0.05), (2, 0.2)]]
    assert align_mtb(frames, reference=0).tolist() == [[0, 0], [2, 0]]
    as16 = [np.rint(f * 65535).astype(np.uint16) for f in frames]
    assert align_mtb(as16, reference=0).tolist() == [[0, 0], [2, 0]]


def test_align_shift_over_limit_raises_with_frame_name():
    radiance = _scene(seed=2)
    frames = [bs.expose(_crop(radiance, 0, dx), 0.4) for dx in (0, 9)]
    with pytest.raises(AlignmentError, match=r"IMG_2\.JPG.*more than the 4 px limit"):
        align_mtb(frames, reference=0, max_shift_px=4, names=["IMG_1.JPG", "IMG_2.JPG"])
    assert align_mtb(frames, reference=0, max_shift_px=16).tolist() == [[0, 0], [0, 9]]


def test_apply_shifts_marks_edges_invalid():
    frame = np.arange(4 * 5 * 3, dtype=np.uint8).reshape(4, 5, 3)
    (out,), (valid,) = apply_shifts([frame], np.array([[1, -2]]))
    assert valid.sum() == 3 * 3
    assert not valid[0].any() and not valid[:, 3:].any()
    assert np.array_equal(out[1:, :3], frame[:3, 2:])
    assert out[0].max() == 0
    with pytest.raises(AlignmentError):
        apply_shifts([frame], np.array([[4, 0]]))


def test_proxy_8bit_handles_nan_and_ranges():
    frame = np.full((4, 4, 3), 0.5, np.float32)
    frame[0, 0] = np.nan
    frame[1, 1] = 7.0
    proxy = proxy_8bit(frame)
    assert proxy.dtype == np.uint8 and proxy[0, 0] == 0 and proxy[1, 1] == 255
    assert proxy[2, 2] == round(255 * 0.5 ** (1 / 2.2))


# ------------------------------------------------------------- handheld synthetic cards


def _handheld_bracket(tmp_path, raw, size_px, seed):
    """Decoded frames in exposure order, their exposures, and the true alignment shifts."""
    from ndfield.capture.decode import load_frame
    from ndfield.synthetic.card import write_card

    manifest = write_card(
        tmp_path / "card", brackets=1, handheld=True, size_px=size_px, seed=seed, raw=raw
    )
    bracket = manifest.brackets[0]
    order = np.argsort(bracket.exposures_s)
    files = [bracket.files[i] for i in order]
    frames = [load_frame(f, raw_dtype="uint16").pixels for f in files]
    exposures = [bracket.exposures_s[i] for i in order]
    # the card moves the scene by (dx, dy); aligning moves it back by (-dy, -dx)
    true = np.array([(-dy, -dx) for dx, dy in (bracket.shifts_px[i] for i in order)])
    return frames, exposures, true, manifest


@pytest.mark.parametrize("raw", [False, True], ids=["jpeg", "dng"])
@pytest.mark.parametrize("size_px", [128, 256])
@pytest.mark.parametrize("seed", [0, 2])
def test_align_handheld_card_recovers_true_shifts(tmp_path, raw, size_px, seed):
    frames, exposures, true, _ = _handheld_bracket(tmp_path, raw, size_px, seed)
    assert np.abs(true).max() <= 2.0 and np.abs(true).max() > 1.0
    shifts = align_mtb(frames, exposures=exposures)
    assert shifts[len(frames) // 2].tolist() == [0, 0]
    assert np.abs(shifts - np.rint(true)).max() <= 1, (shifts.tolist(), np.round(true, 2))
    if raw:  # linear data: the sub-pixel estimate is within about half a pixel along the chain
        fine = measure_shifts(frames, exposures=exposures)
        assert np.abs(fine - true).max() < 0.65, np.round(fine - true, 2)


def test_align_jpeg_card_with_camera_response(tmp_path):
    frames, exposures, true, manifest = _handheld_bracket(tmp_path, False, 256, 1)
    lut = np.exp(manifest.camera.inverse_log_response())
    fine = measure_shifts(frames, exposures=exposures, lut=lut)
    assert np.abs(fine - true).max() < 0.5, np.round(fine - true, 2)
    assert np.abs(fine - true).mean() < 0.15


def test_align_mostly_black_frame():
    """A short frame whose median is black (only highlights exposed) still aligns.

    Bitmaps thresholded at such a frame's own median are empty; the pair proxies
    clip both frames to the range both expose well.
    """
    radiance = _scene(seed=3)
    radiance[100:140, 100:160] *= 400.0  # a bright window
    offsets = [(2, -3), (0, 0)]
    exposures = [0.0005, 0.4]
    pairs = zip(offsets, exposures, strict=True)
    frames = [bs.expose(_crop(radiance, dy, dx), h) for (dy, dx), h in pairs]
    assert np.median(frames[0]) <= 2  # black almost everywhere
    assert align_mtb(frames, exposures=exposures).tolist() == [list(offsets[0]), [0, 0]]


def test_measure_shifts_sub_pixel():
    import cv2

    from ndfield.synthetic.camera import shift_image

    radiance = cv2.GaussianBlur(_scene(seed=4).astype(np.float32), (0, 0), 1.5)
    base = _crop(radiance, 0, 0, size=160)
    frames = [shift_image(base, 0.3, -1.6) * np.float32(0.02), base * np.float32(0.08)]
    fine = measure_shifts(frames, exposures=[0.02, 0.08], reference=1)
    # content moved by (dx, dy) = (0.3, -1.6): aligning moves it by (dy, dx) = (1.6, -0.3)
    np.testing.assert_allclose(fine[0], [1.6, -0.3], atol=0.05)
    assert align_mtb(frames, exposures=[0.02, 0.08], reference=1).tolist() == [[2, 0], [0, 0]]


def test_align_needs_no_exposures():
    """The ratio of neighbouring frames is measured from the pixels."""
    radiance = _scene(seed=5)
    offsets = [(1, 2), (0, 0), (-2, 1)]
    frames = [
        bs.expose(_crop(radiance, dy, dx), h)
        for (dy, dx), h in zip(offsets, [0.1, 0.4, 1.6], strict=True)
    ]
    assert align_mtb(frames).tolist() == [list(o) for o in offsets]
