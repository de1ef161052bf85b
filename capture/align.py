"""Translation alignment of bracket frames (median threshold bitmaps).

Finds the shift of every frame relative to a reference frame (the middle of
the bracket in exposure order) with Ward's (2003) median threshold bitmaps,
comparing each frame with its exposure *neighbour* and chaining the shifts.

Why not the bitmaps of each frame on its own (OpenCV ``AlignMTB`` on 8-bit
proxies): a short frame of a daylight bracket is black except for the sky and
the sun, so its median is black, the bitmap below the median is excluded
entirely and every trial shift scores (almost) no error; the search then runs
to its limit (-7 px on a 128 px card whose true shifts are under 2 px).  Here
both frames of a pair are linearised (camera response or raw values), the
ratio of their exposures is measured from the pixels well exposed in both,
and both are clipped to the radiance range *both* expose well and encoded as
log radiance.  The two proxies then show the same picture; each bitmap is
thresholded at the median of its unclipped pixels, errors are counted as a
fraction of the overlap (so shifting content off the frame is not rewarded),
and the pixels dark even in the longest exposure - outside the lens's image
circle, which stays with the camera - are left out.  The integer shift is
refined to sub-pixel precision by Gauss-Newton on the same proxies.

Shift convention: ``(dy, dx)`` [px] moves the frame's content so it lies on the
reference; :func:`apply_shifts` applies the rounded shifts and marks the
pixels shifted in from outside the frame as invalid.  A shift larger than
``max_shift_px`` raises :class:`AlignmentError` instead of warping silently.
OpenCV's ``AlignMTB`` on per-frame 8-bit proxies remains the fallback for a
pair without a common well-exposed range.

* :func:`align_mtb` - whole-pixel shifts (dy, dx) [px] of each frame.
* :func:`measure_shifts` - the same, sub-pixel [px].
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

__all__ = ["AlignmentError", "align_mtb", "measure_shifts", "apply_shifts", "proxy_8bit"]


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
    exposures: Sequence[float] | None = None,
    lut: NDArray | None = None,
) -> NDArray[np.int64]:
    """Integer shift of each frame that aligns it with the reference frame.

    The frames must be in exposure order (shortest first, as
    :func:`~ndfield.capture.merge.merge_bracket` sorts them).  Each frame is
    aligned to its neighbour towards the reference and the pair shifts are
    chained (see :func:`measure_shifts`); the sum is rounded to whole pixels.

    Parameters
    ----------
    frames : sequence of ndarray (H, W, 3)
        The bracket in exposure order (uint8, uint16 or linear float).
    reference : int, optional
        Index of the reference frame (default: the middle one).
    max_shift_px : int
        Largest allowed shift along either axis [px].
    exclude_range : int
        Proxy levels (of 0-255) around the threshold left out of the bitmaps [-].
    names : sequence of str, optional
        Frame names for the error message.
    exposures : sequence of float, optional
        Relative exposures [s]: they name the longest frame (default the last)
        and give the ratio of a pair with too few pixels well exposed in both
        frames to measure it.
    lut : ndarray (3, 256), optional
        Relative exposure of each 8-bit code value per channel (the camera
        response, ``CameraResponse.linear_lut()``); default a 2.2 gamma.

    Returns
    -------
    ndarray (n, 2) of int
        ``(dy, dx)`` [px] per frame: ``apply_shifts`` moves frame content by it.

    Raises
    ------
    AlignmentError
        If a frame would need a shift larger than ``max_shift_px``.
    """
    shifts = measure_shifts(
        frames, reference=reference, max_shift_px=max_shift_px, exclude_range=exclude_range,
        names=names, exposures=exposures, lut=lut,
    )  # fmt: skip
    return np.rint(shifts).astype(np.int64)


def measure_shifts(
    frames: Sequence[NDArray],
    *,
    reference: int | None = None,
    max_shift_px: int = 32,
    exclude_range: int = 4,
    names: Sequence[str] | None = None,
    exposures: Sequence[float] | None = None,
    lut: NDArray | None = None,
    subpixel: bool = True,
) -> NDArray[np.float64]:
    """Sub-pixel shift of each frame that aligns it with the reference frame.

    Frames of different exposure only share the scene where both are well
    exposed, so each frame is compared with its exposure neighbour towards the
    reference.  For a pair, both frames are linearised (``lut`` or the raw
    values), the ratio of their exposures is measured as the median ratio of
    pixels well exposed in both, and both are clipped to the radiance range
    where *both* are well exposed and encoded as log radiance.  The two proxies
    then show the same picture, so their median threshold bitmaps match however
    dark or bright either frame is (see the module docstring).  The integer
    bitmap shift is refined by Gauss-Newton on the same proxies (with
    ``subpixel``).  The pair shifts are summed along the chain to the reference.

    Parameters
    ----------
    frames, reference, max_shift_px, exclude_range, names, exposures, lut
        As for :func:`align_mtb`.
    subpixel : bool
        Refine each pair's integer shift to sub-pixel precision.

    Returns
    -------
    ndarray (n, 2) of float
        ``(dy, dx)`` [px] per frame (0 for the reference); moving the frame's
        content by it aligns it with the reference.

    Raises
    ------
    AlignmentError
        If a frame would need a shift larger than ``max_shift_px``.
    """
    frames = [np.asarray(f) for f in frames]
    n = len(frames)
    if n == 0:
        return np.zeros((0, 2), dtype=np.float64)
    ref = n // 2 if reference is None else int(reference)
    if not 0 <= ref < max(n, 1):
        raise ValueError(f"reference {reference} is not a frame index (0..{n - 1})")
    names = list(names) if names is not None else [f"frame {i}" for i in range(n)]
    h, w = frames[0].shape[:2]
    # Search up to 2^max_bits - 1 px, well past the limit, so larger shifts are seen and refused.
    # Pyramid levels are also limited so the coarsest bitmap keeps >= 16 px per side.
    max_bits = math.ceil(math.log2(4 * (max(max_shift_px, 0) + 1)))
    max_bits = max(1, min(max_bits, int(math.log2(max(min(h, w) // 16, 2)))))
    mtb = cv2.createAlignMTB(max_bits, exclude_range, True)
    # Pixels dark even in the longest exposure are outside the lens's image circle (or
    # black): that edge stays with the camera and would pull every shift towards 0.
    longest = int(np.argmax(exposures)) if exposures is not None else n - 1
    lin_long, lo_long, _ = _linearise(frames[longest], lut)
    static = cv2.dilate((lin_long <= lo_long).view(np.uint8), np.ones((5, 5), np.uint8)) > 0
    del lin_long
    shifts = np.zeros((n, 2), dtype=np.float64)
    chain = [(i, i + 1) for i in range(ref, n - 1)] + [(i, i - 1) for i in range(ref, 0, -1)]
    linear: dict[int, tuple[NDArray[np.float32], float, float]] = {}  # the pair's two only
    for anchor, moving in chain:
        linear = {i: linear.get(i) or _linearise(frames[i], lut) for i in (anchor, moving)}
        ratio = None
        if exposures is not None:
            ratio = float(exposures[moving]) / float(exposures[anchor])
        pair = _pair_proxies(linear[anchor], linear[moving], ratio)
        step = None if pair is None else _mtb_shift(*pair, static, max_bits, exclude_range)
        if step is None:  # no common well-exposed range: bitmaps of each frame alone
            dx, dy = mtb.calculateShift(proxy_8bit(frames[anchor]), proxy_8bit(frames[moving]))
            step = np.array([dy, dx], dtype=np.float64)
        elif subpixel:
            step = _refine(pair[0], pair[1], static, step)
        shifts[moving] = shifts[anchor] + step
        total = np.rint(shifts[moving]).astype(int)
        if np.max(np.abs(total)) > max_shift_px:
            raise AlignmentError(
                f"{names[moving]}: shifted by ({total[0]}, {total[1]}) px relative to "
                f"{names[ref]}, more than the {max_shift_px} px limit"
            )
    return shifts


#: Code values (8-bit) and fractions of the white level (linear) that bound
#: "well exposed" for alignment: darker pixels are noisy, brighter ones may clip.
_WELL_8BIT = (8, 247)
_WELL_LINEAR = (0.005, 0.95)


def _linearise(frame: NDArray, lut: NDArray | None) -> tuple[NDArray[np.float32], float, float]:
    """(max-channel linear value (H, W), lowest and highest well-exposed value)."""
    channels = [frame[..., c] for c in range(3)]
    if frame.dtype == np.uint8:
        table = (
            np.asarray(lut, dtype=np.float32)
            if lut is not None
            else np.tile((np.arange(256, dtype=np.float32) / 255.0) ** 2.2, (3, 1))
        )
        table = np.nan_to_num(table, nan=0.0, posinf=0.0, neginf=0.0)
        lin = table[0][channels[0]]
        np.maximum(lin, table[1][channels[1]], out=lin)
        np.maximum(lin, table[2][channels[2]], out=lin)
        lo_code, hi_code = _WELL_8BIT
        low = float(table[:, lo_code].max())
        high = float(table[:, hi_code].min())
        # any channel above the well-exposed top: not a usable value
        clipped = np.maximum(np.maximum(channels[0], channels[1]), channels[2]) > hi_code
    else:
        top = np.maximum(np.maximum(channels[0], channels[1]), channels[2])
        if frame.dtype == np.uint16:
            lin = top.astype(np.float32)
            lin *= np.float32(1.0 / 65535.0)
        else:
            lin = np.nan_to_num(top.astype(np.float32), nan=0.0, posinf=1.0, neginf=0.0)
        low, high = _WELL_LINEAR
        clipped = lin > high
    lin = np.asarray(lin, dtype=np.float32)
    lin[clipped] = np.float32(np.inf)
    return lin, low, high


def _pair_proxies(
    a: tuple[NDArray[np.float32], float, float],
    b: tuple[NDArray[np.float32], float, float],
    ratio: float | None,
) -> tuple[NDArray[np.float32], NDArray[np.float32]] | None:
    """Log proxies [0, 255] of two frames over their common well-exposed range.

    0 and 255 are the ends of the range: pixels darker or brighter than it
    (in either frame) are clipped to them, the same in both proxies.
    """
    va, lo_a, hi_a = a
    vb, lo_b, hi_b = b
    both = (va > lo_a) & (va < hi_a) & (vb > lo_b) & (vb < hi_b)
    if np.count_nonzero(both) >= max(64, both.size // 1000):
        ratio = float(np.median(vb[both] / va[both]))  # measured H_b / H_a
    if ratio is None or not (math.isfinite(ratio) and ratio > 0):
        return None
    low = max(lo_a, lo_b / ratio)
    high = min(hi_a, hi_b / ratio)
    if not high > 1.5 * low:
        return None
    log_lo, log_hi = math.log(low), math.log(high)
    out = []
    for v, factor in ((va, 1.0), (vb, 1.0 / ratio)):
        x = np.clip(v * np.float32(factor), np.float32(low), np.float32(high))
        f = (np.log(x) - np.float32(log_lo)) * np.float32(255.0 / (log_hi - log_lo))
        out.append(np.clip(f, np.float32(0.0), np.float32(255.0)).astype(np.float32))
    return out[0], out[1]


def _mtb_shift(
    fa: NDArray[np.float32],
    fb: NDArray[np.float32],
    static: NDArray[np.bool_],
    levels: int,
    exclude: float,
) -> NDArray[np.float64] | None:
    """Integer ``(dy, dx)`` to apply to ``fb`` so its bitmap matches ``fa``'s (Ward 2003).

    The threshold of each proxy is the median of its pixels inside the common
    range (not clipped to 0 or 255), so a frame that is mostly dark or bright
    still gives a balanced bitmap; clipped pixels keep their side of it.  The
    error of a trial shift is the fraction of differing bits over the overlap
    of the two frames (pixels within ``exclude`` of the threshold left out), so
    shifting content out of the frame is not rewarded; ``static`` pixels (the
    image-circle edge) are left out too.  Coarse to fine over ``levels``
    halvings, trying the 3x3 neighbourhood at each level.
    """
    thresholds = []
    for f in (fa, fb):
        inside = f[(f > 0.5) & (f < 254.5) & ~static]  # not clipped (float rounding aside)
        if inside.size < 64:
            return None
        thresholds.append(float(np.median(inside)))
    pyr_a, pyr_b, pyr_s = [fa], [fb], [static.astype(np.uint8) * np.uint8(255)]
    for _ in range(levels):
        if min(pyr_a[-1].shape) < 32:
            break
        half = {"fx": 0.5, "fy": 0.5, "interpolation": cv2.INTER_AREA}
        pyr_a.append(cv2.resize(pyr_a[-1], None, **half))
        pyr_b.append(cv2.resize(pyr_b[-1], None, **half))
        pyr_s.append(cv2.resize(pyr_s[-1], None, **half))  # any static site: > 0
    dy = dx = 0
    for level in range(len(pyr_a) - 1, -1, -1):
        ta, tb = thresholds
        moving = pyr_s[level] == 0
        bits_a, keep_a = pyr_a[level] > ta, (np.abs(pyr_a[level] - ta) > exclude) & moving
        bits_b, keep_b = pyr_b[level] > tb, (np.abs(pyr_b[level] - tb) > exclude) & moving
        dy, dx = 2 * dy, 2 * dx
        best = None
        for sy in (-1, 0, 1):
            for sx in (-1, 0, 1):
                err = _bit_error(bits_a, keep_a, bits_b, keep_b, dy + sy, dx + sx)
                if best is None or err < best[0]:
                    best = (err, dy + sy, dx + sx)
        _, dy, dx = best
        if level == 0:
            break
    return np.array([dy, dx], dtype=np.float64)


def _bit_error(bits_a, keep_a, bits_b, keep_b, dy: int, dx: int) -> float:
    """Fraction of differing bits with ``b`` moved by ``(dy, dx)``, over the overlap."""
    h, w = bits_a.shape
    if abs(dy) >= h or abs(dx) >= w:
        return math.inf
    out_y = slice(max(dy, 0), h + min(dy, 0))
    out_x = slice(max(dx, 0), w + min(dx, 0))
    in_y = slice(max(-dy, 0), h + min(-dy, 0))
    in_x = slice(max(-dx, 0), w + min(-dx, 0))
    keep = keep_a[out_y, out_x] & keep_b[in_y, in_x]
    compared = np.count_nonzero(keep)
    if compared == 0:
        return math.inf
    differ = np.count_nonzero((bits_a[out_y, out_x] ^ bits_b[in_y, in_x]) & keep)
    return differ / compared


def _match_tones(fb: NDArray[np.float32], fa: NDArray[np.float32]) -> NDArray[np.float32]:
    """``fb`` with the unclipped values mapped so their histogram matches ``fa``'s.

    The proxies agree in tone only as far as the response used to linearise
    them is right (a 2.2 gamma before a camera response is known); the bitmaps
    do not care, but a gradient-based refinement would be biased.  A monotonic
    remapping does not move edges.
    """
    inside_a = fa[(fa > 0.5) & (fa < 254.5)]
    inside_b = fb[(fb > 0.5) & (fb < 254.5)]
    if inside_a.size < 64 or inside_b.size < 64:
        return fb
    levels = np.linspace(0.0, 1.0, 65)
    qa = np.quantile(inside_a, levels)
    qb = np.quantile(inside_b, levels)
    keep = np.concatenate([[True], np.diff(qb) > 1e-6])  # np.interp needs increasing xp
    xp = np.concatenate([[0.0], qb[keep], [255.0]])
    fp = np.concatenate([[0.0], qa[keep], [255.0]])
    return np.interp(fb, xp, fp).astype(np.float32)


#: Largest side of the window used for the sub-pixel refinement [px].
_REFINE_WINDOW_PX = 2048


def _refine(
    fa: NDArray[np.float32], fb: NDArray[np.float32], static: NDArray[np.bool_], step: NDArray
) -> NDArray:
    """Refine an integer shift ``(dy, dx)`` (to apply to ``fb``) to sub-pixel precision.

    Gauss-Newton (Lucas-Kanade) on the two log proxies, over the pixels inside
    the common range in both (clipped pixels carry no gradient information),
    within a centre window of at most ``_REFINE_WINDOW_PX`` per side.  A
    refinement that moves more than 1.5 px from the integer shift, or that is
    ill-conditioned, is dropped.
    """
    h, w = fa.shape
    if max(h, w) > _REFINE_WINDOW_PX:  # a translation: a large centre window is enough
        y0, x0 = max(0, (h - _REFINE_WINDOW_PX) // 2), max(0, (w - _REFINE_WINDOW_PX) // 2)
        window = np.s_[y0 : y0 + _REFINE_WINDOW_PX, x0 : x0 + _REFINE_WINDOW_PX]
        fa, fb, static = fa[window], fb[window], static[window]
        h, w = fa.shape
    start = np.asarray(step, dtype=np.float64)
    margin = int(np.max(np.abs(start))) + 3
    if h <= 2 * margin + 8 or w <= 2 * margin + 8:
        return start
    fb = _match_tones(fb, fa)
    a = cv2.GaussianBlur(fa, (0, 0), 1.0)
    b = cv2.GaussianBlur(fb, (0, 0), 1.0)
    inner = np.zeros((h, w), dtype=bool)
    inner[margin : h - margin, margin : w - margin] = True
    inner &= (fa > 0.5) & (fa < 254.5) & ~static
    d = start.copy()
    for _ in range(10):
        warp = np.array([[1.0, 0.0, d[1]], [0.0, 1.0, d[0]]], dtype=np.float64)
        moved = cv2.warpAffine(b, warp, (w, h), flags=cv2.INTER_LINEAR,
                               borderMode=cv2.BORDER_REPLICATE)  # fmt: skip
        raw = cv2.warpAffine(fb, warp, (w, h), flags=cv2.INTER_LINEAR,
                             borderMode=cv2.BORDER_REPLICATE)  # fmt: skip
        use = inner & (raw > 0.5) & (raw < 254.5)
        if np.count_nonzero(use) < 32:
            return start
        gy, gx = np.gradient(moved)
        gx, gy, r = gx[use], gy[use], (moved - a)[use]
        m = np.array([[gy @ gy, gy @ gx], [gx @ gy, gx @ gx]], dtype=np.float64)
        if np.linalg.cond(m) > 1e6:
            return start
        delta = np.linalg.solve(m, np.array([gy @ r, gx @ r], dtype=np.float64))
        d += delta
        if np.max(np.abs(d - start)) > 1.5:
            return start
        if np.max(np.abs(delta)) < 0.005:
            break
    return d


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
