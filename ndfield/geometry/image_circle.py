"""The image circle of a fisheye picture, found from its dark border.

Contents
--------
:func:`detect_image_circle`
    Threshold, then a least-squares (Kasa) circle fit to the border points:
    ``image -> (centre_px, radius_px)``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["detect_image_circle"]


def detect_image_circle(
    image: ArrayLike, threshold: float | None = None
) -> tuple[tuple[float, float], float]:
    """Find a fisheye's image circle: threshold, then a least-squares circle fit.

    The leftmost and rightmost above-threshold pixel of every row and the top and bottom
    one of every column are taken as border points; a circle is fitted to them
    algebraically (Kasa) and refitted twice without points more than 2 px off it.

    Parameters
    ----------
    image : array_like, shape (H, W) or (H, W, 3)
        Luminance [cd/m²] or linear RGB; only its brightness relative to ``threshold``
        matters.
    threshold : float, optional
        Level separating the image circle from the dark border (same units as
        ``image``); default 5 % of the median of the central quarter of the picture.

    Returns
    -------
    centre_px : (float, float)
        Circle centre (x, y) in continuous pixel coordinates [px].
    radius_px : float
        Circle radius [px].

    Raises
    ------
    ValueError
        If fewer than 8 border points are found (no dark border to detect).
    """
    img = np.asarray(image, dtype=np.float64)
    if img.ndim == 3:
        img = img.mean(axis=-1)
    img = np.where(np.isfinite(img), img, 0.0)
    height, width = img.shape
    if threshold is None:
        centre = img[height * 3 // 8 : height * 5 // 8 + 1, width * 3 // 8 : width * 5 // 8 + 1]
        threshold = 0.05 * float(np.median(centre))
    bright = img > threshold
    points = []
    for axis in (1, 0):
        any_bright = bright.any(axis=axis)
        first = np.argmax(bright, axis=axis)
        last = bright.shape[axis] - 1 - np.argmax(np.flip(bright, axis=axis), axis=axis)
        lines = np.nonzero(any_bright)[0].astype(np.float64) + 0.5
        # border between the last dark pixel and the first bright one
        lo = first[any_bright].astype(np.float64)
        hi = last[any_bright].astype(np.float64) + 1.0
        if axis == 1:  # rows: points (x, y)
            points += [np.stack([lo, lines], 1), np.stack([hi, lines], 1)]
        else:
            points += [np.stack([lines, lo], 1), np.stack([lines, hi], 1)]
    pts = np.concatenate(points)
    # drop points on the picture frame (circle cut by the sensor)
    on_frame = (pts[:, 0] <= 0) | (pts[:, 0] >= width) | (pts[:, 1] <= 0) | (pts[:, 1] >= height)
    pts = pts[~on_frame]
    if len(pts) < 8:
        raise ValueError("could not find the image circle: no dark border above the threshold")
    keep = np.ones(len(pts), dtype=bool)
    for _ in range(3):
        p = pts[keep]
        design = np.column_stack([p[:, 0], p[:, 1], np.ones(len(p))])
        rhs = p[:, 0] ** 2 + p[:, 1] ** 2
        sol, *_ = np.linalg.lstsq(design, rhs, rcond=None)
        cx, cy = sol[0] / 2.0, sol[1] / 2.0
        radius = float(np.sqrt(sol[2] + cx * cx + cy * cy))
        resid = np.abs(np.hypot(pts[:, 0] - cx, pts[:, 1] - cy) - radius)
        keep = resid <= 2.0
        if keep.sum() < 8:
            break
    return (float(cx), float(cy)), radius
