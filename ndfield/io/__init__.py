"""Image and file I/O shared by every stage.

* :mod:`ndfield.io.rgbe` - Radiance RGBE pictures (``.hdr``)
* :mod:`ndfield.io.exr` - OpenEXR float32 images (``.exr``)
* :mod:`ndfield.io.atomic` - write-then-rename, so no half file is ever seen
* :mod:`ndfield.io.meta` - :class:`ImageMeta`, the metadata both formats carry
"""

import os
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ndfield.io.atomic import atomic_path, remove_partials, write_bytes_atomic
from ndfield.io.exr import ExrFormatError, read_exr, write_exr
from ndfield.io.meta import ImageMeta
from ndfield.io.rgbe import HdrFormatError, read_hdr, write_hdr

__all__ = [
    "ImageMeta",
    "atomic_path",
    "remove_partials",
    "write_bytes_atomic",
    "read_hdr",
    "write_hdr",
    "HdrFormatError",
    "read_exr",
    "write_exr",
    "ExrFormatError",
    "read_image",
    "write_image",
]


def read_image(path: str | os.PathLike[str]) -> tuple[NDArray[np.float32], ImageMeta]:
    """Read ``.exr`` as OpenEXR and anything else as a Radiance picture.

    Returns linear RGB radiance float32 (H, W, 3) [W sr⁻¹ m⁻²] and its metadata.
    """
    if Path(path).suffix.lower() == ".exr":
        rgb, meta, _ = read_exr(path)
        return rgb, meta
    return read_hdr(path)


def write_image(
    path: str | os.PathLike[str], rgb: NDArray[np.floating], meta: ImageMeta | None = None
) -> Path:
    """Write by extension: ``.exr`` as float32 OpenEXR, anything else as RGBE."""
    if Path(path).suffix.lower() == ".exr":
        return write_exr(path, rgb, meta)
    return write_hdr(path, rgb, meta)
