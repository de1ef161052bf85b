"""Units and conventions shared by every stage.

Radiometric convention
----------------------
Images hold linear RGB *radiance* in Radiance's units (W sr⁻¹ m⁻² per channel,
the values a Radiance picture stores).  Photometric luminance follows from the
luminous efficacy constant of 179 lm/W used by Radiance:

* sRGB / Rec. 709 primaries (cameras converted to sRGB, hdrscope, Photosphere):
  ``L = 179 · (0.2126 R + 0.7152 G + 0.0722 B)`` [cd/m²]
* Radiance's standard primaries (``RGB_PRIMARIES`` in ``color.h``, evalglare):
  ``L = 179 · (0.265 R + 0.670 G + 0.065 B)`` [cd/m²]

Every file ndfield writes records which primaries its pixels use
(``PRIMARIES=`` in RGBE headers, ``chromaticities`` in OpenEXR), so the right
weights can be picked when it is read back.

Angles
------
The public API takes and returns degrees (names end in ``_deg``); radians stay
inside functions (``_rad``).  Azimuth is measured in degrees **east of north**
(clockwise seen from above: N = 0°, E = 90°, S = 180°, W = 270°), as in pvlib.
Altitude (elevation) is degrees above the horizon.

The sun
-------
The sun is a disc of the mean apparent diameter ``SUN_DIAMETER_DEG`` = 0.533°
(Radiance's ``gensky``/``gendaylit`` value; the true diameter varies between
0.524° in July and 0.542° in January).

Panoramas
---------
Equirectangular panoramas have width = 2 × height.  The centre of column ``u``
looks at azimuth ``(u + 0.5) / W × 360°`` (east of true north) and the centre of
row ``v`` at elevation ``90° − (v + 0.5) / H × 180°`` (row 0 is the zenith row).
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "LUMINOUS_EFFICACY_LM_PER_W",
    "LUMINANCE_WEIGHTS",
    "PRIMARIES_CHROMATICITIES",
    "Primaries",
    "SUN_DIAMETER_DEG",
    "luminance_cdm2",
    "radiance_from_luminance",
    "panorama_azimuth_deg",
    "panorama_elevation_deg",
]

#: Radiance's white-light luminous efficacy [lm/W].
LUMINOUS_EFFICACY_LM_PER_W = 179.0

Primaries = Literal["srgb", "radiance"]

#: Luminance weights of linear R, G, B for each set of primaries.
LUMINANCE_WEIGHTS: dict[str, tuple[float, float, float]] = {
    "srgb": (0.2126, 0.7152, 0.0722),
    "radiance": (0.265, 0.670, 0.065),
}

#: Mean apparent angular diameter of the solar disc [deg] (Radiance's ``gensky`` value).
SUN_DIAMETER_DEG = 0.533

#: CIE xy chromaticities (red, green, blue, white) of each set of primaries.
PRIMARIES_CHROMATICITIES: dict[str, tuple[float, ...]] = {
    "srgb": (0.640, 0.330, 0.300, 0.600, 0.150, 0.060, 0.3127, 0.3290),
    "radiance": (0.640, 0.330, 0.290, 0.600, 0.150, 0.060, 0.3333, 0.3333),
}


def luminance_cdm2(rgb: ArrayLike, primaries: Primaries = "srgb") -> NDArray[np.float32]:
    """Luminance of linear RGB radiance.

    Parameters
    ----------
    rgb : array_like, shape (..., 3)
        Linear RGB radiance [W sr⁻¹ m⁻²].
    primaries : {"srgb", "radiance"}
        Primaries the RGB values refer to.

    Returns
    -------
    ndarray, shape (...)
        Luminance [cd/m²], float32 (computed in float64).

    Examples
    --------
    >>> float(luminance_cdm2([1.0, 1.0, 1.0]))
    179.0
    """
    weights = np.asarray(LUMINANCE_WEIGHTS[primaries], dtype=np.float64)
    rgb64 = np.asarray(rgb, dtype=np.float64)
    if rgb64.shape[-1] != 3:
        raise ValueError(f"expected a last axis of 3 (R, G, B), got shape {rgb64.shape}")
    return (LUMINOUS_EFFICACY_LM_PER_W * (rgb64 @ weights)).astype(np.float32)


def radiance_from_luminance(lum_cdm2: ArrayLike) -> NDArray[np.float32]:
    """Grey RGB radiance [W sr⁻¹ m⁻²] whose luminance is ``lum_cdm2`` [cd/m²].

    Grey pixels (R = G = B) have the same luminance under both sets of primaries,
    which makes them safe to exchange with Radiance tools.

    >>> radiance_from_luminance([179.0]).tolist()
    [[1.0, 1.0, 1.0]]
    """
    grey = np.asarray(lum_cdm2, dtype=np.float64) / LUMINOUS_EFFICACY_LM_PER_W
    return np.repeat(grey[..., None], 3, axis=-1).astype(np.float32)


def panorama_azimuth_deg(width: int) -> NDArray[np.float64]:
    """Azimuth of each panorama column centre [degrees east of north].

    >>> panorama_azimuth_deg(4).tolist()
    [45.0, 135.0, 225.0, 315.0]
    """
    return (np.arange(width) + 0.5) / width * 360.0


def panorama_elevation_deg(height: int) -> NDArray[np.float64]:
    """Elevation of each panorama row centre [degrees above the horizon].

    >>> panorama_elevation_deg(2).tolist()
    [45.0, -45.0]
    """
    return 90.0 - (np.arange(height) + 0.5) / height * 180.0
