"""Fisheye pictures as evalglare sees them: pixel directions and solid angles, and view errors.

:func:`fisheye_geometry_vta` and :func:`fisheye_geometry_radiance` build the
``-vta`` / ``-vth`` geometry exactly as evalglare 3.06 does (pixel centres,
spherical-quadrilateral solid angles of the four corner rays, the 90° cut);
:func:`geometry_from_arrays` takes any other projection.  See
:mod:`ndfield.model.glare.dgp` for the method and its references.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ndfield.model.glare.dgp_formulas import position_index_guth_iwata

__all__ = [
    "FisheyeGeometry",
    "GlareViewError",
    "fisheye_geometry_vta",
    "fisheye_geometry_radiance",
    "geometry_from_arrays",
]


class GlareViewError(ValueError):
    """A view cannot be evaluated (no valid pixels, bad luminance); names the view."""


@dataclasses.dataclass(frozen=True)
class FisheyeGeometry:
    """Per-pixel geometry of a square fisheye view.

    Attributes
    ----------
    size_px : int
        Image side S [px].
    dirs : ndarray, shape (S, S, 3)
        Unit direction of each pixel centre in the view frame (x right, y up,
        z = view direction).
    omega_sr : ndarray, shape (S, S)
        Solid angle of each pixel [sr]; 0 where the pixel does not count.
    valid : ndarray, shape (S, S), bool
        Pixels that count (centre at most 90° off axis, solid angle > 0).
    vup : ndarray, shape (3,)
        The view's up vector in the view frame (evalglare's ``-vu``), used by
        the position index; (0, 1, 0) for a view whose up is the image up.
    projection : str
        Name of the projection, e.g. ``"vta 180"``.
    """

    size_px: int
    dirs: NDArray[np.float64]
    omega_sr: NDArray[np.float64]
    valid: NDArray[np.bool_]
    vup: NDArray[np.float64]
    projection: str

    @functools.cached_property
    def ev_weights(self) -> NDArray[np.float32]:
        """cos θ · ω per pixel, flattened, 0 outside the valid pixels [sr]."""
        w = np.where(self.valid, self.dirs[..., 2] * self.omega_sr, 0.0)
        return w.reshape(-1).astype(np.float32)

    @functools.cached_property
    def omega_weights(self) -> NDArray[np.float32]:
        """ω per valid pixel, flattened, 0 elsewhere [sr]."""
        return np.where(self.valid, self.omega_sr, 0.0).reshape(-1).astype(np.float32)

    @functools.cached_property
    def weights(self) -> NDArray[np.float32]:
        """``(P, 2)`` columns :attr:`ev_weights` and :attr:`omega_weights` (one pass)."""
        return np.ascontiguousarray(np.stack([self.ev_weights, self.omega_weights], axis=1))

    @functools.cached_property
    def omega_total_sr(self) -> float:
        """Σ ω over the valid pixels [sr]."""
        return float(np.where(self.valid, self.omega_sr, 0.0).sum())

    @functools.cached_property
    def flat_dirs(self) -> NDArray[np.float64]:
        return np.ascontiguousarray(self.dirs.reshape(-1, 3))

    @functools.cached_property
    def flat_valid(self) -> NDArray[np.bool_]:
        return self.valid.reshape(-1)

    @functools.cached_property
    def flat_omega(self) -> NDArray[np.float64]:
        return np.where(self.valid, self.omega_sr, 0.0).reshape(-1)

    @functools.cached_property
    def flat_row_col(self) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """Row and column [px] of every pixel, flattened (row-major)."""
        rows, cols = np.divmod(np.arange(self.size_px * self.size_px), self.size_px)
        return rows, cols

    @functools.cached_property
    def position_index(self) -> NDArray[np.float64]:
        """Position index of every pixel centre, flattened."""
        return position_index_guth_iwata(self.flat_dirs, self.vup)

    @functools.cached_property
    def max_pitch_rad(self) -> float:
        """Largest angle between the centres of neighbouring pixels, per pixel step [rad]."""
        d = self.dirs
        steps = [
            (d[:, 1:] * d[:, :-1]).sum(-1),
            (d[1:, :] * d[:-1, :]).sum(-1),
        ]
        ok = [self.valid[:, 1:] & self.valid[:, :-1], self.valid[1:, :] & self.valid[:-1, :]]
        worst = 0.0
        for cos_step, m in zip(steps, ok, strict=True):
            if m.any():
                worst = max(worst, float(np.arccos(np.clip(cos_step[m], -1, 1)).max()))
        return worst

    def safe_radius_px(self, angle_rad: float) -> int:
        """Dilation radius [px] such that pixels it joins are surely within ``angle_rad``."""
        if self.max_pitch_rad <= 0:
            return 0
        reach = 0.9 * angle_rad / self.max_pitch_rad  # image distance surely within the angle
        return max(0, int((reach - 1.5) // 2))

    @functools.cached_property
    def search_pixels(self) -> float:
        """evalglare's search radius in pixels for r = 1 rad (``search_pix / r``).

        evalglare measures the angle between the pixel at (S/2, S/2) and the
        one 10 px further on the diagonal, doubles it and divides by 10.
        """
        s = self.size_px
        x0, y0 = s // 2, s // 2
        x1, y1 = min(s // 2 + 10, s - 1), min(s // 2 + 10, s - 1)
        d0 = self.dirs[s - 1 - y0, x0]
        d1 = self.dirs[s - 1 - y1, x1]
        r_center = math.acos(float(np.clip(np.dot(d0, d1), -1.0, 1.0))) * 2.0 / 10.0
        return 1.0 / r_center if r_center > 0 else math.inf


def _radiance_fisheye_dirs(
    loc_x: NDArray[np.float64], loc_y: NDArray[np.float64], view_type: str, fov_deg: float
):
    """Radiance ``viewray`` for ``-vta``/``-vth``: image locations in [0, 1] -> directions.

    ``loc_y`` grows upwards.  Returns directions (..., 3) in the view frame and
    a mask of the locations ``viewray`` accepts.
    """
    if view_type == "a":  # angular fisheye: off-axis angle proportional to radius
        x = (loc_x - 0.5) * (fov_deg / 180.0)
        y = (loc_y - 0.5) * (fov_deg / 180.0)
        d = np.sqrt(x * x + y * y)
        inside = d <= 1.0
        theta = np.pi * d
        with np.errstate(invalid="ignore", divide="ignore"):
            scale = np.where(d > 1e-12, np.sin(theta) / np.where(d > 1e-12, d, 1.0), np.pi)
        return np.stack([x * scale, y * scale, np.cos(theta)], axis=-1), inside
    if view_type == "h":  # hemispherical fisheye: radius proportional to sin(angle)
        k = 2.0 * math.sin(math.radians(fov_deg) / 2.0)
        x = (loc_x - 0.5) * k
        y = (loc_y - 0.5) * k
        z2 = 1.0 - x * x - y * y
        inside = z2 >= 0.0
        return np.stack([x, y, np.sqrt(np.maximum(z2, 0.0))], axis=-1), inside
    raise ValueError(f"unsupported fisheye view type -vt{view_type} (use a or h)")


def _triangle_area_sr(a, b, c) -> NDArray[np.float64]:
    """Solid angle of spherical triangles with unit vertices (Van Oosterom & Strackee)."""
    num = np.abs(np.einsum("...i,...i->...", a, np.cross(b, c)))
    den = 1.0 + (a * b).sum(-1) + (b * c).sum(-1) + (c * a).sum(-1)
    return 2.0 * np.arctan2(num, den)


def _quad_solid_angles(corners: NDArray[np.float64]) -> NDArray[np.float64]:
    """Solid angle of the geodesic quads of a (S+1, S+1, 3) grid of unit corner rays."""
    c00 = corners[:-1, :-1]
    c01 = corners[:-1, 1:]
    c11 = corners[1:, 1:]
    c10 = corners[1:, :-1]
    return _triangle_area_sr(c00, c01, c11) + _triangle_area_sr(c00, c11, c10)


@functools.lru_cache(maxsize=16)
def fisheye_geometry_radiance(
    size_px: int, view_type: str = "a", fov_deg: float = 180.0
) -> FisheyeGeometry:
    """Geometry of a square Radiance fisheye picture, as evalglare builds it.

    Pixel directions come from Radiance's ``viewray``; each pixel's solid angle
    is the spherical quadrilateral of its four corner rays (0 when a corner
    falls outside the projection); pixels count when their centre is at most
    90° off axis and their solid angle is positive.

    Parameters
    ----------
    size_px : int
        Image side S [px].
    view_type : {"a", "h"}
        ``-vta`` (angular, equidistant) or ``-vth`` (hemispherical, orthographic).
    fov_deg : float
        Full field of view across the image (``-vh`` = ``-vv``) [deg]; at most
        180 for ``-vth``.

    Returns
    -------
    FisheyeGeometry
        Cached; treat as read-only.
    """
    if size_px < 2:
        raise ValueError(f"fisheye size must be at least 2 px, got {size_px}")
    limit = 180.0 if view_type == "h" else 360.0
    if not 0 < fov_deg <= limit:
        raise ValueError(
            f"-vt{view_type} field of view must be in (0, {limit:g}] deg, got {fov_deg}"
        )
    s = int(size_px)
    centres = (np.arange(s) + 0.5) / s
    loc_x = np.broadcast_to(centres[None, :], (s, s))
    loc_y = np.broadcast_to(centres[::-1, None], (s, s))  # row 0 at the top
    dirs, inside = _radiance_fisheye_dirs(loc_x, loc_y, view_type, fov_deg)
    edges = np.arange(s + 1) / s
    cx = np.broadcast_to(edges[None, :], (s + 1, s + 1))
    cy = np.broadcast_to(edges[::-1, None], (s + 1, s + 1))
    corners, corner_inside = _radiance_fisheye_dirs(cx, cy, view_type, fov_deg)
    omega = _quad_solid_angles(corners)
    quad_ok = (
        corner_inside[:-1, :-1]
        & corner_inside[:-1, 1:]
        & corner_inside[1:, :-1]
        & corner_inside[1:, 1:]
    )
    omega = np.where(quad_ok, omega, 0.0)
    valid = inside & (dirs[..., 2] >= 0.0) & (omega > 0.0)
    return FisheyeGeometry(
        size_px=s,
        dirs=dirs,
        omega_sr=omega,
        valid=valid,
        vup=np.array([0.0, 1.0, 0.0]),
        projection=f"vt{view_type} {fov_deg:g}",
    )


def fisheye_geometry_vta(size_px: int, fov_deg: float = 180.0) -> FisheyeGeometry:
    """Geometry of a square angular (equidistant) fisheye, Radiance ``-vta``.

    Parameters
    ----------
    size_px : int
        Image side S [px].
    fov_deg : float
        Full field of view across the image (``-vh`` = ``-vv``) [deg].

    Returns
    -------
    FisheyeGeometry
        Cached; treat as read-only.

    Examples
    --------
    >>> g = fisheye_geometry_vta(64)
    >>> round(g.omega_total_sr / (2 * np.pi), 2)  # the hemisphere (edge pixels count whole)
    1.0
    """
    return fisheye_geometry_radiance(int(size_px), "a", float(fov_deg))


def geometry_from_arrays(
    dirs: ArrayLike,
    omega_sr: ArrayLike,
    valid: ArrayLike | None = None,
    vup: ArrayLike = (0.0, 1.0, 0.0),
    projection: str = "custom",
) -> FisheyeGeometry:
    """Geometry of any square view from per-pixel directions and solid angles.

    Parameters
    ----------
    dirs : array_like, shape (S, S, 3)
        Direction of each pixel centre in the view frame (x right, y up,
        z = view direction); normalised here.
    omega_sr : array_like, shape (S, S)
        Solid angle of each pixel [sr].
    valid : array_like of bool, shape (S, S), optional
        Pixels that hold image data; pixels more than 90° off axis or with a
        zero solid angle are dropped in any case.
    vup : array_like, shape (3,)
        View up vector in the view frame.
    projection : str
        Name recorded in the geometry.
    """
    d = np.asarray(dirs, dtype=np.float64)
    om = np.asarray(omega_sr, dtype=np.float64)
    if d.ndim != 3 or d.shape[2] != 3 or d.shape[0] != d.shape[1]:
        raise ValueError(f"dirs must have shape (S, S, 3) of a square view, got {d.shape}")
    if om.shape != d.shape[:2]:
        raise ValueError(f"omega_sr shape {om.shape} does not match dirs {d.shape[:2]}")
    norm = np.linalg.norm(d, axis=-1, keepdims=True)
    ok = np.isfinite(norm[..., 0]) & (norm[..., 0] > 0) & np.isfinite(om)
    d = np.where(ok[..., None], d / np.where(norm > 0, norm, 1.0), np.array([0.0, 0.0, -1.0]))
    om = np.where(ok, om, 0.0)
    v = ok & (d[..., 2] >= 0.0) & (om > 0.0)
    if valid is not None:
        v &= np.asarray(valid, dtype=bool)
    return FisheyeGeometry(
        size_px=int(d.shape[0]),
        dirs=d,
        omega_sr=om,
        valid=v,
        vup=np.asarray(vup, dtype=np.float64),
        projection=projection,
    )
