"""A folder of luminance panoramas with an index CSV: the training-set input format.

Any tool's equirectangular panoramas can be trained on - ndfield's calibrated
captures, Radiance renderings, the synthetic site - if they follow the
project's panorama convention (:mod:`ndfield.units`) and come with an
``index.csv``::

    file,time
    2026-03-20T12-30.hdr,2026-03-20T12:30:00-05:00

``file`` is relative to the folder (``.hdr`` or ``.exr``), ``time`` is ISO 8601
*with its UTC offset*.  Optional columns ``sunpatch`` and ``skymap`` name
companion panoramas of the same hour; optional ``valid`` names an 8-bit PNG
mask (non-zero = valid pixel).  Other columns are kept as text.
"""

from __future__ import annotations

import csv
import dataclasses
import os
from datetime import datetime
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ndfield.io import ImageMeta, read_image, write_image
from ndfield.io.atomic import atomic_path
from ndfield.units import luminance_cdm2, radiance_from_luminance

__all__ = [
    "PanoramaRecord",
    "PanoramaFolderError",
    "read_index",
    "read_luminance",
    "write_luminance",
    "write_index",
]


class PanoramaFolderError(ValueError):
    """A malformed index or panorama (names the file, the line and the problem)."""


@dataclasses.dataclass
class PanoramaRecord:
    """One row of an index: an hour and its files (absolute paths)."""

    time: datetime
    file: Path
    sunpatch: Path | None = None
    skymap: Path | None = None
    valid: Path | None = None
    extra: dict[str, str] = dataclasses.field(default_factory=dict)


def read_index(folder: str | os.PathLike[str], name: str = "index.csv") -> list[PanoramaRecord]:
    """Read ``folder/index.csv`` (rows sorted by time)."""
    root = Path(folder)
    path = root / name
    try:
        handle = open(path, newline="")
    except FileNotFoundError:
        raise PanoramaFolderError(f"{path}: no index file") from None
    records = []
    with handle:
        reader = csv.DictReader(handle)
        if reader.fieldnames is None or not {"file", "time"} <= set(reader.fieldnames):
            raise PanoramaFolderError(f"{path}: needs the columns 'file' and 'time'")
        for line, row in enumerate(reader, start=2):
            try:
                time = datetime.fromisoformat(row["time"])
            except (TypeError, ValueError):
                raise PanoramaFolderError(
                    f"{path}: line {line}, field time: {row['time']!r} is not ISO 8601"
                ) from None
            if time.tzinfo is None:
                raise PanoramaFolderError(
                    f"{path}: line {line}, field time: {row['time']!r} has no UTC offset"
                )
            files = {}
            for key in ("file", "sunpatch", "skymap", "valid"):
                value = (row.get(key) or "").strip()
                files[key] = root / value if value else None
            if files["file"] is None:
                raise PanoramaFolderError(f"{path}: line {line}, field file: empty")
            extra = {k: v for k, v in row.items() if k not in files and k != "time" and k}
            records.append(PanoramaRecord(time, files.pop("file"), **files, extra=extra))
    records.sort(key=lambda record: record.time)
    return records


def read_luminance(path: str | os.PathLike[str]) -> NDArray[np.float32]:
    """Luminance [cd/m²] (H, W) of a panorama file, checking the 2:1 shape."""
    rgb, meta = read_image(path)
    if rgb.shape[1] != 2 * rgb.shape[0]:
        raise PanoramaFolderError(
            f"{path}: {rgb.shape[1]}x{rgb.shape[0]} is not an equirectangular panorama (2:1)"
        )
    return luminance_cdm2(rgb, "radiance" if meta.primaries == "radiance" else "srgb")


def write_luminance(
    path: str | os.PathLike[str],
    lum_cdm2: NDArray[np.floating],
    time: datetime | None = None,
    extra: dict[str, str] | None = None,
) -> Path:
    """Write a luminance panorama [cd/m²] as grey radiance (``.hdr`` or ``.exr``)."""
    meta = ImageMeta(capdate=time, extra={"NDFIELD_PROJECTION": "equirect", **(extra or {})})
    return write_image(path, radiance_from_luminance(np.maximum(lum_cdm2, 0)), meta)


def write_index(folder: str | os.PathLike[str], rows: list[dict[str, str]]) -> Path:
    """Write ``folder/index.csv`` atomically from dict rows (``file`` and ``time`` first)."""
    root = Path(folder)
    fields = ["file", "time"] + sorted({k for row in rows for k in row} - {"file", "time"})
    with atomic_path(root / "index.csv") as tmp:
        with open(tmp, "w", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=fields)
            writer.writeheader()
            writer.writerows(rows)
    return root / "index.csv"
