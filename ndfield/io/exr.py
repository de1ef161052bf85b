"""OpenEXR images in float32, with ndfield metadata as string attributes.

Luminance is always stored as 32-bit float: half floats overflow at 65504,
far below a 1.6e9 cd/m² sun (and below its radiance of 8.9e6 W sr⁻¹ m⁻²).
Extra single-channel planes (for example the ``overflow`` mask) can be stored
beside ``R``, ``G`` and ``B``.
"""

from __future__ import annotations

import os
from datetime import datetime
from pathlib import Path

import numpy as np
import OpenEXR
from numpy.typing import NDArray

from ndfield.io.atomic import atomic_path
from ndfield.io.meta import ImageMeta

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
    try:
        with OpenEXR.File(str(source), separate_channels=True) as exr_file:
            header = dict(exr_file.header())
            channels = {name: channel.pixels for name, channel in exr_file.channels().items()}
    except Exception as error:  # OpenEXR raises bare RuntimeError/OSError variants
        raise ExrFormatError(f"{source}: not a readable OpenEXR file ({error})") from None
    missing = [name for name in ("R", "G", "B") if name not in channels]
    if missing:
        raise ExrFormatError(f"{source}: missing channels {', '.join(missing)}")
    rgb = np.stack([channels.pop(name) for name in ("R", "G", "B")], axis=-1).astype(np.float32)
    planes = {name: np.asarray(plane, dtype=np.float32) for name, plane in channels.items()}
    return rgb, _meta_from_attributes(header), planes


def _meta_attributes(meta: ImageMeta) -> dict[str, str]:
    attributes = {f"{_PREFIX}primaries": meta.primaries}
    if meta.view:
        attributes[f"{_PREFIX}view"] = meta.view
    if meta.capdate is not None:
        attributes[f"{_PREFIX}capdate"] = meta.capdate.isoformat()
    for key, value in meta.extra.items():
        attributes[f"{_PREFIX}extra_{key}"] = str(value)
    return attributes


def _meta_from_attributes(header: dict[str, object]) -> ImageMeta:
    meta = ImageMeta()
    for key, value in header.items():
        if not key.startswith(_PREFIX):
            continue
        name = key[len(_PREFIX) :]
        text = value.decode() if isinstance(value, bytes) else str(value)
        if name == "primaries":
            meta.primaries = text
        elif name == "view":
            meta.view = text
        elif name == "capdate":
            meta.capdate = datetime.fromisoformat(text)
        elif name.startswith("extra_"):
            meta.extra[name[len("extra_") :]] = text
    return meta
