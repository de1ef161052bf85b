"""RAMMG multi-level spatial contrast (Rizzi, Algeri, Medeghini, Marini 2004).

Definition (for a grey image, at each pyramid level):

1. every pixel's weighted mean absolute difference to its 8 neighbours, edge
   neighbours weighing 1 and diagonal ones 1/√2 (the weights sum to 4 + 2√2,
   which normalises them);
2. the mean of that over the level;
3. the next level is the 2×2 box mean of the previous one (an odd last row or
   column is dropped), until ``levels`` levels or a side below 2 px;
4. RAMMG is the mean over the levels.

Choices where the literature is open (documented, and parameters):

* **Input scale.**  Rizzi et al. work on 8-bit grey levels; Rockcastle et al.
  (2016) and Liu (2019) apply RAMMG to luminance maps without stating the
  transform.  Raw luminance makes the value scale with brightness and lets
  one sunlit pixel dominate; the default here is ``scale="log10"``
  (log10 of luminance floored at ``floor_cdm2``), so the value is invariant
  to exposure and reads as "decades of luminance".  ``scale="luminance"``
  uses cd/m² directly (what Accelerad's ``calcRAMMG`` does).
* **Borders and masks.**  A pixel's weights are renormalised over the
  neighbours that exist and are valid (Accelerad instead skips border pixels
  but divides by W·H).  ``valid`` masks fisheye circles; coarser levels
  average the valid children, and a coarse pixel is valid when any child is.
  ``wrap_columns=True`` joins the first and last columns of an
  equirectangular panorama.
* **Liu's normalisation.**  The dissertation's equation divides by 8·m_l on
  top of the 4 + 2√2 weight normalisation; that only rescales by 1/8 and is
  not applied here.

References
----------
.. [1] A. Rizzi, T. Algeri, G. Medeghini, D. Marini, "A proposal for contrast
   measure in digital images", CGIV 2004, 187-192.
.. [2] S. Rockcastle, M. L. Ámundadóttir, M. Andersen, "Contrast measures for
   predicting perceptual effects of daylight in architectural renderings",
   Lighting Research & Technology 49 (2017) 882-903,
   doi:10.1177/1477153516644292.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["rammg_rizzi2004", "level_contrast_rizzi2004"]

_DIAG = 1.0 / math.sqrt(2.0)
_OFFSETS = (
    (-1, -1, _DIAG),
    (-1, 0, 1.0),
    (-1, 1, _DIAG),
    (0, -1, 1.0),
    (0, 1, 1.0),
    (1, -1, _DIAG),
    (1, 0, 1.0),
    (1, 1, _DIAG),
)


def _shift(a: NDArray, dr: int, dc: int, wrap_columns: bool, fill) -> NDArray:
    """``out[..., r, c] = a[..., r + dr, c + dc]``; outside the image -> ``fill``."""
    out = np.full_like(a, fill)
    h, w = a.shape[-2:]
    rs_dst = slice(max(0, -dr), h - max(0, dr))
    rs_src = slice(max(0, dr), h - max(0, -dr))
    if wrap_columns:
        rolled = np.roll(a, -dc, axis=-1)
        out[..., rs_dst, :] = rolled[..., rs_src, :]
    else:
        cs_dst = slice(max(0, -dc), w - max(0, dc))
        cs_src = slice(max(0, dc), w - max(0, -dc))
        out[..., rs_dst, cs_dst] = a[..., rs_src, cs_src]
    return out


def level_contrast_rizzi2004(
    grey: ArrayLike, valid: ArrayLike | None = None, wrap_columns: bool = False
) -> NDArray[np.float64]:
    """Mean weighted 8-neighbour contrast of one level, per image.

    Parameters
    ----------
    grey : array_like, shape (..., H, W)
        Grey values (already transformed, e.g. log10 luminance).
    valid : array_like of bool, shape (..., H, W), optional
        Pixels that take part; default all.
    wrap_columns : bool
        Treat the first and last columns as neighbours (panoramas).

    Returns
    -------
    ndarray, shape (...)
        Mean over valid pixels of Σ w |g − g_j| / Σ w over valid neighbours j.

    Examples
    --------
    >>> float(level_contrast_rizzi2004(np.ones((4, 4))))
    0.0
    """
    g = np.asarray(grey, dtype=np.float64)
    v = np.ones(g.shape, dtype=bool) if valid is None else np.broadcast_to(valid, g.shape)
    num = np.zeros_like(g)
    den = np.zeros_like(g)
    for dr, dc, weight in _OFFSETS:
        gn = _shift(g, dr, dc, wrap_columns, 0.0)
        vn = _shift(v, dr, dc, wrap_columns, False) & v
        num += np.where(vn, weight * np.abs(g - gn), 0.0)
        den += np.where(vn, weight, 0.0)
    per_pixel = np.where(den > 0, num / np.where(den > 0, den, 1.0), 0.0)
    counted = v & (den > 0)
    n = counted.sum(axis=(-2, -1))
    total = np.where(counted, per_pixel, 0.0).sum(axis=(-2, -1))
    return np.where(n > 0, total / np.maximum(n, 1), 0.0)


def _downsample(g: NDArray, v: NDArray) -> tuple[NDArray, NDArray]:
    h, w = g.shape[-2:]
    h2, w2 = h // 2, w // 2
    gc = g[..., : 2 * h2, : 2 * w2]
    vc = v[..., : 2 * h2, : 2 * w2].astype(np.float64)
    shape = g.shape[:-2] + (h2, 2, w2, 2)
    wsum = vc.reshape(shape).sum(axis=(-3, -1))
    gsum = (gc * vc).reshape(shape).sum(axis=(-3, -1))
    return np.where(wsum > 0, gsum / np.maximum(wsum, 1e-300), 0.0), wsum > 0


def rammg_rizzi2004(
    lum_cdm2: ArrayLike,
    levels: int = 5,
    *,
    scale: Literal["log10", "luminance"] = "log10",
    floor_cdm2: float = 1e-2,
    valid: ArrayLike | None = None,
    wrap_columns: bool = False,
) -> NDArray[np.float64] | float:
    """RAMMG contrast of luminance images (Rizzi et al. 2004).

    Parameters
    ----------
    lum_cdm2 : array_like, shape (H, W) or (N, H, W)
        Luminance [cd/m²] of panoramas or fisheye views.
    levels : int
        Pyramid levels (5 by default, as used for 460×230 panoramas); fewer
        are used when a side would drop below 2 px.
    scale : {"log10", "luminance"}
        Contrast of log10 luminance [decades] (default) or of luminance [cd/m²].
    floor_cdm2 : float
        Luminance floor before the logarithm [cd/m²].
    valid : array_like of bool, shape (H, W) or (N, H, W), optional
        Pixels that take part (e.g. the fisheye circle).
    wrap_columns : bool
        Join the first and last columns (equirectangular panoramas).

    Returns
    -------
    float or ndarray, shape (N,)
        RAMMG in decades (``log10``) or cd/m² (``luminance``).

    Examples
    --------
    >>> rammg_rizzi2004(np.full((32, 64), 100.0))
    0.0
    """
    lum = np.asarray(lum_cdm2, dtype=np.float64)
    single = lum.ndim == 2
    if lum.ndim not in (2, 3):
        raise ValueError(f"expected (H, W) or (N, H, W) luminance, got shape {lum.shape}")
    if levels < 1:
        raise ValueError(f"levels must be at least 1, got {levels}")
    if not np.all(np.isfinite(lum)):
        raise ValueError("luminance holds NaN or infinite values")
    if scale == "log10":
        g = np.log10(np.maximum(lum, floor_cdm2))
    elif scale == "luminance":
        g = lum
    else:
        raise ValueError(f"scale must be 'log10' or 'luminance', got {scale!r}")
    v = np.ones(g.shape, dtype=bool) if valid is None else np.broadcast_to(valid, g.shape)
    if not v.any():
        raise ValueError("no valid pixels")
    results = []
    for level in range(levels):
        if level > 0:
            if min(g.shape[-2:]) < 4:
                break
            g, v = _downsample(g, v)
        results.append(level_contrast_rizzi2004(g, v, wrap_columns))
    out = np.mean(results, axis=0)
    return float(out) if single else out
