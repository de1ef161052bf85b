"""Translation alignment of bracket frames (median threshold bitmaps).

Uses OpenCV's ``AlignMTB`` (Ward 2003) to find the integer shift of every
frame relative to a reference frame (the middle of the sorted bracket).  The
bitmaps are exposure invariant, so frames of any exposure can be compared; for
linear (RAW) frames an 8-bit proxy is made by a 1/2.2 gamma first.  A shift
larger than ``max_shift_px`` raises :class:`AlignmentError` instead of
warping silently.  Shifts are applied by :func:`apply_shifts`, which marks
the pixels shifted in from outside the frame as invalid.

* :func:`align_mtb` - shifts (dy, dx) [px] of each frame.
* :func:`apply_shifts` - shifted frames and per-frame validity masks.
* :func:`proxy_8bit` - grey 8-bit proxy of a uint8/uint16/float frame.

References
----------
Ward, G. (2003). Fast, robust image registration for compositing high dynamic
range photographs from hand-held exposures. Journal of Graphics Tools 8(2),
17-30. doi:10.1080/10867651.2003.10487583
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import cv2
import numpy as np
from numpy.typing import NDArray

__all__ = ["AlignmentError", "align_mtb", "apply_shifts", "proxy_8bit"]


class AlignmentError(ValueError):
    """A frame is shifted by more than the allowed limit (or cannot be aligned)."""


def proxy_8bit(frame: NDArray) -> NDArray[np.uint8]:
    """Grey 8-bit proxy (H, W) of a frame for bitmap alignment.

    uint8 frames are averaged over channels; uint16 (value / 65535) and float
    frames (linear, [0, 1]) are averaged and encoded with a 1/2.2 gamma.
    """
    if frame.dtype == np.uint8:
        return cv2.cvtColor(np.ascontiguousarray(frame), cv2.COLOR_RGB2GRAY)
    scale = 1.0 / 65535.0 if frame.dtype == np.uint16 else 1.0
    grey = np.asarray(frame, dtype=np.float32).mean(axis=2) * np.float32(scale)
    grey = np.clip(np.nan_to_num(grey, nan=0.0, posinf=1.0), 0.0, 1.0)
    return np.rint(255.0 * grey ** (1.0 / 2.2)).astype(np.uint8)


def align_mtb(
    frames: Sequence[NDArray],
    *,
    reference: int | None = None,
    max_shift_px: int = 32,
    exclude_range: int = 4,
    names: Sequence[str] | None = None,
) -> NDArray[np.int64]:
    """Integer shift of each frame that aligns it with the reference frame.

    Parameters
    ----------
    frames : sequence of ndarray (H, W, 3)
        The bracket (uint8, uint16 or linear float).
    reference : int, optional
        Index of the reference frame (default: the middle one).
    max_shift_px : int
        Largest allowed shift along either axis [px].
    exclude_range : int
        Grey levels around the median ignored in the bitmaps [8-bit code].
    names : sequence of str, optional
        Frame names for the error message.

    Returns
    -------
    ndarray (n, 2) of int
        ``(dy, dx)`` [px] per frame: ``apply_shifts`` moves frame content by it.

    Raises
    ------
    AlignmentError
        If a frame would need a shift larger than ``max_shift_px``.
    """
    n = len(frames)
    ref = n // 2 if reference is None else reference
    names = list(names) if names is not None else [f"frame {i}" for i in range(n)]
    # Search up to 2^max_bits - 1 px, well past the limit, so larger shifts are seen and refused.
    # Pyramid levels are also limited so the coarsest bitmap keeps >= 16 px per side.
    h, w = np.asarray(frames[0]).shape[:2]
    max_bits = math.ceil(math.log2(4 * (max(max_shift_px, 0) + 1)))
    max_bits = max(1, min(max_bits, int(math.log2(max(min(h, w) // 16, 2)))))
    mtb = cv2.createAlignMTB(max_bits, exclude_range, True)
    proxies = [proxy_8bit(np.asarray(f)) for f in frames]
    shifts = np.zeros((n, 2), dtype=np.int64)
    for i in range(n):
        if i == ref:
            continue
        dx, dy = mtb.calculateShift(proxies[ref], proxies[i])
        shifts[i] = (int(dy), int(dx))
        if max(abs(int(dx)), abs(int(dy))) > max_shift_px:
            raise AlignmentError(
                f"{names[i]}: shifted by ({int(dy)}, {int(dx)}) px relative to "
                f"{names[ref]}, more than the {max_shift_px} px limit"
            )
    return shifts


def apply_shifts(
    frames: Sequence[NDArray], shifts: NDArray[np.int64]
) -> tuple[list[NDArray], list[NDArray[np.bool_]]]:
    """Shift each frame by its integer ``(dy, dx)``; pixels shifted in are invalid.

    Parameters
    ----------
    frames : sequence of ndarray (H, W, 3)
        The bracket.
    shifts : ndarray (n, 2) of int
        ``(dy, dx)`` [px] per frame: output pixel ``(y, x)`` takes input
        ``(y - dy, x - dx)``.

    Returns
    -------
    frames : list of ndarray
        Shifted copies (unshifted frames are returned as they are), same dtype.
    valid : list of ndarray (H, W) bool
        False where the output pixel has no source pixel (filled with 0).
    """
    out, valid = [], []
    for frame, (dy, dx) in zip(frames, np.asarray(shifts), strict=True):
        frame = np.asarray(frame)
        h, w = frame.shape[:2]
        mask = np.ones((h, w), dtype=bool)
        if dy == 0 and dx == 0:
            out.append(frame)
            valid.append(mask)
            continue
        if abs(dy) >= h or abs(dx) >= w:
            raise AlignmentError(f"shift ({dy}, {dx}) px is larger than the {h}x{w} frame")
        shifted = np.zeros_like(frame)
        ys, yd = (slice(0, h - dy), slice(dy, h)) if dy >= 0 else (slice(-dy, h), slice(0, h + dy))
        xs, xd = (slice(0, w - dx), slice(dx, w)) if dx >= 0 else (slice(-dx, w), slice(0, w + dx))
        shifted[yd, xd] = frame[ys, xs]
        mask[:] = False
        mask[yd, xd] = True
        out.append(shifted)
        valid.append(mask)
    return out, valid
