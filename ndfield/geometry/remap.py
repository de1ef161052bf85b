"""Remapping float pictures without losing flux: panorama ↔ fisheye, panorama resize.

Contents
--------
:func:`panorama_to_fisheye`
    ``(pano, yaw_deg, pitch_deg, size_px, ...) -> (img, valid)``
:func:`fisheye_to_panorama`
    ``(img, width, ..., yaw_deg=, pitch_deg=) -> (pano, valid)``
:func:`panorama_resize`
    ``(pano, width) -> (pano, valid)``, area-averaging when shrinking.
:func:`resample_conserving_flux`
    The engine behind them: any picture through any coordinate mapping, the pictures
    described by :class:`SourceGrid` and :class:`DestinationGrid`, the sub-sampling by
    :class:`Sampling`.
:data:`MAX_SIDE_PX`
    OpenCV's limit on the side of a picture.

Every result is float32, flux-conserving, never negative, and comes with a validity mask.

Method
------
Resampling goes through OpenCV's ``remap`` with ``INTER_LINEAR`` and float32 maps (never
cubic or Lanczos, which ring negative around a 10⁹ cd/m² sun).  Invalid, NaN, infinite
and negative source pixels are given zero weight *before* sampling, and the result is the
weighted mean of the valid samples, so nothing spreads.  Shrinking is an area average:
the source is first reduced by exact solid-angle-weighted block means, then each
destination pixel averages ``s × s`` bilinear sub-samples over its footprint, weighted by
solid angle.  Pixels far brighter than the rest (a sun: over 1000 × the median) are not
interpolated at all: their flux ``L ω`` is moved exactly into the destination pixels
around the point where they land, split bilinearly, which keeps both the flux and its
centroid.  Ev from the result is then within 1 % of Ev from the source even with a
one-pixel sun beside a pole of a 64 × 32 panorama (tests: within 0.6 %).  OpenCV limits
pictures to fewer than 32767 pixels per side.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from ndfield.geometry.directions import (
    _fisheye_px_to_camera,
    _pano_height,
    camera_basis,
    equirect_directions_at,
    equirect_pixels_from_directions,
    fisheye_off_axis_deg,
    fisheye_pixels_from_directions,
)
from ndfield.geometry.fisheye import DEFAULT_LENS, FisheyeLens, _as_lens, _shape
from ndfield.geometry.solid_angles import (
    _fisheye_density,
    equirect_density,
    equirect_solid_angles,
    fisheye_solid_angles,
)

_Mapping = Callable[
    [NDArray[np.float64], NDArray[np.float64]],
    tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]],
]
_Density = Callable[[NDArray[np.float64], NDArray[np.float64]], NDArray[np.float64]]

__all__ = [
    "MAX_SIDE_PX",
    "DestinationGrid",
    "Sampling",
    "SourceGrid",
    "resample_conserving_flux",
    "panorama_to_fisheye",
    "fisheye_to_panorama",
    "panorama_resize",
]

#: OpenCV's remap works on pictures with fewer than this many pixels per side.
MAX_SIDE_PX = 32767


def _check_side(shape: tuple[int, ...], what: str) -> None:
    if max(shape[0], shape[1]) >= MAX_SIDE_PX:
        raise ValueError(
            f"{what} is {shape[1]}x{shape[0]} px; remapping needs fewer than {MAX_SIDE_PX} px "
            "per side"
        )


def _block_average(
    data: NDArray[np.float32],
    good: NDArray[np.bool_],
    omega: NDArray[np.float64] | None,
    k: int,
) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """Solid-angle-weighted k × k block means and the valid fraction of each block.

    Returns the block means times their valid fraction (premultiplied) and the valid
    fraction, both float32; partial blocks at the right and bottom are padded with
    zero weight.
    """
    height, width, channels = data.shape
    out_h, out_w = -(-height // k), -(-width // k)
    prem = np.zeros((out_h, out_w, channels), dtype=np.float32)
    frac = np.zeros((out_h, out_w), dtype=np.float32)
    rows_per_chunk = max(1, 512 // k)
    for bstart in range(0, out_h, rows_per_chunk):
        bstop = min(out_h, bstart + rows_per_chunk)
        r0, r1 = bstart * k, min(height, bstop * k)
        nb = bstop - bstart
        om = np.ones((r1 - r0, width)) if omega is None else np.asarray(omega[r0:r1], np.float64)
        w_all = np.zeros((nb * k, out_w * k))
        w_all[: r1 - r0, :width] = om
        w_good = np.zeros_like(w_all)
        w_good[: r1 - r0, :width] = om * good[r0:r1]
        vals = np.zeros((nb * k, out_w * k, channels))
        vals[: r1 - r0, :width] = data[r0:r1] * w_good[: r1 - r0, :width, None]
        sum_all = w_all.reshape(nb, k, out_w, k).sum(axis=(1, 3))
        sum_good = w_good.reshape(nb, k, out_w, k).sum(axis=(1, 3))
        sum_vals = vals.reshape(nb, k, out_w, k, channels).sum(axis=(1, 3))
        f = np.where(sum_all > 0, sum_good / np.where(sum_all > 0, sum_all, 1.0), 0.0)
        mean = sum_vals / np.where(sum_good > 0, sum_good, 1.0)[..., None]
        prem[bstart:bstop] = mean * f[..., None]
        frac[bstart:bstop] = f
    return prem, frac


def _bright_pixels(
    data: NDArray[np.float32], good: NDArray[np.bool_], ratio: float, max_fraction: float = 0.005
) -> NDArray[np.bool_]:
    """Valid pixels brighter than ``ratio`` × the median (at most ``max_fraction`` of them)."""
    peak = data.max(axis=-1)
    positive = peak[good & (peak > 0)]
    if positive.size == 0:
        return np.zeros(good.shape, dtype=bool)
    level = ratio * float(np.median(positive))
    bright = good & (peak > level)
    limit = max(1, int(max_fraction * positive.size))
    if bright.sum() > limit:
        cut = np.partition(peak[bright], -limit)[-limit]
        bright &= peak >= cut
    return bright


def _splat_flux(
    data: NDArray[np.float32],
    bright: NDArray[np.bool_],
    omega: NDArray[np.float64],
    src_to_dest: _Mapping,
    dest_omega: NDArray[np.float64],
    dest_valid: NDArray[np.bool_],
    wrap_x: bool,
) -> NDArray[np.float64]:
    """Luminance added to the destination by moving bright pixels' flux exactly."""
    dest_h, dest_w = dest_omega.shape
    rows, cols = np.nonzero(bright)
    flux = data[rows, cols].astype(np.float64) * omega[rows, cols, None]
    x, y, ok = src_to_dest(cols + 0.5, rows + 0.5)
    fx, fy = np.asarray(x, np.float64) - 0.5, np.asarray(y, np.float64) - 0.5
    x0, y0 = np.floor(fx).astype(np.int64), np.floor(fy).astype(np.int64)
    tx, ty = fx - x0, fy - y0
    targets = []
    for dx, dy, w in ((0, 0, (1 - tx) * (1 - ty)), (1, 0, tx * (1 - ty)), (0, 1, (1 - tx) * ty)):
        targets.append((x0 + dx, y0 + dy, w))
    targets.append((x0 + 1, y0 + 1, tx * ty))
    usable = []
    for xi, yi, w in targets:
        if wrap_x:
            xi = np.mod(xi, dest_w)
        inside = np.asarray(ok, bool) & (xi >= 0) & (xi < dest_w) & (yi >= 0) & (yi < dest_h)
        xc, yc = np.clip(xi, 0, dest_w - 1), np.clip(yi, 0, dest_h - 1)
        inside &= dest_valid[yc, xc] & (dest_omega[yc, xc] > 0)
        usable.append((xc, yc, np.where(inside, w, 0.0)))
    total = sum(w for _, _, w in usable)
    added = np.zeros((dest_h, dest_w, data.shape[2]), dtype=np.float64)
    for xc, yc, w in usable:
        share = np.where(total > 0, w / np.where(total > 0, total, 1.0), 0.0)
        np.add.at(added, (yc, xc), flux * share[:, None])
    return added / np.where(dest_omega > 0, dest_omega, 1.0)[..., None]


@dataclasses.dataclass(frozen=True)
class SourceGrid:
    """What the remapping needs to know of the source picture's pixels.

    Attributes
    ----------
    valid : array_like of bool, shape (H, W), optional
        Source pixels that may be used; NaN, infinite and negative pixels are always
        excluded.
    solid_angles : array_like, shape (H, W), optional
        Solid angle of each source pixel [sr], the weights of the block means; default
        uniform.
    wrap_x : bool
        Source columns wrap around (panoramas).
    pole_rows : bool
        The source is an equirectangular panorama: sampling above the top row or below the
        bottom row continues across the pole (half a turn round in azimuth).
    """

    valid: ArrayLike | None = None
    solid_angles: ArrayLike | None = None
    wrap_x: bool = False
    pole_rows: bool = False

    @classmethod
    def panorama(cls, width: int, valid: ArrayLike | None = None) -> SourceGrid:
        """An equirectangular panorama ``width`` px wide."""
        return cls(valid, equirect_solid_angles(width), wrap_x=True, pole_rows=True)


@dataclasses.dataclass(frozen=True)
class DestinationGrid:
    """The destination picture's size and what its pixels span on the sphere.

    Attributes
    ----------
    shape : (int, int)
        Destination (height, width) [px].
    density : callable, optional
        ``(x, y) -> density``: solid angle per unit destination area at destination points
        (any constant factor); sub-samples are weighted by it so that each destination
        pixel is a solid-angle mean.  Default uniform.
    solid_angles : array_like, shape (height, width), optional
        Solid angle of each destination pixel [sr], for the bright-pixel flux.
    wrap_x : bool
        Destination columns wrap around (panoramas), for the bright-pixel flux.
    """

    shape: tuple[int, int]
    density: _Density | None = None
    solid_angles: ArrayLike | None = None
    wrap_x: bool = False

    @classmethod
    def panorama(cls, width: int) -> DestinationGrid:
        """An equirectangular panorama ``width`` px wide."""
        shape = (_pano_height(width), width)
        return cls(shape, equirect_density(width), equirect_solid_angles(width), wrap_x=True)


@dataclasses.dataclass(frozen=True)
class Sampling:
    """How finely destination footprints are sampled and when flux is moved exactly.

    Attributes
    ----------
    supersample : int, optional
        Sub-samples per destination pixel side; default from the mapping's local scale
        (90th percentile) and ``sample_spacing_px``, at most ``max_supersample``.
    max_supersample : int
        Upper bound on the automatic ``supersample``.
    sample_spacing_px : float
        Largest wanted distance between sub-samples [source px].
    splat_ratio : float
        Brightness, relative to the median valid pixel, above which a pixel's flux is
        moved exactly instead of interpolated.
    """

    supersample: int | None = None
    max_supersample: int = 16
    sample_spacing_px: float = 0.1
    splat_ratio: float = 1.0e3


def resample_conserving_flux(
    src: ArrayLike,
    dest_to_src: _Mapping,
    dest: DestinationGrid,
    *,
    source: SourceGrid = SourceGrid(),
    src_to_dest: _Mapping | None = None,
    sampling: Sampling = Sampling(),
) -> tuple[NDArray[np.float32], NDArray[np.bool_]]:
    """Resample a float picture through a coordinate mapping, averaging over footprints.

    Two steps keep the flux of even a one-pixel sun:

    1. where the destination is at least ``k`` times coarser than the source everywhere
       (5th percentile of the local scale), the source is first reduced by exact
       ``k × k`` block means weighted by solid angle (``source.solid_angles``), which
       conserve ``Σ L ω``;
    2. each destination pixel is the mean of ``s × s`` bilinear sub-samples spread evenly
       over its footprint, ``s`` chosen so that sub-samples are at most
       ``sampling.sample_spacing_px`` (reduced) source pixels apart, where the sampled
       integral of a bilinear spike is exact to a fraction of a percent.  The mapping is
       evaluated exactly at the destination pixel corners and interpolated bilinearly
       between them, and sub-samples are weighted by ``dest.density`` (solid angle per
       unit area).

    Invalid source pixels carry zero weight and each mean is taken over the valid weight
    only, so a NaN, or the black border outside a fisheye's circle, never leaks in.

    Parameters
    ----------
    src : array_like, shape (H, W) or (H, W, C), C <= 3
        Source picture, e.g. linear RGB radiance [W sr⁻¹ m⁻²] or luminance [cd/m²].
    dest_to_src : callable
        ``(x, y) -> (sx, sy, ok)``: continuous destination coordinates [px] (float64 arrays)
        to continuous source coordinates [px] and a mask of points that have a source.
    dest : DestinationGrid
        The destination's size, density, solid angles and wrap.
    source : SourceGrid
        The source's valid pixels, solid angles, wrap and poles.
    src_to_dest : callable, optional
        Inverse mapping ``(sx, sy) -> (x, y, ok)``.  With it and both grids' solid angles,
        pixels brighter than ``sampling.splat_ratio`` × the median (a sun; at most 0.5 %
        of the pixels) that land in a destination pixel of at least their own solid angle
        are not interpolated but their flux ``L ω`` is put exactly into the destination
        pixels around where they land (split bilinearly), so a point sun keeps its flux
        even next to a panorama's poles, where interpolation weights do not follow the
        pixels' solid angles.  Where the destination is finer, bright pixels are
        interpolated like the rest and keep their angular size.
    sampling : Sampling
        Sub-sampling density and the bright-pixel threshold.

    Returns
    -------
    dest : ndarray, float32, shape (dest_h, dest_w[, C])
        Resampled picture, zero where invalid, never negative.
    valid : ndarray of bool, shape (dest_h, dest_w)
        Destination pixels whose footprint is at least half covered by valid source.
    """
    data, squeeze = _as_picture(src)
    dest_h, dest_w = (int(v) for v in dest.shape)
    _check_side((dest_h, dest_w), "destination picture")
    src_h, src_w, channels = data.shape
    good = np.all(np.isfinite(data) & (data >= 0), axis=-1)
    if source.valid is not None:
        good &= np.asarray(source.valid, dtype=bool)
    omega = _solid_angle_map(source.solid_angles, (src_h, src_w), "source solid angles")
    dest_omega = _solid_angle_map(dest.solid_angles, (dest_h, dest_w), "destination solid angles")
    bright = np.zeros((src_h, src_w), dtype=bool)
    if src_to_dest is not None and omega is not None and dest_omega is not None:
        bright = _bright_pixels(data, good, sampling.splat_ratio)
        if bright.any():
            bright = _keep_where_dest_coarser(bright, omega, dest_omega, src_to_dest, dest.wrap_x)
    corners = _corner_mapping(dest_to_src, dest_h, dest_w, src_w, source.wrap_x, dest.density)
    k = _block_size(corners.scale_lo, src_h, src_w, source.pole_rows or source.wrap_x)
    coarse = _reduced_source(data, good, bright, omega, k)
    coarse, pad = _pad_source(coarse, source.wrap_x, source.pole_rows)
    level = corners.scale_hi / k / sampling.sample_spacing_px
    s = _supersample_level(sampling.supersample, level, sampling.max_supersample)
    acc, dens_sum = _sample_footprints(coarse, corners, s, k, pad, src_w, source.wrap_x)
    out, valid = _weighted_means(acc, dens_sum, channels)
    if bright.any():
        out += _splat_flux(data, bright, omega, src_to_dest, dest_omega, valid, dest.wrap_x)
    out = np.maximum(out, 0.0).astype(np.float32)
    if squeeze:
        out = out[..., 0]
    return out, valid


def _as_picture(src: ArrayLike) -> tuple[NDArray[np.float32], bool]:
    """The source as float32 (H, W, C) and whether it had no channel axis."""
    data = np.asarray(src, dtype=np.float32)
    squeeze = data.ndim == 2
    if squeeze:
        data = data[..., None]
    if data.ndim != 3 or data.shape[2] > 3:
        raise ValueError(f"expected an (H, W) or (H, W, C<=3) picture, got shape {data.shape}")
    _check_side(data.shape, "source picture")
    return data, squeeze


def _solid_angle_map(
    values: ArrayLike | None, shape: tuple[int, int], name: str
) -> NDArray[np.float64] | None:
    """Per-pixel solid angles [sr] as float64, checked against the picture's shape."""
    if values is None:
        return None
    omega = np.asarray(values, dtype=np.float64)
    if omega.shape != shape:
        raise ValueError(f"{name} has shape {omega.shape}, expected {shape}")
    return omega


def _keep_where_dest_coarser(
    bright: NDArray[np.bool_],
    omega: NDArray[np.float64],
    dest_omega: NDArray[np.float64],
    src_to_dest: _Mapping,
    dest_wrap_x: bool,
) -> NDArray[np.bool_]:
    """Bright pixels whose flux is moved exactly: those landing in a pixel at least as large."""
    rows, cols = np.nonzero(bright)
    x, y, ok = src_to_dest(cols + 0.5, rows + 0.5)
    xi = np.asarray(np.floor(x), dtype=np.int64)
    yi = np.clip(np.asarray(np.floor(y), dtype=np.int64), 0, dest_omega.shape[0] - 1)
    xi = np.mod(xi, dest_omega.shape[1]) if dest_wrap_x else xi
    xi = np.clip(xi, 0, dest_omega.shape[1] - 1)
    coarser = np.asarray(ok, bool) & (dest_omega[yi, xi] >= omega[rows, cols])
    kept = bright.copy()
    kept[rows[~coarser], cols[~coarser]] = False
    return kept


@dataclasses.dataclass(frozen=True)
class _Corners:
    """The mapping at the four corners of every destination pixel (upper-left, upper-right,
    lower-left, lower-right), and the spread of its local scale [source px per dest px]."""

    x: list[NDArray[np.float64]]
    y: list[NDArray[np.float64]]
    ok: list[NDArray[np.float32]]
    density: list[NDArray[np.float64]] | None
    scale_lo: float
    scale_hi: float


def _corners_of(grid: NDArray) -> list[NDArray]:
    return [grid[:-1, :-1], grid[:-1, 1:], grid[1:, :-1], grid[1:, 1:]]


def _corner_mapping(
    dest_to_src: _Mapping,
    dest_h: int,
    dest_w: int,
    src_w: int,
    wrap_x: bool,
    dest_density: _Density | None,
) -> _Corners:
    """Evaluate the mapping (and the density) exactly at every destination pixel corner."""
    xc = np.arange(dest_w + 1, dtype=np.float64)[None, :]
    yc = np.arange(dest_h + 1, dtype=np.float64)[:, None]
    xc, yc = np.broadcast_arrays(xc, yc)
    csx, csy, cok = dest_to_src(xc, yc)
    corners_x = _corners_of(csx)
    corners_y = _corners_of(csy)
    if wrap_x:  # put the four corners of each pixel on the same turn
        ref = corners_x[0]
        corners_x = [ref] + [
            ref + ((c - ref + src_w / 2.0) % src_w - src_w / 2.0) for c in corners_x[1:]
        ]
    corners_ok = _corners_of(cok.astype(np.float32))
    corners_d = None
    if dest_density is not None:
        corners_d = _corners_of(np.asarray(dest_density(xc, yc), dtype=np.float64))
    scale = np.maximum(
        np.hypot(corners_x[1] - corners_x[0], corners_y[1] - corners_y[0]),
        np.hypot(corners_x[2] - corners_x[0], corners_y[2] - corners_y[0]),
    )
    usable = (np.minimum.reduce(corners_ok) > 0) & np.isfinite(scale)
    if np.any(usable):
        scale_lo, scale_hi = np.percentile(scale[usable], [5, 90])
    else:
        scale_lo = scale_hi = 1.0
    return _Corners(corners_x, corners_y, corners_ok, corners_d, scale_lo, scale_hi)


def _block_size(scale_lo: float, src_h: int, src_w: int, whole_rows_and_columns: bool) -> int:
    """Side ``k`` of the block means: at most the finest local scale (5th percentile)."""
    k = max(1, int(np.floor(scale_lo)))
    if whole_rows_and_columns:  # keep whole panorama rows and columns in every block
        k = max(d for d in range(1, k + 1) if src_h % d == 0 and src_w % d == 0)
    return k


def _reduced_source(
    data: NDArray[np.float32],
    good: NDArray[np.bool_],
    bright: NDArray[np.bool_],
    omega: NDArray[np.float64] | None,
    k: int,
) -> NDArray[np.float32]:
    """Step 1: k × k block means with two extra channels, the gathered and the valid fraction.

    The picture channels are premultiplied by the gathered fraction (valid and not moved
    exactly); the last channel is the valid fraction, bright pixels included.
    """
    gather_good = good & ~bright
    zeroed = np.where(gather_good[..., None], data, 0.0).astype(np.float32)
    if k > 1:
        prem, frac = _block_average(zeroed, gather_good, omega, k)
        cover = _block_average(zeroed[..., :1], good, omega, k)[1] if bright.any() else frac
    else:
        frac = gather_good.astype(np.float32)
        prem = zeroed
        cover = good.astype(np.float32)
    return np.concatenate([prem, frac[..., None], cover[..., None]], axis=-1)


def _pad_source(
    coarse: NDArray[np.float32], wrap_x: bool, pole_rows: bool
) -> tuple[NDArray[np.float32], tuple[int, int]]:
    """Pad a panorama across its poles and its wrap-around seam; returns (padded, (px, py))."""
    coarse_w = coarse.shape[1]
    pad_x = 2 if wrap_x else 0
    pad_y = 1 if pole_rows else 0
    if pole_rows:  # the row beyond a pole is the same row half a turn round
        top = np.roll(coarse[:1], coarse_w // 2, axis=1)
        bottom = np.roll(coarse[-1:], coarse_w // 2, axis=1)
        coarse = np.concatenate([top, coarse, bottom], axis=0)
    if wrap_x:
        coarse = np.concatenate([coarse[:, -pad_x:], coarse, coarse[:, :pad_x]], axis=1)
    coarse = np.ascontiguousarray(coarse, dtype=np.float32)
    _check_side(coarse.shape, "padded source picture")
    return coarse, (pad_x, pad_y)


def _supersample_level(supersample: int | None, level: float, max_supersample: int) -> int:
    """Sub-samples per destination pixel side: given, or ``level`` rounded up (1 to the max)."""
    if supersample is None:
        supersample = int(np.clip(np.ceil(level - 1e-9), 1, max_supersample))
    s = int(supersample)
    if s < 1:
        raise ValueError(f"supersample must be >= 1, got {supersample}")
    return s


def _lerp(c: list[NDArray], u: float, v: float) -> NDArray[np.float64]:
    """Bilinear interpolation between four corner arrays at (u, v) in [0, 1]²."""
    return (1 - u) * (1 - v) * c[0] + u * (1 - v) * c[1] + (1 - u) * v * c[2] + u * v * c[3]


def _sample_footprints(
    coarse: NDArray[np.float32],
    corners: _Corners,
    s: int,
    k: int,
    pad: tuple[int, int],
    src_w: int,
    wrap_x: bool,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Step 2: density-weighted sums of s × s bilinear sub-samples over each footprint.

    Returns the weighted sums (dest_h, dest_w, C + 2) and the sums of the weights.
    """
    dest_h, dest_w = corners.ok[0].shape
    depth = coarse.shape[2]
    pad_x, pad_y = pad
    acc = np.zeros((dest_h, dest_w, depth), dtype=np.float64)
    dens_sum = np.zeros((dest_h, dest_w), dtype=np.float64)
    for a in range(s):
        for b in range(s):
            u, v = (a + 0.5) / s, (b + 0.5) / s
            sx = _lerp(corners.x, u, v)
            sy = _lerp(corners.y, u, v)
            ok = _lerp(corners.ok, u, v) >= 0.5
            if wrap_x:
                sx = np.mod(sx, src_w)
            map_x = np.where(ok, sx / k - 0.5 + pad_x, -10.0).astype(np.float32)
            map_y = np.where(ok, sy / k - 0.5 + pad_y, -10.0).astype(np.float32)
            sample = cv2.remap(
                coarse,
                map_x,
                map_y,
                interpolation=cv2.INTER_LINEAR,
                borderMode=cv2.BORDER_CONSTANT,
                borderValue=0,
            )
            sample = sample.reshape(dest_h, dest_w, depth)
            if corners.density is None:
                acc += sample
                dens_sum += 1.0
            else:
                dens = _lerp(corners.density, u, v)
                acc += sample * dens[..., None]
                dens_sum += dens
    return acc, dens_sum


def _weighted_means(
    acc: NDArray[np.float64], dens_sum: NDArray[np.float64], channels: int
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Means over the valid weight, and pixels whose footprint is at least half valid."""
    wsum = acc[..., channels]
    valid = (acc[..., channels + 1] >= 0.5 * dens_sum) & (dens_sum > 0)
    safe = np.where(wsum > 0, wsum, 1.0)
    dest = np.where(
        valid[..., None] & (wsum[..., None] > 0), acc[..., :channels] / safe[..., None], 0.0
    )
    return dest, valid


def _pano_width_of(pano: NDArray[np.floating]) -> int:
    height, width = pano.shape[:2]
    if width != 2 * height:
        raise ValueError(f"panorama must have width = 2 x height, got {width}x{height}")
    return width


def panorama_to_fisheye(
    pano: ArrayLike,
    yaw_deg: float,
    pitch_deg: float,
    size_px: int | tuple[int, int],
    lens: FisheyeLens = DEFAULT_LENS,
    *,
    roll_deg: float = 0.0,
    valid: ArrayLike | None = None,
    supersample: int | None = None,
) -> tuple[NDArray[np.float32], NDArray[np.bool_]]:
    """Cut a fisheye view at any yaw and pitch out of an equirectangular panorama.

    Parameters
    ----------
    pano : array_like, shape (H, 2H) or (H, 2H, 3)
        Panorama (linear RGB radiance [W sr⁻¹ m⁻²] or luminance [cd/m²]).
    yaw_deg : float
        Azimuth of the view direction [deg east of north].
    pitch_deg : float
        Elevation of the view direction [deg].
    size_px : int or (int, int)
        Output size [px].
    lens : FisheyeLens
        Output projection, field of view and image circle; by default the circle is
        inscribed (Radiance's layout).
    roll_deg : float
        Camera roll [deg] (see :func:`ndfield.geometry.camera_basis`).
    valid : array_like of bool, shape (H, 2H), optional
        Panorama pixels that hold data.
    supersample : int, optional
        See :func:`resample_conserving_flux`.

    Returns
    -------
    img : ndarray, float32
        Fisheye view, zero outside the image circle and where the panorama is invalid.
    valid : ndarray of bool, shape (H, W)
        Pixels inside the circle with valid panorama data.
    """
    data = np.asarray(pano, dtype=np.float32)
    width = _pano_width_of(data)
    lens = _as_lens(lens)
    out_h, out_w = _shape(size_px)
    cx, cy, radius = lens.circle(out_h, out_w)
    basis = np.stack(camera_basis(yaw_deg, pitch_deg, roll_deg), axis=0)
    orientation = dict(yaw_deg=yaw_deg, pitch_deg=pitch_deg, roll_deg=roll_deg)

    def mapping(x, y):
        cam, ok = _fisheye_px_to_camera(x, y, lens.projection, lens.fov_deg, cx, cy, radius)
        sx, sy = equirect_pixels_from_directions(cam @ basis, width)
        return sx, sy, ok

    def density(x, y):
        return _fisheye_density(x, y, lens.projection, lens.fov_deg, cx, cy, radius)

    def inverse(sx, sy):
        dirs = equirect_directions_at(sx, sy, width)
        return fisheye_pixels_from_directions(dirs, (out_h, out_w), lens, **orientation)

    dest = DestinationGrid((out_h, out_w), density, fisheye_solid_angles((out_h, out_w), lens))
    return resample_conserving_flux(
        data,
        mapping,
        dest,
        source=SourceGrid.panorama(width, valid),
        src_to_dest=inverse,
        sampling=Sampling(supersample),
    )


def fisheye_to_panorama(
    img: ArrayLike,
    width: int,
    lens: FisheyeLens = DEFAULT_LENS,
    *,
    yaw_deg: float = 0.0,
    pitch_deg: float = 0.0,
    roll_deg: float = 0.0,
    valid: ArrayLike | None = None,
    supersample: int | None = None,
) -> tuple[NDArray[np.float32], NDArray[np.bool_]]:
    """Project a fisheye picture into an equirectangular panorama.

    Parameters
    ----------
    img : array_like, shape (H, W) or (H, W, 3)
        Fisheye picture (linear RGB radiance [W sr⁻¹ m⁻²] or luminance [cd/m²]).
    width : int
        Panorama width [px] (height = width / 2).
    lens : FisheyeLens
        The fisheye's projection, field of view and image circle.
    yaw_deg : float
        Heading of the camera: azimuth of its view direction [deg east of north].
    pitch_deg : float
        Elevation of the view direction [deg] (+90 for a sky camera).
    roll_deg : float
        Camera roll [deg].
    valid : array_like of bool, optional
        Fisheye pixels that hold data (pixels outside the circle are always excluded).
    supersample : int, optional
        See :func:`resample_conserving_flux`.

    Returns
    -------
    pano : ndarray, float32, shape (width/2, width[, 3])
        Panorama, zero where the fisheye does not see.
    valid : ndarray of bool, shape (width/2, width)
        Panorama pixels covered by the fisheye (the hidden part is marked invalid).
    """
    data = np.asarray(img, dtype=np.float32)
    lens = _as_lens(lens)
    src_h, src_w = data.shape[:2]
    cx, cy, radius = lens.circle(src_h, src_w)
    _, geom_ok = fisheye_off_axis_deg((src_h, src_w), lens)
    src_valid = geom_ok if valid is None else geom_ok & np.asarray(valid, dtype=bool)
    orientation = dict(yaw_deg=yaw_deg, pitch_deg=pitch_deg, roll_deg=roll_deg)

    def mapping(x, y):
        dirs = equirect_directions_at(x, y, width)
        return fisheye_pixels_from_directions(dirs, (src_h, src_w), lens, **orientation)

    basis = np.stack(camera_basis(yaw_deg, pitch_deg, roll_deg), axis=0)

    def inverse(sx, sy):
        cam, ok = _fisheye_px_to_camera(sx, sy, lens.projection, lens.fov_deg, cx, cy, radius)
        x, y = equirect_pixels_from_directions(cam @ basis, width)
        return x, y, ok

    return resample_conserving_flux(
        data,
        mapping,
        DestinationGrid.panorama(width),
        source=SourceGrid(src_valid, fisheye_solid_angles((src_h, src_w), lens)),
        src_to_dest=inverse,
        sampling=Sampling(supersample),
    )


def panorama_resize(
    pano: ArrayLike,
    width: int,
    *,
    valid: ArrayLike | None = None,
    supersample: int | None = None,
) -> tuple[NDArray[np.float32], NDArray[np.bool_]]:
    """Resize an equirectangular panorama, area-averaging when shrinking.

    Parameters
    ----------
    pano : array_like, shape (H, 2H) or (H, 2H, 3)
        Panorama (linear RGB radiance or luminance).
    width : int
        New width [px] (height = width / 2).
    valid : array_like of bool, optional
        Panorama pixels that hold data.
    supersample : int, optional
        See :func:`resample_conserving_flux`.

    Returns
    -------
    pano : ndarray, float32
        Resized panorama.
    valid : ndarray of bool
        Valid pixels of the result.
    """
    data = np.asarray(pano, dtype=np.float32)
    src_w = _pano_width_of(data)
    scale = src_w / width

    def mapping(x, y):
        return x * scale, y * scale, np.ones(x.shape, dtype=bool)

    def inverse(sx, sy):
        return sx / scale, sy / scale, np.ones(np.shape(sx), dtype=bool)

    return resample_conserving_flux(
        data,
        mapping,
        DestinationGrid.panorama(width),
        source=SourceGrid.panorama(src_w, valid),
        src_to_dest=inverse,
        sampling=Sampling(supersample),
    )
