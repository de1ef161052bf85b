"""Fixed-range feature scaling and the luminance transform of the network.

Every feature is scaled to [0, 1] over a *fixed physical range*, never the
training set's own range: a month of captures does not span the year, and the
year must be scaled the same way (Liu 2019, §5.3).

Luminance (the target and the ``avg``, ``sunpatch`` and ``skymap`` inputs)::

    x = (log10(L) - log10(L_floor)) / (log10(L_max) - log10(L_floor))   for L > L_floor
    x = 0                                                                for L <= L_floor
    y = x ** (1 / gamma)

with ``L_floor = 1e-3`` cd/m² (darker is black to any glare or daylight
metric; zero luminance maps to 0 and back to exactly 0) and
``L_max = 1.6e9`` cd/m² (the solar disc, Karandikar 1955).  Liu hand-picked
gamma = 1.5 for one room and suggested choosing it automatically;
:func:`choose_gamma` picks the gamma that puts the mean of the transformed
training luminance at 0.5, and the model file records it.  (The
dissertation's printed normalisation ``(x - x_max)/(x_max - x_min)`` is a typo
for ``x - x_min``.)

References
----------
Liu, Y. (2019). Computing long-term daylighting simulations from high dynamic
range imagery using deep neural networks. PhD dissertation, University of
Washington.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "LUMINANCE_FLOOR_CDM2",
    "LUMINANCE_MAX_CDM2",
    "FeatureRanges",
    "LuminanceTransform",
    "choose_gamma",
]

LUMINANCE_FLOOR_CDM2 = 1e-3
LUMINANCE_MAX_CDM2 = 1.6e9


@dataclasses.dataclass(frozen=True)
class LuminanceTransform:
    """log10, fixed-range normalisation and gamma for luminance [cd/m²]."""

    gamma: float = 1.5
    floor_cdm2: float = LUMINANCE_FLOOR_CDM2
    max_cdm2: float = LUMINANCE_MAX_CDM2

    def forward(self, lum_cdm2: ArrayLike) -> NDArray[np.float32]:
        """Luminance [cd/m²] -> network units in [0, 1].

        >>> t = LuminanceTransform(gamma=1.0)
        >>> t.forward([0.0, 1e-3, 1.6e9]).tolist()
        [0.0, 0.0, 1.0]
        """
        lum = np.asarray(lum_cdm2, dtype=np.float64)
        lo, hi = np.log10(self.floor_cdm2), np.log10(self.max_cdm2)
        safe = np.maximum(np.nan_to_num(lum, nan=0.0, posinf=self.max_cdm2), self.floor_cdm2)
        x = np.clip((np.log10(safe) - lo) / (hi - lo), 0.0, 1.0)
        return np.power(x, 1.0 / self.gamma).astype(np.float32)

    def inverse(self, y: ArrayLike) -> NDArray[np.float32]:
        """Network units -> luminance [cd/m²]; values <= 0 give exactly 0.

        >>> t = LuminanceTransform(gamma=2.0)
        >>> round(float(t.inverse(t.forward([1234.5]))[0]), 1)
        1234.5
        """
        y64 = np.clip(np.asarray(y, dtype=np.float64), 0.0, 1.0)
        lo, hi = np.log10(self.floor_cdm2), np.log10(self.max_cdm2)
        x = np.power(y64, self.gamma)
        lum = np.power(10.0, lo + x * (hi - lo))
        return np.where(y64 > 0.0, lum, 0.0).astype(np.float32)


def choose_gamma(
    lum_cdm2: ArrayLike,
    weights: ArrayLike | None = None,
    *,
    target_mean: float = 0.5,
    bounds: tuple[float, float] = (0.2, 20.0),
) -> float:
    """The gamma whose transformed (weighted) mean luminance is ``target_mean``.

    The mean of ``x ** (1/gamma)`` grows monotonically with gamma, so a
    bisection in log(gamma) finds it.  Returns a bound when the target cannot
    be reached (e.g. an all-black training set).

    >>> lum = np.array([1e-2, 1.0, 100.0, 1e4])
    >>> g = choose_gamma(lum)
    >>> round(float(LuminanceTransform(gamma=g).forward(lum).mean()), 3)
    0.5
    """
    base = LuminanceTransform(gamma=1.0).forward(lum_cdm2).astype(np.float64).ravel()
    w = np.ones_like(base) if weights is None else np.asarray(weights, np.float64).ravel()
    if w.shape != base.shape:
        raise ValueError(f"weights shape {w.shape} does not match luminance {base.shape}")
    total = w.sum()
    if total <= 0:
        raise ValueError("weights sum to zero")

    def mean_at(gamma: float) -> float:
        return float((np.power(base, 1.0 / gamma) * w).sum() / total)

    lo, hi = np.log(bounds[0]), np.log(bounds[1])
    if mean_at(bounds[1]) <= target_mean:
        return bounds[1]
    if mean_at(bounds[0]) >= target_mean:
        return bounds[0]
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if mean_at(float(np.exp(mid))) < target_mean:
            lo = mid
        else:
            hi = mid
    return float(np.exp(0.5 * (lo + hi)))


@dataclasses.dataclass(frozen=True)
class FeatureRanges:
    """Fixed physical ranges of the non-luminance features.

    Attributes
    ----------
    altitude_deg : (min, max)
        Sun altitude [deg]; below-horizon hours are never predicted.
    azimuth_deg : (min, max)
        Sun azimuth [deg east of north].
    dni_wm2, dhi_wm2 : (min, max)
        Direct-normal and diffuse-horizontal irradiance [W/m²]; 1367 W/m² is
        the solar constant, 700 W/m² above any measured diffuse irradiance.
    window_lux : (min, max)
        Illuminance passed by the windows [lux], scaled on a log10 axis
        (the brightest sky plus sun gives about 1.3e5 lux).
    """

    altitude_deg: tuple[float, float] = (0.0, 90.0)
    azimuth_deg: tuple[float, float] = (0.0, 360.0)
    dni_wm2: tuple[float, float] = (0.0, 1367.0)
    dhi_wm2: tuple[float, float] = (0.0, 700.0)
    window_lux: tuple[float, float] = (1.0, 2.0e5)

    @staticmethod
    def scale(values: ArrayLike, bounds: tuple[float, float]) -> NDArray[np.float32]:
        """Scale to [0, 1] over ``bounds`` and clip (values outside are flagged elsewhere)."""
        lo, hi = bounds
        v = np.asarray(values, dtype=np.float64)
        return np.clip((v - lo) / (hi - lo), 0.0, 1.0).astype(np.float32)

    @staticmethod
    def scale_log(values: ArrayLike, bounds: tuple[float, float]) -> NDArray[np.float32]:
        """Scale log10(values) to [0, 1] over log10(bounds); values below the floor give 0."""
        lo, hi = np.log10(bounds[0]), np.log10(bounds[1])
        v = np.log10(np.maximum(np.asarray(values, dtype=np.float64), bounds[0]))
        return np.clip((v - lo) / (hi - lo), 0.0, 1.0).astype(np.float32)
