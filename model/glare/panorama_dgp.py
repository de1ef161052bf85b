"""DGP of views cut from equirectangular panoramas: the annual path.

:func:`dgp_panoramas` evaluates fisheye views of a stack of panoramas as
:func:`~ndfield.model.glare.dgp.dgp_batch_wienold2006` would evaluate the
projected fisheyes; with the sparse projector of
:mod:`ndfield.model.glare.view_projector` the fisheyes are never formed (each
view is a fixed convex linear map of the panorama, so Ev and the mean
luminance are dot products with precomputed weights and only the fisheye pixels
fed by panorama pixels above the threshold are evaluated).
"""

from __future__ import annotations

import contextlib
import dataclasses
from collections.abc import Callable, Sequence

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from ndfield.model.glare.dgp import (
    DgpBatch,
    _batch_from_sources,
    _sources_of_view,
    default_view_yaws_deg,
    dgp_batch_wienold2006,
)
from ndfield.model.glare.dgp_formulas import GlareOptions
from ndfield.model.glare.fisheye_geometry import (
    FisheyeGeometry,
    GlareViewError,
    fisheye_geometry_vta,
)

__all__ = ["dgp_panoramas"]

_PROJECTORS: dict[tuple[int, int], object] = {}


def _default_projector(width: int, size_px: int):  # noqa: ANN202 - a projector callable
    """A cached sparse projector when the fisheye is at least as fine as the panorama.

    (Each fisheye pixel then spans less than a panorama pixel, where bilinear
    sub-sampling is exact enough; finer panoramas go through
    :func:`ndfield.geometry.panorama_to_fisheye`, which block-averages first.)
    """
    from ndfield.geometry import panorama_to_fisheye
    from ndfield.model.glare.view_projector import FisheyeViewProjector

    if 180.0 / size_px > 360.0 / width:
        return panorama_to_fisheye
    key = (width, size_px)
    if key not in _PROJECTORS:
        _PROJECTORS[key] = FisheyeViewProjector(width, size_px)
    return _PROJECTORS[key]


def dgp_panoramas(
    lum_cdm2: ArrayLike,
    yaw_deg: ArrayLike | None = None,
    pitch_deg: float = 0.0,
    size_px: int = 512,
    *,
    valid: ArrayLike | None = None,
    hour_labels: Sequence[str] | None = None,
    projector: Callable[..., tuple[NDArray, NDArray]] | None = None,
    **options,
) -> DgpBatch:
    """DGP of fisheye views cut from equirectangular luminance panoramas.

    Each panorama is projected to ``size_px`` angular (``-vta``, 180°) fisheyes
    looking at each yaw (with :func:`ndfield.geometry.panorama_to_fisheye`,
    flux-conserving), and all views of all panoramas are evaluated as
    :func:`dgp_batch_wienold2006` evaluates them.

    With the sparse projector of :mod:`ndfield.model.glare.view_projector` (the
    default whenever the fisheye is at least as fine as the panorama) the
    fisheyes are never formed: every view is a fixed convex linear map of the
    panorama, so Ev, the mean luminance and the solid angle of the valid pixels
    are dot products of the panorama with weights precomputed per view, and a
    fisheye pixel can only exceed the glare-source threshold where a panorama
    pixel feeding it does.  Only those fisheye pixels are evaluated and handed
    to the same source grouping, peak extraction and source terms, so the cost
    follows the glare sources' area, not the image size.  The results equal
    those of the projected fisheyes to float rounding (the fisheye pixels here
    are summed in float64, the projected fisheyes hold float32; a pixel within
    about 10⁻⁶ of the threshold may fall on the other side).  Panoramas with
    negative or non-finite values, and other projectors, take the projection
    path.

    Parameters
    ----------
    lum_cdm2 : array_like, shape (T, H, 2H) or (H, 2H)
        Luminance panoramas [cd/m²] (see :mod:`ndfield.units` for the layout).
    yaw_deg : array_like, shape (V,), optional
        View azimuths [deg east of north]; default :func:`default_view_yaws_deg`.
    pitch_deg : float
        View elevation [deg].
    size_px : int
        Fisheye side [px] (evalglare recommends ≥ 800; 512 keeps a 0.5° sun at
        about 20 pixels).
    valid : array_like of bool, shape (T, H, 2H) or (H, 2H), optional
        Panorama pixels holding data.
    hour_labels : sequence of str, shape (T,), optional
        Names of the panoramas (hours) for error messages.
    projector : callable, optional
        Replacement for ``panorama_to_fisheye`` with the same call
        ``projector(pano, yaw_deg, pitch_deg, size_px, valid=...) -> (img, valid)``
        producing 180° angular fisheyes (e.g. one that caches its sampling maps).
    **options
        The options of :func:`dgp_batch_wienold2006` (threshold, search radius,
        peak extraction, low-light correction; ``workers`` threads share the
        hours, ``chunk`` only matters for the projection path).

    Returns
    -------
    DgpBatch
        N = T·V views, hour-major: view ``v`` of hour ``t`` is entry ``t·V + v``.
    """
    from ndfield.model.glare.view_projector import FisheyeViewProjector

    pano = np.asarray(lum_cdm2, dtype=np.float32)
    if pano.ndim == 2:
        pano = pano[None]
    if pano.ndim != 3 or pano.shape[2] != 2 * pano.shape[1]:
        raise ValueError(f"expected (T, H, 2H) luminance panoramas, got shape {pano.shape}")
    if projector is None:
        projector = _default_projector(pano.shape[2], size_px)
    yaws = default_view_yaws_deg() if yaw_deg is None else np.atleast_1d(np.asarray(yaw_deg, float))
    n_hours, n_views = pano.shape[0], yaws.size
    pvalid = None
    if valid is not None:
        pvalid = np.broadcast_to(np.asarray(valid, dtype=bool), pano.shape)
    names = [
        f"{hour_labels[t] if hour_labels is not None else f'panorama {t}'}, view {v} "
        f"(yaw {yaw:g} deg, pitch {pitch_deg:g} deg)"
        for t in range(n_hours)
        for v, yaw in enumerate(yaws)
    ]
    linear = (
        isinstance(projector, FisheyeViewProjector)
        and projector.size_px == size_px
        and projector.width == pano.shape[2]
        and n_views > 0
        and bool(np.isfinite(pano).all())
        and not bool((pano < 0).any())
    )
    if linear:
        return _dgp_panoramas_linear(
            pano, yaws, float(pitch_deg), projector, pvalid, names, **options
        )
    return _dgp_panoramas_projected(
        pano, yaws, pitch_deg, size_px, projector, pvalid, names, options
    )


def _dgp_panoramas_projected(
    pano: NDArray[np.float32],
    yaws: NDArray[np.float64],
    pitch_deg: float,
    size_px: int,
    projector: Callable[..., tuple[NDArray, NDArray]],
    pvalid: NDArray[np.bool_] | None,
    names: list[str],
    options: dict,
) -> DgpBatch:
    """:func:`dgp_panoramas` by projecting every fisheye and running the batch DGP on them."""
    n_hours, n_views = pano.shape[0], yaws.size
    views = np.empty((n_hours * n_views, size_px, size_px), dtype=np.float32)
    masks = np.empty((n_hours * n_views, size_px, size_px), dtype=bool)
    batched = getattr(projector, "project", None)
    for v, yaw in enumerate(yaws):
        if batched is not None:  # all hours of a view in one call
            try:
                img, ok = batched(pano, float(yaw), float(pitch_deg), valid=pvalid)
            except (ValueError, cv2.error) as error:
                raise GlareViewError(
                    f"view {v} (yaw {yaw:g} deg): projection failed: {error}"
                ) from error
            views[v::n_views] = img
            masks[v::n_views] = ok
            continue
        for t in range(n_hours):
            try:
                img, ok = projector(
                    pano[t],
                    float(yaw),
                    float(pitch_deg),
                    size_px,
                    valid=None if pvalid is None else pvalid[t],
                )
            except (ValueError, cv2.error) as error:
                raise GlareViewError(
                    f"{names[t * n_views + v]}: projection failed: {error}"
                ) from error
            views[t * n_views + v] = img
            masks[t * n_views + v] = ok
    return dgp_batch_wienold2006(
        views, fisheye_geometry_vta(size_px), valid=masks, labels=names, **options
    )


#: Relative margin below the threshold for the panorama pixels that may feed a source
#: pixel (a fisheye pixel is a convex combination; the margin covers its rounding).
_CANDIDATE_MARGIN = 1e-5

_VIEW_WEIGHTS: dict[tuple, tuple[NDArray[np.float64], NDArray[np.bool_], float]] = {}


def _view_weights(projector, yaw_deg: float, pitch_deg: float, pano_valid, geo: FisheyeGeometry):
    """Per-panorama-pixel weights of Ev and of Σ L ω for one view and panorama mask.

    Returns ``(weights (H·W, 2) float64 [sr], fisheye mask (S²,) bool, Σ ω of the
    mask [sr])``; cached by the operator's parameters and the mask's digest.
    """
    import hashlib

    digest = None
    if pano_valid is not None:
        digest = hashlib.blake2b(np.packbits(pano_valid).tobytes(), digest_size=16).digest()
    key = (
        projector.width,
        projector.size_px,
        projector.supersample,
        round(yaw_deg, 9),
        round(pitch_deg, 9),
        digest,
        geo.projection,
    )
    if key not in _VIEW_WEIGHTS:
        op = projector.operator(yaw_deg, pitch_deg)
        mask = projector.view_mask(yaw_deg, pitch_deg, pano_valid).reshape(-1) & geo.flat_valid
        ev_w = np.where(mask, geo.dirs[..., 2].reshape(-1) * geo.omega_sr.reshape(-1), 0.0)
        om_w = np.where(mask, geo.flat_omega, 0.0)
        weights = np.stack([op.transpose_apply(ev_w), op.transpose_apply(om_w)], axis=1)
        if len(_VIEW_WEIGHTS) >= 64:
            _VIEW_WEIGHTS.clear()
        _VIEW_WEIGHTS[key] = (weights, mask, float(om_w.sum()))
    return _VIEW_WEIGHTS[key]


def _dgp_panoramas_linear(
    pano: NDArray[np.float32],
    yaws: NDArray[np.float64],
    pitch_deg: float,
    projector,
    pvalid: NDArray[np.bool_] | None,
    names: list[str],
    *,
    glare: GlareOptions | None = None,
    task_lum_cdm2: ArrayLike | None = None,
    chunk: int = 32,
    workers: int = 1,
    **changes,
) -> DgpBatch:
    """:func:`dgp_panoramas` without forming the fisheyes (see there); same options.

    ``chunk`` is accepted for the interface of :func:`dgp_batch_wienold2006` and
    has no effect here; ``workers`` threads share the hours.
    """
    del chunk
    options = dataclasses.replace(glare or GlareOptions(), **changes)
    n_hours, n_views = pano.shape[0], yaws.size
    n = n_hours * n_views
    geo = fisheye_geometry_vta(projector.size_px)
    flat = pano.reshape(n_hours, -1)
    group_of_hour, group_masks = _mask_groups(pvalid, n_hours)
    ev, lum_sum, omega_tot, masks = _view_levels(
        flat, yaws, pitch_deg, projector, geo, group_of_hour, group_masks
    )
    empty = np.flatnonzero((omega_tot <= 0).reshape(-1))
    if empty.size:
        raise GlareViewError(f"{names[int(empty[0])]}: no valid pixels in the view")
    ev = ev.reshape(-1)
    av = (lum_sum / omega_tot).reshape(-1)
    task = None
    if task_lum_cdm2 is not None:
        task = np.broadcast_to(np.asarray(task_lum_cdm2, dtype=np.float64), (n,))
    thr = options.thresholds(av, task)
    sources = _HourSources(
        flat=flat,
        thr=thr,
        candidate_thr=(thr - _CANDIDATE_MARGIN * np.abs(thr)).reshape(n_hours, n_views),
        ops=[projector.operator(float(yaw), pitch_deg) for yaw in yaws],
        view_masks=[masks[g] for g in group_of_hour],
        geo=geo,
        options=options,
    )
    for op in sources.ops:  # fill the lazy tables before threads share them
        op.prepare()
    for cached in ("flat_dirs", "flat_omega", "flat_row_col", "position_index", "max_pitch_rad"):
        getattr(geo, cached)
    src_parts: list[tuple] = []
    with _blas_single_thread():
        if workers > 1 and n_hours > 1:
            from concurrent.futures import ThreadPoolExecutor

            with ThreadPoolExecutor(workers) as pool:
                for parts in pool.map(sources, range(n_hours)):
                    src_parts.extend(parts)
        else:
            for t in range(n_hours):
                src_parts.extend(sources(t))
    return _batch_from_sources(n, ev, av, thr, src_parts, options.low_light)


def _mask_groups(
    pvalid: NDArray[np.bool_] | None, n_hours: int
) -> tuple[NDArray[np.intp], list[NDArray[np.bool_] | None]]:
    """Hours grouped by their panorama mask (usually one mask for all).

    Returns each hour's group and each group's mask (``None``: every pixel valid).
    """
    if pvalid is None:
        return np.zeros(n_hours, dtype=np.intp), [None]
    packed = np.packbits(pvalid.reshape(n_hours, -1), axis=1)
    _, first, group_of_hour = np.unique(packed, axis=0, return_index=True, return_inverse=True)
    return group_of_hour.reshape(-1), [np.ascontiguousarray(pvalid[t]) for t in first]


def _view_levels(
    flat: NDArray[np.float32],
    yaws: NDArray[np.float64],
    pitch_deg: float,
    projector,
    geo: FisheyeGeometry,
    group_of_hour: NDArray[np.intp],
    group_masks: list[NDArray[np.bool_] | None],
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], list[list]]:
    """Ev [lux], Σ L ω and Σ ω [sr] of every (hour, view), as dot products with
    per-view panorama weights, and each mask group's fisheye masks per view."""
    n_hours, n_views = flat.shape[0], yaws.size
    ev = np.empty((n_hours, n_views))
    lum_sum = np.empty((n_hours, n_views))
    omega_tot = np.empty((n_hours, n_views))
    masks = []
    for g, gmask in enumerate(group_masks):
        hours = np.flatnonzero(group_of_hour == g)
        block = flat[hours].astype(np.float64)
        view_masks = []
        for v, yaw in enumerate(yaws):
            weights, fmask, omega = _view_weights(projector, float(yaw), pitch_deg, gmask, geo)
            ev[hours, v], lum_sum[hours, v] = (block @ weights).T
            omega_tot[hours, v] = omega
            view_masks.append(fmask)
        masks.append(view_masks)
    return ev, lum_sum, omega_tot, masks


@dataclasses.dataclass
class _HourSources:
    """The glare sources of one hour's views, from the panorama pixels that can
    feed fisheye pixels above the threshold (callable with the hour index)."""

    flat: NDArray[np.float32]
    thr: NDArray[np.float64]
    candidate_thr: NDArray[np.float64]
    ops: list
    view_masks: list[list[NDArray[np.bool_]]]
    geo: FisheyeGeometry
    options: GlareOptions

    def __call__(self, t: int) -> list[tuple]:
        parts: list[tuple] = []
        p = self.flat[t].astype(np.float64)  # exact; the weights are float64 anyway
        hot = np.flatnonzero(p > self.candidate_thr[t].min())
        if hot.size == 0:
            return parts
        hot_lum = p[hot]
        n_views = len(self.ops)
        for v in range(n_views):
            feeding = hot[hot_lum > self.candidate_thr[t, v]]
            if feeding.size == 0:
                continue
            rows, vals = self.ops[v].values_near(feeding, p)
            i = t * n_views + v
            above = (vals > self.thr[i]) & self.view_masks[t][v].take(rows)
            if not above.any():
                continue
            part = _sources_of_view(
                rows[above],
                vals[above],
                self.geo,
                self.options.cos_link,
                self.options.extracts_peaks(self.geo),
                self.options.peak_limit_cdm2,
                True,
            )
            parts.append((i,) + part)
        return parts


def _blas_single_thread() -> contextlib.AbstractContextManager:
    """BLAS on one thread inside the block (threadpoolctl, a scikit-learn dependency).

    The grouping's small matrix products would otherwise wake BLAS threads that
    keep spinning on the other cores between them.
    """
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:  # pragma: no cover - threadpoolctl comes with scikit-learn
        return contextlib.nullcontext()
    return threadpool_limits(limits=1, user_api="blas")
