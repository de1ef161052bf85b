"""The vectorised RGBE run-length encoder writes exactly the bytes of plane-by-plane coding."""

from __future__ import annotations

import numpy as np
import pytest

from ndfield.io import ImageMeta, read_hdr, write_hdr
from ndfield.io.rgbe import _encode_scanlines, float_to_rgbe

MINRUN, CODED_RUN = 4, 8


def _reference_plane(plane: np.ndarray) -> bytes:
    """One byte plane coded on its own, the straightforward way (Radiance's fwritecolrs,
    runs of 8 or more coded, pieces of at most 127 / 128 bytes)."""
    out = bytearray()
    values = plane.tolist()
    size, literal_from, i = len(values), 0, 0

    def literals(stop: int) -> None:
        nonlocal literal_from
        while literal_from < stop:
            piece = values[literal_from : min(stop, literal_from + 128)]
            out.append(len(piece))
            out.extend(piece)
            literal_from += len(piece)

    while i < size:
        j = i
        while j < size and values[j] == values[i]:
            j += 1
        if j - i >= CODED_RUN:
            literals(i)
            remaining = j - i
            while remaining >= MINRUN:
                count = min(remaining, 127)
                out.extend((128 + count, values[i]))
                remaining -= count
            literal_from = j - remaining  # a 1-3 byte remainder joins the literals
        i = j
    literals(size)
    return bytes(out)


def _reference(rgbe: np.ndarray) -> bytes:
    width = rgbe.shape[1]
    chunks = []
    for row in rgbe:
        chunks.append(bytes((2, 2, width >> 8, width & 0xFF)))
        chunks.extend(_reference_plane(row[:, c]) for c in range(4))
    return b"".join(chunks)


def _runs_image(rng: np.random.Generator, height: int, width: int, levels: int) -> np.ndarray:
    """Planes made of runs whose lengths straddle every coding boundary."""
    lengths = [1, 2, 3, 4, 5, 7, 8, 9, 126, 127, 128, 130, 131, 133, 254, 255, 258]
    image = np.empty((height, width, 4), dtype=np.uint8)
    for r in range(height):
        for c in range(4):
            values: list[int] = []
            while len(values) < width:
                values += [int(rng.integers(0, levels))] * int(rng.choice(lengths))
            image[r, :, c] = values[:width]
    return image


@pytest.mark.parametrize("width", [8, 9, 127, 128, 129, 131, 255, 256, 300, 515])
def test_rle_bytes_equal_plane_by_plane_coding(width):
    rng = np.random.default_rng(width)
    for levels in (2, 256):
        image = _runs_image(rng, 3, width, levels)
        assert _encode_scanlines(image) == _reference(image)
    noise = rng.integers(0, 256, (2, width, 4), dtype=np.uint8)
    assert _encode_scanlines(noise) == _reference(noise)
    flat = np.zeros((2, width, 4), dtype=np.uint8)
    assert _encode_scanlines(flat) == _reference(flat)


def test_rle_blocks_of_rows_join_seamlessly(monkeypatch):
    import ndfield.io.rgbe as rgbe

    rng = np.random.default_rng(5)
    image = _runs_image(rng, 7, 64, 3)
    whole = _encode_scanlines(image)
    monkeypatch.setattr(rgbe, "_BLOCK_BYTES", 1)  # one row per block
    assert _encode_scanlines(image) == whole == _reference(image)


@pytest.mark.parametrize("width", [5, 64])  # flat (too narrow for RLE) and RLE scanlines
def test_picture_bytes_do_not_depend_on_threads(monkeypatch, tmp_path, width):
    """Blocks of rows converted and encoded on several threads join into the same file."""
    import ndfield.io.rgbe as rgbe

    rng = np.random.default_rng(6)
    rgb = rng.lognormal(0.0, 3.0, (23, width, 3)).astype(np.float32)
    rgb[3:9, 2:] = 7.5  # runs worth coding
    monkeypatch.setattr(rgbe, "_BLOCK_BYTES", 4 * width * 2)  # two rows per block
    monkeypatch.setattr(rgbe.os, "cpu_count", lambda: 1)
    serial = write_hdr(tmp_path / "serial.hdr", rgb).read_bytes()
    monkeypatch.setattr(rgbe.os, "cpu_count", lambda: 4)
    threaded = write_hdr(tmp_path / "threaded.hdr", rgb).read_bytes()
    assert threaded == serial
    rgbe = float_to_rgbe(rgb)
    assert serial.endswith(_reference(rgbe) if width >= 8 else rgbe.tobytes())
    bad = rgb.copy()
    bad[21, 1, 0] = np.nan  # in the last block: nothing is written
    with pytest.raises(ValueError, match="NaN"):
        write_hdr(tmp_path / "bad.hdr", bad)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["serial.hdr", "threaded.hdr"]


def test_rle_sun_sky_shadow_round_trip(tmp_path):
    rgb = np.full((40, 96, 3), 1e-3 / 179.0, dtype=np.float32)  # 0.001 cd/m² shadow
    rgb[:20] = np.linspace(10.0, 60.0, 96, dtype=np.float32)[None, :, None]  # smooth sky
    rgb[5, 50] = 1.6e9 / 179.0  # a one-pixel sun
    path = write_hdr(tmp_path / "s.hdr", rgb, ImageMeta())
    back, _ = read_hdr(path)
    assert _encode_scanlines(float_to_rgbe(rgb)) == _reference(float_to_rgbe(rgb))
    np.testing.assert_allclose(back, rgb, rtol=0.01)
