"""Luminous-overflow (solar corona) correction after Jakubiec et al. (2016).

Contents
--------
:func:`correct_overflow_jakubiec2016`
    Give the overflow-mask pixels one luminance so that the picture's vertical
    illuminance equals the meter's.
:func:`overflow_mask_threshold`, :func:`correct_overflow_threshold`
    Mask = pixels at or above a luminance (evalglare ``-M Lmin Ev``).
:func:`overflow_mask_disc`, :func:`correct_overflow_disc`
    Mask = a disc around a pixel (evalglare ``-N x y angle Ev``).
:class:`OverflowResult`
    Corrected picture plus what was done and why (``status``, ``reason``, illuminances).

Method
------
A camera cannot record the sun: its pixels saturate in every exposure and the merged
picture underestimates the illuminance at the lens.  With ``Ev_meas`` measured at the lens
during the capture, ``Ev_img = Σ L_i w_i`` computed from the picture (``w_i`` the
cosine-weighted solid angle of pixel ``i``, see :mod:`calibrate.illuminance`), and
``E_sel = Σ_sel L_i w_i`` the part contributed by the overflow mask, every mask pixel is
set to

``L* = (Ev_meas − Ev_img + E_sel) / Σ_sel w_i``    (capped at 2·10⁹ cd/m²)

so that the corrected picture's Ev equals the meter.  For pixels clipped to one value in
every exposure this is a uniform luminance increment over the mask.  Nothing is changed
when the meter reads less than (or the same as) the picture, when there is no mask, or no
reading; the result says which.  This is the correction Wienold's evalglare applies with
``-M`` and ``-N``; the tests check agreement with evalglare to 1 %.  Corrected pixels are
grey (R = G = B), so their luminance is the same under sRGB and Radiance primaries.

References
----------
J. A. Jakubiec, K. Van Den Wymelenberg, M. Inanici, A. Mahic, "Improving the accuracy of
measurements in daylit interior scenes using high dynamic range photography", Proc. PLEA
2016 Los Angeles (2016).  J. Wienold, evalglare 3.0 (Fraunhofer ISE / EPFL), in Radiance.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ndfield.calibrate.illuminance import luminance_map
from ndfield.geometry import (
    DEFAULT_LENS,
    FisheyeLens,
    fisheye_directions,
    fisheye_directions_at,
    fisheye_off_axis_deg,
    fisheye_projected_solid_angles,
)
from ndfield.units import radiance_from_luminance

__all__ = [
    "OverflowResult",
    "correct_overflow_jakubiec2016",
    "overflow_mask_threshold",
    "overflow_mask_disc",
    "correct_overflow_threshold",
    "correct_overflow_disc",
    "LUM_CAP_CDM2",
]

#: Largest luminance given to overflow pixels [cd/m²] (evalglare's cap).
LUM_CAP_CDM2 = 2.0e9


@dataclasses.dataclass(frozen=True)
class OverflowResult:
    """Outcome of an overflow correction.

    Attributes
    ----------
    image : ndarray, float32
        The picture, corrected or (when ``status`` is not a correction) unchanged.
    status : str
        ``"corrected"``; ``"capped"`` (corrected, but L* hit the cap so Ev stays short);
        ``"not_needed"`` (meter ≤ picture); ``"no_mask"``; ``"empty_mask"`` (mask holds no
        pixel in view); ``"no_reading"``.
    reason : str
        One sentence for the log and the file header.
    method : str
        ``"mask"``, ``"threshold"`` or ``"disc"``.
    ev_meter_lux : float or None
        Meter reading [lux].
    ev_image_lux : float or None
        Ev of the picture before correction [lux].
    ev_corrected_lux : float or None
        Ev after correction [lux] (equal to ``ev_image_lux`` when nothing changed).
    lum_set_cdm2 : float or None
        Luminance given to the mask pixels [cd/m²].
    n_pixels : int
        Mask pixels in view.
    """

    image: NDArray[np.float32]
    status: str
    reason: str
    method: str = "mask"
    ev_meter_lux: float | None = None
    ev_image_lux: float | None = None
    ev_corrected_lux: float | None = None
    lum_set_cdm2: float | None = None
    n_pixels: int = 0

    @property
    def corrected(self) -> bool:
        """Whether pixels were changed."""
        return self.status in ("corrected", "capped")


def _reading(ev_meter_lux: float | None) -> float | None:
    if ev_meter_lux is None:
        return None
    value = float(ev_meter_lux)
    if math.isnan(value):
        return None
    if not math.isfinite(value) or value <= 0:
        raise ValueError(
            f"illuminance reading {value:g} lux is not a usable vertical illuminance "
            "(zero or negative: meter covered, off, or not recorded)"
        )
    return value


def correct_overflow_jakubiec2016(
    image: ArrayLike,
    overflow_mask: ArrayLike | None,
    ev_meter_lux: float | None,
    lens: FisheyeLens = DEFAULT_LENS,
    *,
    valid: ArrayLike | None = None,
    primaries: str = "srgb",
    lum_cap_cdm2: float = LUM_CAP_CDM2,
    method: str = "mask",
) -> OverflowResult:
    """Assign the illuminance the picture misses to its overflow pixels.

    Parameters
    ----------
    image : array_like, shape (H, W, 3) or (H, W)
        Calibrated fisheye picture: linear RGB radiance [W sr⁻¹ m⁻²] or luminance [cd/m²].
    overflow_mask : array_like of bool, shape (H, W), or None
        Pixels saturated in every exposure (from ingest), or ``None`` when unknown.
    ev_meter_lux : float or None
        Vertical illuminance measured at the lens during the capture [lux]; ``None`` or NaN
        when there is no reading.
    lens
        Lens geometry (:class:`ndfield.geometry.FisheyeLens`).
    valid : array_like of bool, optional
        Pixels that count in Ev.
    primaries : {"srgb", "radiance"}
        Primaries of RGB input.
    lum_cap_cdm2 : float
        Largest luminance given to the mask [cd/m²].
    method : str
        Label stored in the result.

    Returns
    -------
    OverflowResult

    Raises
    ------
    ValueError
        A zero, negative or infinite reading, or a mask of the wrong shape.
    """
    data = np.asarray(image, dtype=np.float32)
    meter = _reading(ev_meter_lux)
    if overflow_mask is None:
        return OverflowResult(
            data,
            "no_mask",
            "no overflow mask: the luminous-overflow correction was not applied",
            method,
            meter,
        )
    lum = luminance_map(data, primaries)
    weights = fisheye_projected_solid_angles(lum.shape, lens)
    usable = np.isfinite(lum) & (lum >= 0)
    if valid is not None:
        usable &= np.asarray(valid, dtype=bool)
    lum_ok = np.where(usable, lum, 0.0)
    ev_image = float(np.sum(lum_ok * weights))
    if meter is None:
        return OverflowResult(
            data,
            "no_reading",
            "no illuminance reading at the lens: the luminous-overflow correction was not applied",
            method,
            None,
            ev_image,
            ev_image,
        )
    sel = _overflow_pixels(overflow_mask, lens, weights, valid)
    n_sel = int(sel.sum())
    if n_sel == 0:
        return OverflowResult(
            data,
            "empty_mask",
            "the overflow mask holds no pixel in front of the lens: nothing corrected",
            method,
            meter,
            ev_image,
            ev_image,
        )
    if meter <= ev_image:
        return OverflowResult(
            data,
            "not_needed",
            f"meter {meter:.0f} lx is not above the picture's {ev_image:.0f} lx "
            f"({100 * (ev_image / meter - 1):+.1f} %): no overflow to add",
            method,
            meter,
            ev_image,
            ev_image,
            None,
            n_sel,
        )
    return _fill_overflow(
        data, sel, weights * lum_ok, weights, meter, ev_image, lum_cap_cdm2, method
    )


def _overflow_pixels(
    overflow_mask: ArrayLike,
    lens: FisheyeLens,
    weights: NDArray[np.float64],
    valid: ArrayLike | None,
) -> NDArray[np.bool_]:
    """Mask pixels in front of the lens (and valid) that can take the missing light."""
    mask = np.asarray(overflow_mask, dtype=bool)
    if mask.shape != weights.shape:
        raise ValueError(f"overflow mask has shape {mask.shape}, picture {weights.shape}")
    _, inside = fisheye_off_axis_deg(weights.shape, lens)
    sel = mask & inside & (weights > 0)
    if valid is not None:
        sel &= np.asarray(valid, dtype=bool)
    return sel


def _fill_overflow(
    data: NDArray[np.float32],
    sel: NDArray[np.bool_],
    ev_parts_lux: NDArray[np.float64],
    weights: NDArray[np.float64],
    meter: float,
    ev_image: float,
    lum_cap_cdm2: float,
    method: str,
) -> OverflowResult:
    """Set the selected pixels to the one luminance that makes Ev match the meter.

    ``ev_parts_lux`` is each pixel's share of the picture's Ev (L·cosθ·ω) and
    ``weights`` its cosθ·ω [sr]; the luminance is capped at ``lum_cap_cdm2``.
    """
    n_sel = int(sel.sum())
    w_sel = float(np.sum(weights[sel]))
    e_sel = float(np.sum(ev_parts_lux[sel]))
    lum_set = (meter - ev_image + e_sel) / w_sel
    status = "capped" if lum_set > lum_cap_cdm2 else "corrected"
    lum_set = min(lum_set, float(lum_cap_cdm2))
    out = data.copy()
    out[sel] = (
        radiance_from_luminance(np.float64(lum_set)) if out.ndim == 3 else np.float32(lum_set)
    )
    ev_after = ev_image - e_sel + lum_set * w_sel
    if status == "capped":
        reason = (
            f"{n_sel} overflow pixels capped at {lum_set:.3g} cd/m2; Ev reaches {ev_after:.0f} "
            f"of the meter's {meter:.0f} lx (mask too small?)"
        )
    else:
        reason = (
            f"{n_sel} overflow pixels set to {lum_set:.4g} cd/m2 so that Ev matches the meter "
            f"({ev_image:.0f} -> {meter:.0f} lx)"
        )
    return OverflowResult(out, status, reason, method, meter, ev_image, ev_after, lum_set, n_sel)


def overflow_mask_threshold(
    image: ArrayLike, lum_min_cdm2: float, *, primaries: str = "srgb"
) -> NDArray[np.bool_]:
    """Pixels with luminance at or above ``lum_min_cdm2`` [cd/m²] (evalglare ``-M``)."""
    if not lum_min_cdm2 > 0:
        raise ValueError(f"luminance threshold must be positive, got {lum_min_cdm2}")
    lum = luminance_map(image, primaries)
    return np.isfinite(lum) & (lum >= lum_min_cdm2)


def overflow_mask_disc(
    size_px: int | tuple[int, int],
    x_px: float,
    y_px: float,
    angle_deg: float,
    lens: FisheyeLens = DEFAULT_LENS,
) -> NDArray[np.bool_]:
    """Pixels within a cone of full apex angle ``angle_deg`` around the ray through a point.

    Parameters
    ----------
    size_px, lens
        Picture geometry (:class:`ndfield.geometry.FisheyeLens`).
    x_px, y_px : float
        Cone axis: a point in continuous picture coordinates [px] (rows from the top; the
        centre of pixel ``[i, j]`` is ``(j + 0.5, i + 0.5)``).  evalglare's ``-N x y``
        counts integer ``y`` from the *bottom* row: ``y_px = H - 1 - y + 0.5``.
    angle_deg : float
        Full apex angle of the cone [deg] (evalglare's ``-N`` angle, given there in
        radians); pixels whose centre ray lies within ``angle_deg / 2`` of the axis count.

    Returns
    -------
    ndarray of bool, shape (H, W)
    """
    axis, on_circle = fisheye_directions_at(
        np.array([float(x_px)]), np.array([float(y_px)]), size_px, lens
    )
    if not on_circle[0]:
        raise ValueError(f"disc centre ({x_px}, {y_px}) lies outside the image circle")
    dirs, inside = fisheye_directions(size_px, lens)
    axis_world = axis[0]
    cos_sep = np.clip(dirs @ axis_world, -1.0, 1.0)
    return inside & (2.0 * np.arccos(cos_sep) <= np.radians(angle_deg))


def correct_overflow_threshold(
    image: ArrayLike,
    lum_min_cdm2: float,
    ev_meter_lux: float | None,
    lens: FisheyeLens = DEFAULT_LENS,
    **kwargs,
) -> OverflowResult:
    """Overflow correction of the pixels at or above ``lum_min_cdm2`` (evalglare ``-M``).

    Parameters
    ----------
    image, ev_meter_lux, lens, kwargs
        As in :func:`correct_overflow_jakubiec2016`.
    lum_min_cdm2 : float
        Luminance threshold [cd/m²].

    Returns
    -------
    OverflowResult
    """
    mask = overflow_mask_threshold(image, lum_min_cdm2, primaries=kwargs.get("primaries", "srgb"))
    return correct_overflow_jakubiec2016(
        image, mask, ev_meter_lux, lens, method="threshold", **kwargs
    )


def correct_overflow_disc(
    image: ArrayLike,
    x_px: float,
    y_px: float,
    angle_deg: float,
    ev_meter_lux: float | None,
    lens: FisheyeLens = DEFAULT_LENS,
    **kwargs,
) -> OverflowResult:
    """Overflow correction of a disc around a pixel (evalglare ``-N``).

    Parameters
    ----------
    image, ev_meter_lux, lens, kwargs
        As in :func:`correct_overflow_jakubiec2016`.
    x_px, y_px, angle_deg
        As in :func:`overflow_mask_disc`.

    Returns
    -------
    OverflowResult
    """
    shape = np.shape(image)[:2]
    mask = overflow_mask_disc(shape, x_px, y_px, angle_deg, lens)
    return correct_overflow_jakubiec2016(image, mask, ev_meter_lux, lens, method="disc", **kwargs)
