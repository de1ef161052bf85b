"""Grey-card luminance scaling: one factor = meter reading / picture luminance of the card.

Contents
--------
:class:`BoxRegion`, :class:`CircleRegion`, :func:`region_mask`
    The grey target's region in the capture's pixel coordinates (row 0 = top,
    column 0 = left, continuous coordinates as in :mod:`ndfield.geometry`).
:class:`GreyCardResult`, :func:`grey_card_factor`
    The factor with its provenance and warnings.
:func:`apply_grey_card`
    Multiply a picture by the factor.
:class:`GreyCardWarning`
    Category of the warnings (factor outside 0.5-2, light changed during the sequence).

A spot luminance meter reading of a grey card (or any diffuse target) in the scene
anchors the absolute scale of a merged HDR picture (Inanici 2006; Pierson et al. 2020).
A factor far from 1 usually means a wrong region, a wrong exposure value or a meter
pointed elsewhere, and is flagged; so is a meter reading that changed by more than 10 %
between before and after the bracket, because the light changed while it was shot.
"""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ndfield.calibrate.illuminance import luminance_map

__all__ = [
    "BoxRegion",
    "CircleRegion",
    "Region",
    "region_mask",
    "GreyCardResult",
    "GreyCardWarning",
    "grey_card_factor",
    "apply_grey_card",
    "FACTOR_RANGE",
    "MAX_READING_CHANGE",
]

#: Factors outside this range raise a :class:`GreyCardWarning`.
FACTOR_RANGE = (0.5, 2.0)
#: Largest relative change between before and after readings without a warning.
MAX_READING_CHANGE = 0.10


class GreyCardWarning(UserWarning):
    """A grey-card calibration that deserves a second look."""


@dataclasses.dataclass(frozen=True)
class BoxRegion:
    """Pixels ``[y0:y1, x0:x1]`` (rows y from the top, columns x from the left) [px]."""

    x0: int
    y0: int
    x1: int
    y1: int


@dataclasses.dataclass(frozen=True)
class CircleRegion:
    """Pixels whose centre lies within ``radius`` of ``(cx, cy)`` (continuous coords) [px]."""

    cx: float
    cy: float
    radius: float


Region = BoxRegion | CircleRegion


def region_mask(region: Region, shape: tuple[int, ...]) -> NDArray[np.bool_]:
    """Boolean mask of ``region`` in a picture of ``shape`` (H, W[, 3]).

    Raises
    ------
    ValueError
        If the region holds no pixel of the picture.

    >>> int(region_mask(BoxRegion(1, 1, 3, 2), (4, 4)).sum())
    2
    """
    height, width = shape[:2]
    mask = np.zeros((height, width), dtype=bool)
    if isinstance(region, BoxRegion):
        x0, x1 = max(0, int(region.x0)), min(width, int(region.x1))
        y0, y1 = max(0, int(region.y0)), min(height, int(region.y1))
        if x1 > x0 and y1 > y0:
            mask[y0:y1, x0:x1] = True
    elif isinstance(region, CircleRegion):
        x = np.arange(width)[None, :] + 0.5
        y = np.arange(height)[:, None] + 0.5
        mask = (x - region.cx) ** 2 + (y - region.cy) ** 2 <= region.radius**2
    else:
        raise TypeError(f"expected a BoxRegion or CircleRegion, got {type(region).__name__}")
    if not mask.any():
        raise ValueError(f"grey-card region {region} holds no pixel of a {width}x{height} picture")
    return mask


@dataclasses.dataclass(frozen=True)
class GreyCardResult:
    """Outcome of a grey-card calibration.

    Attributes
    ----------
    factor : float
        Multiplier that makes the picture's card luminance equal the meter reading.
    meter_cdm2 : float
        Reading used [cd/m²] (mean of before and after when both are given).
    image_cdm2 : float
        Mean luminance of the card region in the picture before scaling [cd/m²].
    n_pixels : int
        Valid pixels in the region.
    readings_cdm2 : tuple of float
        The readings given (before[, after]) [cd/m²].
    warnings : tuple of str
        Warnings raised (also issued as :class:`GreyCardWarning`).
    """

    factor: float
    meter_cdm2: float
    image_cdm2: float
    n_pixels: int
    readings_cdm2: tuple[float, ...]
    warnings: tuple[str, ...] = ()


def _check_reading(value: float, name: str) -> float:
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{name} luminance reading is not a number ({value})")
    if value <= 0:
        raise ValueError(
            f"{name} luminance reading is {value:g} cd/m2; a grey card needs a positive "
            "reading (meter covered, off, or the reading was not recorded)"
        )
    return value


def grey_card_factor(
    image: ArrayLike,
    region: Region,
    meter_cdm2: float,
    meter_after_cdm2: float | None = None,
    *,
    primaries: str = "srgb",
    valid: ArrayLike | None = None,
) -> GreyCardResult:
    """Scale factor from a grey card's meter reading and its luminance in the picture.

    Parameters
    ----------
    image : array_like, shape (H, W, 3) or (H, W)
        Linear RGB radiance [W sr⁻¹ m⁻²] or luminance [cd/m²] of the merged capture.
    region : BoxRegion or CircleRegion
        The card's pixels.
    meter_cdm2 : float
        Spot meter reading of the card [cd/m²] (taken before the bracket).
    meter_after_cdm2 : float, optional
        Second reading taken after the bracket [cd/m²]; the mean of both is used.
    primaries : {"srgb", "radiance"}
        Primaries of RGB input.
    valid : array_like of bool, optional
        Usable pixels (e.g. not saturated in every exposure).

    Returns
    -------
    GreyCardResult

    Raises
    ------
    ValueError
        A zero, negative or non-numeric reading; an empty region; a region with no valid
        pixel or a non-positive mean luminance.

    Warns
    -----
    GreyCardWarning
        Factor outside :data:`FACTOR_RANGE`; readings that differ by more than
        :data:`MAX_READING_CHANGE`.
    """
    before = _check_reading(meter_cdm2, "before")
    readings = (before,)
    messages = []
    if meter_after_cdm2 is not None:
        after = _check_reading(meter_after_cdm2, "after")
        readings = (before, after)
        change = abs(after - before) / before
        if change > MAX_READING_CHANGE:
            messages.append(
                f"grey-card readings changed by {100 * change:.0f} % during the capture "
                f"({before:g} -> {after:g} cd/m2): the light changed while the bracket was shot"
            )
    meter = float(np.mean(readings))
    lum = luminance_map(image, primaries)
    mask = region_mask(region, lum.shape)
    usable = mask & np.isfinite(lum)
    if valid is not None:
        usable &= np.asarray(valid, dtype=bool)
    n_pixels = int(usable.sum())
    if n_pixels == 0:
        raise ValueError(f"grey-card region {region} has no valid pixel")
    image_cdm2 = float(lum[usable].mean())
    if not image_cdm2 > 0:
        raise ValueError(
            f"grey-card region {region} has mean luminance {image_cdm2:g} cd/m2 in the "
            "picture; cannot scale"
        )
    factor = meter / image_cdm2
    lo, hi = FACTOR_RANGE
    if not lo <= factor <= hi:
        messages.append(
            f"grey-card factor {factor:.3g} is outside {lo:g}-{hi:g}: check the region, the "
            "exposure values and where the meter was pointed"
        )
    for message in messages:
        warnings.warn(message, GreyCardWarning, stacklevel=2)
    return GreyCardResult(
        factor=factor,
        meter_cdm2=meter,
        image_cdm2=image_cdm2,
        n_pixels=n_pixels,
        readings_cdm2=readings,
        warnings=tuple(messages),
    )


def apply_grey_card(image: ArrayLike, result: GreyCardResult | float) -> NDArray[np.float32]:
    """Multiply a picture by a grey-card factor (a :class:`GreyCardResult` or a number).

    >>> apply_grey_card(np.ones((1, 1, 3)), 2.0).tolist()
    [[[2.0, 2.0, 2.0]]]
    """
    factor = result.factor if isinstance(result, GreyCardResult) else float(result)
    if not (math.isfinite(factor) and factor > 0):
        raise ValueError(f"grey-card factor must be positive, got {factor}")
    return (np.asarray(image, dtype=np.float32) * np.float32(factor)).astype(np.float32)
