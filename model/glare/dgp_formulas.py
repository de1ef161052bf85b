"""The formulas of the Daylight Glare Probability (Wienold & Christoffersen 2006, evalglare 3.06).

The position index (Guth above, Iwata-Kikuchi below the line of sight), the
DGP formula with evalglare's constants, the low-light correction, the classes
and the task luminance.  See :mod:`ndfield.model.glare.dgp` for the method and
its references.
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

if TYPE_CHECKING:
    from ndfield.model.glare.fisheye_geometry import FisheyeGeometry


__all__ = [
    "GlareOptions",
    "DGP_CLASS_LIMITS",
    "position_index_guth_iwata",
    "dgp_formula_wienold2006",
    "low_light_factor_wienold2006",
    "dgp_class",
    "task_luminance",
]

#: Upper DGP limits of the classes imperceptible, perceptible, disturbing.
DGP_CLASS_LIMITS: tuple[float, float, float] = (0.35, 0.40, 0.45)
_CLASS_NAMES = ("imperceptible", "perceptible", "disturbing", "intolerable")

# evalglare's constants (a1..a5, c1..c3 in its source).
_C1_PER_LUX = 5.87e-5
_C2 = 0.092
_C3 = 0.159
_EV_EXPONENT = 1.87
_POSINDEX_MAX = 16.0


def position_index_guth_iwata(
    dirs: ArrayLike, vup: ArrayLike = (0.0, 1.0, 0.0)
) -> NDArray[np.float64]:
    """Position index of directions, Guth above / Iwata-Kikuchi below the line of sight.

    Parameters
    ----------
    dirs : array_like, shape (..., 3)
        Unit directions in the view frame (z = line of sight).
    vup : array_like, shape (3,)
        View up vector in the same frame.

    Returns
    -------
    ndarray, shape (...)
        Position index P (dimensionless, 1 on the line of sight, capped at 16),
        evaluated with evalglare's angle conventions: σ the angle from the
        view direction, τ the angle between ``vup`` and the direction's
        projection on the image plane.

    Examples
    --------
    >>> round(float(position_index_guth_iwata([0.0, 0.0, 1.0])), 4)
    1.0
    """
    d = np.asarray(dirs, dtype=np.float64)
    up = np.asarray(vup, dtype=np.float64)
    up = up / np.linalg.norm(up)
    vdir = np.array([0.0, 0.0, 1.0])
    cos_s = np.clip(d[..., 2], -1.0, 1.0)
    sigma_rad = np.arccos(cos_s)
    with np.errstate(divide="ignore", invalid="ignore"):
        hv = d / cos_s[..., None] - vdir
        hn = np.linalg.norm(hv, axis=-1, keepdims=True)
        hv = np.where(hn > 0, hv / np.where(hn > 0, hn, 1.0), 0.0)
    tau_rad = np.arccos(np.clip(hv @ up, -1.0, 1.0))
    # evalglare's vertical angle: vv = vdir x (vdir x vup); phi < 0 is below.
    hvec = np.cross(vdir, up)
    vv = np.cross(vdir, hvec)
    phi = np.arccos(np.clip(d @ vv, -1.0, 1.0)) - np.pi / 2
    sigma = np.degrees(sigma_rad)
    tau = np.degrees(tau_rad)
    guth = np.exp(
        (35.2 - 0.31889 * tau - 1.22 * np.exp(-2.0 * tau / 9.0)) / 1000.0 * sigma
        + (21.0 + 0.26667 * tau - 0.002963 * tau * tau) / 100000.0 * sigma * sigma
    )
    with np.errstate(invalid="ignore", over="ignore"):
        beta = np.degrees(
            np.arctan(np.tan(sigma_rad) * np.sqrt(1.0 + 0.3225 * np.cos(tau_rad) ** 2))
        )
    iwata = np.exp(6.49 / 1000.0 * beta + 21.0 / 100000.0 * beta * beta)
    p = np.where(phi < 0, iwata, guth)
    p = np.where(np.isfinite(p), p, _POSINDEX_MAX)
    return np.minimum(p, _POSINDEX_MAX)


def dgp_formula_wienold2006(ev_lux: ArrayLike, glare_sum: ArrayLike = 0.0) -> NDArray[np.float64]:
    """DGP from Ev [lux] and Σ L_s² ω_s / P² [cd²/m⁴·sr], with evalglare's constants.

    ``DGP = 5.87e-5 Ev + 0.092 log10(1 + glare_sum / Ev^1.87) + 0.159``, capped at 1;
    the second term is dropped where ``glare_sum`` is 0 (no sources).

    >>> round(float(dgp_formula_wienold2006(1000.0)), 4)
    0.2177
    """
    ev = np.asarray(ev_lux, dtype=np.float64)
    gs = np.asarray(glare_sum, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        term = np.where(
            gs > 0, _C2 * np.log10(1.0 + gs / np.power(np.maximum(ev, 1e-300), _EV_EXPONENT)), 0.0
        )
    return np.minimum(_C1_PER_LUX * ev + term + _C3, 1.0)


def low_light_factor_wienold2006(ev_lux: ArrayLike) -> NDArray[np.float64]:
    """evalglare's low-light correction factor (``-C l+``); 1 at Ev ≥ 1000 lux.

    >>> round(float(low_light_factor_wienold2006(328.0)), 4)
    0.9796
    """
    ev = np.asarray(ev_lux, dtype=np.float64)
    z = np.exp(np.minimum(0.024 * ev - 4.0, 50.0))
    return np.where(ev < 1000.0, z / (1.0 + z), 1.0)


def dgp_class(dgp: ArrayLike) -> NDArray[np.str_]:
    """Class names: imperceptible ≤ 0.35 < perceptible ≤ 0.40 < disturbing ≤ 0.45 < intolerable.

    >>> dgp_class([0.30, 0.38, 0.42, 0.50]).tolist()
    ['imperceptible', 'perceptible', 'disturbing', 'intolerable']
    """
    idx = np.searchsorted(np.asarray(DGP_CLASS_LIMITS), np.asarray(dgp, dtype=np.float64), "left")
    return np.asarray(_CLASS_NAMES)[idx]


def task_luminance(
    lum_cdm2: ArrayLike, geometry: FisheyeGeometry, row: int, col: int, half_angle_deg: float
) -> NDArray[np.float64]:
    """ω-weighted mean luminance [cd/m²] within ``half_angle_deg`` of pixel (row, col).

    evalglare's ``-t x y r`` averages the pixels whose doubled angular distance
    from the task pixel is ≤ r, i.e. ``half_angle_deg = degrees(r) / 2``
    (evalglare's y counts from the bottom row: ``row = S - 1 - y``).
    """
    lum = np.asarray(lum_cdm2, dtype=np.float64)
    d0 = geometry.dirs[row, col]
    near = (geometry.flat_dirs @ d0) >= math.cos(math.radians(half_angle_deg))
    w = np.where(near, geometry.omega_sr.reshape(-1), 0.0)
    if w.sum() <= 0:
        raise ValueError(f"task area around pixel ({row}, {col}) holds no pixels")
    flat = lum.reshape(lum.shape[:-2] + (-1,))
    return flat @ w / w.sum()


@dataclasses.dataclass(frozen=True)
class GlareOptions:
    """evalglare's options of a DGP evaluation (its defaults).

    Attributes
    ----------
    threshold_cdm2 : float
        Fixed glare-source threshold [cd/m²] (evalglare ``-b x`` with x > 100).
    threshold_factor : float, optional
        If given, the threshold is this factor times the task luminance or,
        without a task, times the view's mean luminance (``-b x`` with x ≤ 100;
        ``-t`` alone means a factor of 5).
    search_radius_rad : float
        evalglare's ``-r`` [rad]; pixels within half of it join one source.
    peak_extraction : bool
        Extract pixels ≥ ``peak_limit_cdm2`` as separate sources (``-y``/``-x``).
    peak_limit_cdm2 : float
        Peak limit [cd/m²] (``-Y``).
    low_light : bool
        Apply the low-light correction (``-C l+``).
    """

    threshold_cdm2: float = 2000.0
    threshold_factor: float | None = None
    search_radius_rad: float = 0.2
    peak_extraction: bool = True
    peak_limit_cdm2: float = 50000.0
    low_light: bool = False

    def thresholds(
        self, av_lum_cdm2: NDArray[np.float64], task_lum_cdm2: NDArray[np.float64] | None
    ) -> NDArray[np.float64]:
        """Glare-source threshold of each view [cd/m²] from its mean (or task) luminance."""
        if self.threshold_factor is None:
            return np.full(len(av_lum_cdm2), float(self.threshold_cdm2))
        base = av_lum_cdm2 if task_lum_cdm2 is None else task_lum_cdm2
        return float(self.threshold_factor) * np.asarray(base, dtype=np.float64)

    def extracts_peaks(self, geometry: FisheyeGeometry) -> bool:
        """Whether peaks are extracted: on, and the search radius at least a pixel."""
        return self.peak_extraction and geometry.search_pixels * self.search_radius_rad >= 1.0

    @property
    def cos_link(self) -> float:
        """Cosine of half the search radius: pixels closer than that join one source."""
        return math.cos(self.search_radius_rad / 2.0)
