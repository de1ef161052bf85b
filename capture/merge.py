"""Merge an exposure bracket into one HDR radiance image.

* :func:`merge_bracket` - sort, check, optionally align, measure exposures and
  merge a bracket of 8-bit or linear frames; returns a :class:`MergeResult`.
* :class:`MergeResult` - radiance, overflow/underflow masks, exposures used.
* :class:`BracketError` - a bracket that cannot be merged as given.

Units of the result
-------------------
``radiance`` is an exposure-normalised sensor value per channel ("relative
radiance"), float32 (H, W, 3):

* 8-bit frames: ``exp(g(z)) / H`` with the camera response ``g`` (``g(128) = 0``),
  so 1.0 is the radiance that reaches code value 128 at ``H = 1``;
* linear frames (RAW, black-subtracted, 1.0 = white level): ``v / H``,
  so 1.0 is the radiance that just reaches the white level at ``H = 1``;

where ``H = t · (ISO / 100) / N²`` is the relative exposure [s] (exposure
time ``t`` [s], ISO speed, f-number ``N``).  One camera constant, fixed by the
grey-card or luminance-meter calibration, turns it into W sr⁻¹ m⁻².  For 8-bit
frames each channel carries the constant of its own curve (``g(128) = 0`` per
channel), so that calibration also fixes the channels' balance; linear frames
share one constant.

Method
------
Every frame gives a radiance estimate ``X_i`` per pixel and channel; the result
is the weighted mean ``Σ w_i X_i / Σ w_i`` in the radiance (not the code
value) domain.  8-bit frames use Debevec & Malik's hat weight of the code
value, 0 at or below ``black`` and at or above ``saturation``.  Linear frames use
a trapezoid in the sensor value (0 at ``black``, 1 from ``2·black`` up to
``0.9·saturation``, 0 at ``saturation``) times ``H_i``, the inverse-variance
weight for shot noise, which makes the estimate ``Σ w v / Σ w H``.

A pixel channel with no weight in any frame is *not* a NaN: if it is
saturated in the longest (valid) frame it takes the value of the shortest saturated frame
(with a bracket saturated everywhere, the shortest exposure: a lower bound)
and is flagged in ``overflow_mask``; otherwise it is black in every frame, takes
the value of the longest exposure and is flagged in ``underflow_mask``.

Frames are processed in row chunks with lookup tables (per uint8 / uint16
value) for the estimates and weights, so memory beyond the inputs is the
float32 output plus a few chunk buffers.

References
----------
Debevec, P. E. and Malik, J. (1997). Recovering high dynamic range radiance
maps from photographs. Proc. SIGGRAPH 97, 369-378. doi:10.1145/258734.258884
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import cv2
import numpy as np
from numpy.typing import NDArray

from ndfield.capture.align import align_mtb, apply_shifts
from ndfield.capture.debevec1997 import CameraResponse, hat_weights
from ndfield.capture.exposure_ratio import ExposureEstimate
from ndfield.capture.exposure_ratio import measure_exposures as _measure

__all__ = ["MergeResult", "BracketError", "merge_bracket", "relative_exposure"]

_DEFAULTS = {"uint8": (4.0, 250.0), "linear": (0.002, 0.98)}
#: Pixels per merge chunk: small enough that its buffers stay in the CPU cache.
_CHUNK_PIXELS = 32768


class BracketError(ValueError):
    """A bracket that cannot be merged as given (sizes, dtypes, exposures)."""


@dataclass
class MergeResult:
    """A merged bracket.  Per-frame arrays are in sorted order (shortest first).

    Attributes
    ----------
    radiance : ndarray (H, W, 3) float32
        Relative radiance (see the module docstring) [exposure-normalised sensor value].
    overflow_mask : ndarray (H, W) bool
        Some channel saturated wherever it had no weight (sun, speculars): a lower bound.
    underflow_mask : ndarray (H, W) bool
        Some channel black in every frame.
    order : ndarray (n,) int
        Input index of each sorted frame.
    exposures_nominal : ndarray (n,)
        Relative exposures as given [s].
    exposures_used : ndarray (n,)
        Relative exposures the merge used (measured by default) [s].
    exposures_measured : ndarray (n,) or None
        Exposures measured from the pixels, None when not measured [s].
    shifts : ndarray (n, 2) int or None
        ``(dy, dx)`` alignment shifts [px], None when not aligned.
    warnings : list of str
        Exposure and alignment remarks naming the frames.
    """

    radiance: NDArray[np.float32]
    overflow_mask: NDArray[np.bool_]
    underflow_mask: NDArray[np.bool_]
    order: NDArray[np.int64]
    exposures_nominal: NDArray[np.float64]
    exposures_used: NDArray[np.float64]
    exposures_measured: NDArray[np.float64] | None = None
    shifts: NDArray[np.int64] | None = None
    warnings: list[str] = field(default_factory=list)


def relative_exposure(exposure_s: float, f_number: float, iso: float) -> float:
    """Relative exposure ``H = t · (ISO / 100) / N²`` [s].

    Parameters
    ----------
    exposure_s : float
        Exposure time [s].
    f_number : float
        Aperture f-number [-].
    iso : float
        ISO speed [-].

    Examples
    --------
    >>> relative_exposure(1 / 125, 11.0, 200)  # doctest: +ELLIPSIS
    0.000132231404958677...
    """
    if not (exposure_s > 0 and f_number > 0 and iso > 0):
        raise BracketError(
            f"exposure time {exposure_s} s, f/{f_number}, ISO {iso}: all must be positive"
        )
    return exposure_s * (iso / 100.0) / (f_number * f_number)


def _linear_weight(v: NDArray[np.float32], black: float, saturation: float) -> NDArray[np.float32]:
    """Trapezoid weight of linear values (see the module docstring); ``v`` is float32."""
    rise = np.float32(1.0 / max(black, 1e-12))
    top = np.float32(0.9 * saturation)
    fall = np.float32(1.0 / (saturation - top))
    w = v - np.float32(black)
    w *= rise
    np.minimum(w, np.float32(1.0), out=w)
    np.maximum(w, np.float32(0.0), out=w)
    high = np.float32(saturation) - v
    high *= fall
    np.minimum(high, np.float32(1.0), out=high)
    np.maximum(high, np.float32(0.0), out=high)
    w *= high
    return w


def _clean_linear(part: NDArray) -> NDArray[np.float32]:
    """float32 copy of linear values with NaN and -inf as 0 and +inf as 2 (saturated)."""
    v = np.fmax(part, np.float32(0.0), dtype=np.float32)  # fmax drops NaN
    np.minimum(v, np.float32(2.0), out=v)
    return v


def _check(frames: Sequence[NDArray], exposures: Sequence[float], names: list[str]) -> str:
    if len(frames) == 0:
        raise BracketError("empty bracket")
    if len(exposures) != len(frames):
        raise BracketError(f"{len(frames)} frames but {len(exposures)} exposures")
    first = frames[0]
    kind = "uint8" if first.dtype == np.uint8 else "linear"
    for name, frame, h in zip(names, frames, exposures, strict=True):
        if frame.ndim != 3 or frame.shape[2] != 3:
            raise BracketError(f"{name}: need an (H, W, 3) image, got shape {frame.shape}")
        if frame.shape != first.shape:
            raise BracketError(f"{name}: size {frame.shape} differs from {names[0]} {first.shape}")
        if frame.dtype != first.dtype:
            raise BracketError(f"{name}: dtype {frame.dtype} differs from {names[0]} {first.dtype}")
        if not (np.isfinite(h) and h > 0):
            raise BracketError(f"{name}: exposure {h} is not a positive finite number")
    if kind == "linear" and first.dtype != np.uint16 and first.dtype.kind != "f":
        raise BracketError(f"{names[0]}: unsupported dtype {first.dtype} (uint8, uint16, float)")
    return kind


def merge_bracket(
    frames: Sequence[NDArray],
    exposures: Sequence[float],
    *,
    response: CameraResponse | None = None,
    saturation: float | None = None,
    black: float | None = None,
    measure_exposures: bool = True,
    exposure_threshold: float = 0.03,
    align: bool = False,
    max_shift_px: int = 32,
    duplicate_tolerance: float = 0.01,
    names: Sequence[str] | None = None,
    chunk_rows: int | None = None,
    workers: int = 1,
) -> MergeResult:
    """Merge a bracket of one static scene into relative radiance.

    Parameters
    ----------
    frames : sequence of ndarray (H, W, 3)
        uint8 codes (with ``response``) or linear frames: uint16 (read as
        value / 65535) or float in [0, 1] (black-subtracted, 1 = white level).
        Any order: frames are sorted by exposure.
    exposures : sequence of float
        Relative exposure of each frame, ``t · (ISO/100) / N²`` [s]
        (see :func:`relative_exposure`); nominal EXIF values are fine.
    response : CameraResponse, optional
        Camera response, required for uint8 frames; must be None for linear frames.
    saturation, black : float, optional
        Values at or above ``saturation`` / at or below ``black`` get no weight
        [8-bit code for uint8 frames, fraction of white level otherwise].
        Defaults: 250 and 4 codes; 0.98 and 0.002 of white level.
    measure_exposures : bool
        Measure each frame's exposure from pixels well exposed in it and its
        neighbour (:func:`~ndfield.capture.exposure_ratio.measure_exposures`)
        and merge with the measured exposures (anchored on the median frame).
    exposure_threshold : float
        Measured-vs-nominal difference above which a warning names the frame [-].
    align : bool
        Align frames with median threshold bitmaps before merging.
    max_shift_px : int
        Largest alignment shift accepted [px]; beyond it ``AlignmentError``.
    duplicate_tolerance : float
        Two frames whose exposures differ by less than this fraction are a
        duplicate; the bracket is refused (:class:`BracketError`), since on real
        cards this means auto-ISO/auto-exposure or misread EXIF [-].
    names : sequence of str, optional
        Frame names (file names) for messages.
    chunk_rows : int, optional
        Rows merged at a time; default about 32768 pixels per chunk, which keeps
        the chunk buffers in the CPU cache (memory use beyond the inputs is the
        float32 output plus a few such buffers).
    workers : int
        Threads merging chunks at once (numpy's gathers and sums release the GIL).
        The chunks are disjoint rows, so the result does not depend on it.

    Returns
    -------
    MergeResult

    Raises
    ------
    BracketError
        Mismatched sizes or dtypes, bad or duplicate exposures, a missing response.
    AlignmentError
        With ``align=True``, a frame shifted by more than ``max_shift_px``.
    """
    frames = [np.asarray(f) for f in frames]
    names = list(names) if names is not None else [f"frame {i}" for i in range(len(frames))]
    kind = _check(frames, exposures, names)
    black, saturation = _levels(kind, response, names[0], black, saturation)
    order, frames, names, nominal = _sorted(frames, exposures, names, duplicate_tolerance)
    warnings: list[str] = []
    lut = response.linear_lut() if response is not None else None
    shifts, valid = None, None
    if align and len(frames) > 1:
        frames, shifts, valid = _aligned(frames, nominal, names, lut, max_shift_px, warnings)
    measured, used = None, nominal
    if measure_exposures and len(frames) > 1:
        estimate = _measured(frames, nominal, names, lut, kind, black, saturation,
                             exposure_threshold)  # fmt: skip
        measured = used = estimate.measured
        warnings += estimate.warnings
    merger = _Merger(kind, frames, used, lut, black, saturation, valid)
    radiance, overflow, underflow = _merged(merger, frames[0].shape[:2], chunk_rows, workers)
    n_over = int(overflow.sum())
    if n_over:
        warnings.append(f"{n_over} pixels saturated in every usable frame (overflow_mask)")
    return MergeResult(
        radiance=radiance,
        overflow_mask=overflow,
        underflow_mask=underflow,
        order=order.astype(np.int64),
        exposures_nominal=nominal,
        exposures_used=np.asarray(used, dtype=np.float64),
        exposures_measured=measured,
        shifts=shifts,
        warnings=warnings,
    )


def _levels(
    kind: str,
    response: CameraResponse | None,
    first_name: str,
    black: float | None,
    saturation: float | None,
) -> tuple[float, float]:
    """The black and saturation levels of a bracket, after checking its response."""
    if kind == "uint8" and response is None:
        raise BracketError(
            f"{first_name}: 8-bit frames need a camera response (use linear_response() "
            "for linear 8-bit data)"
        )
    if kind == "linear" and response is not None:
        raise BracketError(f"{first_name}: linear frames are merged without a response curve")
    default_black, default_sat = _DEFAULTS[kind]
    black = default_black if black is None else float(black)
    saturation = default_sat if saturation is None else float(saturation)
    if not black < saturation:
        raise BracketError(f"black level {black} must be below saturation {saturation}")
    return black, saturation


def _sorted(
    frames: list[NDArray],
    exposures: Sequence[float],
    names: list[str],
    duplicate_tolerance: float,
) -> tuple[NDArray[np.intp], list[NDArray], list[str], NDArray[np.float64]]:
    """Frames, names and exposures sorted by exposure (shortest first); duplicates refused."""
    nominal_in = np.asarray(exposures, dtype=np.float64)
    order = np.argsort(nominal_in, kind="stable")
    frames = [frames[i] for i in order]
    names = [names[i] for i in order]
    nominal = nominal_in[order]
    for i in range(len(nominal) - 1):
        if nominal[i + 1] < nominal[i] * (1.0 + duplicate_tolerance):
            raise BracketError(
                f"{names[i]} and {names[i + 1]} have the same exposure "
                f"({nominal[i]:.6g} and {nominal[i + 1]:.6g}); a bracket needs distinct "
                "exposures (check auto-ISO and the EXIF exposure time)"
            )
    return order, frames, names, nominal


def _aligned(
    frames: list[NDArray],
    nominal: NDArray[np.float64],
    names: list[str],
    lut: NDArray[np.float32] | None,
    max_shift_px: int,
    warnings: list[str],
) -> tuple[list[NDArray], NDArray[np.int64], list[NDArray[np.bool_]] | None]:
    """Frames aligned with median threshold bitmaps, their shifts and valid masks."""
    shifts = align_mtb(frames, max_shift_px=max_shift_px, names=names, exposures=nominal, lut=lut)
    if not np.any(shifts):
        return frames, shifts, None
    frames, valid = apply_shifts(frames, shifts)
    pairs = zip(names, shifts, strict=True)
    moved = [f"{n} ({dy:+d}, {dx:+d})" for n, (dy, dx) in pairs if dy or dx]
    warnings.append("aligned: " + ", ".join(moved) + " px (dy, dx)")
    return frames, shifts, valid


def _measured(
    frames: list[NDArray],
    nominal: NDArray[np.float64],
    names: list[str],
    lut: NDArray[np.float32] | None,
    kind: str,
    black: float,
    saturation: float,
    threshold: float,
) -> ExposureEstimate:
    """Exposures measured from the pixels well exposed in neighbouring frames."""
    span = saturation - black
    if kind == "uint8":
        low, high = black + 0.1 * span, saturation - 0.1 * span
    else:
        low, high = 8.0 * black, 0.9 * saturation
    return _measure(frames, nominal, lut=lut, low=low, high=high, threshold=threshold, names=names)


def _merged(
    merger: _Merger, shape: tuple[int, int], chunk_rows: int | None, workers: int
) -> tuple[NDArray[np.float32], NDArray[np.bool_], NDArray[np.bool_]]:
    """Radiance, overflow and underflow masks, merged in row chunks on ``workers`` threads."""
    h, w = shape
    radiance = np.empty((h, w, 3), dtype=np.float32)
    overflow = np.zeros((h, w), dtype=bool)
    underflow = np.zeros((h, w), dtype=bool)
    step = max(1, int(chunk_rows) if chunk_rows else _CHUNK_PIXELS // max(w, 1))
    chunks = [slice(r0, min(h, r0 + step)) for r0 in range(0, h, step)]

    def merge_chunk(rows: slice) -> None:
        merger.merge_rows(rows, radiance[rows], overflow[rows], underflow[rows])

    _run_chunks(merge_chunk, chunks, workers)
    return radiance, overflow, underflow


def _run_chunks(work: Callable[[slice], None], chunks: list[slice], workers: int) -> None:
    """``work`` on every chunk, on ``workers`` threads (in the calling thread for 1)."""
    if workers <= 1 or len(chunks) < 2:
        for rows in chunks:
            work(rows)
        return
    with ThreadPoolExecutor(max_workers=min(workers, len(chunks))) as pool:
        list(pool.map(work, chunks))  # re-raises a chunk's error


class _Merger:
    """Chunk-wise weighted mean; holds the per-frame lookup tables."""

    def __init__(
        self,
        kind: str,
        frames: list[NDArray],
        exposures: NDArray[np.float64],
        lut: NDArray[np.float32] | None,
        black: float,
        saturation: float,
        valid: list[NDArray[np.bool_]] | None,
    ) -> None:
        self.kind = kind
        self.frames = frames
        self.exposures = np.asarray(exposures, dtype=np.float64)
        self.black = black
        self.saturation = saturation
        self.valid = valid
        self.est_lut: list[NDArray[np.float32]] = []
        self.wx_lut: list[NDArray[np.float32]] = []
        self.w_lut: NDArray[np.float32] | None = None
        self.pair_lut: list[NDArray[np.complex64]] = []
        if kind == "uint8":
            w = hat_weights(black, saturation)
            self.w_lut = w.astype(np.float32)
            for h in self.exposures:
                est = np.asarray(lut, dtype=np.float64) / h  # (3, 256)
                self.est_lut.append(np.ascontiguousarray(est.T[None]).astype(np.float32))
                self.wx_lut.append(np.ascontiguousarray((est * w).T[None]).astype(np.float32))
        elif frames[0].dtype == np.uint16:
            v = np.arange(65536, dtype=np.float32) / np.float32(65535.0)
            w16 = _linear_weight(v, black, saturation)
            self.w_lut = w16
            self.wv_lut = (w16 * v).astype(np.float32)
            self.v_lut = v
            if valid is None:
                # numerator and denominator of a frame in one gather: w·v + i·(w·H), the
                # same float32 products and sums as two gathers and a multiply
                for h in self.exposures:
                    pair = np.empty(65536, dtype=np.complex64)
                    pair.real = self.wv_lut
                    pair.imag = w16 * np.float32(h)
                    self.pair_lut.append(pair)

    def _values(
        self, i: int, rows: slice, bufs: tuple[NDArray, NDArray] | None = None
    ) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        """(w·X-numerator, weight-denominator) of frame ``i`` over ``rows``.

        8-bit frames write into ``bufs`` (two float32 arrays of the chunk's shape).
        """
        part = self.frames[i][rows]
        h = np.float32(self.exposures[i])
        if self.kind == "uint8":
            part = np.ascontiguousarray(part)
            if bufs is None or bufs[0].shape != part.shape:
                bufs = (np.empty(part.shape, np.float32), np.empty(part.shape, np.float32))
            num = cv2.LUT(part, self.wx_lut[i], dst=bufs[0])
            den = cv2.LUT(part, self.w_lut, dst=bufs[1])
        elif part.dtype == np.uint16:
            num = np.take(self.wv_lut, part)  # Σ w v ...
            den = np.take(self.w_lut, part)
            den *= h  # ... / Σ w H
        else:
            v = _clean_linear(part)
            den = _linear_weight(v, self.black, self.saturation)
            num = den * v
            den *= h
        if self.valid is not None:
            ok = self.valid[i][rows][..., None]
            num *= ok
            den *= ok
        return num, den

    def _estimate(
        self, i: int, rows: slice, flat: NDArray[np.intp]
    ) -> tuple[NDArray, NDArray, NDArray]:
        """(radiance estimate, saturated, valid) of frame ``i`` at chunk entries ``flat``.

        ``flat`` indexes the chunk's (rows, W, 3) values in C order.
        """
        part = self.frames[i][rows]
        z = _at(part, flat)
        if self.valid is None:
            ok = np.ones(z.shape, bool)
        else:
            ok = _at(self.valid[i][rows], flat // 3)
        if self.kind == "uint8":
            est = self.est_lut[i][0][z, flat % 3]
            return est, z >= self.saturation, ok
        if part.dtype == np.uint16:
            v = self.v_lut[z]
        else:
            v = _clean_linear(z)
        return v / np.float32(self.exposures[i]), v >= self.saturation, ok

    def merge_rows(
        self,
        rows: slice,
        out: NDArray[np.float32],
        overflow: NDArray[np.bool_],
        underflow: NDArray[np.bool_],
    ) -> None:
        if self.pair_lut:  # uint16 frames, no alignment mask: one gather per frame
            total = np.take(self.pair_lut[0], self.frames[0][rows])
            for i in range(1, len(self.frames)):
                total += np.take(self.pair_lut[i], self.frames[i][rows])
            acc, wsum = total.real, total.imag
        elif self.kind == "uint8":  # later frames go through reused buffers, summed by OpenCV
            acc, wsum = self._values(0, rows)
            bufs = (np.empty_like(acc), np.empty_like(wsum))
            for i in range(1, len(self.frames)):
                num, den = self._values(i, rows, bufs)
                cv2.add(acc, num, dst=acc)
                cv2.add(wsum, den, dst=wsum)
        else:
            acc, wsum = self._values(0, rows)
            for i in range(1, len(self.frames)):
                num, den = self._values(i, rows)
                acc += num
                wsum += den
        empty = wsum <= 0
        # divide everywhere (a masked divide is slower): the entries without weight get
        # NaN or inf here and are all overwritten below
        with np.errstate(divide="ignore", invalid="ignore"):
            np.divide(acc, wsum, out=out)
        if not empty.any():
            return
        flat = np.flatnonzero(empty)  # C order of (rows, W, 3), as np.nonzero
        n = flat.size
        # Longest valid frame: its value (the underflow answer) and whether it is
        # saturated (then the pixel overflowed: weight 0 everywhere, bright somewhere).
        under_val = np.zeros(n, np.float32)
        longest_sat = np.zeros(n, bool)
        todo = np.arange(n)
        for i in range(len(self.frames) - 1, -1, -1):
            if todo.size == 0:
                break
            est, sat, ok = self._estimate(i, rows, flat[todo])
            under_val[todo[ok]] = est[ok]
            longest_sat[todo[ok]] = sat[ok]
            todo = todo[~ok]
        any_sat = longest_sat
        # Shortest saturated frame of the overflowed pixels: a lower bound.
        over_val = under_val.copy()
        todo = np.flatnonzero(any_sat)
        for i in range(len(self.frames)):
            if todo.size == 0:
                break
            est, sat, ok = self._estimate(i, rows, flat[todo])
            hit = sat & ok
            over_val[todo[hit]] = est[hit]
            todo = todo[~hit]
        _put(out, flat, np.where(any_sat, over_val, under_val))
        pixel = flat // 3
        _put(overflow, pixel[any_sat], True)
        _put(underflow, pixel[~any_sat], True)


def _at(array: NDArray, flat: NDArray[np.intp]) -> NDArray:
    """``array`` at C-order flat indices (no copy of a contiguous array)."""
    if array.flags.c_contiguous:
        return array.reshape(-1)[flat]
    return array[np.unravel_index(flat, array.shape)]


def _put(array: NDArray, flat: NDArray[np.intp], values: object) -> None:
    """Set ``array`` (in place) at C-order flat indices."""
    if array.flags.c_contiguous:
        array.reshape(-1)[flat] = values
    else:
        array[np.unravel_index(flat, array.shape)] = values
