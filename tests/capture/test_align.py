"""Tests for capture/align.py: bitmap alignment with a shift limit."""

from __future__ import annotations

import numpy as np
import pytest

from ndfield.capture.align import AlignmentError, align_mtb, apply_shifts, proxy_8bit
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
