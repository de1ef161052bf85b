"""The bit-level float -> RGBE encoder gives exactly the bytes of the frexp formulation."""

from __future__ import annotations

import hashlib

import numpy as np

from ndfield.io import ImageMeta, read_hdr, write_hdr
from ndfield.io.rgbe import float_to_rgbe


def _reference_rgbe(rgb: np.ndarray) -> np.ndarray:
    """Radiance's setcolr with np.frexp: mantissas ``c * m * 256 / peak``, exponent e + 128."""
    pixels = np.asarray(rgb)
    if pixels.dtype != np.float32:
        pixels = pixels.astype(np.float64 if pixels.dtype == np.float64 else np.float32)
    peak = np.maximum(np.maximum(pixels[..., 0], pixels[..., 1]), pixels[..., 2])
    peak = peak.astype(np.float32)
    mantissa, exponent = np.frexp(peak)
    visible = peak > 1e-32
    scale = np.zeros_like(peak)
    np.divide(mantissa * np.float32(256.0), peak, out=scale, where=visible)
    out = np.empty(pixels.shape[:-1] + (4,), dtype=np.uint8)
    for channel in range(3):
        value = pixels[..., channel] * scale
        np.minimum(value, 255.0, out=value)
        out[..., channel] = value.astype(np.uint8)
    out[..., 3] = np.where(visible, np.clip(exponent + 128, 0, 255), 0).astype(np.uint8)
    return out


def _edge_values() -> np.ndarray:
    f32 = np.finfo(np.float32)
    powers = (2.0 ** np.arange(-126, 128)).astype(np.float32)
    special = np.array(
        [0.0, -0.0, 1e-45, 1e-40, f32.tiny, 1e-32, 1.0000001e-32, 1e-31, 1.6e9, 1.6e9 / 179,
         1e-3 / 179, 0.5, 1.0, 255.0 / 256.0, f32.max, 3e38],
        dtype=np.float32,
    )  # fmt: skip
    return np.concatenate(
        [
            special,
            powers,
            np.nextafter(powers, np.float32(0)),  # just below each power of two
            np.nextafter(powers, np.float32(np.inf)),  # just above
        ]
    )


def test_float_to_rgbe_edge_values_match_frexp_reference():
    values = _edge_values()
    rng = np.random.default_rng(7)
    triples = values[rng.integers(0, values.size, size=(50_000, 3))]
    grey = np.repeat(values[:, None], 3, axis=1)
    for rgb in (triples, grey, values[:, None] * np.array([1.0, 0.5, 0.0], np.float32)):
        np.testing.assert_array_equal(float_to_rgbe(rgb), _reference_rgbe(rgb))


def test_float_to_rgbe_random_bits_match_frexp_reference():
    rng = np.random.default_rng(11)
    # every finite non-negative float32 bit pattern is equally likely: denormals included
    bits = rng.integers(0, 0x7F800000, size=(100_000, 3), dtype=np.uint32)
    rgb = bits.view(np.float32)
    np.testing.assert_array_equal(float_to_rgbe(rgb), _reference_rgbe(rgb))
    scene = (10.0 ** rng.uniform(-6, 9.5, size=(64, 96, 3))).astype(np.float32)
    np.testing.assert_array_equal(float_to_rgbe(scene), _reference_rgbe(scene))


def test_float_to_rgbe_float64_and_integer_input_match_reference():
    rng = np.random.default_rng(3)
    rgb64 = 10.0 ** rng.uniform(-40, 38.4, size=(20_000, 3))
    rgb64[:500] = np.nextafter(2.0 ** rng.integers(-100, 127, size=(500, 3)), 0.0)
    np.testing.assert_array_equal(float_to_rgbe(rgb64), _reference_rgbe(rgb64))
    ints = rng.integers(0, 1000, size=(100, 3))
    np.testing.assert_array_equal(float_to_rgbe(ints), _reference_rgbe(ints))


def test_write_hdr_digest_is_the_file_hash(tmp_path):
    rng = np.random.default_rng(2)
    rgb = rng.uniform(0, 4, size=(16, 32, 3)).astype(np.float32)
    digest = hashlib.sha256()
    path = write_hdr(tmp_path / "d.hdr", rgb, ImageMeta(view="-vta -vh 180 -vv 180"), digest=digest)
    assert digest.hexdigest() == hashlib.sha256(path.read_bytes()).hexdigest()
    back, _ = read_hdr(path)
    # within one mantissa step of each pixel's largest channel
    assert np.all(np.abs(back - rgb) <= rgb.max(axis=-1, keepdims=True) / 128.0)
