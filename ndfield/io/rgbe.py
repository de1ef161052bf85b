"""Radiance RGBE (``.hdr``/``.pic``) pictures, read and written in numpy.

Files follow Radiance's own conventions so that ``getinfo``, ``pvalue``,
``pcomb`` and ``evalglare`` accept them:

* the ``#?RADIANCE`` magic, a ``FORMAT=32-bit_rle_rgbe`` line, ``EXPOSURE=``,
  ``PRIMARIES=``, ``VIEW=`` (fisheyes), ``CAPDATE=``/``GMT=`` and ndfield's own
  ``NDFIELD_*`` lines, a blank line, then the standard ``-Y H +X W`` resolution
  string (row 0 is the top of the picture);
* new-style run-length encoded scanlines (each of the four byte planes is
  encoded separately; runs of four or more equal bytes become run codes), for
  widths 8-32767, flat pixels otherwise.  Reading accepts both; old-style
  (``1 1 1 n``) run codes from pre-1991 writers are not expanded.

Quantisation: a pixel ``(r, g, b)`` is stored as three 8-bit mantissas and a
shared exponent of its largest component, so that component keeps a relative
error below 0.4 % (half a step of a mantissa ≥ 128); the dimmer components of a
saturated colour are coarser.  Values from 1e-38 to 1.7e38 are representable,
so a 1.6e9 cd/m² sun and a 1e-3 cd/m² shadow survive in one file.

Reference: G. Ward, "Real pixels", Graphics Gems II (1991) 80-83.
"""

from __future__ import annotations

import os
import re
from concurrent.futures import ThreadPoolExecutor
from datetime import datetime, timedelta, timezone
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ndfield import __version__
from ndfield.io.atomic import atomic_path
from ndfield.io.meta import ImageMeta
from ndfield.units import PRIMARIES_CHROMATICITIES

__all__ = ["read_hdr", "write_hdr", "float_to_rgbe", "rgbe_to_float", "HdrFormatError"]

_MINRUN = 4  # shortest run a decoder must accept as a run code (Radiance's color.c)
#: Shortest run the writer codes as a run: a 4-7 byte run inside a literal span saves at
#: most 5 bytes but splits the span (one more count byte); coding only runs of 8 or more
#: keeps the files within a few per cent of Radiance's own and writes noisy HDR planes
#: several times faster.
_RUN_WORTH_CODING = 8
_CAPDATE_FORMAT = "%Y:%m:%d %H:%M:%S"
_KEY_PATTERN = re.compile(r"^[A-Z][A-Z0-9_]*$")
#: Control bytes other than tab and newline never occur in a Radiance text header.
_BINARY = re.compile(rb"[\x00-\x08\x0b-\x1f\x7f]")
#: ``-Y 512 +X 768``: two signed axes (one X, one Y) and their sizes in pixels.
_RESOLUTION = re.compile(
    r"^(?P<s1>[-+])(?P<a1>[XY]) +(?P<n1>\d{1,9}) +(?P<s2>[-+])(?P<a2>[XY]) +(?P<n2>\d{1,9})$"
)
#: Bytes of RGBE pixels run-length encoded at a time.
_BLOCK_BYTES = 1 << 20


class HdrFormatError(ValueError):
    """A file is not a readable Radiance picture (the message names the file)."""


def float_to_rgbe(rgb: NDArray[np.floating]) -> NDArray[np.uint8]:
    """Encode linear RGB (..., 3) into RGBE bytes (..., 4), as Radiance's ``setcolr``.

    Raises
    ------
    ValueError
        If any value is negative, NaN or infinite (RGBE cannot hold them).

    >>> float_to_rgbe(np.array([[1.0, 0.5, 0.25]])).tolist()
    [[128, 64, 32, 129]]
    """
    pixels = np.asarray(rgb)
    if pixels.dtype != np.float32:
        # float64 input keeps float64 so values beyond float32's range are refused, not inf
        pixels = pixels.astype(np.float64 if pixels.dtype == np.float64 else np.float32)
    if pixels.shape[-1] != 3:
        raise ValueError(f"expected a last axis of 3 (R, G, B), got shape {pixels.shape}")
    red, green, blue = pixels[..., 0], pixels[..., 1], pixels[..., 2]
    # per-channel maxima: a reduction over a length-3 last axis is slow in numpy
    peak = np.maximum(np.maximum(red, green), blue)
    # np.maximum and a max reduction propagate NaN, so one maximum finds NaN and infinities
    if peak.size and not np.isfinite(peak.max()):
        raise ValueError("RGBE cannot store NaN or infinite values")
    if pixels.size and pixels.min() < 0:
        raise ValueError("RGBE cannot store negative values")
    if pixels.dtype == np.float64 and peak.size and peak.max() > np.finfo(np.float32).max:
        raise ValueError("value too large for RGBE")
    peak = peak.astype(np.float32, copy=False)
    # frexp from the float32 bits: a normal peak = 1.f * 2^(b - 127) = m * 2^e with m in
    # [0.5, 1) and e = b - 126 (b the biased exponent field).  The mantissa scale
    # m * 256 / peak is then exactly 2^(8 - e), a float32 with exponent field 261 - b.
    # Peaks at or below 1e-32 (zero, denormals) are stored as 0 (Radiance's setcolr).
    visible = peak > 1e-32
    biased = peak.view(np.uint32) >> np.uint32(23)  # sign bit is 0: peak >= 0 (or -0.0)
    scale_bits = np.uint32(261) - biased
    scale_bits <<= np.uint32(23)
    scale_bits *= visible  # scale 0 for invisible pixels
    scale = scale_bits.view(np.float32)
    out = np.empty(pixels.shape[:-1] + (4,), dtype=np.uint8)
    for channel in range(3):
        # channel <= peak, so value <= m * 256 < 256: the power-of-two product is exact
        # (or below 1 where it is denormal) and truncates as Radiance's setcolr does
        value = pixels[..., channel] * scale
        if pixels.dtype != np.float32:
            np.minimum(value, 255.0, out=value)
        out[..., channel] = value
    # exponent byte e + 128 = b + 2, clipped to 255 as before (peaks >= 2^127)
    exponent = np.minimum(biased + np.uint32(2), np.uint32(255))
    exponent *= visible
    out[..., 3] = exponent
    return out


def rgbe_to_float(rgbe: NDArray[np.uint8]) -> NDArray[np.float32]:
    """Decode RGBE bytes (..., 4) into linear RGB float32 (..., 3), as ``colr_color``.

    >>> rgbe = np.array([[128, 64, 32, 129]], dtype=np.uint8)
    >>> rgbe_to_float(rgbe).astype(float).round(4).tolist()
    [[1.0039, 0.5039, 0.2539]]
    """
    rgbe = np.asarray(rgbe, dtype=np.uint8)
    exponent = rgbe[..., 3].astype(np.int32)
    factor = np.where(exponent > 0, np.ldexp(1.0, exponent - (128 + 8)), 0.0)
    return ((rgbe[..., :3].astype(np.float64) + 0.5) * factor[..., None]).astype(np.float32)


def write_hdr(
    path: str | os.PathLike[str],
    rgb: NDArray[np.floating],
    meta: ImageMeta | None = None,
    *,
    digest: Any | None = None,
) -> Path:
    """Write linear RGB radiance as a run-length encoded Radiance picture, atomically.

    Parameters
    ----------
    path : path-like
        Destination; written under a temporary name and renamed when complete.
    rgb : ndarray, shape (H, W, 3) or (H, W)
        Linear radiance [W sr⁻¹ m⁻²]; a 2-D array is written as grey.
    meta : ImageMeta, optional
        Header content (primaries, view, capture date, ``NDFIELD_*`` lines).
    digest : hashlib hash object, optional
        Updated with every byte of the file as written (for example
        ``hashlib.sha256()``), so its content hash needs no second read.

    Returns
    -------
    Path
        The written file.
    """
    meta = meta or ImageMeta()
    pixels = np.asarray(rgb)
    if pixels.ndim == 2:
        pixels = np.repeat(pixels[..., None], 3, axis=-1)
    if pixels.ndim != 3 or pixels.shape[2] != 3:
        raise ValueError(f"expected an (H, W, 3) image, got shape {pixels.shape}")
    height, width = pixels.shape[:2]
    if height < 1 or width < 1:
        raise ValueError("cannot write an empty picture")
    header = _header_bytes(meta, height, width)
    # built whole before the file opens: a NaN, inf or negative value writes nothing
    body = _encode_scanlines(pixels, from_float=True)
    final = Path(path)
    with atomic_path(final) as tmp:
        with open(tmp, "wb") as handle:
            handle.write(header)
            handle.write(body)
    if digest is not None:
        digest.update(header)
        digest.update(body)
    return final


def read_hdr(path: str | os.PathLike[str]) -> tuple[NDArray[np.float32], ImageMeta]:
    """Read a Radiance picture into linear RGB float32 (H, W, 3) and its metadata.

    ``EXPOSURE=`` factors are divided out, so the pixels are the original
    radiance [W sr⁻¹ m⁻²]; the factor removed is reported in ``meta.exposure``.
    Row 0 of the result is the top of the picture whatever the file's
    orientation string.

    Raises
    ------
    HdrFormatError
        If the file is not a Radiance picture or is truncated (names the file).
    """
    source = Path(path)
    data = source.read_bytes()
    try:
        meta, height, width, flips, offset = _parse_header(data)
        rgbe = _decode_scanlines(data, offset, height, width)
    except HdrFormatError as error:
        raise HdrFormatError(f"{source}: {error}") from None
    pixels = rgbe_to_float(rgbe)
    if meta.exposure != 1.0:
        pixels = (pixels / np.float32(meta.exposure)).astype(np.float32)
    pixels = _to_standard_orientation(pixels, flips)
    return pixels, meta


# --------------------------------------------------------------------------- header


def _header_bytes(meta: ImageMeta, height: int, width: int) -> bytes:
    lines = ["#?RADIANCE", f"SOFTWARE= ndfield {__version__}", "FORMAT=32-bit_rle_rgbe"]
    lines.append("EXPOSURE=1.000000e+00")
    chroma = PRIMARIES_CHROMATICITIES.get(meta.primaries)
    if chroma is None:
        raise ValueError(f"unknown primaries {meta.primaries!r}")
    lines.append("PRIMARIES= " + " ".join(f"{value:.4f}" for value in chroma))
    lines.append(f"NDFIELD_PRIMARIES={meta.primaries}")
    if meta.view:
        lines.append(f"VIEW= {meta.view.strip()}")
    if meta.capdate is not None:
        lines.append(f"CAPDATE= {meta.capdate.strftime(_CAPDATE_FORMAT)}")
        if meta.capdate.tzinfo is not None:
            gmt = meta.capdate.astimezone(timezone.utc)
            lines.append(f"GMT= {gmt.strftime(_CAPDATE_FORMAT)}")
            lines.append(f"NDFIELD_CAPTIME={meta.capdate.isoformat()}")
    for key, value in meta.extra.items():
        if not _KEY_PATTERN.match(key):
            raise ValueError(f"header key {key!r} must be upper-case letters, digits, underscores")
        text = str(value)
        if "\n" in text or "\t" in text:
            raise ValueError(f"header value for {key} must not contain tabs or newlines")
        lines.append(f"{key}={text}")
    return ("\n".join(lines) + "\n\n" + f"-Y {height} +X {width}\n").encode("ascii")


def _parse_header(data: bytes) -> tuple[ImageMeta, int, int, tuple[str, str], int]:
    if not (data.startswith(b"#?") or data.startswith(b"FORMAT=")):
        raise HdrFormatError("not a Radiance picture (no '#?' magic line)")
    end = data.find(b"\n\n")
    if end < 0:
        raise HdrFormatError("header is not terminated by a blank line (truncated?)")
    if _BINARY.search(data[:end]):
        raise HdrFormatError("binary bytes in the text header (corrupt file)")
    meta = ImageMeta(exposure=1.0)
    file_format = "32-bit_rle_rgbe"
    times: dict[str, str] = {}
    primaries_line: str | None = None
    for raw_line in data[:end].split(b"\n")[1:]:
        line = raw_line.decode("latin-1").strip()
        if not line or line.startswith("#") or "=" not in line:
            continue
        key, value = line.split("=", 1)
        key, value = key.strip(), value.strip()
        if key == "FORMAT":
            file_format = value
        elif key == "EXPOSURE":
            meta.exposure *= _exposure(line, value)
        elif key == "VIEW":
            meta.view = f"{meta.view} {value}".strip() if meta.view else value
        elif key in ("CAPDATE", "GMT", "NDFIELD_CAPTIME"):
            times[key] = value
        elif key == "PRIMARIES":
            primaries_line = value
        elif key == "NDFIELD_PRIMARIES":
            meta.primaries = value
        elif key.startswith("NDFIELD_"):
            meta.extra[key] = value
    if file_format != "32-bit_rle_rgbe":
        raise HdrFormatError(f"unsupported pixel format {file_format!r} (only RGBE is read)")
    meta.primaries = _primaries(meta.primaries, primaries_line, b"NDFIELD_PRIMARIES=" in data[:end])
    meta.capdate = _capture_time(times)
    offset = end + 2
    newline = data.find(b"\n", offset)
    if newline < 0:
        raise HdrFormatError("missing resolution line (truncated?)")
    text = data[offset:newline].decode("latin-1")
    match = _RESOLUTION.match(text.strip())
    if match is None or match["a1"] == match["a2"]:
        raise HdrFormatError(f"bad resolution line {text[:80]!r}")
    first, second = int(match["n1"]), int(match["n2"])
    parts = [match["s1"] + match["a1"], "", match["s2"] + match["a2"]]
    if match["a1"] == "Y":
        height, width = first, second
    else:
        width, height = first, second
    _check_size(height, width, len(data) - (newline + 1))
    return meta, height, width, (parts[0], parts[2]), newline + 1


def _check_size(height: int, width: int, pixel_bytes: int) -> None:
    """Refuse a resolution the file's pixel data cannot hold, before anything is allocated.

    A run-length encoded scanline takes at least 4 bytes of header and, per byte
    plane, one 2-byte run code per 127 pixels; a flat one 4 bytes per pixel.
    """
    if height < 1 or width < 1:
        raise HdrFormatError(f"resolution {width}x{height} px is empty or negative")
    if 8 <= width <= 0x7FFF:
        least = height * (4 + 4 * 2 * -(-width // 127))
    else:
        least = height * width * 4
    if pixel_bytes < least:
        raise HdrFormatError(
            f"header claims {width}x{height} px, but the file holds only {pixel_bytes} bytes "
            f"of pixels (at least {least} needed): truncated or a corrupt resolution line"
        )


def _exposure(line: str, value: str) -> float:
    try:
        factor = float(value)
    except ValueError:
        raise HdrFormatError(f"bad EXPOSURE line {line!r}") from None
    if not (np.isfinite(factor) and factor > 0):
        raise HdrFormatError(f"bad EXPOSURE line {line!r} (must be a positive number)")
    return factor


def _primaries(named: str, line: str | None, has_named: bool) -> str:
    """The primaries: ``NDFIELD_PRIMARIES=`` checked against ``PRIMARIES=`` (either alone)."""
    if has_named and named not in PRIMARIES_CHROMATICITIES:
        raise HdrFormatError(f"unknown NDFIELD_PRIMARIES={named!r}")
    if line is None:
        return named
    try:
        values = tuple(float(v) for v in line.split())
    except ValueError:
        raise HdrFormatError(f"bad PRIMARIES line {line[:80]!r}") from None
    found = next(
        (
            name
            for name, chroma in PRIMARIES_CHROMATICITIES.items()
            if len(values) == 8 and np.allclose(values, chroma, atol=5e-4)
        ),
        None,
    )
    if has_named and found != named:
        raise HdrFormatError(f"PRIMARIES= {line[:80]} disagrees with NDFIELD_PRIMARIES={named}")
    if found is None and len(values) != 8:
        raise HdrFormatError(f"bad PRIMARIES line {line[:80]!r} (8 numbers expected)")
    return found or named


def _capture_time(times: dict[str, str]) -> datetime | None:
    """The capture time from ``NDFIELD_CAPTIME``, ``CAPDATE`` and ``GMT``, checked against
    each other; local ``CAPDATE`` and ``GMT`` alone give the UTC offset."""
    parsed: dict[str, datetime] = {}
    for key, value in times.items():
        try:
            if key == "NDFIELD_CAPTIME":
                parsed[key] = datetime.fromisoformat(value)
            else:
                parsed[key] = datetime.strptime(value, _CAPDATE_FORMAT)
        except ValueError:
            raise HdrFormatError(f"bad {key} line {value[:80]!r}") from None
    captime, local, gmt = (parsed.get(k) for k in ("NDFIELD_CAPTIME", "CAPDATE", "GMT"))
    if captime is not None and captime.tzinfo is not None:
        if local is not None and captime.replace(tzinfo=None, microsecond=0) != local:
            raise HdrFormatError(f"NDFIELD_CAPTIME {captime} disagrees with CAPDATE {local}")
        utc = captime.astimezone(timezone.utc).replace(tzinfo=None, microsecond=0)
        if gmt is not None and utc != gmt:
            raise HdrFormatError(f"NDFIELD_CAPTIME {captime} disagrees with GMT {gmt}")
        return captime
    if captime is not None:
        return captime
    if local is not None and gmt is not None:
        offset = local - gmt
        if abs(offset) > timedelta(hours=14) or offset.total_seconds() % 900:
            raise HdrFormatError(f"CAPDATE {local} and GMT {gmt} differ by {offset}")
        return local.replace(tzinfo=timezone(offset))
    return local


def _to_standard_orientation(
    pixels: NDArray[np.float32], axes: tuple[str, str]
) -> NDArray[np.float32]:
    """Bring a picture stored in any of Radiance's 8 orientations to ``-Y +X``."""
    first, second = axes
    if first[1] == "X":  # columns stored as scanlines: transpose to rows
        pixels = pixels.transpose(1, 0, 2)
        first, second = second, first
    if first == "+Y":
        pixels = pixels[::-1]
    if second == "-X":
        pixels = pixels[:, ::-1]
    return np.ascontiguousarray(pixels)


# --------------------------------------------------------------------------- scanlines


def _encode_scanlines(image: NDArray[Any], *, from_float: bool = False) -> bytes:
    """File bytes of all scanlines of RGBE ``image`` (H, W, 4), or of float RGB (H, W, 3).

    Rows are independent: blocks of about 1 MB are converted (with ``from_float``)
    and encoded on up to 4 threads (numpy releases the GIL), and joined in order,
    so the bytes do not depend on the number of threads.
    """
    height, width = image.shape[:2]

    def encoded(block: NDArray[Any]) -> bytes:
        rgbe = float_to_rgbe(block) if from_float else block
        if width < 8 or width > 0x7FFF:  # too narrow or wide for RLE: flat scanlines
            return np.ascontiguousarray(rgbe).tobytes()
        return _encode_rows(rgbe)

    step = max(1, _BLOCK_BYTES // (4 * width))  # the index arrays of a block stay small
    blocks = [image[r0 : r0 + step] for r0 in range(0, height, step)]
    workers = min(len(blocks), os.cpu_count() or 1, 4)
    if workers <= 1:
        return b"".join(map(encoded, blocks))
    with ThreadPoolExecutor(max_workers=workers) as pool:
        return b"".join(pool.map(encoded, blocks))


def _encode_rows(rgbe: NDArray[np.uint8]) -> bytes:
    """New-style RLE scanlines of a block of rows, vectorised over all its byte planes.

    The bytes are those of coding each plane on its own (Radiance's ``fwritecolrs``
    with runs of ``_RUN_WORTH_CODING`` or more coded): a run is written in pieces of
    at most 127 (a 1-3 byte remainder joins the following literals), literals in
    pieces of at most 128 with a count byte before each.
    """
    rows, width = rgbe.shape[:2]
    planes = np.ascontiguousarray(rgbe.transpose(0, 2, 1)).reshape(-1)  # row, channel, x
    size = planes.size
    n_planes = rows * 4
    run_start, run_len = _long_runs(planes, width)
    # a run is coded in pieces of 127; a 1-3 byte remainder joins the next literal span
    full, rest = np.divmod(run_len, 127)
    last_coded = rest >= _MINRUN
    n_pieces = full + last_coded
    run_stop = run_start + run_len - np.where(last_coded, 0, rest)
    # literal spans: from each plane start or coded-run end to the next run or plane end
    plane_edges = np.arange(n_planes, dtype=np.int64) * width
    lit_start = np.sort(np.concatenate([plane_edges, run_stop]))
    lit_stop = np.sort(np.concatenate([run_start, plane_edges + width]))
    lit_len = lit_stop - lit_start
    lit_pieces = -(-lit_len // 128)
    # tokens in file order: row marker (kind 0), literal span (1), coded run (2)
    row_edges = plane_edges[::4]
    position = np.concatenate([row_edges, lit_start, run_start])
    kind = np.concatenate(
        [
            np.zeros(row_edges.size, np.int8),
            np.ones(lit_start.size, np.int8),
            np.full(run_start.size, 2, np.int8),
        ]
    )
    out_size = np.concatenate([np.full(row_edges.size, 4), lit_len + lit_pieces, 2 * n_pieces])
    order = np.lexsort((kind, position))
    offset = np.empty(order.size, dtype=np.int64)
    offset[order] = np.cumsum(out_size[order]) - out_size[order]
    total = int(out_size.sum())
    out = np.empty(total, dtype=np.uint8)
    literal = np.ones(total, dtype=bool)  # output bytes that are literal data
    # row markers 2 2 W_hi W_lo
    marker_at = offset[: row_edges.size]
    for k, value in enumerate((2, 2, width >> 8, width & 0xFF)):
        out[marker_at + k] = value
        literal[marker_at + k] = False
    # literal spans: a count byte (1-128) before each piece of up to 128 bytes
    lit_off = offset[row_edges.size : row_edges.size + lit_start.size]
    span = np.repeat(np.arange(lit_start.size), lit_pieces)
    piece = np.arange(span.size) - np.repeat(np.cumsum(lit_pieces) - lit_pieces, lit_pieces)
    head = lit_off[span] + 129 * piece
    out[head] = np.minimum(128, lit_len[span] - 128 * piece)
    literal[head] = False
    # coded runs: (128 + count, value) pairs, count 127 but for a last piece of 4-126
    run_off = offset[row_edges.size + lit_start.size :]
    run = np.repeat(np.arange(run_start.size), n_pieces)
    piece = np.arange(run.size) - np.repeat(np.cumsum(n_pieces) - n_pieces, n_pieces)
    pair = run_off[run] + 2 * piece
    count = np.where((piece == full[run]) & last_coded[run], rest[run], 127)
    out[pair] = 128 + count
    out[pair + 1] = planes[run_start[run]]
    literal[pair] = False
    literal[pair + 1] = False
    # the literal bytes keep their order: every byte outside the coded part of a run
    edges = np.empty(2 * run_start.size + 2, dtype=np.int64)
    edges[0], edges[-1] = 0, size
    edges[1:-1:2], edges[2:-1:2] = run_start, run_stop
    is_literal = np.zeros(edges.size - 1, dtype=bool)
    is_literal[0::2] = True
    out[literal] = planes[np.repeat(is_literal, np.diff(edges))]
    return out.tobytes()


def _long_runs(
    planes: NDArray[np.uint8], width: int
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Start and length of every maximal run of ``_RUN_WORTH_CODING`` or more equal bytes.

    ``planes`` is a sequence of planes of ``width`` bytes; runs never cross a plane
    boundary.  Byte ``p`` starts a window of ``k`` equal bytes when ``k - 1``
    consecutive neighbour pairs from ``p`` are equal; windows are found by AND-ing
    shifted copies (doubling the window), so only the few long runs are listed, not
    every run of a noisy plane.  A maximal run ``[s, e)`` is the block of window
    starts ``s .. e - k`` (blocks of two runs never touch).
    """
    size = planes.size
    k = _RUN_WORTH_CODING
    if size < k:
        empty = np.zeros(0, dtype=np.int64)
        return empty, empty
    same = planes[1:] == planes[:-1]  # same[p]: bytes p and p + 1 are equal
    same[width - 1 :: width] = False  # ... and in one plane
    window = same  # window[p]: bytes p .. p + span - 1 are equal
    span = 2
    while span < k:
        step = min(span - 1, k - span)  # combine windows overlapping in all but `step`
        window = window[:-step] & window[step:]
        span += step
    # window has size - k + 1 entries; blocks of True are the long runs
    edges = np.flatnonzero(window[1:] != window[:-1]) + 1  # where a block starts or ends
    if window[0]:
        edges = np.concatenate(([0], edges))
    if window[-1]:
        edges = np.concatenate((edges, [window.size]))
    first, after = edges[0::2], edges[1::2]
    return first.astype(np.int64), (after - first + (k - 1)).astype(np.int64)


def _decode_scanlines(data: bytes, offset: int, height: int, width: int) -> NDArray[np.uint8]:
    buffer = np.frombuffer(data, dtype=np.uint8)
    rgbe = np.empty((height, width, 4), dtype=np.uint8)
    position = offset
    for row in range(height):
        head = buffer[position : position + 4]
        is_rle = (
            8 <= width <= 0x7FFF
            and head.size == 4
            and head[0] == 2
            and head[1] == 2
            and not head[2] & 0x80
        )
        if not is_rle:
            count = (height - row) * width * 4
            flat = buffer[position : position + count]
            if flat.size < count:
                raise HdrFormatError(f"file ends in scanline {row} of {height} (truncated)")
            rgbe[row:] = flat.reshape(height - row, width, 4)
            return rgbe
        if (int(head[2]) << 8 | int(head[3])) != width:
            raise HdrFormatError(f"scanline {row} length does not match the picture width")
        position += 4
        for channel in range(4):
            position = _decode_plane(buffer, position, rgbe[row, :, channel], row)
    return rgbe


def _decode_plane(
    buffer: NDArray[np.uint8], position: int, plane: NDArray[np.uint8], row: int
) -> int:
    filled = 0
    width = plane.size
    end = buffer.size
    while filled < width:
        if position >= end:
            raise HdrFormatError(f"file ends in scanline {row} (truncated)")
        code = int(buffer[position])
        position += 1
        if code > 128:
            count = code - 128
            if filled + count > width or position >= end:
                raise HdrFormatError(f"bad run length in scanline {row}")
            plane[filled : filled + count] = buffer[position]
            position += 1
        else:
            count = code
            if count == 0 or filled + count > width or position + count > end:
                raise HdrFormatError(f"bad literal length in scanline {row} (truncated?)")
            plane[filled : filled + count] = buffer[position : position + count]
            position += count
        filled += count
    return position
