"""OpenEXR images in float32, with ndfield metadata as string attributes.

Luminance is always stored as 32-bit float: half floats overflow at 65504,
far below a 1.6e9 cd/m² sun (and below its radiance of 8.9e6 W sr⁻¹ m⁻²).
Extra single-channel planes (for example the ``overflow`` mask) can be stored
beside ``R``, ``G`` and ``B``.
"""

from __future__ import annotations

import os
import struct
from datetime import datetime
from pathlib import Path

import numpy as np
import OpenEXR
from numpy.typing import NDArray

from ndfield.io.atomic import atomic_path
from ndfield.io.meta import ImageMeta
from ndfield.units import PRIMARIES_CHROMATICITIES

__all__ = ["read_exr", "write_exr", "ExrFormatError"]

_PREFIX = "ndfield_"
#: Lossless compressions offered for float32 data (PXR24, B44 and DWA are lossy or
#: half-float only).  Measured on a merged 1024x1024 capture (RGB + overflow plane,
#: 16.8 MB raw): ZIP 10.6 MB in 0.19 s of CPU, ZIPS 11.1 MB / 0.18 s, PIZ 10.6 MB /
#: 0.44 s, RLE 12.3 MB / 0.05 s, none 16.8 MB / 0.02 s.
_COMPRESSIONS = {
    "zip": OpenEXR.ZIP_COMPRESSION,
    "zips": OpenEXR.ZIPS_COMPRESSION,
    "piz": OpenEXR.PIZ_COMPRESSION,
    "rle": OpenEXR.RLE_COMPRESSION,
    "none": OpenEXR.NO_COMPRESSION,
}


class ExrFormatError(ValueError):
    """A file is not a readable OpenEXR image (the message names the file)."""


#: Largest picture read [pixels] (a 32768 x 32768 float32 RGB image is 12 GiB).
MAX_PIXELS = 1 << 30
#: Largest ratio of decoded pixel bytes to file bytes accepted: zlib cannot
#: compress by more than about 1032:1, RLE by 64:1.
MAX_COMPRESSION_RATIO = 2000
_MAGIC = b"\x76\x2f\x31\x01"
#: Scanlines per chunk of each compression code (OpenEXR file layout document).
_LINES_PER_CHUNK = {0: 1, 1: 1, 2: 1, 3: 16, 4: 32, 5: 16, 6: 32, 7: 32, 8: 32, 9: 256}
_BYTES_PER_SAMPLE = {0: 4, 1: 2, 2: 4}  # UINT, HALF, FLOAT


def write_exr(
    path: str | os.PathLike[str],
    rgb: NDArray[np.floating],
    meta: ImageMeta | None = None,
    planes: dict[str, NDArray[np.generic]] | None = None,
    *,
    compression: str = "zip",
) -> Path:
    """Write linear RGB radiance [W sr⁻¹ m⁻²] as float32 OpenEXR, atomically.

    Parameters
    ----------
    rgb : ndarray, shape (H, W, 3)
        Linear radiance; NaN and infinite values are refused.
    meta : ImageMeta, optional
        Stored as ``ndfield_*`` string attributes.
    planes : dict, optional
        Extra (H, W) planes stored as float32 channels under their names.
    compression : {"zip", "zips", "piz", "rle", "none"}
        Lossless OpenEXR compression: ZIP (the smallest, default), or RLE (about
        4x less CPU time, files about 16 % larger on noisy captures).
    """
    if compression not in _COMPRESSIONS:
        raise ValueError(f"compression must be one of {sorted(_COMPRESSIONS)}, got {compression!r}")
    meta = meta or ImageMeta()
    pixels = np.ascontiguousarray(rgb, dtype=np.float32)
    if pixels.ndim != 3 or pixels.shape[2] != 3:
        raise ValueError(f"expected an (H, W, 3) image, got shape {pixels.shape}")
    if not np.all(np.isfinite(pixels)):
        raise ValueError("refusing to write NaN or infinite values")
    channels: dict[str, NDArray[np.float32]] = {"RGB": pixels}
    for name, plane in (planes or {}).items():
        array = np.ascontiguousarray(plane, dtype=np.float32)
        if array.shape != pixels.shape[:2]:
            raise ValueError(f"plane {name!r} has shape {array.shape}, image {pixels.shape[:2]}")
        channels[name] = array
    header: dict[str, object] = {
        "compression": _COMPRESSIONS[compression],
        "type": OpenEXR.scanlineimage,
    }
    for key, value in _meta_attributes(meta).items():
        header[key] = value
    final = Path(path)
    with atomic_path(final) as tmp:
        with OpenEXR.File(header, channels) as exr_file:
            exr_file.write(str(tmp))
    return final


def read_exr(
    path: str | os.PathLike[str],
) -> tuple[NDArray[np.float32], ImageMeta, dict[str, NDArray[np.float32]]]:
    """Read an OpenEXR image: RGB float32 (H, W, 3), its metadata, and extra planes."""
    source = Path(path)
    _check_header(source)
    try:
        with OpenEXR.File(str(source), separate_channels=True) as exr_file:
            header = dict(exr_file.header())
            channels = {name: channel.pixels for name, channel in exr_file.channels().items()}
    except Exception as error:  # OpenEXR raises bare RuntimeError/OSError variants
        raise ExrFormatError(f"{source}: not a readable OpenEXR file ({error})") from None
    missing = [name for name in ("R", "G", "B") if name not in channels]
    if missing:
        raise ExrFormatError(f"{source}: missing channels {', '.join(missing)}")
    shapes = {np.shape(plane) for plane in channels.values()}
    if len(shapes) != 1:
        raise ExrFormatError(f"{source}: channels differ in size (subsampled planes are not read)")
    rgb = np.stack([channels.pop(name) for name in ("R", "G", "B")], axis=-1).astype(np.float32)
    bad = int(np.count_nonzero(~np.isfinite(rgb)))
    if bad:
        raise ExrFormatError(f"{source}: {bad} NaN or infinite pixel values (corrupt data?)")
    planes = {name: np.asarray(plane, dtype=np.float32) for name, plane in channels.items()}
    try:
        meta = _meta_from_attributes(header)
    except ValueError as error:
        raise ExrFormatError(f"{source}: bad ndfield attribute ({error})") from None
    return rgb, meta, planes


def _meta_attributes(meta: ImageMeta) -> dict[str, object]:
    attributes: dict[str, object] = {f"{_PREFIX}primaries": meta.primaries}
    if meta.view:
        attributes[f"{_PREFIX}view"] = meta.view
    if meta.capdate is not None:
        attributes[f"{_PREFIX}capdate"] = meta.capdate.isoformat()
        # OpenEXR's standard capDate (local time) and utcOffset (UTC - local [s]) repeat
        # the time, so a corrupt attribute is caught on reading
        attributes["capDate"] = meta.capdate.strftime("%Y:%m:%d %H:%M:%S")
        offset = meta.capdate.utcoffset()
        if offset is not None:
            attributes["utcOffset"] = float(-offset.total_seconds())
    for key, value in meta.extra.items():
        attributes[f"{_PREFIX}extra_{key}"] = str(value)
    return attributes


def _meta_from_attributes(header: dict[str, object]) -> ImageMeta:
    """Metadata from ``ndfield_*`` attributes, checked against OpenEXR's capDate/utcOffset.

    Raises ``ValueError`` for an unknown ``ndfield_`` attribute, unknown primaries,
    ``ndfield_*`` attributes without primaries, or times that disagree.
    """
    meta = ImageMeta()
    names = {key[len(_PREFIX) :] for key in header if key.startswith(_PREFIX)}
    if names and "primaries" not in names:
        raise ValueError("ndfield attributes without ndfield_primaries (corrupt header)")
    for key, value in header.items():
        if not key.startswith(_PREFIX):
            continue
        name = key[len(_PREFIX) :]
        text = value.decode() if isinstance(value, bytes) else str(value)
        if name == "primaries":
            if text not in PRIMARIES_CHROMATICITIES:
                raise ValueError(f"unknown primaries {text!r}")
            meta.primaries = text
        elif name == "view":
            meta.view = text
        elif name == "capdate":
            meta.capdate = datetime.fromisoformat(text)
        elif name.startswith("extra_"):
            meta.extra[name[len("extra_") :]] = text
        else:
            raise ValueError(f"unknown attribute {key!r}")
    _check_capdate(meta.capdate, header.get("capDate"), header.get("utcOffset"))
    return meta


def _check_capdate(capdate: datetime | None, local: object, utc_offset: object) -> None:
    if capdate is None or local is None:
        return
    text = local.decode() if isinstance(local, bytes) else str(local)
    if capdate.strftime("%Y:%m:%d %H:%M:%S") != text:
        raise ValueError(f"ndfield_capdate {capdate.isoformat()} disagrees with capDate {text}")
    offset = capdate.utcoffset()
    if offset is not None and utc_offset is not None:
        try:
            disagree = abs(float(utc_offset) + offset.total_seconds()) > 0.5  # type: ignore[arg-type]
        except (TypeError, ValueError):
            disagree = True
        if disagree:
            raise ValueError(f"ndfield_capdate {capdate.isoformat()} disagrees with utcOffset")


def _check_header(source: Path) -> None:
    """Refuse a header whose picture the file cannot hold, before any pixel is allocated.

    Reads the first part's header only (attributes up to the null byte): the data
    window gives the size, the channel list and compression the decoded bytes and
    the number of chunks whose offsets must fit in the file.
    """
    try:
        size = source.stat().st_size
        with open(source, "rb") as handle:
            head = handle.read(1 << 16)
    except OSError:
        return  # OpenEXR names the problem (missing file, permission) itself
    if head[:4] != _MAGIC:
        raise ExrFormatError(f"{source}: not an OpenEXR file (no magic number)")
    tiled = bool(head[5] & 0x02)
    attributes = _header_attributes(source, head)
    window = attributes.get("dataWindow")
    channels = attributes.get("channels")
    if window is None or channels is None or len(window) != 16:
        raise ExrFormatError(f"{source}: header has no data window or channel list")
    x0, y0, x1, y1 = struct.unpack("<4i", window)
    width, height = x1 - x0 + 1, y1 - y0 + 1
    if width < 1 or height < 1:
        raise ExrFormatError(f"{source}: data window {width}x{height} px is empty or negative")
    if width * height > MAX_PIXELS:
        raise ExrFormatError(
            f"{source}: header claims {width}x{height} px, more than the {MAX_PIXELS} px read"
        )
    raw = width * height * _bytes_per_pixel(source, channels)
    compression = attributes.get("compression", b"\x00")[0]
    chunks = -(-height // _LINES_PER_CHUNK.get(compression, 1))
    if raw > MAX_COMPRESSION_RATIO * size or (not tiled and 8 * chunks > size):
        raise ExrFormatError(
            f"{source}: header claims {width}x{height} px, more than the {size}-byte file can "
            "hold: truncated or a corrupt header"
        )


def _header_attributes(source: Path, head: bytes) -> dict[str, bytes]:
    """``name -> value bytes`` of the first header's attributes."""
    attributes: dict[str, bytes] = {}
    position = 8
    while True:
        end = head.find(b"\x00", position)
        if end < 0:
            raise ExrFormatError(f"{source}: header is truncated or longer than 64 KiB")
        if end == position:
            return attributes
        name = head[position:end].decode("latin-1")
        type_end = head.find(b"\x00", end + 1)
        if type_end < 0 or type_end + 5 > len(head):
            raise ExrFormatError(f"{source}: header is truncated (attribute {name!r})")
        (length,) = struct.unpack("<i", head[type_end + 1 : type_end + 5])
        start = type_end + 5
        if length < 0 or start + length > len(head):
            raise ExrFormatError(f"{source}: attribute {name!r} has a bad size ({length} bytes)")
        attributes[name] = head[start : start + length]
        position = start + length


def _bytes_per_pixel(source: Path, channels: bytes) -> int:
    """Sum of the sample sizes of a ``chlist`` attribute [bytes]."""
    total, position = 0, 0
    while position < len(channels) and channels[position] != 0:
        end = channels.find(b"\x00", position)
        if end < 0 or end + 17 > len(channels):
            raise ExrFormatError(f"{source}: corrupt channel list")
        (pixel_type,) = struct.unpack("<i", channels[end + 1 : end + 5])
        if pixel_type not in _BYTES_PER_SAMPLE:
            raise ExrFormatError(f"{source}: channel pixel type {pixel_type} is not 0, 1 or 2")
        total += _BYTES_PER_SAMPLE[pixel_type]
        position = end + 17
    if total == 0:
        raise ExrFormatError(f"{source}: the channel list is empty")
    return total
