"""Accuracy metrics of predicted luminance panoramas (Liu 2019, §5.6).

Per-pixel errors on log10 luminance, weighted by each pixel's solid angle so
the stretched polar rows of an equirectangular panorama do not dominate
(:func:`ndfield.geometry.equirect_solid_angles` gives the weights):

* ``log10 MSE = Σ ω (log10 L̂ − log10 L)² / Σ ω``
* ``log10 RER = sqrt(Σ ω (log10 L̂ − log10 L)² / Σ ω (log10 L)²)``

Luminance below 1 cd/m² is taken as 1 cd/m² (log10 = 0) before the log, as
the public implementation of the method does: darker pixels are black to any
daylight metric and would otherwise dominate log errors.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["log10_errors", "LOG_FLOOR_CDM2"]

LOG_FLOOR_CDM2 = 1.0


def log10_errors(
    predicted_cdm2: ArrayLike,
    truth_cdm2: ArrayLike,
    solid_angle_sr: ArrayLike,
    valid: ArrayLike | None = None,
) -> dict[str, float]:
    """Solid-angle-weighted log10 MSE and RER over (N, H, W) stacks.

    Returns
    -------
    dict
        ``log10_mse``, ``log10_rer`` (over all hours and valid pixels) and
        ``log10_mse_median_hour`` (the median over hours of each hour's MSE).
    """
    pred = np.log10(np.maximum(np.asarray(predicted_cdm2, np.float64), LOG_FLOOR_CDM2))
    true = np.log10(np.maximum(np.asarray(truth_cdm2, np.float64), LOG_FLOOR_CDM2))
    weight = np.broadcast_to(np.asarray(solid_angle_sr, np.float64), pred.shape[-2:])
    if valid is not None:
        weight = weight * np.asarray(valid, dtype=np.float64)
    sq = (pred - true) ** 2
    per_hour = (sq * weight).sum(axis=(-2, -1)) / weight.sum()
    return {
        "log10_mse": float(per_hour.mean()),
        "log10_rer": float(np.sqrt((sq * weight).sum() / max((true**2 * weight).sum(), 1e-30))),
        "log10_mse_median_hour": float(np.median(per_hour)),
    }
