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
    "image_format",
    "IMAGE_EXTENSIONS",
]

#: Picture formats by file extension (lower case).
IMAGE_EXTENSIONS = {".hdr": "rgbe", ".pic": "rgbe", ".exr": "exr"}


def image_format(path: str | os.PathLike[str]) -> str:
    """``"rgbe"`` or ``"exr"``, decided by the extension of ``path``.

    Raises
    ------
    ValueError
        For any other extension; the message lists the accepted ones.

    >>> image_format("sky.exr")
    'exr'
    """
    suffix = Path(path).suffix.lower()
    if suffix not in IMAGE_EXTENSIONS:
        accepted = ", ".join(IMAGE_EXTENSIONS)
        raise ValueError(
            f"{path}: cannot tell the picture format from {suffix or 'no extension'!r}; "
            f"name the file with one of {accepted}"
        )
    return IMAGE_EXTENSIONS[suffix]


def read_image(path: str | os.PathLike[str]) -> tuple[NDArray[np.float32], ImageMeta]:
    """Read ``.exr`` as OpenEXR and anything else as a Radiance picture.

    Returns linear RGB radiance float32 (H, W, 3) [W sr⁻¹ m⁻²] and its metadata.
    A directory is refused with :class:`IsADirectoryError` naming it.
    """
    if Path(path).is_dir():
        raise IsADirectoryError(21, "is a folder, not a picture", str(path))
    if Path(path).suffix.lower() == ".exr":
        rgb, meta, _ = read_exr(path)
        return rgb, meta
    return read_hdr(path)


def write_image(
    path: str | os.PathLike[str], rgb: NDArray[np.floating], meta: ImageMeta | None = None
) -> Path:
    """Write by extension: ``.exr`` as float32 OpenEXR, ``.hdr``/``.pic`` as RGBE.

    Raises
    ------
    ValueError
        For any other extension (see :func:`image_format`).
    IsADirectoryError
        When ``path`` names an existing folder.
    """
    kind = image_format(path)
    if Path(path).is_dir():
        raise IsADirectoryError(21, "is a folder; give a file name for the picture", str(path))
    if kind == "exr":
        return write_exr(path, rgb, meta)
    return write_hdr(path, rgb, meta)
