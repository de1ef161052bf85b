"""Daylight Glare Probability on fisheye views, computed as evalglare 3.06 does.

The Daylight Glare Probability (Wienold & Christoffersen 2006) is evaluated on
stacks of fisheye luminance images, batched over views and hours: the
per-pixel work (vertical illuminance, average luminance, glare-source
thresholding) is one matrix product and one comparison over the whole stack;
only the grouping of the (few) glare-source pixels runs per image.  For
views cut from panoramas (:func:`dgp_panoramas`, a year of predicted hours)
the fisheyes are not even formed: each view is a fixed convex linear map of
the panorama, so Ev and the mean luminance are dot products with per-view
panorama weights, and only the fisheye pixels fed by panorama pixels above the
threshold are evaluated and grouped.

Image convention
----------------
Images are ``(S, S)`` arrays of luminance [cd/m²], row 0 at the top, column 0
at the left, the view direction at the image centre, "up" towards row 0.  The
view frame used for directions is x = right, y = up, z = view direction.

What is computed (evalglare 3.06, default options)
--------------------------------------------------
* **Pixels.**  For an angular (equidistant, ``-vta``) fisheye the off-axis
  angle of a pixel centre is ``θ = fov · ρ / S`` (ρ the distance from the image
  centre [px]); its solid angle is the spherical quadrilateral spanned by its
  four corner rays; a pixel counts only if its centre is ≤ 90° off axis.
  ``-vth`` pictures use Radiance's hemispherical mapping the same way; other
  projections enter through :func:`geometry_from_arrays`.
* **Ev** = Σ L cos θ ω [lux];  ``av_lum`` = Σ L ω / Σ ω [cd/m²].
* **Glare-source pixels:** ``L > threshold``; by default a fixed 2000 cd/m².
  evalglare's ``-b x`` maps to ``threshold_cdm2=x`` for x > 100 and to
  ``threshold_factor=x`` (× the task luminance, or × ``av_lum`` when no task is
  given) for x ≤ 100.
* **Grouping (search radius r, default 0.2 rad).**  evalglare compares twice
  the angular separation of two pixels with r, so pixels join one source when
  they lie within r/2 of each other.  Its first scan assigns each pixel to the
  first source found within r/2 and its second scan merges sources that face
  each other; the result is the single-linkage grouping at r/2, which is what
  is computed here (8-connected components, then components whose closest
  pixels are within r/2 are joined).
* **Peak extraction** (on by default): pixels at or above 50,000 cd/m² are
  taken out of their source and grouped the same way into separate sources
  (so the sun is its own source).  As in evalglare it is skipped when the
  search radius is below one pixel (images below about 45 px for 180°).
* **Each source:** L_s = Σ L ω / Σ ω, ω_s = Σ ω, and the position index P at
  the L·ω-weighted centroid, truncated to an integer pixel as evalglare does
  (in its coordinates: x = column, y = rows counted from the bottom).
* **Position index:** Guth above the line of sight,
  ``P = exp[(35.2 − 0.31889τ − 1.22e^(−2τ/9))·10⁻³σ + (21 + 0.26667τ − 0.002963τ²)·10⁻⁵σ²]``,
  Iwata/Kikuchi below it, ``β = atan(tan σ √(1 + 0.3225 cos²τ))``,
  ``P = exp(6.49·10⁻³β + 21·10⁻⁵β²)``; σ, τ in degrees; P capped at 16.
* **DGP** = 5.87·10⁻⁵ Ev + 0.092 log10(1 + Σ L_s² ω_s / (P² Ev^1.87)) + 0.159,
  capped at 1.  The published constants are 9.18·10⁻² and 0.16 (Wienold &
  Christoffersen 2006); evalglare's code uses 0.092 and 0.159, and so does
  this module, so that its numbers can be compared with evalglare's.
* **Low-light correction** (off by default, evalglare ``-C l+``): DGP is
  multiplied by ``e^(0.024Ev−4) / (1 + e^(0.024Ev−4))`` when Ev < 1000 lux.
* **Classes:** imperceptible (DGP ≤ 0.35), perceptible (≤ 0.40), disturbing
  (≤ 0.45), intolerable (> 0.45).

Contents
--------
* this module: :func:`dgp_batch_wienold2006` (stack ``(N, S, S)`` ->
  :class:`DgpBatch`), :func:`dgp_wienold2006` (one view -> :class:`GlareResult`),
  :func:`default_view_yaws_deg`;
* :mod:`~ndfield.model.glare.panorama_dgp`: :func:`dgp_panoramas`
  (equirectangular panoramas -> views -> DGP, the annual path);
* :mod:`~ndfield.model.glare.fisheye_geometry`: :func:`fisheye_geometry_vta`,
  :func:`fisheye_geometry_radiance` (``-vta``/``-vth`` exactly as evalglare
  builds them), :func:`geometry_from_arrays`;
* :mod:`~ndfield.model.glare.dgp_formulas`: :func:`position_index_guth_iwata`,
  :func:`dgp_formula_wienold2006`, :func:`low_light_factor_wienold2006`,
  :func:`dgp_class`, :func:`task_luminance`;
* :mod:`~ndfield.model.glare.glare_sources`: the grouping of source pixels.

The names of the last three are re-exported here.

Agreement with evalglare
------------------------
On generated fisheyes (discs, windows, suns, speckled surfaces; 200-512 px;
``tests/model/glare/test_dgp.py``) DGP and Ev agree with the evalglare 3.06 binary
to its printed digits, source counts included, for the default options and for
``-b``, ``-r``, ``-x`` and ``-C l+``.  Known, deliberate differences:

* The grouping is the exact single-linkage result that evalglare's greedy
  scans approximate, so two sources of exactly equal solid angle facing each
  other (which its merge rule leaves apart) are joined, and below about 45 px
  (where evalglare runs only its first, order-dependent scan) sources may group
  differently.
* Where a source's centroid falls on a pixel row or column (a sun one pixel
  high), the centroid is snapped to that integer before truncation, which
  picked the same pixel as evalglare in 140 of 140 such test cases; a
  different floating-point history in evalglare could still pick the pixel
  below (P then differs by one pixel).
* evalglare's neighbour search starts at the pixel itself, where
  ``acos(d·d)`` is NaN whenever rounding makes ``d·d`` exceed 1; the search
  then skips that pixel's own row, so two one-pixel peaks side by side in a
  row can stay two sources there (seen once in 80 test images, ΔDGP 2·10⁻⁵).
  They are one source here.
* Smoothing (``-s``), task-area colouring, masks, zones and the other glare
  indices (DGI, UGR, ...) are not implemented.
* Files are read with the luminance weights of their own primaries
  (:mod:`ndfield.units`); evalglare always uses Radiance's.  Grey pixels give
  the same luminance either way.

References
----------
.. [1] J. Wienold, J. Christoffersen, "Evaluation methods and development of a
   new glare prediction model for daylight environments with the use of CCD
   cameras", Energy and Buildings 38 (2006) 743-757,
   doi:10.1016/j.enbuild.2006.03.017.
.. [2] J. Wienold, evalglare 3.06 (Radiance), Fraunhofer ISE / EPFL; source
   ``src/util/evalglare.c`` and ``pictool.c`` of the Radiance distribution.
.. [3] T. Iwata, M. Tokura, "Position index for a glare source located below
   the line of vision", Lighting Research & Technology 29 (1997) 172-178, in
   the form of CIE 2010 with T. Kikuchi's correction (evalglare 3.02).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ndfield.model.glare.dgp_formulas import (
    DGP_CLASS_LIMITS,
    GlareOptions,
    dgp_class,
    dgp_formula_wienold2006,
    low_light_factor_wienold2006,
    position_index_guth_iwata,
    task_luminance,
)
from ndfield.model.glare.fisheye_geometry import (
    FisheyeGeometry,
    GlareViewError,
    fisheye_geometry_radiance,
    fisheye_geometry_vta,
    geometry_from_arrays,
)
from ndfield.model.glare.glare_sources import GlareSource, _link_groups

__all__ = [
    "DGP_CLASS_LIMITS",
    "GlareOptions",
    "FisheyeGeometry",
    "GlareSource",
    "GlareResult",
    "DgpBatch",
    "GlareViewError",
    "fisheye_geometry_vta",
    "fisheye_geometry_radiance",
    "geometry_from_arrays",
    "position_index_guth_iwata",
    "dgp_formula_wienold2006",
    "low_light_factor_wienold2006",
    "dgp_class",
    "task_luminance",
    "dgp_wienold2006",
    "dgp_batch_wienold2006",
    "default_view_yaws_deg",
]


@dataclasses.dataclass(frozen=True)
class GlareResult:
    """DGP of one view.

    Attributes
    ----------
    dgp : float
        Daylight Glare Probability (after the low-light correction if asked).
    ev_lux : float
        Vertical illuminance at the eye [lux].
    av_lum_cdm2 : float
        ω-weighted mean luminance of the view [cd/m²].
    threshold_cdm2 : float
        Glare-source threshold used [cd/m²].
    glare_class : str
        imperceptible, perceptible, disturbing or intolerable.
    sources : tuple of GlareSource
    """

    dgp: float
    ev_lux: float
    av_lum_cdm2: float
    threshold_cdm2: float
    glare_class: str
    sources: tuple[GlareSource, ...]

    def as_dict(self) -> dict:
        """JSON-ready dictionary."""
        out = dataclasses.asdict(self)
        out["sources"] = [dataclasses.asdict(s) for s in self.sources]
        return out


@dataclasses.dataclass(frozen=True)
class DgpBatch:
    """DGP of a stack of views.

    Attributes
    ----------
    dgp, ev_lux, av_lum_cdm2, threshold_cdm2 : ndarray, shape (N,)
        Per view: DGP, Ev [lux], mean luminance [cd/m²], threshold [cd/m²].
    n_sources : ndarray of int, shape (N,)
    source_view : ndarray of int, shape (M,)
        View index of each of the M sources (sorted by view).
    source_lum_cdm2, source_omega_sr, source_position_index : ndarray, shape (M,)
    source_row, source_col : ndarray, shape (M,)
        L·ω-weighted centroid [px], row 0 at the top.
    source_sigma_deg : ndarray, shape (M,)
    source_n_pixels : ndarray of int, shape (M,)
    source_peak : ndarray of bool, shape (M,)
    """

    dgp: NDArray[np.float64]
    ev_lux: NDArray[np.float64]
    av_lum_cdm2: NDArray[np.float64]
    threshold_cdm2: NDArray[np.float64]
    n_sources: NDArray[np.int64]
    source_view: NDArray[np.int64]
    source_lum_cdm2: NDArray[np.float64]
    source_omega_sr: NDArray[np.float64]
    source_position_index: NDArray[np.float64]
    source_row: NDArray[np.float64]
    source_col: NDArray[np.float64]
    source_sigma_deg: NDArray[np.float64]
    source_n_pixels: NDArray[np.int64]
    source_peak: NDArray[np.bool_]

    @property
    def glare_class(self) -> NDArray[np.str_]:
        """Class name per view."""
        return dgp_class(self.dgp)

    def __len__(self) -> int:
        return int(self.dgp.size)

    def result(self, i: int) -> GlareResult:
        """The :class:`GlareResult` of view ``i``."""
        sel = np.nonzero(self.source_view == i)[0]
        sources = tuple(
            GlareSource(
                lum_cdm2=float(self.source_lum_cdm2[k]),
                omega_sr=float(self.source_omega_sr[k]),
                position_index=float(self.source_position_index[k]),
                row=float(self.source_row[k]),
                col=float(self.source_col[k]),
                sigma_deg=float(self.source_sigma_deg[k]),
                n_pixels=int(self.source_n_pixels[k]),
                peak=bool(self.source_peak[k]),
            )
            for k in sel
        )
        return GlareResult(
            dgp=float(self.dgp[i]),
            ev_lux=float(self.ev_lux[i]),
            av_lum_cdm2=float(self.av_lum_cdm2[i]),
            threshold_cdm2=float(self.threshold_cdm2[i]),
            glare_class=str(dgp_class(self.dgp[i])),
            sources=sources,
        )


# --------------------------------------------------------------------------- main entry


def _view_name(labels: Sequence[str] | None, i: int) -> str:
    return labels[i] if labels is not None else f"view {i}"


def dgp_batch_wienold2006(
    lum_cdm2: ArrayLike,
    geometry: FisheyeGeometry | None = None,
    *,
    glare: GlareOptions | None = None,
    task_lum_cdm2: ArrayLike | None = None,
    valid: ArrayLike | None = None,
    labels: Sequence[str] | None = None,
    chunk: int = 32,
    workers: int = 1,
    **changes,
) -> DgpBatch:
    """DGP (Wienold & Christoffersen 2006, as evalglare 3.06) of a stack of fisheye views.

    Parameters
    ----------
    lum_cdm2 : array_like, shape (N, S, S) or (S, S)
        Luminance [cd/m²], row 0 at the top.  float32 input avoids a copy.
    geometry : FisheyeGeometry, optional
        Pixel geometry; default :func:`fisheye_geometry_vta` (S, 180°).
    glare : GlareOptions, optional
        evalglare's options (default ``GlareOptions()``, evalglare's defaults);
        keyword arguments named as its fields change them
        (``threshold_factor=5``, ``low_light=True`` ...).
    task_lum_cdm2 : array_like, shape (N,) or scalar, optional
        Task luminance [cd/m²] (see :func:`task_luminance`), for a threshold factor.
    valid : array_like of bool, shape (N, S, S) or (S, S), optional
        Pixels holding data per view (e.g. from a panorama projection); others
        are ignored.  A view left with no valid pixel is an error.
    labels : sequence of str, optional
        A name per view (hour and view direction) used in error messages.
    chunk : int
        Views processed per block (bounds the temporary memory).
    workers : int
        Threads working on blocks at once (numpy and OpenCV release the GIL
        for the per-pixel work).

    Returns
    -------
    DgpBatch

    Raises
    ------
    GlareViewError
        If a view has no valid pixels or holds negative, NaN or infinite
        luminance; the message names the view.
    """
    options = dataclasses.replace(glare or GlareOptions(), **changes)
    lum = _view_stack(lum_cdm2)
    n, s = lum.shape[0], lum.shape[1]
    if labels is not None and len(labels) != n:
        raise ValueError(f"{len(labels)} labels for {n} views")
    geo = geometry if geometry is not None else fisheye_geometry_vta(s)
    if geo.size_px != s:
        raise ValueError(f"geometry is {geo.size_px} px, images are {s} px")
    if geo.omega_total_sr <= 0:
        raise GlareViewError(
            f"{_view_name(labels, 0)}: the {geo.projection} view has no valid pixels"
        )
    job = _BatchJob(
        flat=lum.reshape(n, s * s),
        geo=geo,
        options=options,
        valid=None if valid is None else np.broadcast_to(np.asarray(valid, dtype=bool), (n, s, s)),
        task=None
        if task_lum_cdm2 is None
        else np.broadcast_to(np.asarray(task_lum_cdm2, dtype=np.float64), (n,)),
        labels=labels,
        chunk=chunk,
    )
    return job.run(workers)


def _view_stack(lum_cdm2: ArrayLike) -> NDArray[np.floating]:
    """Luminance as an (N, S, S) float stack (one view gains a leading axis)."""
    lum = np.asarray(lum_cdm2)
    if lum.ndim == 2:
        lum = lum[None]
    if lum.ndim != 3 or lum.shape[1] != lum.shape[2]:
        raise ValueError(f"expected (N, S, S) square fisheye luminance, got shape {lum.shape}")
    if lum.dtype != np.float32 and lum.dtype != np.float64:
        lum = lum.astype(np.float32)
    return lum


@dataclasses.dataclass
class _BatchJob:
    """One DGP batch, worked through in blocks of ``chunk`` views.

    ``flat`` holds the views as rows of S² pixels; ``valid`` (N, S, S) and
    ``task`` (N,) are optional.  Blocks fill ``ev``/``av``/``thr`` in place and
    return the glare sources of their views, so threads can share one job.
    """

    flat: NDArray[np.floating]
    geo: FisheyeGeometry
    options: GlareOptions
    valid: NDArray[np.bool_] | None
    task: NDArray[np.float64] | None
    labels: Sequence[str] | None
    chunk: int
    ev: NDArray[np.float64] = dataclasses.field(init=False)
    av: NDArray[np.float64] = dataclasses.field(init=False)
    thr: NDArray[np.float64] = dataclasses.field(init=False)

    def __post_init__(self) -> None:
        n = self.flat.shape[0]
        self.ev, self.av, self.thr = np.empty(n), np.empty(n), np.empty(n)

    def run(self, workers: int) -> DgpBatch:
        """Every block, on ``workers`` threads when there are several blocks."""
        for cached in ("weights", "flat_valid", "flat_dirs", "flat_omega", "flat_row_col"):
            getattr(self.geo, cached)  # fill the caches before threads share the geometry
        _ = self.geo.position_index
        n = self.flat.shape[0]
        starts = list(range(0, n, self.chunk))
        src_parts: list[tuple] = []
        if workers > 1 and len(starts) > 1:
            from concurrent.futures import ThreadPoolExecutor

            with ThreadPoolExecutor(workers) as pool:
                for parts in pool.map(self.block, starts):
                    src_parts.extend(parts)
        else:
            for start in starts:
                src_parts.extend(self.block(start))
        return _batch_from_sources(n, self.ev, self.av, self.thr, src_parts, self.options.low_light)

    def block(self, start: int) -> list[tuple]:
        """Ev, mean luminance and threshold of one block, then its sources."""
        stop = min(self.flat.shape[0], start + self.chunk)
        flat = self.flat[start:stop]
        vmask = None
        if self.valid is not None:
            vmask = self.valid[start:stop].reshape(stop - start, -1)
        self._levels(start, flat, vmask)
        neg = np.nonzero(flat.min(axis=1) < 0)[0]
        if neg.size:
            raise GlareViewError(
                f"{_view_name(self.labels, start + int(neg[0]))}: negative luminance values"
            )
        return self._sources(start, flat, vmask)

    def _levels(
        self, start: int, flat: NDArray[np.floating], vmask: NDArray[np.bool_] | None
    ) -> None:
        """Fill Ev [lux], mean luminance and threshold [cd/m²] of the block's views."""
        geo, stop = self.geo, start + flat.shape[0]
        if vmask is None:
            e, a = (flat @ geo.weights.astype(flat.dtype, copy=False)).T
            omega_tot = np.full(flat.shape[0], geo.omega_total_sr)
        else:
            vmask = vmask & geo.flat_valid
            wflat = np.where(vmask, flat, 0)
            e = wflat @ geo.ev_weights.astype(flat.dtype)
            a = wflat @ geo.omega_weights.astype(flat.dtype)
            omega_tot = (vmask.astype(np.float32) @ geo.omega_weights).astype(np.float64)
        bad = ~np.isfinite(e) | ~np.isfinite(a)
        for k in np.nonzero(bad | (omega_tot <= 0))[0]:
            name = _view_name(self.labels, start + int(k))
            if omega_tot[k] <= 0:
                raise GlareViewError(f"{name}: no valid pixels in the view")
            raise GlareViewError(f"{name}: luminance holds NaN or infinite values")
        self.ev[start:stop] = e
        self.av[start:stop] = a / omega_tot
        task = None if self.task is None else self.task[start:stop]
        self.thr[start:stop] = self.options.thresholds(self.av[start:stop], task)

    def _sources(
        self, start: int, flat: NDArray[np.floating], vmask: NDArray[np.bool_] | None
    ) -> list[tuple]:
        """The glare sources of each view of the block, from its pixels above threshold."""
        geo, options = self.geo, self.options
        thr = self.thr[start : start + flat.shape[0]]
        vi, pi = np.divmod(np.flatnonzero(flat > thr.astype(flat.dtype)[:, None]), flat.shape[1])
        keep = geo.flat_valid[pi]
        if vmask is not None:
            keep &= vmask[vi, pi]
        vi, pi = vi[keep], pi[keep]
        do_peaks = options.extracts_peaks(geo)
        bounds = np.searchsorted(vi, np.arange(flat.shape[0] + 1))
        parts: list[tuple] = []
        for k in np.nonzero(np.diff(bounds))[0]:
            pix = pi[bounds[k] : bounds[k + 1]]
            vals = flat[k, pix].astype(np.float64)
            part = _sources_of_view(
                pix, vals, geo, options.cos_link, do_peaks, options.peak_limit_cdm2
            )
            parts.append((start + int(k),) + part)
        return parts


def _sources_of_view(
    pix: NDArray[np.intp],
    vals: NDArray[np.float64],
    geo: FisheyeGeometry,
    cos_link: float,
    do_peaks: bool,
    peak_limit: float,
    cell_pairs: bool = False,
) -> tuple[NDArray, ...]:
    """Group one view's source pixels and return the per-source values.

    ``cell_pairs`` is passed to :func:`_link_groups`.
    """
    s = geo.size_px
    flat_rows, flat_cols = geo.flat_row_col
    rows, cols = flat_rows.take(pix), flat_cols.take(pix)
    safe = geo.safe_radius_px(math.acos(cos_link))
    labels = _link_groups(rows, cols, pix, geo.flat_dirs, cos_link, safe, cell_pairs)
    n_groups = int(labels.max()) + 1
    sel = None
    if do_peaks and vals.max() > peak_limit:
        sel = np.flatnonzero(vals >= peak_limit)
        peak_labels = _link_groups(
            rows[sel], cols[sel], pix[sel], geo.flat_dirs, cos_link, safe, cell_pairs
        )
        labels = labels.copy()
        labels[sel] = n_groups + peak_labels
        present = np.bincount(labels) > 0  # drop groups left without pixels
        labels = (np.cumsum(present) - 1)[labels]
        n_groups = int(present.sum())
    om = geo.flat_omega.take(pix)
    lw = vals * om
    x_pict = cols.astype(np.float64)
    if n_groups == 1:  # plain sums
        w_om = np.array([om.sum()])
        w_lw = np.array([lw.sum()])
        # (elementwise products: a BLAS dot would wake its threads for one sum)
        cx = np.array([(x_pict * lw).sum()]) / w_lw
        cy = (s - 1) - np.array([(rows * lw).sum()]) / w_lw
        npx = np.array([pix.size])
    else:
        w_om = np.bincount(labels, weights=om, minlength=n_groups)
        w_lw = np.bincount(labels, weights=lw, minlength=n_groups)
        cx = np.bincount(labels, weights=x_pict * lw, minlength=n_groups) / w_lw
        cy = (s - 1) - np.bincount(labels, weights=rows * lw, minlength=n_groups) / w_lw
        npx = np.bincount(labels, minlength=n_groups)
    # A centroid on a pixel coordinate (a source one pixel high or wide) comes out
    # of evalglare's running mean as that integer; snap rounding noise to it
    # before truncating, or the truncation would pick the pixel below.
    cx = np.where(np.abs(cx - np.round(cx)) < 1e-9, np.round(cx), cx)
    cy = np.where(np.abs(cy - np.round(cy)) < 1e-9, np.round(cy), cy)
    ix = np.clip(cx.astype(np.intp), 0, s - 1)
    iy = np.clip(cy.astype(np.intp), 0, s - 1)
    centre_pix = (s - 1 - iy) * s + ix
    p = geo.position_index[centre_pix]
    sigma = np.degrees(np.arccos(np.clip(geo.flat_dirs[centre_pix, 2], -1.0, 1.0)))
    peak = np.zeros(n_groups)
    if sel is not None and sel.size:
        peak[labels[sel]] = 1.0
    lum_s = w_lw / w_om
    row_c = (s - 1) - cy
    return lum_s, w_om, p, row_c, cx, sigma, npx.astype(np.float64), peak


def dgp_wienold2006(
    lum_cdm2: ArrayLike, geometry: FisheyeGeometry | None = None, **options
) -> GlareResult:
    """DGP of one fisheye view; the options are those of :func:`dgp_batch_wienold2006`.

    Parameters
    ----------
    lum_cdm2 : array_like, shape (S, S)
        Luminance [cd/m²] of a square fisheye, row 0 at the top.
    geometry : FisheyeGeometry, optional
        Default: angular fisheye (``-vta``) of 180°.

    Examples
    --------
    >>> r = dgp_wienold2006(np.full((64, 64), 500.0, np.float32))
    >>> round(r.ev_lux, 0), r.glare_class
    (1571.0, 'imperceptible')
    """
    lum = np.asarray(lum_cdm2)
    if lum.ndim != 2:
        raise ValueError(f"expected one (S, S) image, got shape {lum.shape}")
    return dgp_batch_wienold2006(lum[None], geometry, **options).result(0)


def default_view_yaws_deg(n_views: int = 10, start_deg: float = 0.0) -> NDArray[np.float64]:
    """Yaw of ``n_views`` horizontal views at equal steps (36° for 10) [deg east of north].

    >>> default_view_yaws_deg(4).tolist()
    [0.0, 90.0, 180.0, 270.0]
    """
    if n_views < 1:
        raise ValueError(f"need at least one view, got {n_views}")
    return (start_deg + np.arange(n_views) * 360.0 / n_views) % 360.0


def _batch_from_sources(
    n: int,
    ev: NDArray[np.float64],
    av: NDArray[np.float64],
    thr: NDArray[np.float64],
    src_parts: list[tuple],
    low_light: bool,
) -> DgpBatch:
    """Assemble a :class:`DgpBatch` from per-view values and ``_sources_of_view`` parts."""
    if src_parts:
        view_ix = np.concatenate([np.full(p[1].size, p[0]) for p in src_parts])
        cols = [np.concatenate([p[j] for p in src_parts]) for j in range(1, 9)]
    else:
        view_ix = np.zeros(0, dtype=np.int64)
        cols = [np.zeros(0) for _ in range(8)]
    s_lum, s_om, s_p, s_row, s_col, s_sig, s_npx, s_peak = cols
    glare_sum = np.bincount(view_ix, weights=s_lum**2 * s_om / s_p**2, minlength=n)
    dgp = dgp_formula_wienold2006(ev, glare_sum)
    if low_light:
        dgp = dgp * low_light_factor_wienold2006(ev)
    return DgpBatch(
        dgp=dgp,
        ev_lux=ev,
        av_lum_cdm2=av,
        threshold_cdm2=thr,
        n_sources=np.bincount(view_ix, minlength=n).astype(np.int64),
        source_view=view_ix.astype(np.int64),
        source_lum_cdm2=s_lum,
        source_omega_sr=s_om,
        source_position_index=s_p,
        source_row=s_row,
        source_col=s_col,
        source_sigma_deg=s_sig,
        source_n_pixels=s_npx.astype(np.int64),
        source_peak=s_peak.astype(bool),
    )
