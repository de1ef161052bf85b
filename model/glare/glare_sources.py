"""Glare sources: single-linkage grouping of the pixels above the threshold, as evalglare does.

Pixels join one source when they lie within half the search radius of each
other (the exact result evalglare's two greedy scans approximate); a source is
reported as a :class:`GlareSource`.  See :mod:`ndfield.model.glare.dgp`.
"""

from __future__ import annotations

import dataclasses
import math

import cv2
import numpy as np
from numpy.typing import NDArray

__all__ = ["GlareSource"]


# --------------------------------------------------------------------------- grouping


#: Pairs of boundary pixels below which two components are compared by one product.
_DIRECT_PAIRS = 250_000


def _any_pair_within(a: NDArray[np.float64], b: NDArray[np.float64], cos_limit: float) -> bool:
    """Whether some row of ``a`` and some row of ``b`` (unit vectors) have ``a·b ≥ cos_limit``.

    The same answer as ``(a @ b.T).max() >= cos_limit`` without forming all
    products: the directions are binned in cubes whose side is the chord of the
    angle, so two directions within the angle lie in the same or neighbouring
    cubes, and only those pairs are compared.
    """
    if a.shape[0] * b.shape[0] <= _DIRECT_PAIRS or cos_limit <= 0.0:
        return bool((a @ b.T).max() >= cos_limit)
    side = math.sqrt(2.0 - 2.0 * cos_limit) * (1.0 + 1e-9) + 1e-12
    cell_a = np.floor(a / side).astype(np.int64)
    cell_b = np.floor(b / side).astype(np.int64)
    low = np.minimum(cell_a.min(axis=0), cell_b.min(axis=0)) - 1
    span = np.maximum(cell_a.max(axis=0), cell_b.max(axis=0)) - low + 2

    def key(cell: NDArray[np.int64]) -> NDArray[np.int64]:
        c = cell - low
        return (c[:, 0] * span[1] + c[:, 1]) * span[2] + c[:, 2]

    key_b = key(cell_b)
    order = np.argsort(key_b, kind="stable")
    sorted_b = key_b[order]
    key_a = key(cell_a)
    for d0 in (-1, 0, 1):
        for d1 in (-1, 0, 1):
            for d2 in (-1, 0, 1):
                q = key_a + (d0 * span[1] + d1) * span[2] + d2
                left = np.searchsorted(sorted_b, q, "left")
                right = np.searchsorted(sorted_b, q, "right")
                has = np.flatnonzero(right > left)
                if has.size == 0:
                    continue
                counts = right[has] - left[has]
                ia = np.repeat(has, counts)
                offsets = np.cumsum(counts) - counts
                ib = order[np.arange(int(counts.sum())) + np.repeat(left[has] - offsets, counts)]
                if (np.einsum("ij,ij->i", a[ia], b[ib]) >= cos_limit).any():
                    return True
    return False


def _within_cap(
    dirs: NDArray[np.float64], centre: NDArray[np.float64], angle_rad: float
) -> NDArray[np.float64]:
    """The unit vectors ``dirs`` at most ``angle_rad`` from ``centre``."""
    if angle_rad >= math.pi:
        return dirs
    cos_d = dirs[:, 0] * centre[0] + dirs[:, 1] * centre[1] + dirs[:, 2] * centre[2]
    return dirs[cos_d >= math.cos(angle_rad)]


def _find(parent: list[int], i: int) -> int:
    while parent[i] != i:
        parent[i] = parent[parent[i]]
        i = parent[i]
    return i


def _link_groups(
    rows: NDArray[np.intp],
    cols: NDArray[np.intp],
    pix: NDArray[np.intp],
    flat_dirs: NDArray[np.float64],
    cos_limit: float,
    safe_radius_px: int = 0,
    cell_pairs: bool = False,
) -> NDArray[np.intp]:
    """Single-linkage groups of pixels whose centres lie within an angle.

    Pixels that form one 8-connected component are one group at once.
    Otherwise pixels closer than ``2 * safe_radius_px + 1`` px in the image (a
    distance known to be within the angle) are joined by a dilation and
    connected components; the remaining components whose closest boundary
    pixels are within the angle (``dot ≥ cos_limit``) are then joined pair by
    pair.  With ``cell_pairs`` each pair of components is compared on the
    boundary pixels that lie within the angle of the other's bounding cap only,
    through :func:`_any_pair_within` (the same test, without forming every
    product).  Every shortcut joins only pixels that the test would join and
    keeps every pair it could join, so the groups are the single-linkage groups.
    Returns a group label 0..G-1 per pixel.
    """
    n = rows.size
    if n == 1:
        return np.zeros(1, dtype=np.intp)
    pad = 1 + safe_radius_px
    r0, c0 = rows.min(), cols.min()
    h, w = int(rows.max() - r0) + 1 + 2 * pad, int(cols.max() - c0) + 1 + 2 * pad
    mask = np.zeros((h, w), dtype=np.uint8)
    at = rows * w + cols  # flat index in the padded box
    at += (pad - r0) * w + (pad - c0)
    mask.reshape(-1)[at] = 1
    count, label_img = cv2.connectedComponents(mask, connectivity=8, ltype=cv2.CV_32S)
    if count == 2:  # one 8-connected component: one group, whatever the dilation
        return np.zeros(n, dtype=np.intp)
    if safe_radius_px > 0:
        size = 2 * safe_radius_px + 1
        kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (size, size))
        grown = cv2.dilate(mask, kernel)
        count, label_img = cv2.connectedComponents(grown, connectivity=8, ltype=cv2.CV_32S)
        if count == 2:
            return np.zeros(n, dtype=np.intp)
    labels = label_img.reshape(-1).take(at).astype(np.intp) - 1
    k = count - 1
    eroded = cv2.erode(
        mask, np.ones((3, 3), np.uint8), borderType=cv2.BORDER_CONSTANT, borderValue=0
    )
    boundary = eroded.reshape(-1).take(at) == 0
    b_lab = labels[boundary]
    b_dir = flat_dirs[pix[boundary]]
    order = np.argsort(b_lab, kind="stable")
    b_lab, b_dir = b_lab[order], b_dir[order]
    starts = np.searchsorted(b_lab, np.arange(k + 1))
    # Bounding cap of each component: centre and angular radius.
    sums = np.add.reduceat(b_dir, starts[:-1], axis=0)
    centre = sums / np.linalg.norm(sums, axis=1, keepdims=True)
    cos_c = np.clip((b_dir * centre[b_lab]).sum(1), -1.0, 1.0)
    radius = np.maximum.reduceat(np.arccos(cos_c), starts[:-1])
    limit = math.acos(min(1.0, cos_limit))
    between = np.arccos(np.clip(centre @ centre.T, -1.0, 1.0))
    cand = between <= radius[:, None] + radius[None, :] + limit + 1e-9
    ii, jj = np.nonzero(np.triu(cand, 1))
    parent = list(range(k))
    for i, j in zip(ii.tolist(), jj.tolist(), strict=True):
        ri, rj = _find(parent, i), _find(parent, j)
        if ri == rj:
            continue
        a = b_dir[starts[i] : starts[i + 1]]
        b = b_dir[starts[j] : starts[j + 1]]
        if cell_pairs:
            # only pixels within the angle of the other component's cap can pair
            # (triangle inequality; the margin is far above rounding)
            a = _within_cap(a, centre[j], radius[j] + limit + 1e-9)
            b = _within_cap(b, centre[i], radius[i] + limit + 1e-9)
            near = a.size > 0 and b.size > 0 and _any_pair_within(a, b, cos_limit)
        else:
            near = (a @ b.T).max() >= cos_limit
        if near:
            parent[rj] = ri
    roots = np.array([_find(parent, i) for i in range(k)])
    _, compact = np.unique(roots, return_inverse=True)
    return compact[labels]


# --------------------------------------------------------------------------- results


@dataclasses.dataclass(frozen=True)
class GlareSource:
    """One glare source of one view.

    Attributes
    ----------
    lum_cdm2 : float
        ω-weighted mean luminance L_s [cd/m²].
    omega_sr : float
        Solid angle ω_s [sr].
    position_index : float
        Position index P at the (truncated) centroid pixel.
    row, col : float
        L·ω-weighted centroid [px], row 0 at the top.
    sigma_deg : float
        Angle of the centroid pixel from the view direction [deg].
    n_pixels : int
        Number of pixels.
    peak : bool
        Whether the source was extracted as a peak (≥ the peak limit).
    """

    lum_cdm2: float
    omega_sr: float
    position_index: float
    row: float
    col: float
    sigma_deg: float
    n_pixels: int
    peak: bool
