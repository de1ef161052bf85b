"""The one-gather merge of 16-bit frames gives the same bits as the arithmetic path."""

from __future__ import annotations

import numpy as np

from ndfield.capture.merge import merge_bracket


def test_merge_uint16_lut_equals_float_arithmetic():
    rng = np.random.default_rng(7)
    exposures = [2.0 ** (-13 + 2 * i) for i in range(5)]
    truth = rng.lognormal(0.0, 3.0, (24, 40, 3))
    frames = []
    for h in exposures:
        v = np.clip(truth * h * 300.0, 0.0, 1.0)
        frames.append(np.round(v * 65535.0).astype(np.uint16))
    frames[0][:3] = 0  # black in the shortest frame
    frames[-1][3:6] = 65535  # saturated in the longest
    for f in frames:
        f[6, :4] = 65535  # saturated everywhere: overflow
        f[7, :4] = 0  # black everywhere: underflow
    as_float = [f.astype(np.float32) / np.float32(65535.0) for f in frames]
    lut = merge_bracket(frames, exposures, measure_exposures=False)
    arithmetic = merge_bracket(as_float, exposures, measure_exposures=False)
    np.testing.assert_array_equal(lut.radiance, arithmetic.radiance)
    np.testing.assert_array_equal(lut.overflow_mask, arithmetic.overflow_mask)
    np.testing.assert_array_equal(lut.underflow_mask, arithmetic.underflow_mask)
    assert lut.overflow_mask[6, :4].all() and lut.underflow_mask[7, :4].all()


def test_merge_non_contiguous_frames_equal_contiguous():
    """Pixels without weight (black corners, saturated sun) are found by flat index."""
    rng = np.random.default_rng(3)
    exposures = [2.0 ** (-13 + 2 * i) for i in range(5)]
    truth = rng.lognormal(0.0, 3.0, (30, 44, 3))
    truth[:5, :7] = 0.0  # black in every frame (outside a fisheye circle)
    truth[20:22, 30:33] = 1e9  # saturated in every frame
    frames = [np.round(np.clip(truth * h * 300.0, 0.0, 1.0) * 65535).astype(np.uint16)
              for h in exposures]  # fmt: skip
    flipped = [np.ascontiguousarray(f[:, ::-1]) for f in frames]
    views = [f[:, ::-1] for f in flipped]  # negative strides: not C-contiguous
    assert not views[0].flags.c_contiguous
    for chunk_rows in (None, 7):
        a = merge_bracket(frames, exposures, chunk_rows=chunk_rows)
        b = merge_bracket(views, exposures, chunk_rows=chunk_rows)
        np.testing.assert_array_equal(a.radiance, b.radiance)
        np.testing.assert_array_equal(a.overflow_mask, b.overflow_mask)
        np.testing.assert_array_equal(a.underflow_mask, b.underflow_mask)
        assert a.underflow_mask[:5, :7].all() and a.overflow_mask[20:22, 30:33].all()
        assert np.isfinite(a.radiance).all()
