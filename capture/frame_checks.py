"""Check every frame of a bracket against its neighbours before it is trusted.

A JPEG can decode without a word from the decoder and still be wrong: a few
flipped bits in its entropy-coded data shift the brightness of every block after
them, and a frame from another moment (a cloud, a person walking in) shows another
scene.  Merged with the rest, such a frame spoils the capture, and, in the first
bracket of a camera, the response recovered from it.  Every frame is therefore
compared with its neighbours on small linearised thumbnails:

1. Each frame is sampled at about :data:`THUMBNAIL_PX` points on its long side,
   each the mean of a small block of linearised pixels (8-bit codes through a 2.2
   gamma, :func:`gamma_lut`; raw data as it is), which averages sensor and JPEG
   noise down.
2. For each pair of frames up to two steps apart in exposure, the log values of
   the pixels well exposed in both follow one increasing curve, whatever the
   camera response (for a right response it is the exposure ratio; the check
   needs no response, so a response recovered from a bad frame cannot hide it).
   The *disagreement* of the pair is the fraction of those pixels further than
   :data:`RATIO_TOLERANCE` from the curve (the medians of quantile bins).
3. A frame's disagreement is the smallest of its pairs': a frame is only as
   suspect as its best agreement with a neighbour, so a good frame beside a bad
   one is not blamed.  A frame whose disagreement exceeds both
   :data:`MAX_DISAGREEMENT` and :data:`OUTLIER_FACTOR` times the bracket's
   typical pair disagreement, over at least :data:`MIN_DISAGREEING_PIXELS`
   pixels, is left out, with its file and figures named.  The
   relative test keeps phone brackets, whose frames all disagree (local tone
   mapping), from losing every frame: :func:`consistency` reports those.

:func:`consistency` gives a capture's self-consistency figure: where two or more
frames are well exposed, how far each frame's radiance estimate (through the
response and the measured exposures) lies from their mean.

Public objects
--------------
FrameCheck, Thumbnail, thumbnails, check_frames, consistency, Consistency,
THUMBNAIL_PX, RATIO_TOLERANCE, MAX_DISAGREEMENT, OUTLIER_FACTOR
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import cv2
import numpy as np
from numpy.typing import NDArray

__all__ = [
    "FrameCheck",
    "Thumbnail",
    "Consistency",
    "thumbnails",
    "check_frames",
    "consistency",
    "gamma_lut",
    "THUMBNAIL_PX",
    "RATIO_TOLERANCE",
    "MAX_DISAGREEMENT",
    "OUTLIER_FACTOR",
    "MIN_DISAGREEING_PIXELS",
]

#: Long side of the thumbnails the frames are compared on [px].
THUMBNAIL_PX = 160
#: Largest |ln| of a pixel's ratio to the pair's median ratio that counts as agreeing [-]:
#: ln 1.25, a quarter of the value (noise on area-averaged thumbnails is a few per cent).
RATIO_TOLERANCE = math.log(1.25)
_TOLERANCE_FACTOR = math.exp(RATIO_TOLERANCE)
#: Fraction of disagreeing pixels above which a frame may be an outlier [-].
MAX_DISAGREEMENT = 0.01
#: How many times the bracket's typical pair disagreement an outlier exceeds [-].
OUTLIER_FACTOR = 4.0
#: Side of the block of pixels averaged into one thumbnail pixel [px].
_BLOCK_PX = 2
#: Quantile bins of the curve between two frames' values (see ``_pair``).
_CURVE_BINS = 24
#: Fewest pixels well exposed in both frames for a pair to be compared.
_MIN_PAIR_PIXELS = 64
#: Fewest disagreeing thumbnail pixel channels that can make a frame an outlier: a
#: corrupt block or another scene moves many; a handful next to the sun disc (JPEG
#: ringing at its edge in the one frame that exposes it) is not a reason to lose the
#: only frame that measures the sun.
MIN_DISAGREEING_PIXELS = 24
#: Well-exposed range of 8-bit codes and of linear values (as the merge's exposure
#: measurement: 10 % of the range in from black and saturation).
_WELL_EXPOSED = {"uint8": (28.6, 225.4), "linear": (0.016, 0.882)}


@dataclasses.dataclass
class Thumbnail:
    """A frame reduced for comparison.

    Attributes
    ----------
    linear : ndarray (h, w, 3) float32
        Area-averaged linear value [relative sensor exposure].
    good : ndarray (h, w, 3) bool
        Every pixel under the thumbnail pixel was well exposed.
    """

    linear: NDArray[np.float32]
    good: NDArray[np.bool_]


@dataclasses.dataclass
class FrameCheck:
    """The outcome of :func:`check_frames` (indices into the frames as given).

    Attributes
    ----------
    keep : list of int
        Frames that agree with their neighbours.
    dropped : dict of int to str
        Frames left out, with the reason.
    disagreement : list of float
        Each frame's disagreement (NaN where no neighbour could be compared) [-].
    typical : float
        Median disagreement of the bracket's pairs [-].
    """

    keep: list[int]
    dropped: dict[int, str]
    disagreement: list[float]
    typical: float


@dataclasses.dataclass(frozen=True)
class Consistency:
    """How well the frames of a merged capture agree with each other.

    Attributes
    ----------
    median, p95 : float
        Median and 95th percentile of the relative disagreement of the pixels where
        two or more frames are well exposed [-] (0.02 = 2 %); NaN if there are none.
    pixels : int
        Thumbnail pixel channels compared.
    """

    median: float
    p95: float
    pixels: int

    def text(self) -> str:
        """``"median 1.9 % p95 5.7 % (4096 px)"``."""
        if self.pixels == 0:
            return "not measured (no pixel well exposed in two frames)"
        return f"median {100 * self.median:.1f} % p95 {100 * self.p95:.1f} % ({self.pixels} px)"


def gamma_lut(gamma: float = 2.2) -> NDArray[np.float32]:
    """``(code / 255) ** gamma`` per channel, (3, 256) float32: a response before one is known.

    >>> gamma_lut()[:, 255].tolist()
    [1.0, 1.0, 1.0]
    """
    codes = (np.arange(256, dtype=np.float64) / 255.0) ** gamma
    return np.repeat(codes[None], 3, axis=0).astype(np.float32)


def _factor(shape: tuple[int, ...], size_px: int) -> int:
    return max(1, math.ceil(max(shape[0], shape[1]) / size_px))


def _thumbnail(frame: NDArray, lut: NDArray[np.float32] | None, size_px: int) -> Thumbnail:
    """Mean of a small block of pixels at every ``factor``-th row and column.

    Only ``block² / factor²`` of the frame is read (a 24 MP frame costs about a
    millisecond), and the block mean still averages sensor and JPEG noise down.
    """
    factor = _factor(frame.shape, size_px)
    block = min(factor, _BLOCK_PX)
    kind = "uint8" if frame.dtype == np.uint8 else "linear"
    low, high = _WELL_EXPOSED[kind]
    h = (frame.shape[0] - block) // factor + 1
    w = (frame.shape[1] - block) // factor + 1
    total = np.zeros((h, w, 3), np.float32)
    good = np.ones((h, w, 3), bool)
    table = None
    if frame.dtype == np.uint8:
        table = np.ascontiguousarray(np.asarray(lut, dtype=np.float32).T[None])  # (1, 256, 3)
    for dy in range(block):
        for dx in range(block):
            part = frame[dy : dy + factor * h : factor, dx : dx + factor * w : factor]
            value, ok = _linear_and_good(part, table, low, high)
            total += value
            good &= ok
    total *= np.float32(1.0 / (block * block))
    return Thumbnail(total, good)


def _linear_and_good(
    part: NDArray, table: NDArray[np.float32] | None, low: float, high: float
) -> tuple[NDArray[np.float32], NDArray[np.bool_]]:
    """Linear values of sampled pixels and whether each is well exposed."""
    if table is not None:
        part = np.ascontiguousarray(part)
        return cv2.LUT(part, table), (part > low) & (part < high)
    if part.dtype == np.uint16:
        value = part.astype(np.float32) * np.float32(1.0 / 65535.0)
    else:
        value = np.nan_to_num(part.astype(np.float32), nan=0.0, posinf=2.0, neginf=0.0)
    return value, (value > low) & (value < high)


def thumbnails(
    frames: Sequence[NDArray],
    lut: NDArray[np.float32] | None,
    size_px: int = THUMBNAIL_PX,
) -> list[Thumbnail]:
    """Linearised, area-averaged thumbnails of the frames of a bracket.

    Parameters
    ----------
    frames : sequence of ndarray (H, W, 3)
        uint8 codes (through ``lut``), uint16 (value / 65535) or float linear values.
    lut : ndarray (3, 256) float32 or None
        ``exp(g(z))`` of the camera response for uint8 frames (:func:`gamma_lut`
        before one is known); None for linear frames.
    size_px : int
        Largest thumbnail side [px].

    Returns
    -------
    list of Thumbnail
    """
    return [_thumbnail(np.asarray(f), lut, size_px) for f in frames]


def _pair(a: Thumbnail, b: Thumbnail) -> tuple[float, int]:
    """(disagreement, disagreeing pixels) of two thumbnails: see the module docstring.

    ``a`` is the shorter exposure.  Per channel, the log values of ``b`` against those
    of ``a`` (pixels well exposed in both) follow one increasing curve, whatever the
    camera response: the curve is taken as the medians of :data:`_CURVE_BINS`
    quantile bins, interpolated, and a pixel disagrees when it lies more than
    :data:`RATIO_TOLERANCE` off it.  A pixel well exposed in ``a`` but darker in the
    longer ``b`` (a block lost to zeros or grey) disagrees too.
    """
    disagree, count = 0, 0
    for c in range(3):
        va, vb = a.linear[..., c], b.linear[..., c]
        good = a.good[..., c] & b.good[..., c] & (va > 0) & (vb > 0)
        # darker in the longer exposure than in the shorter: blocks lost (zeroed, grey)
        darker = a.good[..., c] & ~b.good[..., c] & (vb * np.float32(_TOLERANCE_FACTOR) < va)
        n, lost = int(np.count_nonzero(good)), int(np.count_nonzero(darker))
        disagree += lost
        count += lost
        if n >= _MIN_PAIR_PIXELS // 3:
            x, y = np.log(va[good]), np.log(vb[good])
            disagree += int(np.count_nonzero(np.abs(y - _curve(x, y)) > RATIO_TOLERANCE))
            count += n
    if count < _MIN_PAIR_PIXELS:
        return math.nan, 0
    return disagree / count, disagree


def _curve(x: NDArray[np.float32], y: NDArray[np.float32]) -> NDArray[np.float64]:
    """The increasing curve through the medians of ``y`` in quantile bins of ``x``, at ``x``.

    The bins hold equal counts of the values sorted by ``x`` (the few left over, half
    at each end, only extend the curve flat).
    """
    bins = min(_CURVE_BINS, max(1, x.size // 8))
    size = x.size // bins
    start = (x.size - bins * size) // 2
    order = np.argsort(x, kind="stable")[start : start + bins * size].reshape(bins, size)
    centres = np.median(x[order], axis=1)
    levels = np.maximum.accumulate(np.median(y[order], axis=1))
    return np.interp(x, centres, levels)


def check_frames(
    thumbs: Sequence[Thumbnail],
    exposures: Sequence[float],
    names: Sequence[str],
) -> FrameCheck:
    """Find the frames of a bracket that disagree with their neighbours.

    Parameters
    ----------
    thumbs : sequence of Thumbnail
        From :func:`thumbnails`, any order.
    exposures : sequence of float
        Relative exposure of each frame [s]; orders the frames.
    names : sequence of str
        File names for the reasons.

    Returns
    -------
    FrameCheck
    """
    n = len(thumbs)
    order = list(np.argsort(np.asarray(exposures, dtype=np.float64), kind="stable"))
    pairs: dict[tuple[int, int], float] = {}
    counts: dict[tuple[int, int], int] = {}
    for pos in range(n):
        for step in (1, 2):
            if pos + step < n:
                i, j = int(order[pos]), int(order[pos + step])
                value, count = _pair(thumbs[i], thumbs[j])
                if not math.isnan(value):
                    pairs[(i, j)], counts[(i, j)] = value, count
    typical = float(np.median(list(pairs.values()))) if pairs else math.nan
    best = [min((p for p in pairs if k in p), key=pairs.get, default=None) for k in range(n)]
    disagreement = [math.nan if p is None else pairs[p] for p in best]
    limit = max(MAX_DISAGREEMENT, OUTLIER_FACTOR * (typical if pairs else 0.0))
    dropped: dict[int, str] = {}
    for k, value in enumerate(disagreement):
        if value > limit and counts[best[k]] >= MIN_DISAGREEING_PIXELS:
            dropped[k] = (
                f"frame disagrees with its neighbours in exposure: {100 * value:.0f} % of "
                f"its well-exposed pixels differ by more than {_tolerance_text()} from the "
                f"exposure ratio (the bracket's pairs: {100 * typical:.0f} %); a corrupt "
                "file or another scene (clouds, people, a moved camera); frame left out"
            )
    if len(dropped) * 2 > n:  # most frames disagree: nothing stands out, keep them all
        dropped = {}
    keep = [k for k in range(n) if k not in dropped]
    return FrameCheck(keep=keep, dropped=dropped, disagreement=disagreement, typical=typical)


def _tolerance_text() -> str:
    return f"{100 * (math.exp(RATIO_TOLERANCE) - 1):.0f} %"


def consistency(
    thumbs: Sequence[Thumbnail],
    exposures: Sequence[float],
) -> Consistency:
    """Self-consistency of a merged capture: see :class:`Consistency`.

    Parameters
    ----------
    thumbs : sequence of Thumbnail
        The merged frames' thumbnails (through the response used for the merge).
    exposures : sequence of float
        The relative exposures the merge used (measured) [s], one per thumbnail.

    Returns
    -------
    Consistency
        Per thumbnail pixel and channel, the root-mean-square relative deviation of
        the well-exposed frames' radiance estimates from their mean; the median and
        95th percentile over the pixels with two or more such frames.
    """
    estimates = np.stack([t.linear / np.float32(h) for t, h in zip(thumbs, exposures, strict=True)])
    good = np.stack([t.good for t in thumbs]) & (estimates > 0)
    count = good.sum(axis=0)
    several = count >= 2
    if not several.any():
        return Consistency(math.nan, math.nan, 0)
    weights = good.astype(np.float32)
    mean = (estimates * weights).sum(axis=0)[several] / count[several]
    squares = (((estimates[:, several] / mean) - 1.0) ** 2 * weights[:, several]).sum(axis=0)
    spread = np.sqrt(squares / count[several])
    return Consistency(
        median=float(np.median(spread)),
        p95=float(np.percentile(spread, 95)),
        pixels=int(several.sum()),
    )
