"""Fisheye views of many panoramas at once, through a cached sparse resampling operator.

Cutting the same views out of every hour of a year is one linear map per view
(a fisheye pixel is a weighted mean of panorama pixels), the same for every
hour.  :class:`FisheyeViewProjector` builds it once - ``s × s`` sub-samples per
fisheye pixel, each a bilinear read of the panorama (columns wrap, rows stop at
the poles), weighted by the equidistant fisheye's solid angle per unit image
area - and applies it to any number of panoramas as a sparse matrix product
(torch), so a year of 4400 hours × 10 views costs seconds, not hours.

The map of one view is a :class:`ViewOperator`: a sparse, non-negative matrix
whose rows (fisheye pixels) sum to 1, so each fisheye pixel is a convex
combination of the panorama pixels feeding it.  Besides the full product it
offers what an evaluation that never forms the whole fisheye needs: the
transposed product (a per-fisheye-pixel weighting as one weight per panorama
pixel), the fisheye pixels fed by given panorama pixels, and the values of
chosen fisheye pixels only.

Views at one pitch share their trigonometry (turning a view about the
vertical only adds the yaw to every sub-sample's azimuth), so the operators of
the 10 horizontal views of a year are built in a few seconds at 512 px; each
holds about 52 MB at 512 px (its CSR weights, a dense copy of the first six
weights per fisheye pixel, and the first four again grouped by 8 × 8 px tile,
which the pixel values of :meth:`ViewOperator.values_near` read as blocks).

The mapping follows :func:`ndfield.geometry.panorama_to_fisheye`
(equidistant ``-vta`` fisheye, image circle inscribed in the square, row 0 at
the top, the camera basis of :func:`ndfield.geometry.camera_basis`); for
panoramas no finer than the fisheye (each fisheye pixel smaller than a
panorama pixel) it agrees with that function, which also handles shrinking
by exact block means.

Public objects
--------------
* :class:`FisheyeViewProjector` - views of panoramas of one size
* :class:`ViewOperator` - the sparse map of one view
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import warnings
from collections.abc import Iterator

import numpy as np
import torch
from numpy.typing import ArrayLike, NDArray

from ndfield.geometry import camera_basis

__all__ = ["FisheyeViewProjector", "ViewOperator"]


@contextlib.contextmanager
def _one_thread() -> Iterator[None]:
    """Run torch on one thread inside the block, restoring the previous setting."""
    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(previous)


#: Weights per fisheye pixel held in the dense (ELL) part of an operator; most rows have 4.
_ELL_WIDTH = 6
#: Weights that most rows hold (one bilinear cell); the others are gathered separately.
_ELL_COMMON = 4
#: Rows and columns [px] of the fisheye tiles used to find the pixels a panorama pixel
#: may feed (tiles one row high keep the pixels of consecutive tiles in image order).
_TILE_ROWS, _TILE_COLS = 8, 8


def _ranges(starts: NDArray[np.int64], stops: NDArray[np.int64]) -> NDArray[np.int64]:
    """Concatenation of ``arange(starts[i], stops[i])`` for all i (vectorised)."""
    lengths = stops - starts
    total = int(lengths.sum())
    if total == 0:
        return np.zeros(0, dtype=np.int64)
    offsets = np.cumsum(lengths) - lengths
    return np.arange(total, dtype=np.int64) + np.repeat(starts - offsets, lengths)


class ViewOperator:
    """The sparse linear map from a panorama to one fisheye view (CSR, rows sum to 1).

    Fisheye pixel ``i`` (row-major in the ``S × S`` image) is
    ``Σ data[k] · pano[indices[k]]`` over ``k`` in ``indptr[i]:indptr[i + 1]``,
    with ``pano`` the row-major flattened panorama.  The weights are positive
    and sum to 1 in every row that has any, so a fisheye pixel never exceeds
    the brightest panorama pixel feeding it.

    Parameters
    ----------
    width : int
        Panorama width [px] (height = width / 2).
    size_px : int
        Fisheye side S [px].
    indptr : ndarray of int64, shape (S² + 1,)
    indices : ndarray of int64, shape (nnz,)
        Panorama pixel of each weight, sorted within each row, unique per row.
    data : ndarray of float64, shape (nnz,)
        The weights [-].
    circle : ndarray of bool, shape (S, S)
        Fisheye pixels at least half inside the image circle.
    """

    def __init__(
        self,
        width: int,
        size_px: int,
        indptr: NDArray[np.int64],
        indices: NDArray[np.int64],
        data: NDArray[np.float64],
        circle: NDArray[np.bool_],
    ) -> None:
        self.width, self.height, self.size_px = width, width // 2, size_px
        self.indptr, self.indices, self.data = indptr, indices, data
        self.circle = circle

    @property
    def n_fisheye(self) -> int:
        return self.size_px * self.size_px

    @property
    def n_panorama(self) -> int:
        return self.width * self.height

    def entry_rows(self) -> NDArray[np.int64]:
        """Fisheye pixel (row) of every weight, shape (nnz,)."""
        return np.repeat(np.arange(self.n_fisheye, dtype=np.int64), np.diff(self.indptr))

    @functools.cached_property
    def _ell(
        self,
    ) -> tuple[NDArray[np.integer], NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_]]:
        """The first ``_ELL_WIDTH`` weights of each row, padded with zero weights.

        Returns (panorama pixel (K, S²), int32 where it fits; weight (K, S²); rows
        holding more than ``_ELL_COMMON`` weights; rows holding more than K), slot-major
        so that each slot is gathered as one contiguous vector.
        """
        counts = np.diff(self.indptr)
        k = _ELL_WIDTH
        slot = np.arange(self.indices.size) - np.repeat(self.indptr[:-1], counts)
        main = slot < k
        index_type = np.int32 if self.n_panorama < 2**31 else np.int64
        cols = np.zeros((k, self.n_fisheye), dtype=index_type)
        vals = np.zeros((k, self.n_fisheye))
        rows = self.entry_rows()[main]
        cols[slot[main], rows] = self.indices[main]
        vals[slot[main], rows] = self.data[main]
        return cols, vals, counts > _ELL_COMMON, counts > k

    @functools.cached_property
    def _tiles(self) -> tuple[NDArray[np.int64], NDArray[np.int64], int]:
        """Fisheye tiles fed by each panorama pixel: (pointer (H·W + 1,), tiles, tiles per row)."""
        n, th, tw = self.size_px, _TILE_ROWS, _TILE_COLS
        per_row, n_tiles = -(-n // tw), -(-n // th) * -(-n // tw)
        fy, fx = np.divmod(self.entry_rows(), n)
        tile = (fy // th) * per_row + fx // tw
        key = np.unique(self.indices * n_tiles + tile)
        pixel, tiles = np.divmod(key, n_tiles)
        pointer = np.zeros(self.n_panorama + 1, dtype=np.int64)
        np.cumsum(np.bincount(pixel, minlength=self.n_panorama), out=pointer[1:])
        return pointer, tiles, per_row

    @functools.cached_property
    def _tile_ell(
        self,
    ) -> tuple[NDArray[np.integer], NDArray[np.float64], NDArray[np.int64], NDArray[np.bool_]]:
        """The first ``_ELL_COMMON`` weights of each row, grouped by fisheye tile.

        Returns (panorama pixel (T, K, A), weight (T, K, A), fisheye pixel (T, A),
        rows holding more than K weights (T, A)) for tiles of A pixels; slots of a
        tile that fall outside the image have zero weights and the pixel index S².
        """
        n, th, tw = self.size_px, _TILE_ROWS, _TILE_COLS
        per_row, per_col = -(-n // tw), -(-n // th)
        cols, vals, wide, _ = self._ell
        ty, tx = np.divmod(np.arange(per_row * per_col), per_row)
        dy, dx = np.divmod(np.arange(th * tw), tw)
        y = ty[:, None] * th + dy[None, :]
        x = tx[:, None] * tw + dx[None, :]
        inside = (y < n) & (x < n)
        pixel = np.where(inside, y * n + x, n * n)
        safe = np.minimum(pixel, n * n - 1)
        k = _ELL_COMMON
        tile_cols = np.where(inside[:, None], cols[:k, safe].transpose(1, 0, 2), 0)
        tile_vals = np.where(inside[:, None], vals[:k, safe].transpose(1, 0, 2), 0.0)
        tile_wide = inside & wide[safe]
        return (
            np.ascontiguousarray(tile_cols.astype(cols.dtype)),
            np.ascontiguousarray(tile_vals),
            pixel,
            tile_wide,
        )

    @functools.cached_property
    def torch_csr(self) -> torch.Tensor:
        """The operator as a float32 torch CSR tensor, shape (S², H·W)."""
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # torch's beta notice for sparse CSR
            return torch.sparse_csr_tensor(
                torch.from_numpy(self.indptr),
                torch.from_numpy(self.indices),
                torch.from_numpy(self.data.astype(np.float32)),
                size=(self.n_fisheye, self.n_panorama),
                check_invariants=False,
            )

    def apply(self, pano_flat: NDArray[np.float32]) -> NDArray[np.float32]:
        """Fisheye pixels of panoramas given as columns: (H·W, T) float32 -> (S², T)."""
        dense = torch.from_numpy(np.ascontiguousarray(pano_flat, dtype=np.float32))
        with _one_thread():  # torch's sparse product is several times slower on 2 threads
            return (self.torch_csr @ dense).numpy()

    def prepare(self) -> None:
        """Build the lazy lookup tables now (before threads share the operator)."""
        _ = self._ell, self._tiles, self._tile_ell

    def transpose_apply(self, fisheye_weights: ArrayLike) -> NDArray[np.float64]:
        """Per-panorama-pixel weights ``w_pano = Aᵀ w`` of per-fisheye-pixel weights ``w``.

        ``Σ_i w[i] · view[i] = Σ_j w_pano[j] · pano[j]`` for every panorama, so a
        weighted sum over the view (Ev, a mean luminance) becomes one dot product
        with the panorama.

        Parameters
        ----------
        fisheye_weights : array_like, shape (S²,)
            Weight per fisheye pixel (row-major).

        Returns
        -------
        ndarray of float64, shape (H·W,)
        """
        w = np.asarray(fisheye_weights, dtype=np.float64).reshape(-1)
        if w.size != self.n_fisheye:
            raise ValueError(f"expected {self.n_fisheye} fisheye weights, got {w.size}")
        return np.bincount(
            self.indices, weights=self.data * w[self.entry_rows()], minlength=self.n_panorama
        )

    def rows_near(self, pano_pixels: ArrayLike) -> NDArray[np.int64]:
        """Fisheye pixels (sorted) of the tiles that the given panorama pixels feed.

        A superset of the fisheye pixels fed by ``pano_pixels``: every pixel of
        each ``_TILE_ROWS × _TILE_COLS`` tile of the fisheye holding one of them.
        """
        cols = np.asarray(pano_pixels, dtype=np.int64).reshape(-1)
        if cols.size == 0:
            return np.zeros(0, dtype=np.int64)
        pointer, tiles, per_row = self._tiles
        n, th, tw = self.size_px, _TILE_ROWS, _TILE_COLS
        hit = np.zeros(-(-n // th) * per_row, dtype=bool)
        hit[tiles[_ranges(pointer[cols], pointer[cols + 1])]] = True
        hit = hit.reshape(-1, per_row)
        full = np.repeat(np.repeat(hit, th, axis=0), tw, axis=1)[:n, :n]
        return np.flatnonzero(full)

    def values_near(
        self, pano_pixels: ArrayLike, pano_flat: NDArray
    ) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
        """The pixels of :meth:`rows_near` and their values, in one pass over the tiles.

        Parameters
        ----------
        pano_pixels : array_like of int, shape (M,)
            Panorama pixels (row-major indices) whose fisheye pixels are wanted.
        pano_flat : ndarray, shape (H·W,)
            One flattened panorama.

        Returns
        -------
        rows : ndarray of int64, shape (R,)
            The fisheye pixels of :meth:`rows_near`, sorted the same way.
        values : ndarray of float64, shape (R,)
            Their values, equal to ``row_values(rows, pano_flat)`` (the same sums in
            the same order) [same unit as the panorama].
        """
        cols = np.asarray(pano_pixels, dtype=np.int64).reshape(-1)
        if cols.size == 0:
            return np.zeros(0, dtype=np.int64), np.zeros(0)
        pointer, tiles, per_row = self._tiles
        n, th, tw = self.size_px, _TILE_ROWS, _TILE_COLS
        hit = np.zeros(-(-n // th) * per_row, dtype=bool)
        hit[tiles[_ranges(pointer[cols], pointer[cols + 1])]] = True
        t_ix = np.flatnonzero(hit)
        tile_cols, tile_vals, tile_pixel, tile_wide = self._tile_ell
        products = tile_vals.take(t_ix, axis=0) * pano_flat.take(tile_cols.take(t_ix, axis=0))
        out = products[:, 0] + products[:, 1]  # slot by slot, as row_values sums
        for k in range(2, _ELL_COMMON):
            out += products[:, k]
        rows = tile_pixel.take(t_ix, axis=0).reshape(-1)
        out = out.reshape(-1)
        wide = tile_wide.take(t_ix, axis=0).reshape(-1)
        if th > 1:
            # tile order (tile row, tile column, y, x) -> image order (tile row, y,
            # column, x): tile j of a tile row holding m hit tiles from index s puts
            # its pixel (y, x) at A s + y (tw m) + tw (j - s) + x
            tile_row = t_ix // per_row
            first = np.searchsorted(tile_row, tile_row, "left")
            count = np.searchsorted(tile_row, tile_row, "right") - first
            j = np.arange(t_ix.size)
            y, x = np.divmod(np.arange(th * tw), tw)
            start = first * (th * tw) + (j - first) * tw
            pos = (start[:, None] + x[None, :] + y[None, :] * (count * tw)[:, None]).reshape(-1)
            rows_sorted = np.empty_like(rows)
            rows_sorted[pos] = rows
            out_sorted = np.empty_like(out)
            out_sorted[pos] = out
            wide_sorted = np.empty_like(wide)
            wide_sorted[pos] = wide
            rows, out, wide = rows_sorted, out_sorted, wide_sorted
        if n % th or n % tw:
            keep = rows < self.n_fisheye
            rows, out, wide = rows[keep], out[keep], wide[keep]
        more = self._ell[3]
        sub = np.flatnonzero(wide)
        extra = sub[more.take(rows.take(sub))]
        self._add_beyond_common(rows, out, sub, extra, pano_flat)
        return rows, out

    def row_values(self, rows: ArrayLike, pano_flat: NDArray) -> NDArray[np.float64]:
        """Values [same unit as the panorama] of the fisheye pixels ``rows`` only.

        Parameters
        ----------
        rows : array_like of int, shape (R,)
            Fisheye pixels (row-major indices).
        pano_flat : ndarray, shape (H·W,)
            One flattened panorama.

        Returns
        -------
        ndarray of float64, shape (R,)
            ``Σ data · pano`` per row in float64 (0 for a row without weights).
        """
        r = np.asarray(rows, dtype=np.int64).reshape(-1)
        cols, vals, wide, more = self._ell
        # slot by slot, in slot order; the slots past _ELL_COMMON only where a row
        # has weights there (adding the zero weights would not change the sum)
        out = vals[0].take(r) * pano_flat.take(cols[0].take(r))
        for k in range(1, _ELL_COMMON):
            out += vals[k].take(r) * pano_flat.take(cols[k].take(r))
        sub = np.flatnonzero(wide.take(r))
        extra = np.flatnonzero(more.take(r))
        self._add_beyond_common(r, out, sub, extra, pano_flat)
        return out

    def _add_beyond_common(
        self,
        rows: NDArray[np.int64],
        out: NDArray[np.float64],
        sub: NDArray[np.intp],
        extra: NDArray[np.intp],
        pano_flat: NDArray,
    ) -> None:
        """Add the weights past the common slots: ``sub`` rows' wide slots, ``extra`` rows' rest.

        ``sub`` and ``extra`` index ``rows`` and ``out``; the sums keep slot order.
        """
        cols, vals = self._ell[0], self._ell[1]
        if sub.size:
            rw = rows.take(sub)
            part = out.take(sub)
            for k in range(_ELL_COMMON, _ELL_WIDTH):
                part += vals[k].take(rw) * pano_flat.take(cols[k].take(rw))
            out[sub] = part
        if extra.size:
            starts = self.indptr[rows[extra]] + _ELL_WIDTH
            stops = self.indptr[rows[extra] + 1]
            k = _ranges(starts, stops)
            products = self.data[k] * pano_flat[self.indices[k]]
            out[extra] += np.add.reduceat(products, np.cumsum(stops - starts) - (stops - starts))


class _Samples:
    """The yaw-independent part of a view's sub-samples (for one pitch and panorama size).

    Turning the view about the vertical only adds the yaw to every sub-sample's
    azimuth, so the trigonometry is done once per pitch: azimuth at yaw 0,
    continuous panorama row, the sin θ / θ density, the pixels concerned.
    """

    def __init__(self, width: int, size_px: int, supersample: int, pitch_deg: float) -> None:
        s, n, h = supersample, size_px, width // 2
        sub = (np.arange(s) + 0.5) / s
        c = (np.arange(n)[:, None] + sub[None]).reshape(n, s)  # continuous pixel coordinates
        # one row per fisheye pixel (row i, column j), one column per sub-sample (a, b)
        shape = (n, n, s, s)
        centre = radius = n / 2.0
        dx = np.broadcast_to(c[None, :, None, :] - centre, shape).reshape(n * n, s * s)
        dy = np.broadcast_to(centre - c[:, None, :, None], shape).reshape(n * n, s * s)
        rho = np.hypot(dx, dy)
        inside = rho <= radius
        self.circle = (inside.sum(axis=1) >= 0.5 * s * s).reshape(n, n)
        # only pixels with a sub-sample inside the image circle get weights
        self.pixels = np.flatnonzero(inside.any(axis=1))
        dx, dy, rho, inside = (
            dx[self.pixels],
            dy[self.pixels],
            rho[self.pixels],
            inside[self.pixels],
        )
        theta = rho * (np.pi / 2.0 / radius)
        sin_t = np.sin(theta)
        along = sin_t / np.where(rho > 0, rho, 1.0)
        cam_x, cam_y, cam_z = dx * along, dy * along, np.cos(theta)
        right, up, forward = camera_basis(0.0, pitch_deg)
        east = cam_x * right[0] + cam_y * up[0] + cam_z * forward[0]
        north = cam_x * right[1] + cam_y * up[1] + cam_z * forward[1]
        zenith = cam_x * right[2] + cam_y * up[2] + cam_z * forward[2]
        # panorama coordinates (ndfield.geometry.equirect_pixels_from_directions)
        self.az0_deg = np.degrees(np.arctan2(east, north))
        el_deg = np.degrees(np.arcsin(np.clip(zenith, -1.0, 1.0)))
        self.fy = np.clip((90.0 - el_deg) / 180.0 * h - 0.5, 0.0, h - 1.0)
        # solid angle per unit image area of an equidistant fisheye: sin(theta) / theta
        self.density = np.where(theta > 0, sin_t / np.where(theta > 0, theta, 1.0), 1.0) * inside


def _build_operator(width: int, size_px: int, yaw_deg: float, samples: _Samples) -> ViewOperator:
    """Sparse bilinear resampling of ``s × s`` sub-samples per fisheye pixel (see the module)."""
    n, w, h = size_px, width, width // 2
    pixels, density = samples.pixels, samples.density
    y0 = np.floor(samples.fy)
    ay = samples.fy - y0
    y0 = y0.astype(np.int64)
    y1 = np.minimum(y0 + 1, h - 1)
    fx = ((samples.az0_deg + yaw_deg) % 360.0) / 360.0 * w - 0.5
    x0 = np.floor(fx)
    ax = fx - x0
    x0 = x0.astype(np.int64) % w
    x1 = (x0 + 1) % w
    corner_cols = (y0 * w + x0, y0 * w + x1, y1 * w + x0, y1 * w + x1)
    corner_vals = (
        (1 - ax) * (1 - ay) * density,
        ax * (1 - ay) * density,
        (1 - ax) * ay * density,
        ax * ay * density,
    )
    # Most pixels read all their sub-samples from one bilinear cell (away from the
    # last panorama row, where two corners coincide): their row is that cell's four
    # corners with summed weights.  The others sum equal panorama pixels by sorting.
    same = (corner_cols[0] == corner_cols[0][:, :1]).all(axis=1) & (y0[:, 0] < h - 1)
    one, mixed = np.flatnonzero(same), np.flatnonzero(~same)
    one_cols = np.stack([cc[one, 0] for cc in corner_cols], axis=1)
    one_vals = np.stack([cv[one].sum(axis=1) for cv in corner_vals], axis=1)
    order = np.argsort(one_cols, axis=1)  # x1 < x0 where the columns wrap
    one_cols = np.take_along_axis(one_cols, order, axis=1)
    one_vals = np.take_along_axis(one_vals, order, axis=1)
    one_keep = one_vals > 0
    mix_cols = np.concatenate([cc[mixed] for cc in corner_cols], axis=1)
    mix_vals = np.concatenate([cv[mixed] for cv in corner_vals], axis=1)
    mix_cols[mix_vals <= 0] = w * h  # a sentinel past the last panorama pixel, dropped below
    order = np.argsort(mix_cols, axis=1)
    mix_cols = np.take_along_axis(mix_cols, order, axis=1)
    mix_vals = np.take_along_axis(mix_vals, order, axis=1)
    first = np.ones(mix_cols.shape, dtype=bool)
    first[:, 1:] = mix_cols[:, 1:] != mix_cols[:, :-1]
    first &= mix_cols < w * h
    entry = np.cumsum(first.ravel()) - 1
    used = (mix_cols < w * h).ravel()
    mix_sums = np.bincount(entry[used], weights=mix_vals.ravel()[used], minlength=int(first.sum()))
    counts = np.zeros(n * n, dtype=np.int64)
    counts[pixels[one]] = one_keep.sum(axis=1)
    counts[pixels[mixed]] = first.sum(axis=1)
    indptr = np.zeros(n * n + 1, dtype=np.int64)
    np.cumsum(counts, out=indptr[1:])
    indices = np.empty(int(indptr[-1]), dtype=np.int64)
    data = np.empty(int(indptr[-1]))
    for rows, cols, vals, keep, sums in (
        (pixels[one], one_cols, one_vals, one_keep, None),
        (pixels[mixed], mix_cols, None, first, mix_sums),
    ):
        r_ix, k_ix = np.nonzero(keep)  # row-major: by row, then by slot
        per_row = keep.sum(axis=1)
        rank = np.arange(r_ix.size) - np.repeat(np.cumsum(per_row) - per_row, per_row)
        target = indptr[rows[r_ix]] + rank
        indices[target] = cols[r_ix, k_ix]
        data[target] = vals[r_ix, k_ix] if sums is None else sums
    entry_rows = np.repeat(np.arange(n * n), counts)
    norm = np.bincount(entry_rows, weights=data, minlength=n * n)
    data /= norm[entry_rows]
    return ViewOperator(width, size_px, indptr, indices, data, samples.circle)


class FisheyeViewProjector:
    """Equidistant 180° fisheye views of equirectangular panoramas of one size.

    Parameters
    ----------
    width : int
        Panorama width [px] (height = width / 2).
    size_px : int
        Fisheye side [px].
    supersample : int
        Sub-samples per fisheye pixel side.
    """

    def __init__(self, width: int, size_px: int, supersample: int = 3) -> None:
        if width < 4 or width % 2:
            raise ValueError(f"panorama width must be even and >= 4, got {width}")
        if size_px < 2:
            raise ValueError(f"fisheye size must be at least 2 px, got {size_px}")
        self.width, self.height, self.size_px = width, width // 2, size_px
        self.supersample = supersample
        self._operators: dict[tuple[float, float], ViewOperator] = {}
        self._masks: dict[tuple, NDArray[np.bool_]] = {}
        self._samples: dict[float, _Samples] = {}

    def operator(self, yaw_deg: float, pitch_deg: float = 0.0) -> ViewOperator:
        """The (cached) :class:`ViewOperator` of the view at ``yaw_deg``, ``pitch_deg`` [deg]."""
        key = (round(float(yaw_deg), 9), round(float(pitch_deg), 9))
        if key not in self._operators:
            yaw, pitch = key
            if pitch not in self._samples:
                if not -90.0 <= pitch <= 90.0:
                    raise ValueError(f"pitch {pitch} deg is outside [-90, 90]")
                self._samples[pitch] = _Samples(self.width, self.size_px, self.supersample, pitch)
            self._operators[key] = _build_operator(
                self.width, self.size_px, yaw, self._samples[pitch]
            )
        return self._operators[key]

    def view_mask(
        self, yaw_deg: float, pitch_deg: float = 0.0, valid: ArrayLike | None = None
    ) -> NDArray[np.bool_]:
        """Fisheye pixels that hold data, shape (S, S), as :meth:`project` marks them.

        A pixel counts when it lies in the image circle and, given a panorama
        mask ``valid`` (H, W), when less than half of its weight comes from
        invalid panorama pixels.  Cached per view and mask.
        """
        op = self.operator(yaw_deg, pitch_deg)
        if valid is None:
            return op.circle
        good = np.asarray(valid, dtype=bool)
        if good.shape != (self.height, self.width):
            raise ValueError(f"expected a {self.width}x{self.height} mask, got {good.shape}")
        digest = hashlib.blake2b(np.packbits(good).tobytes(), digest_size=16).digest()
        key = (round(float(yaw_deg), 9), round(float(pitch_deg), 9), digest)
        if key not in self._masks:
            bad = (~good).reshape(-1, 1).astype(np.float32)
            leak = op.apply(bad)[:, 0].reshape(self.size_px, self.size_px)
            if len(self._masks) > 64:
                self._masks.clear()
            self._masks[key] = op.circle & (leak < 0.5)
        return self._masks[key]

    def project(
        self,
        lum_cdm2: ArrayLike,
        yaw_deg: float,
        pitch_deg: float = 0.0,
        valid: ArrayLike | None = None,
    ) -> tuple[NDArray[np.float32], NDArray[np.bool_]]:
        """Views of T panoramas (T, H, W) -> (T, S, S) luminance and (T, S, S) validity."""
        pano = np.asarray(lum_cdm2, dtype=np.float32)
        single = pano.ndim == 2
        if single:
            pano = pano[None]
        if pano.shape[1:] != (self.height, self.width):
            raise ValueError(f"expected panoramas of {self.width}x{self.height}, got {pano.shape}")
        op = self.operator(yaw_deg, pitch_deg)
        n = self.size_px
        views = op.apply(pano.reshape(len(pano), -1).T).T.reshape(len(pano), n, n)
        if valid is None:
            ok = np.broadcast_to(op.circle, views.shape).copy()
        else:
            masks = np.broadcast_to(np.asarray(valid, bool), pano.shape)
            ok = np.stack([self.view_mask(yaw_deg, pitch_deg, m) for m in masks])
        views = np.where(ok, np.maximum(views, 0.0), 0.0).astype(np.float32)
        return (views[0], ok[0]) if single else (views, ok)

    def __call__(
        self,
        pano: ArrayLike,
        yaw_deg: float,
        pitch_deg: float,
        size_px: int,
        valid: ArrayLike | None = None,
    ) -> tuple[NDArray[np.float32], NDArray[np.bool_]]:
        """The ``projector`` interface of :func:`ndfield.model.glare.panorama_dgp.dgp_panoramas`."""
        if size_px != self.size_px:
            raise ValueError(f"this projector makes {self.size_px} px views, not {size_px}")
        return self.project(pano, yaw_deg, pitch_deg, valid)
