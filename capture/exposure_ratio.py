"""Measure the actual exposure of each bracket frame from the pixels themselves.

EXIF exposure values are nominal (a camera's "1/125" is 2⁻⁷ s, f/11 is
really f/11.31...), and some JPEG pipelines re-expose or tone-map each frame.
As Photosphere/hdrgen does, each frame's exposure is measured relative to its
neighbour in the sorted bracket from the pixels that are well exposed in both:
the robust median of the ratio of their linearised values.  The chain of
ratios is anchored so that the median frame keeps its nominal exposure, so a
single frame that was re-exposed shows up as one outlier instead of shifting
every other frame.

* :func:`measure_exposures` - measured relative exposures and warnings.
* :class:`ExposureEstimate` - its result.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np
from numpy.typing import NDArray

__all__ = ["ExposureEstimate", "measure_exposures", "linearise"]


@dataclass
class ExposureEstimate:
    """Nominal and measured relative exposures of a bracket (sorted shortest first).

    Attributes
    ----------
    nominal : ndarray (n,)
        Exposures as given (EXIF) [s, ISO-100 and f/1 equivalent].
    measured : ndarray (n,)
        Exposures measured from the pixels, same units.
    pixels : ndarray (n - 1,) of int
        Pixels used for each adjacent-pair ratio (0 where the nominal ratio was kept).
    warnings : list of str
        One line per frame whose measured exposure differs from nominal by more
        than the threshold, or per pair that could not be measured.
    """

    nominal: NDArray[np.float64]
    measured: NDArray[np.float64]
    pixels: NDArray[np.int64]
    warnings: list[str] = field(default_factory=list)


def linearise(
    frame: NDArray, lut: NDArray[np.float32] | None, rows: slice | None = None
) -> NDArray[np.float32]:
    """Relative sensor exposure of a frame: ``lut[c][z]`` for uint8, ``value`` otherwise.

    Parameters
    ----------
    frame : ndarray (H, W, 3)
        uint8 codes (with ``lut``), uint16 (read as value / 65535) or float in [0, 1].
    lut : ndarray (3, 256) float32 or None
        ``exp(g(z))`` from a :class:`~ndfield.capture.debevec1997.CameraResponse`.
    rows : slice, optional
        Rows to convert.
    """
    part = frame if rows is None else frame[rows]
    if lut is not None:
        table = np.ascontiguousarray(np.asarray(lut, dtype=np.float32).T[None])  # (1, 256, 3)
        flat = np.ascontiguousarray(part).reshape(1, -1, 3)
        return cv2.LUT(flat, table).reshape(part.shape)
    if part.dtype == np.uint16:
        return part.astype(np.float32) * np.float32(1.0 / 65535.0)
    return part.astype(np.float32, copy=False)


def _well_exposed(flat: NDArray, low: float, high: float) -> NDArray[np.bool_]:
    """``low < value < high`` of raw frame values (uint16 read as value / 65535).

    For uint16 the test is made on the integers: the codes whose float32 value
    ``code / 65535`` passes form one interval (the conversion is monotonic), found by
    testing all 65536 codes with the same expression, so the result is identical to
    testing the converted values and costs two integer comparisons per value.
    """
    if flat.dtype != np.uint16:
        return (flat > low) & (flat < high)
    codes = np.arange(65536, dtype=np.uint16).astype(np.float32) / 65535.0
    passing = np.flatnonzero((codes > low) & (codes < high))
    if passing.size == 0:
        return np.zeros(flat.shape, dtype=bool)
    first, last = int(passing[0]), int(passing[-1])
    if last - first + 1 != passing.size:  # not an interval (cannot happen): look up each
        return ((codes > low) & (codes < high))[flat]
    return (flat >= np.uint16(first)) & (flat <= np.uint16(last))


def measure_exposures(
    frames: Sequence[NDArray],
    exposures: Sequence[float],
    *,
    lut: NDArray[np.float32] | None = None,
    low: float,
    high: float,
    threshold: float = 0.03,
    min_pixels: int = 64,
    max_pixels: int = 1 << 17,
    names: Sequence[str] | None = None,
) -> ExposureEstimate:
    """Measure relative exposures from adjacent-frame pixel ratios.

    Parameters
    ----------
    frames : sequence of ndarray (H, W, 3)
        The bracket, sorted by ``exposures`` ascending; uint8 codes (linearised
        through ``lut``), uint16 or float linear values in [0, 1].
    exposures : sequence of float
        Nominal relative exposures ``t · (ISO/100) / N²``, ascending [s].
    lut : ndarray (3, 256) float32, optional
        ``exp(g(z))`` of the camera response for uint8 frames.
    low, high : float
        A pixel is well exposed when its *raw frame value* (8-bit code, or
        linear value in [0, 1]; uint16 / 65535) lies strictly between these.
    threshold : float
        Relative difference from nominal above which a frame is reported [-].
    min_pixels : int
        Fewest pixels well exposed in both frames of a pair for a measurement;
        pairs with fewer keep their nominal ratio (and are reported).
    max_pixels : int
        About this many pixels (an even stride over the image) are examined per pair.
    names : sequence of str, optional
        Frame names for the warnings (file names); default ``frame i``.

    Returns
    -------
    ExposureEstimate
    """
    nominal = np.asarray(exposures, dtype=np.float64)
    n = nominal.size
    names = list(names) if names is not None else [f"frame {i}" for i in range(n)]
    h, w = frames[0].shape[:2]
    n_pix = h * w
    # an evenly strided pixel subset is enough for a median (and cheaper than random picks)
    pick = slice(None, None, max(1, -(-n_pix // max_pixels)))
    flats = [np.ascontiguousarray(np.asarray(f).reshape(-1, 3)[pick]) for f in frames]
    # well exposed in each frame (a pair needs both), tested once per frame
    good_in = [_well_exposed(flat, low, high) for flat in flats]
    # 8-bit codes go through the response table once; linear values are converted only
    # where a pair needs them (the same float32 values as converting the whole subset)
    lin = [linearise(flat[None], lut)[0] if lut is not None else None for flat in flats]
    log_ratio = np.log(nominal[1:] / nominal[:-1])
    pixels = np.zeros(max(n - 1, 0), dtype=np.int64)
    warnings: list[str] = []
    for i in range(n - 1):
        good = good_in[i] & good_in[i + 1]
        count = int(np.count_nonzero(good))
        if count < min_pixels:
            warnings.append(
                f"{names[i]} -> {names[i + 1]}: only {count} pixels well exposed in both; "
                "nominal exposure ratio kept"
            )
            continue
        if lut is not None:
            a, b = lin[i][good], lin[i + 1][good]
        else:
            a, b = linearise(flats[i][good], None), linearise(flats[i + 1][good], None)
        ok = (a > 0) & (b > 0)
        # the median commutes with the (monotonic) log: median of b / a, then one log
        log_ratio[i] = float(np.log(np.median(b[ok] / a[ok])))
        pixels[i] = int(ok.sum())
    log_measured = np.concatenate(([0.0], np.cumsum(log_ratio)))
    offset = np.median(np.log(nominal) - log_measured) if n else 0.0
    measured = np.exp(log_measured + offset)
    rel = measured / nominal - 1.0
    for i in range(n):
        if abs(rel[i]) > threshold:
            warnings.append(
                f"{names[i]}: measured exposure {measured[i]:.6g} differs from EXIF "
                f"{nominal[i]:.6g} by {100 * rel[i]:+.1f} %"
            )
    return ExposureEstimate(nominal, measured, pixels, warnings)
