"""Vertical illuminance Ev at the lens, from a fisheye view or from a panorama.

Contents
--------
:func:`luminance_map`
    Luminance [cd/m²] of an RGB radiance picture, or a luminance map passed through.
:func:`ev_fisheye_lux`
    ``Ev = Σ L · ∫max(cos t, 0) dω`` over a fisheye picture [lux].
:func:`panorama_ev_weights`, :func:`ev_panorama_lux`
    The same for an equirectangular panorama and a view direction (yaw, pitch).

The fisheye weights are the exact cosine-weighted solid angles of
:func:`ndfield.geometry.fisheye_projected_solid_angles`, so a uniform sky of luminance
``L`` seen by a 180° (or wider) fisheye gives exactly ``Ev = π L``.  For panoramas each
pixel's exact solid angle is weighted by the cosine at its centre (zero behind the view
plane).  NaN, infinite and negative pixels and pixels outside ``valid`` contribute nothing.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ndfield.geometry import (
    DEFAULT_LENS,
    FisheyeLens,
    direction_from_angles,
    equirect_directions,
    equirect_solid_angles,
    fisheye_projected_solid_angles,
)
from ndfield.units import luminance_cdm2

__all__ = ["luminance_map", "ev_fisheye_lux", "panorama_ev_weights", "ev_panorama_lux"]


def luminance_map(image: ArrayLike, primaries: str = "srgb") -> NDArray[np.float64]:
    """Luminance [cd/m²] of ``image``: (H, W, 3) linear RGB radiance, or (H, W) luminance.

    Parameters
    ----------
    image : array_like, shape (H, W, 3) or (H, W)
        Linear RGB radiance [W sr⁻¹ m⁻²] or luminance [cd/m²].
    primaries : {"srgb", "radiance"}
        Primaries of RGB input.

    Returns
    -------
    ndarray, shape (H, W)
        Luminance [cd/m²], float64.
    """
    arr = np.asarray(image)
    if arr.ndim == 3 and arr.shape[-1] == 3:
        return luminance_cdm2(arr, primaries).astype(np.float64)
    if arr.ndim == 2:
        return arr.astype(np.float64)
    raise ValueError(f"expected an (H, W, 3) RGB or (H, W) luminance picture, got {arr.shape}")


def _weighted_sum(lum: NDArray[np.float64], weights: NDArray[np.float64], valid) -> float:
    usable = np.isfinite(lum) & (lum >= 0)
    if valid is not None:
        usable &= np.asarray(valid, dtype=bool)
    return float(np.sum(np.where(usable, lum, 0.0) * weights))


def ev_fisheye_lux(
    image: ArrayLike,
    lens: FisheyeLens = DEFAULT_LENS,
    *,
    valid: ArrayLike | None = None,
    primaries: str = "srgb",
) -> float:
    """Illuminance on a plane facing the view direction of a fisheye picture.

    Parameters
    ----------
    image : array_like, shape (H, W, 3) or (H, W)
        Linear RGB radiance [W sr⁻¹ m⁻²] or luminance [cd/m²].
    lens : FisheyeLens
        Projection, field of view and image circle of the picture
        (:class:`ndfield.geometry.FisheyeLens`; default equidistant 180° inscribed).
    valid : array_like of bool, shape (H, W), optional
        Pixels to use.
    primaries : {"srgb", "radiance"}
        Primaries of RGB input.

    Returns
    -------
    float
        Vertical illuminance Ev [lux].

    Examples
    --------
    >>> round(ev_fisheye_lux(np.full((64, 64), 1000.0)) / np.pi, 6)
    1000.0
    """
    lum = luminance_map(image, primaries)
    weights = fisheye_projected_solid_angles(lum.shape, lens)
    return _weighted_sum(lum, weights, valid)


def panorama_ev_weights(width: int, yaw_deg: float, pitch_deg: float) -> NDArray[np.float64]:
    """Per-pixel ``ω · max(cos, 0)`` of a panorama for a view direction [sr].

    Parameters
    ----------
    width : int
        Panorama width [px] (height = width / 2).
    yaw_deg : float
        Azimuth of the view direction [deg east of north].
    pitch_deg : float
        Elevation of the view direction [deg].

    Returns
    -------
    ndarray, shape (width/2, width)
        Cosine-weighted solid angle [sr].
    """
    forward = direction_from_angles(yaw_deg, pitch_deg)
    cos = np.maximum(equirect_directions(width) @ forward, 0.0)
    return equirect_solid_angles(width) * cos


def ev_panorama_lux(
    pano: ArrayLike,
    yaw_deg: float,
    pitch_deg: float = 0.0,
    *,
    valid: ArrayLike | None = None,
    primaries: str = "srgb",
) -> float:
    """Illuminance on a plane facing (yaw, pitch), from an equirectangular panorama.

    Parameters
    ----------
    pano : array_like, shape (H, 2H, 3) or (H, 2H)
        Linear RGB radiance [W sr⁻¹ m⁻²] or luminance [cd/m²].
    yaw_deg : float
        Azimuth of the plane's normal [deg east of north].
    pitch_deg : float
        Elevation of the normal [deg] (0 = vertical plane, 90 = horizontal plane facing up).
    valid : array_like of bool, optional
        Pixels to use.
    primaries : {"srgb", "radiance"}
        Primaries of RGB input.

    Returns
    -------
    float
        Illuminance [lux].

    Examples
    --------
    >>> round(ev_panorama_lux(np.full((64, 128), 1000.0), 0.0) / np.pi, 3)
    1000.0
    """
    lum = luminance_map(pano, primaries)
    height, width = lum.shape
    if width != 2 * height:
        raise ValueError(f"panorama must have width = 2 x height, got {width}x{height}")
    return _weighted_sum(lum, panorama_ev_weights(width, yaw_deg, pitch_deg), valid)
