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
* :func:`dgp_batch_wienold2006` (stack ``(N, S, S)`` -> :class:`DgpBatch`),
  :func:`dgp_wienold2006` (one view -> :class:`GlareResult`),
  :func:`dgp_panoramas` (equirectangular panoramas -> views -> DGP, the annual path).
* Geometry: :func:`fisheye_geometry_vta`, :func:`fisheye_geometry_radiance`
  (``-vta``/``-vth`` exactly as evalglare builds them), :func:`geometry_from_arrays`.
* Pieces: :func:`position_index_guth_iwata`, :func:`dgp_formula_wienold2006`,
  :func:`low_light_factor_wienold2006`, :func:`dgp_class`, :func:`task_luminance`,
  :func:`default_view_yaws_deg`.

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

import contextlib
import dataclasses
import functools
import math
from collections.abc import Callable, Sequence

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "DGP_CLASS_LIMITS",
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
    "dgp_panoramas",
]

#: Upper DGP limits of the classes imperceptible, perceptible, disturbing.
DGP_CLASS_LIMITS: tuple[float, float, float] = (0.35, 0.40, 0.45)
_CLASS_NAMES = ("imperceptible", "perceptible", "disturbing", "intolerable")

# evalglare's constants (a1..a5, c1..c3 in its source).
_C1_PER_LUX = 5.87e-5
_C2 = 0.092
_C3 = 0.159
_EV_EXPONENT = 1.87
_POSINDEX_MAX = 16.0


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


def position_index_guth_iwata(
    dirs: ArrayLike, vup: ArrayLike = (0.0, 1.0, 0.0)
) -> NDArray[np.float64]:
    """Position index of directions, Guth above / Iwata-Kikuchi below the line of sight.

    Parameters
    ----------
    dirs : array_like, shape (..., 3)
        Unit directions in the view frame (z = line of sight).
    vup : array_like, shape (3,)
        View up vector in the same frame.

    Returns
    -------
    ndarray, shape (...)
        Position index P (dimensionless, 1 on the line of sight, capped at 16),
        evaluated with evalglare's angle conventions: σ the angle from the
        view direction, τ the angle between ``vup`` and the direction's
        projection on the image plane.

    Examples
    --------
    >>> round(float(position_index_guth_iwata([0.0, 0.0, 1.0])), 4)
    1.0
    """
    d = np.asarray(dirs, dtype=np.float64)
    up = np.asarray(vup, dtype=np.float64)
    up = up / np.linalg.norm(up)
    vdir = np.array([0.0, 0.0, 1.0])
    cos_s = np.clip(d[..., 2], -1.0, 1.0)
    sigma_rad = np.arccos(cos_s)
    with np.errstate(divide="ignore", invalid="ignore"):
        hv = d / cos_s[..., None] - vdir
        hn = np.linalg.norm(hv, axis=-1, keepdims=True)
        hv = np.where(hn > 0, hv / np.where(hn > 0, hn, 1.0), 0.0)
    tau_rad = np.arccos(np.clip(hv @ up, -1.0, 1.0))
    # evalglare's vertical angle: vv = vdir x (vdir x vup); phi < 0 is below.
    hvec = np.cross(vdir, up)
    vv = np.cross(vdir, hvec)
    phi = np.arccos(np.clip(d @ vv, -1.0, 1.0)) - np.pi / 2
    sigma = np.degrees(sigma_rad)
    tau = np.degrees(tau_rad)
    guth = np.exp(
        (35.2 - 0.31889 * tau - 1.22 * np.exp(-2.0 * tau / 9.0)) / 1000.0 * sigma
        + (21.0 + 0.26667 * tau - 0.002963 * tau * tau) / 100000.0 * sigma * sigma
    )
    with np.errstate(invalid="ignore", over="ignore"):
        beta = np.degrees(
            np.arctan(np.tan(sigma_rad) * np.sqrt(1.0 + 0.3225 * np.cos(tau_rad) ** 2))
        )
    iwata = np.exp(6.49 / 1000.0 * beta + 21.0 / 100000.0 * beta * beta)
    p = np.where(phi < 0, iwata, guth)
    p = np.where(np.isfinite(p), p, _POSINDEX_MAX)
    return np.minimum(p, _POSINDEX_MAX)


def dgp_formula_wienold2006(ev_lux: ArrayLike, glare_sum: ArrayLike = 0.0) -> NDArray[np.float64]:
    """DGP from Ev [lux] and Σ L_s² ω_s / P² [cd²/m⁴·sr], with evalglare's constants.

    ``DGP = 5.87e-5 Ev + 0.092 log10(1 + glare_sum / Ev^1.87) + 0.159``, capped at 1;
    the second term is dropped where ``glare_sum`` is 0 (no sources).

    >>> round(float(dgp_formula_wienold2006(1000.0)), 4)
    0.2177
    """
    ev = np.asarray(ev_lux, dtype=np.float64)
    gs = np.asarray(glare_sum, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        term = np.where(
            gs > 0, _C2 * np.log10(1.0 + gs / np.power(np.maximum(ev, 1e-300), _EV_EXPONENT)), 0.0
        )
    return np.minimum(_C1_PER_LUX * ev + term + _C3, 1.0)


def low_light_factor_wienold2006(ev_lux: ArrayLike) -> NDArray[np.float64]:
    """evalglare's low-light correction factor (``-C l+``); 1 at Ev ≥ 1000 lux.

    >>> round(float(low_light_factor_wienold2006(328.0)), 4)
    0.9796
    """
    ev = np.asarray(ev_lux, dtype=np.float64)
    z = np.exp(np.minimum(0.024 * ev - 4.0, 50.0))
    return np.where(ev < 1000.0, z / (1.0 + z), 1.0)


def dgp_class(dgp: ArrayLike) -> NDArray[np.str_]:
    """Class names: imperceptible ≤ 0.35 < perceptible ≤ 0.40 < disturbing ≤ 0.45 < intolerable.

    >>> dgp_class([0.30, 0.38, 0.42, 0.50]).tolist()
    ['imperceptible', 'perceptible', 'disturbing', 'intolerable']
    """
    idx = np.searchsorted(np.asarray(DGP_CLASS_LIMITS), np.asarray(dgp, dtype=np.float64), "left")
    return np.asarray(_CLASS_NAMES)[idx]


def task_luminance(
    lum_cdm2: ArrayLike, geometry: FisheyeGeometry, row: int, col: int, half_angle_deg: float
) -> NDArray[np.float64]:
    """ω-weighted mean luminance [cd/m²] within ``half_angle_deg`` of pixel (row, col).

    evalglare's ``-t x y r`` averages the pixels whose doubled angular distance
    from the task pixel is ≤ r, i.e. ``half_angle_deg = degrees(r) / 2``
    (evalglare's y counts from the bottom row: ``row = S - 1 - y``).
    """
    lum = np.asarray(lum_cdm2, dtype=np.float64)
    d0 = geometry.dirs[row, col]
    near = (geometry.flat_dirs @ d0) >= math.cos(math.radians(half_angle_deg))
    w = np.where(near, geometry.omega_sr.reshape(-1), 0.0)
    if w.sum() <= 0:
        raise ValueError(f"task area around pixel ({row}, {col}) holds no pixels")
    flat = lum.reshape(lum.shape[:-2] + (-1,))
    return flat @ w / w.sum()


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
    threshold_cdm2: float = 2000.0,
    threshold_factor: float | None = None,
    task_lum_cdm2: ArrayLike | None = None,
    search_radius_rad: float = 0.2,
    peak_extraction: bool = True,
    peak_limit_cdm2: float = 50000.0,
    low_light: bool = False,
    valid: ArrayLike | None = None,
    labels: Sequence[str] | None = None,
    chunk: int = 32,
    workers: int = 1,
) -> DgpBatch:
    """DGP (Wienold & Christoffersen 2006, as evalglare 3.06) of a stack of fisheye views.

    Parameters
    ----------
    lum_cdm2 : array_like, shape (N, S, S) or (S, S)
        Luminance [cd/m²], row 0 at the top.  float32 input avoids a copy.
    geometry : FisheyeGeometry, optional
        Pixel geometry; default :func:`fisheye_geometry_vta` (S, 180°).
    threshold_cdm2 : float
        Fixed glare-source threshold [cd/m²] (evalglare ``-b x`` with x > 100).
    threshold_factor : float, optional
        If given, the threshold is this factor times the task luminance
        ``task_lum_cdm2`` or, without a task, times the view's mean luminance
        (evalglare ``-b x`` with x ≤ 100; ``-t`` alone means a factor of 5).
    task_lum_cdm2 : array_like, shape (N,) or scalar, optional
        Task luminance [cd/m²] (see :func:`task_luminance`).
    search_radius_rad : float
        evalglare's ``-r`` [rad]; pixels within half of it join one source.
    peak_extraction : bool
        Extract pixels ≥ ``peak_limit_cdm2`` as separate sources (``-y``/``-x``).
    peak_limit_cdm2 : float
        Peak limit [cd/m²] (``-Y``).
    low_light : bool
        Apply the low-light correction (``-C l+``).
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
    lum = np.asarray(lum_cdm2)
    single = lum.ndim == 2
    if single:
        lum = lum[None]
    if lum.ndim != 3 or lum.shape[1] != lum.shape[2]:
        raise ValueError(f"expected (N, S, S) square fisheye luminance, got shape {lum.shape}")
    if lum.dtype != np.float32 and lum.dtype != np.float64:
        lum = lum.astype(np.float32)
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
    valid_stack = None
    if valid is not None:
        valid_stack = np.broadcast_to(np.asarray(valid, dtype=bool), (n, s, s))
    task = None
    if task_lum_cdm2 is not None:
        task = np.broadcast_to(np.asarray(task_lum_cdm2, dtype=np.float64), (n,))

    flat_all = lum.reshape(n, s * s)
    ev = np.empty(n)
    av = np.empty(n)
    thr = np.empty(n)
    src_parts: list[tuple] = []
    do_peaks = peak_extraction and geo.search_pixels * search_radius_rad >= 1.0
    cos_link = math.cos(search_radius_rad / 2.0)

    def process(start: int) -> list[tuple]:
        stop = min(n, start + chunk)
        parts: list[tuple] = []
        flat = flat_all[start:stop]
        if valid_stack is None:
            e, a = (flat @ geo.weights.astype(flat.dtype, copy=False)).T
            omega_tot = np.full(stop - start, geo.omega_total_sr)
        else:
            vmask = valid_stack[start:stop].reshape(stop - start, -1) & geo.flat_valid
            wflat = np.where(vmask, flat, 0)
            e = wflat @ geo.ev_weights.astype(flat.dtype)
            a = wflat @ geo.omega_weights.astype(flat.dtype)
            omega_tot = (vmask.astype(np.float32) @ geo.omega_weights).astype(np.float64)
        bad = ~np.isfinite(e) | ~np.isfinite(a)
        for k in np.nonzero(bad | (omega_tot <= 0))[0]:
            i = start + int(k)
            if omega_tot[k] <= 0:
                raise GlareViewError(f"{_view_name(labels, i)}: no valid pixels in the view")
            raise GlareViewError(f"{_view_name(labels, i)}: luminance holds NaN or infinite values")
        ev[start:stop] = e
        av[start:stop] = a / omega_tot
        if threshold_factor is None:
            t = np.full(stop - start, float(threshold_cdm2))
        else:
            base = task[start:stop] if task is not None else av[start:stop]
            t = float(threshold_factor) * base
        thr[start:stop] = t
        above = flat > t.astype(flat.dtype)[:, None]
        vi, pi = np.divmod(np.flatnonzero(above), s * s)
        keep = geo.flat_valid[pi]
        if valid_stack is not None:
            keep &= valid_stack[start:stop].reshape(stop - start, -1)[vi, pi]
        vi, pi = vi[keep], pi[keep]
        neg = np.nonzero(flat.min(axis=1) < 0)[0]
        if neg.size:
            raise GlareViewError(
                f"{_view_name(labels, start + int(neg[0]))}: negative luminance values"
            )
        bounds = np.searchsorted(vi, np.arange(stop - start + 1))
        for k in np.nonzero(np.diff(bounds))[0]:
            pix = pi[bounds[k] : bounds[k + 1]]
            vals = flat[k, pix].astype(np.float64)
            part = _sources_of_view(pix, vals, geo, cos_link, do_peaks, peak_limit_cdm2)
            parts.append((start + int(k),) + part)
        return parts

    for cached in ("weights", "flat_valid", "flat_dirs", "flat_omega", "flat_row_col"):
        getattr(geo, cached)  # fill the caches before threads share the geometry
    _ = geo.position_index
    starts = list(range(0, n, chunk))
    if workers > 1 and len(starts) > 1:
        from concurrent.futures import ThreadPoolExecutor

        with ThreadPoolExecutor(workers) as pool:
            for parts in pool.map(process, starts):
                src_parts.extend(parts)
    else:
        for start in starts:
            src_parts.extend(process(start))

    return _batch_from_sources(n, ev, av, thr, src_parts, low_light)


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
    threshold_cdm2: float = 2000.0,
    threshold_factor: float | None = None,
    task_lum_cdm2: ArrayLike | None = None,
    search_radius_rad: float = 0.2,
    peak_extraction: bool = True,
    peak_limit_cdm2: float = 50000.0,
    low_light: bool = False,
    chunk: int = 32,
    workers: int = 1,
) -> DgpBatch:
    """:func:`dgp_panoramas` without forming the fisheyes (see there); same options.

    ``chunk`` is accepted for the interface of :func:`dgp_batch_wienold2006` and
    has no effect here; ``workers`` threads share the hours.
    """
    del chunk
    n_hours, n_views = pano.shape[0], yaws.size
    n = n_hours * n_views
    s = projector.size_px
    geo = fisheye_geometry_vta(s)
    flat = pano.reshape(n_hours, -1)
    # hours grouped by their panorama mask (usually one mask for all)
    if pvalid is None:
        group_of_hour = np.zeros(n_hours, dtype=np.intp)
        group_masks: list[NDArray[np.bool_] | None] = [None]
    else:
        packed = np.packbits(pvalid.reshape(n_hours, -1), axis=1)
        _, first, group_of_hour = np.unique(packed, axis=0, return_index=True, return_inverse=True)
        group_of_hour = group_of_hour.reshape(-1)
        group_masks = [np.ascontiguousarray(pvalid[t]) for t in first]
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
    empty = np.flatnonzero((omega_tot <= 0).reshape(-1))
    if empty.size:
        raise GlareViewError(f"{names[int(empty[0])]}: no valid pixels in the view")
    ev = ev.reshape(-1)
    av = (lum_sum / omega_tot).reshape(-1)
    if threshold_factor is None:
        thr = np.full(n, float(threshold_cdm2))
    else:
        base = (
            av
            if task_lum_cdm2 is None
            else np.broadcast_to(np.asarray(task_lum_cdm2, dtype=np.float64), (n,))
        )
        thr = float(threshold_factor) * base
    candidate_thr = (thr - _CANDIDATE_MARGIN * np.abs(thr)).reshape(n_hours, n_views)
    do_peaks = peak_extraction and geo.search_pixels * search_radius_rad >= 1.0
    cos_link = math.cos(search_radius_rad / 2.0)
    ops = [projector.operator(float(yaw), pitch_deg) for yaw in yaws]

    def hour_parts(t: int) -> list[tuple]:
        parts: list[tuple] = []
        p = flat[t].astype(np.float64)  # exact; the weights are float64 anyway
        hot = np.flatnonzero(p > candidate_thr[t].min())
        if hot.size == 0:
            return parts
        hot_lum = p[hot]
        view_masks = masks[group_of_hour[t]]
        for v in range(n_views):
            feeding = hot[hot_lum > candidate_thr[t, v]]
            if feeding.size == 0:
                continue
            rows, vals = ops[v].values_near(feeding, p)
            i = t * n_views + v
            above = (vals > thr[i]) & view_masks[v].take(rows)
            if not above.any():
                continue
            part = _sources_of_view(
                rows[above], vals[above], geo, cos_link, do_peaks, peak_limit_cdm2, True
            )
            parts.append((i,) + part)
        return parts

    for op in ops:  # fill the lazy tables before threads share them
        op.prepare()
    for cached in ("flat_dirs", "flat_omega", "flat_row_col", "position_index", "max_pitch_rad"):
        getattr(geo, cached)
    src_parts: list[tuple] = []
    with _blas_single_thread():
        if workers > 1 and n_hours > 1:
            from concurrent.futures import ThreadPoolExecutor

            with ThreadPoolExecutor(workers) as pool:
                for parts in pool.map(hour_parts, range(n_hours)):
                    src_parts.extend(parts)
        else:
            for t in range(n_hours):
                src_parts.extend(hour_parts(t))
    return _batch_from_sources(n, ev, av, thr, src_parts, low_light)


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
