"""Metadata carried by every image file ndfield writes."""

from __future__ import annotations

import dataclasses
from datetime import datetime

__all__ = ["ImageMeta"]


@dataclasses.dataclass
class ImageMeta:
    """What an image file says about its pixels.

    Attributes
    ----------
    primaries : {"srgb", "radiance"}
        Primaries of the linear RGB values (decides the luminance weights).
    view : str or None
        Radiance view options, e.g. ``"-vta -vh 180 -vv 180"`` for an angular
        (equidistant) fisheye, or ``None`` for an equirectangular panorama.
    capdate : datetime or None
        Capture time.  Radiance's ``CAPDATE=`` holds local wall-clock time; a
        tz-aware value also writes ``GMT=`` in UTC.
    exposure : float
        Product of the file's ``EXPOSURE=`` lines.  Readers have already
        divided it out of the pixels; writers always write 1.
    extra : dict[str, str]
        Further ``KEY=value`` pairs, e.g. ``NDFIELD_PROJECTION=equirect``.
        Keys are upper-case letters, digits and underscores.
    """

    primaries: str = "srgb"
    view: str | None = None
    capdate: datetime | None = None
    exposure: float = 1.0
    extra: dict[str, str] = dataclasses.field(default_factory=dict)
