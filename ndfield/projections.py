"""Lens geometry shared by every stage: fisheye projections, panoramas, solid angles, remapping.

Contents
--------
Projections and conventions
    :data:`PROJECTIONS`, :func:`radius_from_angle_px`, :func:`angle_from_radius_deg`,
    :func:`radiance_view`, :func:`camera_basis`, :func:`direction_from_angles`,
    :func:`angles_from_direction`, :func:`detect_image_circle`
Fisheye pixels
    :func:`fisheye_directions` ``(size_px, projection, fov_deg) -> (dirs (H, W, 3), valid)``,
    :func:`fisheye_solid_angles` [sr], :func:`fisheye_projected_solid_angles` (cos-weighted) [sr],
    :func:`fisheye_pixels_from_directions`, :func:`fisheye_off_axis_deg`
Panorama pixels
    :func:`equirect_directions` ``(width) -> (H, W, 3)``, :func:`equirect_solid_angles` [sr],
    :func:`equirect_pixels_from_directions`, :func:`equirect_density`
Remapping (float32, flux-conserving, never negative, with a validity mask)
    :func:`panorama_to_fisheye` ``(pano, yaw_deg, pitch_deg, size_px, ...) -> (img, valid)``,
    :func:`fisheye_to_panorama` ``(img, width, ..., yaw_deg=, pitch_deg=) -> (pano, valid)``,
    :func:`panorama_resize`, :func:`resample_conserving_flux` (the engine behind them)

World frame
-----------
Directions are unit vectors in a local east-north-up frame: ``x`` = east, ``y`` = north,
``z`` = up.  Azimuth is measured in degrees east of true north (as in :mod:`ndfield.units`)
and elevation in degrees above the horizon, so ``d = (sin az cos el, cos az cos el, sin el)``.

Camera frame and view angles
----------------------------
A camera looks along ``forward``; ``yaw_deg`` is the azimuth of the view direction
[deg east of north], ``pitch_deg`` its elevation [deg] (+90 looks at the zenith) and
``roll_deg`` a rotation of the camera about its view axis, positive clockwise as seen from
behind the camera (the image content then turns counter-clockwise).  With roll 0 the
camera's ``right`` vector is horizontal and ``up`` lies in the vertical plane through the
view direction; the camera is tilted, not turned, to reach a pitch, so for pitch = +90 the
image top points to azimuth ``yaw + 180`` and the image right to azimuth ``yaw + 90``.

Image coordinates
-----------------
Row 0 is the top of the picture (the camera's ``up``), column 0 is the left as seen looking
through the camera (Radiance's ``-Y H +X W`` order).  Continuous pixel coordinates
``(x, y)`` run over ``[0, W] × [0, H]``; pixel ``[i, j]`` covers ``[j, j+1] × [i, i+1]``
and its centre is ``(j + 0.5, i + 0.5)``.  A fisheye's image circle has centre
``centre_px = (cx, cy)`` in these coordinates (default ``(W/2, H/2)``, Radiance's) and
radius ``radius_px`` (default ``min(W, H)/2``), which corresponds to the off-axis angle
``fov_deg / 2``.  A point at distance ``rho`` and polar angle ``phi`` (counter-clockwise
from the image right) sits at ``x = cx + rho cos phi``, ``y = cy - rho sin phi`` and looks
along ``sin t cos phi · right + sin t sin phi · up + cos t · forward``, with ``t`` the
off-axis angle given by the projection.  For ``-vta -vh 180 -vv 180`` pictures this is
exactly Radiance's (and evalglare's) ``t = 180° · rho / W``.

Panoramas follow :mod:`ndfield.units`: width = 2 × height, column centre ``u`` at azimuth
``(u + 0.5)/W × 360°``, row centre ``v`` at elevation ``90° − (v + 0.5)/H × 180°``.

Projections (``r`` = distance from the centre for unit focal length, ``t`` = off-axis angle)
---------------------------------------------------------------------------------------------
=================  ===================  ===========  ===============
name               r(t)                 Radiance     largest FOV
=================  ===================  ===========  ===============
``equidistant``    t                    ``-vta``     360°
``equisolid``      2 sin(t/2)           none         360°
``orthographic``   sin t                ``-vth``     180°
``stereographic``  2 tan(t/2)           ``-vts``     < 360°
=================  ===================  ===========  ===============

Solid angles
------------
Per-pixel solid angles are exact integrals over each pixel's footprint clipped to the image
circle, computed with Green's theorem: because the solid-angle density of a fisheye is
radially symmetric, the solid angle of any region is ``(1/2π) ∮ Ω(ρ) dφ`` along its
border, where ``Ω(ρ) = 4π sin²(t(ρ)/2)`` is the solid angle inside radius ``ρ`` (held at
its value on the circle outside it).  Each pixel edge is integrated once (analytically
outside the circle, Gauss-Legendre inside it) and shared by its two pixels, so the sum over
the picture equals the image circle's solid angle ``2π(1 − cos(fov/2))`` to rounding
(2π for 180°).  The cosine-weighted version uses ``π sin² t`` (clipped at 90°), so a
uniform sky of luminance ``L`` gives exactly ``Ev = π L``.  Panorama pixels use the
analytic ``Δaz (sin el_top − sin el_bottom)``, which sums to 4π.

Remapping
---------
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

import functools
from collections.abc import Callable
from typing import Literal

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "PROJECTIONS",
    "Projection",
    "radius_from_angle_px",
    "angle_from_radius_deg",
    "radiance_view",
    "camera_basis",
    "direction_from_angles",
    "angles_from_direction",
    "detect_image_circle",
    "fisheye_directions",
    "fisheye_solid_angles",
    "fisheye_projected_solid_angles",
    "fisheye_pixels_from_directions",
    "fisheye_off_axis_deg",
    "equirect_directions",
    "equirect_solid_angles",
    "equirect_pixels_from_directions",
    "equirect_density",
    "resample_conserving_flux",
    "panorama_to_fisheye",
    "fisheye_to_panorama",
    "panorama_resize",
    "MAX_SIDE_PX",
]

Projection = Literal["equidistant", "equisolid", "orthographic", "stereographic"]

#: Supported fisheye projections and their largest field of view [deg].
PROJECTIONS: dict[str, float] = {
    "equidistant": 360.0,
    "equisolid": 360.0,
    "orthographic": 180.0,
    "stereographic": 359.0,
}

#: OpenCV's remap works on pictures with fewer than this many pixels per side.
MAX_SIDE_PX = 32767

_RADIANCE_VIEW_TYPE = {"equidistant": "-vta", "orthographic": "-vth", "stereographic": "-vts"}
_GAUSS_NODES, _GAUSS_WEIGHTS = np.polynomial.legendre.leggauss(4)
_ROW_CHUNK = 256


# --------------------------------------------------------------------------- projections
def _check_projection(projection: str, fov_deg: float) -> None:
    if projection not in PROJECTIONS:
        raise ValueError(
            f"unknown fisheye projection {projection!r}; expected one of {sorted(PROJECTIONS)}"
        )
    if not (0.0 < fov_deg <= PROJECTIONS[projection]):
        raise ValueError(
            f"field of view {fov_deg} deg is outside (0, {PROJECTIONS[projection]}] "
            f"for the {projection} projection"
        )


def _r_of_t(t_rad: NDArray[np.float64], projection: str) -> NDArray[np.float64]:
    """Unit-focal radius of off-axis angle ``t_rad``."""
    if projection == "equidistant":
        return t_rad
    if projection == "equisolid":
        return 2.0 * np.sin(t_rad / 2.0)
    if projection == "orthographic":
        return np.sin(t_rad)
    return 2.0 * np.tan(t_rad / 2.0)


def _t_of_r(r: NDArray[np.float64], projection: str) -> NDArray[np.float64]:
    """Off-axis angle [rad] of unit-focal radius ``r`` (clipped to the projection's domain)."""
    if projection == "equidistant":
        return np.minimum(r, np.pi)
    if projection == "equisolid":
        return 2.0 * np.arcsin(np.clip(r / 2.0, 0.0, 1.0))
    if projection == "orthographic":
        return np.arcsin(np.clip(r, 0.0, 1.0))
    return 2.0 * np.arctan(r / 2.0)


def _dr_dt(t_rad: NDArray[np.float64], projection: str) -> NDArray[np.float64]:
    """Derivative of the unit-focal radius with respect to the off-axis angle."""
    if projection == "equidistant":
        return np.ones_like(t_rad)
    if projection == "equisolid":
        return np.cos(t_rad / 2.0)
    if projection == "orthographic":
        return np.cos(t_rad)
    return 1.0 / np.cos(t_rad / 2.0) ** 2


def _fisheye_density(
    x: NDArray[np.float64],
    y: NDArray[np.float64],
    projection: str,
    fov_deg: float,
    cx: float,
    cy: float,
    radius: float,
) -> NDArray[np.float64]:
    """Solid angle per unit picture area [sr/px²] at picture points (0 outside the circle)."""
    rho = np.hypot(x - cx, cy - y)
    r_max = float(_r_of_t(np.float64(np.radians(fov_deg / 2.0)), projection))
    k = r_max / radius
    t = _t_of_r(rho * k, projection)
    slope = _dr_dt(t, projection)
    safe_rho = np.where(rho > 0, rho, 1.0)
    sin_over_rho = np.where(rho > 0, np.sin(t) / safe_rho, k)
    dens = sin_over_rho * k / np.maximum(slope, 1e-12)
    return np.where(rho <= radius, dens, 0.0)


def radius_from_angle_px(
    theta_deg: ArrayLike,
    projection: Projection = "equidistant",
    fov_deg: float = 180.0,
    radius_px: float = 1.0,
) -> NDArray[np.float64]:
    """Distance from the image centre of a ray ``theta_deg`` off the lens axis.

    Parameters
    ----------
    theta_deg : array_like
        Off-axis angle [deg], 0 to ``fov_deg / 2``.
    projection : {"equidistant", "equisolid", "orthographic", "stereographic"}
        Fisheye projection.
    fov_deg : float
        Full field of view across the image circle [deg].
    radius_px : float
        Radius of the image circle [px].

    Returns
    -------
    ndarray
        Radius [px].

    Examples
    --------
    >>> radius_from_angle_px([45.0, 90.0], "equidistant", 180.0, 100.0).tolist()
    [50.0, 100.0]
    """
    _check_projection(projection, fov_deg)
    t = np.radians(np.asarray(theta_deg, dtype=np.float64))
    t_max = np.radians(fov_deg / 2.0)
    return radius_px * _r_of_t(t, projection) / _r_of_t(np.float64(t_max), projection)


def angle_from_radius_deg(
    rho_px: ArrayLike,
    projection: Projection = "equidistant",
    fov_deg: float = 180.0,
    radius_px: float = 1.0,
) -> NDArray[np.float64]:
    """Off-axis angle of a point ``rho_px`` from the image centre (inverse of the above).

    Parameters
    ----------
    rho_px : array_like
        Distance from the image centre [px], 0 to ``radius_px``.
    projection, fov_deg, radius_px
        As in :func:`radius_from_angle_px`.

    Returns
    -------
    ndarray
        Off-axis angle [deg].

    Examples
    --------
    >>> angle_from_radius_deg([0.0, 100.0], "orthographic", 180.0, 100.0).round(6).tolist()
    [0.0, 90.0]
    """
    _check_projection(projection, fov_deg)
    rho = np.asarray(rho_px, dtype=np.float64)
    r_max = _r_of_t(np.float64(np.radians(fov_deg / 2.0)), projection)
    return np.degrees(_t_of_r(rho / radius_px * r_max, projection))


def radiance_view(projection: Projection = "equidistant", fov_deg: float = 180.0) -> str | None:
    """Radiance view options for a fisheye picture, e.g. ``"-vta -vh 180 -vv 180"``.

    Returns ``None`` for the equisolid projection, which Radiance has no view type for.
    The options describe pictures with the default centre and radius (image circle
    inscribed in a square picture).

    >>> radiance_view("equidistant", 180)
    '-vta -vh 180 -vv 180'
    """
    _check_projection(projection, fov_deg)
    view_type = _RADIANCE_VIEW_TYPE.get(projection)
    if view_type is None:
        return None
    return f"{view_type} -vh {fov_deg:g} -vv {fov_deg:g}"


def direction_from_angles(azimuth_deg: ArrayLike, elevation_deg: ArrayLike) -> NDArray[np.float64]:
    """Unit vector (east, north, up) of an azimuth [deg east of north] and elevation [deg].

    >>> direction_from_angles(90.0, 0.0).round(12).tolist()
    [1.0, 0.0, 0.0]
    """
    az, el = np.broadcast_arrays(
        np.radians(np.asarray(azimuth_deg, dtype=np.float64)),
        np.radians(np.asarray(elevation_deg, dtype=np.float64)),
    )
    cos_el = np.cos(el)
    return np.stack([np.sin(az) * cos_el, np.cos(az) * cos_el, np.sin(el)], axis=-1)


def angles_from_direction(dirs: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Azimuth [deg east of north, 0-360) and elevation [deg] of direction vectors (..., 3).

    >>> [a.round(6).tolist() for a in angles_from_direction([0.0, -1.0, 1.0])]
    [180.0, 45.0]
    """
    d = np.asarray(dirs, dtype=np.float64)
    norm = np.linalg.norm(d, axis=-1)
    az = np.degrees(np.arctan2(d[..., 0], d[..., 1])) % 360.0
    el = np.degrees(np.arcsin(np.clip(d[..., 2] / np.where(norm > 0, norm, 1.0), -1.0, 1.0)))
    return az, el


def camera_basis(
    yaw_deg: float = 0.0, pitch_deg: float = 0.0, roll_deg: float = 0.0
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """World vectors (right, up, forward) of a camera, following the module's convention.

    Parameters
    ----------
    yaw_deg : float
        Azimuth of the view direction [deg east of north].
    pitch_deg : float
        Elevation of the view direction [deg], -90 to 90.
    roll_deg : float
        Rotation about the view axis [deg], positive clockwise seen from behind the camera.

    Returns
    -------
    right, up, forward : ndarray, shape (3,)
        Unit vectors in the east-north-up frame.

    Examples
    --------
    >>> [(v.round(12) + 0.0).tolist() for v in camera_basis(0.0, 0.0)]
    [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]]
    """
    if not -90.0 <= pitch_deg <= 90.0:
        raise ValueError(f"pitch {pitch_deg} deg is outside [-90, 90]")
    yaw, roll = np.radians(yaw_deg), np.radians(roll_deg)
    forward = direction_from_angles(yaw_deg, pitch_deg)
    right0 = np.array([np.cos(yaw), -np.sin(yaw), 0.0])
    up0 = np.cross(right0, forward)
    right = right0 * np.cos(roll) - up0 * np.sin(roll)
    up = up0 * np.cos(roll) + right0 * np.sin(roll)
    return right, up, forward


# --------------------------------------------------------------------------- fisheye pixels
def _shape(size_px: int | tuple[int, int]) -> tuple[int, int]:
    if isinstance(size_px, (int, np.integer)):
        height = width = int(size_px)
    else:
        height, width = (int(v) for v in size_px)
    if height < 1 or width < 1:
        raise ValueError(f"picture size must be positive, got {size_px}")
    return height, width


def _circle(
    height: int, width: int, centre_px: tuple[float, float] | None, radius_px: float | None
) -> tuple[float, float, float]:
    cx, cy = (width / 2.0, height / 2.0) if centre_px is None else map(float, centre_px)
    radius = min(width, height) / 2.0 if radius_px is None else float(radius_px)
    if not radius > 0:
        raise ValueError(f"image circle radius must be positive, got {radius_px}")
    return cx, cy, radius


def _fisheye_px_to_camera(
    x: NDArray[np.float64],
    y: NDArray[np.float64],
    projection: str,
    fov_deg: float,
    cx: float,
    cy: float,
    radius: float,
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Camera-frame unit vectors (right, up, forward components) of picture points."""
    dx, dy = x - cx, cy - y
    rho = np.hypot(dx, dy)
    r_max = _r_of_t(np.float64(np.radians(fov_deg / 2.0)), projection)
    t = _t_of_r(rho / radius * r_max, projection)
    sin_t = np.sin(t)
    safe = np.where(rho > 0, rho, 1.0)
    cam = np.stack([sin_t * dx / safe, sin_t * dy / safe, np.cos(t)], axis=-1)
    ok = rho <= radius * (1.0 + 1e-12)
    return cam, ok


def fisheye_directions(
    size_px: int | tuple[int, int],
    projection: Projection = "equidistant",
    fov_deg: float = 180.0,
    *,
    centre_px: tuple[float, float] | None = None,
    radius_px: float | None = None,
    yaw_deg: float = 0.0,
    pitch_deg: float = 0.0,
    roll_deg: float = 0.0,
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """World direction of every pixel centre of a fisheye picture.

    Parameters
    ----------
    size_px : int or (int, int)
        Picture size: one number for a square picture, or (height, width) [px].
    projection : {"equidistant", "equisolid", "orthographic", "stereographic"}
        Fisheye projection.
    fov_deg : float
        Full field of view across the image circle [deg]; above 180 is allowed.
    centre_px : (float, float), optional
        Image circle centre (x, y) in continuous pixel coordinates [px]; default the
        picture centre.
    radius_px : float, optional
        Image circle radius [px]; default half the shorter side.
    yaw_deg, pitch_deg, roll_deg : float
        Camera orientation [deg] (see :func:`camera_basis`).  The defaults give the
        camera frame's directions expressed as a camera looking north at the horizon.

    Returns
    -------
    dirs : ndarray, shape (H, W, 3)
        Unit vectors (east, north, up), float64.
    valid : ndarray of bool, shape (H, W)
        Pixel centre inside the image circle.
    """
    _check_projection(projection, fov_deg)
    height, width = _shape(size_px)
    cx, cy, radius = _circle(height, width, centre_px, radius_px)
    x = np.arange(width, dtype=np.float64)[None, :] + 0.5
    y = np.arange(height, dtype=np.float64)[:, None] + 0.5
    x, y = np.broadcast_arrays(x, y)
    cam, ok = _fisheye_px_to_camera(x, y, projection, fov_deg, cx, cy, radius)
    basis = np.stack(camera_basis(yaw_deg, pitch_deg, roll_deg), axis=0)  # rows r, u, f
    return cam @ basis, ok


def fisheye_off_axis_deg(
    size_px: int | tuple[int, int],
    projection: Projection = "equidistant",
    fov_deg: float = 180.0,
    *,
    centre_px: tuple[float, float] | None = None,
    radius_px: float | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Off-axis angle of every fisheye pixel centre (cheaper than full directions).

    Parameters
    ----------
    size_px, projection, fov_deg, centre_px, radius_px
        As in :func:`fisheye_directions`.

    Returns
    -------
    theta_deg : ndarray, shape (H, W)
        Angle from the lens axis [deg] (clipped to the projection's domain outside the
        circle).
    inside : ndarray of bool, shape (H, W)
        Pixel centre inside the image circle.
    """
    _check_projection(projection, fov_deg)
    height, width = _shape(size_px)
    cx, cy, radius = _circle(height, width, centre_px, radius_px)
    rho = np.hypot(
        np.arange(width, dtype=np.float64)[None, :] + 0.5 - cx,
        np.arange(height, dtype=np.float64)[:, None] + 0.5 - cy,
    )
    r_max = _r_of_t(np.float64(np.radians(fov_deg / 2.0)), projection)
    theta = np.degrees(_t_of_r(rho / radius * r_max, projection))
    return theta, rho <= radius * (1.0 + 1e-12)


def fisheye_pixels_from_directions(
    dirs: ArrayLike,
    size_px: int | tuple[int, int],
    projection: Projection = "equidistant",
    fov_deg: float = 180.0,
    *,
    centre_px: tuple[float, float] | None = None,
    radius_px: float | None = None,
    yaw_deg: float = 0.0,
    pitch_deg: float = 0.0,
    roll_deg: float = 0.0,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """Continuous picture coordinates where world directions land in a fisheye picture.

    Parameters
    ----------
    dirs : array_like, shape (..., 3)
        Directions (east, north, up); need not be normalised.
    size_px, projection, fov_deg, centre_px, radius_px, yaw_deg, pitch_deg, roll_deg
        As in :func:`fisheye_directions`.

    Returns
    -------
    x, y : ndarray, shape (...)
        Continuous coordinates [px] (pixel ``[i, j]`` centre is ``(j + 0.5, i + 0.5)``).
    inside : ndarray of bool, shape (...)
        Direction within the field of view.
    """
    _check_projection(projection, fov_deg)
    height, width = _shape(size_px)
    cx, cy, radius = _circle(height, width, centre_px, radius_px)
    right, up, forward = camera_basis(yaw_deg, pitch_deg, roll_deg)
    d = np.asarray(dirs, dtype=np.float64)
    a, b, c = d @ right, d @ up, d @ forward
    lateral = np.hypot(a, b)
    t = np.arctan2(lateral, c)
    t_max = np.radians(fov_deg / 2.0)
    inside = t <= t_max * (1.0 + 1e-12)
    t_eval = np.minimum(t, np.radians(PROJECTIONS[projection] / 2.0))  # projection domain
    rho = radius * _r_of_t(t_eval, projection) / _r_of_t(np.float64(t_max), projection)
    safe = np.where(lateral > 0, lateral, 1.0)
    return cx + rho * a / safe, cy - rho * b / safe, inside


def _edge_integrals(
    x0: NDArray[np.float64],
    y0: NDArray[np.float64],
    dxe: float,
    dye: float,
    cum: Callable[[NDArray[np.float64]], NDArray[np.float64]],
    h0: float,
    rho_clip: float,
    to_theta: Callable[[NDArray[np.float64]], NDArray[np.float64]],
) -> NDArray[np.float64]:
    """``(1/2π) ∫ C(ρ) dφ`` along straight edges from (x0, y0) by (dxe, dye) (centred coords).

    ``C(ρ) = cum(θ(ρ))`` inside ``rho_clip`` and ``cum`` at the clip outside it; ``h0`` is
    the limit of ``C(ρ)/ρ²`` at the centre.
    """
    dx_img, dy_img = dxe, dye
    c_clip = float(cum(to_theta(np.float64(rho_clip))))
    cross = x0 * dy_img - y0 * dx_img
    # total angle swept by the edge
    x1, y1 = x0 + dx_img, y0 + dy_img
    dphi_total = np.arctan2(x0 * y1 - y0 * x1, x0 * x1 + y0 * y1)
    # inside part: |P0 + t D|^2 <= rho_clip^2
    a = dx_img * dx_img + dy_img * dy_img
    b = 2.0 * (x0 * dx_img + y0 * dy_img)
    c = x0 * x0 + y0 * y0 - rho_clip * rho_clip
    disc = b * b - 4.0 * a * c
    root = np.sqrt(np.maximum(disc, 0.0))
    t_in0 = np.clip((-b - root) / (2.0 * a), 0.0, 1.0)
    t_in1 = np.clip((-b + root) / (2.0 * a), 0.0, 1.0)
    has_in = (disc > 0) & (t_in1 > t_in0)
    out = c_clip * dphi_total
    if np.any(has_in):
        idx = np.nonzero(has_in)
        xs, ys, cr = x0[idx], y0[idx], cross[idx]
        ta, tb = t_in0[idx], t_in1[idx]
        pa_x, pa_y = xs + ta * dx_img, ys + ta * dy_img
        pb_x, pb_y = xs + tb * dx_img, ys + tb * dy_img
        dphi_in = np.arctan2(pa_x * pb_y - pa_y * pb_x, pa_x * pb_x + pa_y * pb_y)
        half = (tb - ta) / 2.0
        mid = (tb + ta) / 2.0
        acc = np.zeros_like(xs)
        for node, weight in zip(_GAUSS_NODES, _GAUSS_WEIGHTS, strict=True):
            tt = mid + half * node
            px, py = xs + tt * dx_img, ys + tt * dy_img
            rho2 = px * px + py * py
            rho = np.sqrt(rho2)
            small = rho2 < 1e-18
            h = np.where(small, h0, cum(to_theta(rho)) / np.where(small, 1.0, rho2))
            acc += weight * h
        inside_integral = cr * half * acc
        out[idx] = out[idx] - c_clip * dphi_in + inside_integral
    return out / (2.0 * np.pi)


def _fisheye_integral_map(
    height: int,
    width: int,
    projection: str,
    fov_deg: float,
    cx: float,
    cy: float,
    radius: float,
    kind: str,
) -> NDArray[np.float64]:
    r_max = float(_r_of_t(np.float64(np.radians(fov_deg / 2.0)), projection))

    def to_theta(rho: NDArray[np.float64]) -> NDArray[np.float64]:
        return _t_of_r(rho / radius * r_max, projection)

    k = r_max / radius  # dθ/dρ at the centre
    if kind == "solid":

        def cum(t: NDArray[np.float64]) -> NDArray[np.float64]:
            return 4.0 * np.pi * np.sin(t / 2.0) ** 2

        h0, rho_clip = np.pi * k * k, radius
    else:  # cosine-weighted (projected) solid angle, zero behind the view plane

        def cum(t: NDArray[np.float64]) -> NDArray[np.float64]:
            return np.pi * np.sin(np.minimum(t, np.pi / 2.0)) ** 2

        h0 = np.pi * k * k
        rho_clip = min(radius, float(radius_from_angle_px(90.0, projection, fov_deg, radius)))
    xs = np.arange(width + 1, dtype=np.float64) - cx
    out = np.empty((height, width), dtype=np.float64)
    for start in range(0, height, _ROW_CHUNK):
        stop = min(height, start + _ROW_CHUNK)
        ys = cy - np.arange(start, stop + 1, dtype=np.float64)  # up-positive, rows start..stop
        # horizontal edges: from corner (j, i) to (j+1, i)
        hx0, hy0 = np.broadcast_arrays(xs[None, :-1], ys[:, None])
        horiz = _edge_integrals(hx0, hy0, 1.0, 0.0, cum, h0, rho_clip, to_theta)
        # vertical edges: from corner (j, i) down to (j, i+1)
        vx0, vy0 = np.broadcast_arrays(xs[None, :], ys[:-1, None])
        vert = _edge_integrals(vx0, vy0, 0.0, -1.0, cum, h0, rho_clip, to_theta)
        # counter-clockwise border (x right, y up): bottom +H, right -V, top -H, left +V
        out[start:stop] = horiz[1:] - horiz[:-1] + vert[:, :-1] - vert[:, 1:]
    return np.maximum(out, 0.0)


@functools.lru_cache(maxsize=4)
def _cached_integral_map(*key: object) -> NDArray[np.float64]:
    result = _fisheye_integral_map(*key)  # type: ignore[arg-type]
    result.flags.writeable = False
    return result


def fisheye_solid_angles(
    size_px: int | tuple[int, int],
    projection: Projection = "equidistant",
    fov_deg: float = 180.0,
    *,
    centre_px: tuple[float, float] | None = None,
    radius_px: float | None = None,
) -> NDArray[np.float64]:
    """Solid angle of every fisheye pixel's footprint inside the image circle.

    Parameters
    ----------
    size_px, projection, fov_deg, centre_px, radius_px
        As in :func:`fisheye_directions`.

    Returns
    -------
    ndarray, shape (H, W)
        Solid angle [sr], float64, read-only (cached).  Zero outside the circle; pixels cut
        by the circle get their inside part.  The sum is ``2π(1 − cos(fov/2))`` when the
        circle lies inside the picture.

    Examples
    --------
    >>> omega = fisheye_solid_angles(64, "equidistant", 180.0)
    >>> bool(abs(omega.sum() / (2 * np.pi) - 1) < 1e-9)
    True
    """
    _check_projection(projection, fov_deg)
    height, width = _shape(size_px)
    cx, cy, radius = _circle(height, width, centre_px, radius_px)
    return _cached_integral_map(height, width, projection, float(fov_deg), cx, cy, radius, "solid")


def fisheye_projected_solid_angles(
    size_px: int | tuple[int, int],
    projection: Projection = "equidistant",
    fov_deg: float = 180.0,
    *,
    centre_px: tuple[float, float] | None = None,
    radius_px: float | None = None,
) -> NDArray[np.float64]:
    """Cosine-weighted solid angle ``∫ max(cos t, 0) dω`` of every fisheye pixel.

    These are the weights of illuminance on a plane facing the view direction:
    ``Ev = Σ L · weight`` [lux] for luminance ``L`` [cd/m²].  The sum over a circle of
    180° or more is π.

    Parameters
    ----------
    size_px, projection, fov_deg, centre_px, radius_px
        As in :func:`fisheye_directions`.

    Returns
    -------
    ndarray, shape (H, W)
        Projected solid angle [sr], float64, read-only (cached).
    """
    _check_projection(projection, fov_deg)
    height, width = _shape(size_px)
    cx, cy, radius = _circle(height, width, centre_px, radius_px)
    return _cached_integral_map(
        height, width, projection, float(fov_deg), cx, cy, radius, "projected"
    )


# --------------------------------------------------------------------------- panorama pixels
def _pano_height(width: int) -> int:
    width = int(width)
    if width < 2 or width % 2:
        raise ValueError(f"panorama width must be an even number >= 2, got {width}")
    return width // 2


def equirect_directions(width: int) -> NDArray[np.float64]:
    """World direction of every pixel centre of an equirectangular panorama.

    Parameters
    ----------
    width : int
        Panorama width [px] (height = width / 2).

    Returns
    -------
    ndarray, shape (width/2, width, 3)
        Unit vectors (east, north, up), float64.
    """
    height = _pano_height(width)
    az = (np.arange(width) + 0.5) / width * 360.0
    el = 90.0 - (np.arange(height) + 0.5) / height * 180.0
    return direction_from_angles(az[None, :], el[:, None])


def equirect_solid_angles(width: int) -> NDArray[np.float64]:
    """Exact solid angle of every equirectangular panorama pixel.

    ``ω = (2π / W) · (sin el_top − sin el_bottom)``; the rows sum to 4π.

    Parameters
    ----------
    width : int
        Panorama width [px] (height = width / 2).

    Returns
    -------
    ndarray, shape (width/2, width)
        Solid angle [sr], float64.

    Examples
    --------
    >>> float(equirect_solid_angles(8).sum() / (4 * np.pi))
    1.0
    """
    height = _pano_height(width)
    el_edges = np.radians(90.0 - np.arange(height + 1) / height * 180.0)
    rows = (2.0 * np.pi / width) * (np.sin(el_edges[:-1]) - np.sin(el_edges[1:]))
    return np.repeat(rows[:, None], width, axis=1)


def equirect_pixels_from_directions(
    dirs: ArrayLike, width: int
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Continuous panorama coordinates (x, y) [px] of world directions (..., 3)."""
    height = _pano_height(width)
    az, el = angles_from_direction(dirs)
    return az / 360.0 * width, (90.0 - el) / 180.0 * height


def equirect_density(
    width: int,
) -> Callable[[NDArray[np.float64], NDArray[np.float64]], NDArray[np.float64]]:
    """``dest_density`` for :func:`resample_conserving_flux` into a panorama of ``width``.

    Returns a callable ``(x, y) -> cos(elevation)``: the solid angle per unit panorama
    area up to a constant, so that each panorama pixel becomes a solid-angle mean.
    """
    height = _pano_height(width)

    def density(x: NDArray[np.float64], y: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.broadcast_to(np.maximum(np.sin(np.pi * y / height), 0.0), x.shape)

    return density


def _equirect_px_to_world(
    x: NDArray[np.float64], y: NDArray[np.float64], width: int
) -> NDArray[np.float64]:
    height = width // 2
    return direction_from_angles(x / width * 360.0, 90.0 - y / height * 180.0)


# --------------------------------------------------------------------------- image circle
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


# --------------------------------------------------------------------------- resampling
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
    src_to_dest: Callable,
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


def resample_conserving_flux(
    src: ArrayLike,
    dest_to_src: Callable[
        [NDArray[np.float64], NDArray[np.float64]],
        tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]],
    ],
    dest_shape: tuple[int, int],
    *,
    src_valid: ArrayLike | None = None,
    src_solid_angles: ArrayLike | None = None,
    wrap_x: bool = False,
    pole_rows: bool = False,
    dest_density: Callable[[NDArray[np.float64], NDArray[np.float64]], NDArray[np.float64]]
    | None = None,
    src_to_dest: Callable[
        [NDArray[np.float64], NDArray[np.float64]],
        tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]],
    ]
    | None = None,
    dest_solid_angles: ArrayLike | None = None,
    dest_wrap_x: bool = False,
    splat_ratio: float = 1.0e3,
    supersample: int | None = None,
    max_supersample: int = 16,
    sample_spacing_px: float = 0.1,
) -> tuple[NDArray[np.float32], NDArray[np.bool_]]:
    """Resample a float picture through a coordinate mapping, averaging over footprints.

    Two steps keep the flux of even a one-pixel sun:

    1. where the destination is at least ``k`` times coarser than the source everywhere
       (5th percentile of the local scale), the source is first reduced by exact
       ``k × k`` block means weighted by solid angle (``src_solid_angles``), which
       conserve ``Σ L ω``;
    2. each destination pixel is the mean of ``s × s`` bilinear sub-samples spread evenly
       over its footprint, ``s`` chosen so that sub-samples are at most
       ``sample_spacing_px`` (reduced) source pixels apart, where the sampled integral of
       a bilinear spike is exact to a fraction of a percent.  The mapping is evaluated
       exactly at the destination pixel corners and interpolated bilinearly between them,
       and sub-samples are weighted by ``dest_density`` (solid angle per unit area).

    Invalid source pixels carry zero weight and each mean is taken over the valid weight
    only, so a NaN, or the black border outside a fisheye's circle, never leaks in.

    Parameters
    ----------
    src : array_like, shape (H, W) or (H, W, C), C <= 3
        Source picture, e.g. linear RGB radiance [W sr⁻¹ m⁻²] or luminance [cd/m²].
    dest_to_src : callable
        ``(x, y) -> (sx, sy, ok)``: continuous destination coordinates [px] (float64 arrays)
        to continuous source coordinates [px] and a mask of points that have a source.
    dest_shape : (int, int)
        Destination (height, width) [px].
    src_valid : array_like of bool, shape (H, W), optional
        Source pixels that may be used; NaN, infinite and negative pixels are always
        excluded.
    src_solid_angles : array_like, shape (H, W), optional
        Solid angle of each source pixel [sr], the weights of the block means; default
        uniform.
    wrap_x : bool
        Source columns wrap around (panoramas).
    pole_rows : bool
        The source is an equirectangular panorama: sampling above the top row or below the
        bottom row continues across the pole (half a turn round in azimuth).
    dest_density : callable, optional
        ``(x, y) -> density``: solid angle per unit destination area at destination points
        (any constant factor); sub-samples are weighted by it so that each destination
        pixel is a solid-angle mean.  Default uniform.
    src_to_dest : callable, optional
        Inverse mapping ``(sx, sy) -> (x, y, ok)``.  With it, ``src_solid_angles`` and
        ``dest_solid_angles``, pixels brighter than ``splat_ratio`` × the median (a sun;
        at most 0.5 % of the pixels) that land in a destination pixel of at least their
        own solid angle are not interpolated but their flux ``L ω`` is put exactly into
        the destination pixels around where they land (split bilinearly), so a point sun
        keeps its flux even next to a panorama's poles, where interpolation weights do
        not follow the pixels' solid angles.  Where the destination is finer, bright
        pixels are interpolated like the rest and keep their angular size.
    dest_solid_angles : array_like, shape (dest_h, dest_w), optional
        Solid angle of each destination pixel [sr], for the bright-pixel flux.
    dest_wrap_x : bool
        Destination columns wrap around (panoramas), for the bright-pixel flux.
    splat_ratio : float
        Brightness, relative to the median valid pixel, above which a pixel's flux is
        moved exactly instead of interpolated.
    supersample : int, optional
        Sub-samples per destination pixel side; default from the mapping's local scale
        (90th percentile) and ``sample_spacing_px``, at most ``max_supersample``.
    max_supersample : int
        Upper bound on the automatic ``supersample``.
    sample_spacing_px : float
        Largest wanted distance between sub-samples [source px].

    Returns
    -------
    dest : ndarray, float32, shape (dest_h, dest_w[, C])
        Resampled picture, zero where invalid, never negative.
    valid : ndarray of bool, shape (dest_h, dest_w)
        Destination pixels whose footprint is at least half covered by valid source.
    """
    data = np.asarray(src, dtype=np.float32)
    squeeze = data.ndim == 2
    if squeeze:
        data = data[..., None]
    if data.ndim != 3 or data.shape[2] > 3:
        raise ValueError(f"expected an (H, W) or (H, W, C<=3) picture, got shape {data.shape}")
    _check_side(data.shape, "source picture")
    dest_h, dest_w = (int(v) for v in dest_shape)
    _check_side((dest_h, dest_w), "destination picture")
    src_h, src_w, channels = data.shape
    good = np.all(np.isfinite(data) & (data >= 0), axis=-1)
    if src_valid is not None:
        good &= np.asarray(src_valid, dtype=bool)
    omega = None if src_solid_angles is None else np.asarray(src_solid_angles, np.float64)
    if omega is not None and omega.shape != (src_h, src_w):
        raise ValueError(f"src_solid_angles has shape {omega.shape}, expected {(src_h, src_w)}")
    dest_omega = None
    if dest_solid_angles is not None:
        dest_omega = np.asarray(dest_solid_angles, dtype=np.float64)
        if dest_omega.shape != (int(dest_shape[0]), int(dest_shape[1])):
            raise ValueError(f"dest_solid_angles has shape {dest_omega.shape}, not {dest_shape}")
    bright = np.zeros((src_h, src_w), dtype=bool)
    if src_to_dest is not None and omega is not None and dest_omega is not None:
        bright = _bright_pixels(data, good, splat_ratio)
        if bright.any():  # move exactly only where the destination is the coarser grid
            rows, cols = np.nonzero(bright)
            x, y, ok = src_to_dest(cols + 0.5, rows + 0.5)
            xi = np.asarray(np.floor(x), dtype=np.int64)
            yi = np.clip(np.asarray(np.floor(y), dtype=np.int64), 0, dest_omega.shape[0] - 1)
            xi = np.mod(xi, dest_omega.shape[1]) if dest_wrap_x else xi
            xi = np.clip(xi, 0, dest_omega.shape[1] - 1)
            coarser = np.asarray(ok, bool) & (dest_omega[yi, xi] >= omega[rows, cols])
            bright[rows[~coarser], cols[~coarser]] = False
    gather_good = good & ~bright

    # the mapping at every destination pixel corner; sub-samples interpolate between them
    xc = np.arange(dest_w + 1, dtype=np.float64)[None, :]
    yc = np.arange(dest_h + 1, dtype=np.float64)[:, None]
    xc, yc = np.broadcast_arrays(xc, yc)
    csx, csy, cok = dest_to_src(xc, yc)
    corners_x = [csx[:-1, :-1], csx[:-1, 1:], csx[1:, :-1], csx[1:, 1:]]
    corners_y = [csy[:-1, :-1], csy[:-1, 1:], csy[1:, :-1], csy[1:, 1:]]
    if wrap_x:  # put the four corners of each pixel on the same turn
        ref = corners_x[0]
        corners_x = [ref] + [
            ref + ((c - ref + src_w / 2.0) % src_w - src_w / 2.0) for c in corners_x[1:]
        ]
    okf = cok.astype(np.float32)
    corners_ok = [okf[:-1, :-1], okf[:-1, 1:], okf[1:, :-1], okf[1:, 1:]]
    if dest_density is not None:
        cd = np.asarray(dest_density(xc, yc), dtype=np.float64)
        corners_d = [cd[:-1, :-1], cd[:-1, 1:], cd[1:, :-1], cd[1:, 1:]]
    scale = np.maximum(
        np.hypot(corners_x[1] - corners_x[0], corners_y[1] - corners_y[0]),
        np.hypot(corners_x[2] - corners_x[0], corners_y[2] - corners_y[0]),
    )
    usable = (np.minimum.reduce(corners_ok) > 0) & np.isfinite(scale)
    if np.any(usable):
        scale_lo, scale_hi = np.percentile(scale[usable], [5, 90])
    else:
        scale_lo = scale_hi = 1.0

    # step 1: exact solid-angle-weighted block means
    k = max(1, int(np.floor(scale_lo)))
    if pole_rows or wrap_x:  # keep whole panorama rows and columns in every block
        k = max(d for d in range(1, k + 1) if src_h % d == 0 and src_w % d == 0)
    zeroed = np.where(gather_good[..., None], data, 0.0).astype(np.float32)
    if k > 1:
        prem, frac = _block_average(zeroed, gather_good, omega, k)
        cover = _block_average(zeroed[..., :1], good, omega, k)[1] if bright.any() else frac
    else:
        frac = gather_good.astype(np.float32)
        prem = zeroed
        cover = good.astype(np.float32)
    coarse = np.concatenate([prem, frac[..., None], cover[..., None]], axis=-1)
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

    # step 2: bilinear sub-samples over each destination footprint
    if supersample is None:
        level = scale_hi / k / sample_spacing_px
        supersample = int(np.clip(np.ceil(level - 1e-9), 1, max_supersample))
    s = int(supersample)
    if s < 1:
        raise ValueError(f"supersample must be >= 1, got {supersample}")
    acc = np.zeros((dest_h, dest_w, channels + 2), dtype=np.float64)
    dens_sum = np.zeros((dest_h, dest_w), dtype=np.float64)

    def lerp(c, u, v):
        return (1 - u) * (1 - v) * c[0] + u * (1 - v) * c[1] + (1 - u) * v * c[2] + u * v * c[3]

    for a in range(s):
        for b in range(s):
            u, v = (a + 0.5) / s, (b + 0.5) / s
            sx = lerp(corners_x, u, v)
            sy = lerp(corners_y, u, v)
            ok = lerp(corners_ok, u, v) >= 0.5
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
            sample = sample.reshape(dest_h, dest_w, channels + 2)
            if dest_density is None:
                acc += sample
                dens_sum += 1.0
            else:
                dens = lerp(corners_d, u, v)
                acc += sample * dens[..., None]
                dens_sum += dens
    wsum = acc[..., channels]
    valid = (acc[..., channels + 1] >= 0.5 * dens_sum) & (dens_sum > 0)
    safe = np.where(wsum > 0, wsum, 1.0)
    dest = np.where(
        valid[..., None] & (wsum[..., None] > 0), acc[..., :channels] / safe[..., None], 0.0
    )
    if bright.any():
        dest += _splat_flux(
            data,
            bright,
            omega,
            src_to_dest,
            dest_omega,
            valid,
            dest_wrap_x,  # type: ignore[arg-type]
        )
    dest = np.maximum(dest, 0.0).astype(np.float32)
    if squeeze:
        dest = dest[..., 0]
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
    projection: Projection = "equidistant",
    fov_deg: float = 180.0,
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
        Output size [px]; the image circle is inscribed (Radiance's layout).
    projection : {"equidistant", "equisolid", "orthographic", "stereographic"}
        Output projection.
    fov_deg : float
        Output field of view [deg].
    roll_deg : float
        Camera roll [deg] (see :func:`camera_basis`).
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
    _check_projection(projection, fov_deg)
    out_h, out_w = _shape(size_px)
    cx, cy, radius = _circle(out_h, out_w, None, None)
    basis = np.stack(camera_basis(yaw_deg, pitch_deg, roll_deg), axis=0)

    def mapping(x, y):
        cam, ok = _fisheye_px_to_camera(x, y, projection, fov_deg, cx, cy, radius)
        sx, sy = equirect_pixels_from_directions(cam @ basis, width)
        return sx, sy, ok

    def density(x, y):
        return _fisheye_density(x, y, projection, fov_deg, cx, cy, radius)

    def inverse(sx, sy):
        dirs = _equirect_px_to_world(sx, sy, width)
        return fisheye_pixels_from_directions(
            dirs,
            (out_h, out_w),
            projection,
            fov_deg,
            yaw_deg=yaw_deg,
            pitch_deg=pitch_deg,
            roll_deg=roll_deg,
        )

    return resample_conserving_flux(
        data,
        mapping,
        (out_h, out_w),
        src_valid=valid,
        src_solid_angles=equirect_solid_angles(width),
        dest_density=density,
        src_to_dest=inverse,
        dest_solid_angles=fisheye_solid_angles((out_h, out_w), projection, fov_deg),
        wrap_x=True,
        pole_rows=True,
        supersample=supersample,
    )


def fisheye_to_panorama(
    img: ArrayLike,
    width: int,
    projection: Projection = "equidistant",
    fov_deg: float = 180.0,
    *,
    yaw_deg: float = 0.0,
    pitch_deg: float = 0.0,
    roll_deg: float = 0.0,
    centre_px: tuple[float, float] | None = None,
    radius_px: float | None = None,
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
    projection, fov_deg, centre_px, radius_px
        The fisheye's lens geometry (see :func:`fisheye_directions`).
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
    _check_projection(projection, fov_deg)
    src_h, src_w = data.shape[:2]
    height = _pano_height(width)
    cx, cy, radius = _circle(src_h, src_w, centre_px, radius_px)
    _, geom_ok = fisheye_off_axis_deg(
        (src_h, src_w), projection, fov_deg, centre_px=(cx, cy), radius_px=radius
    )
    src_valid = geom_ok if valid is None else geom_ok & np.asarray(valid, dtype=bool)
    kwargs = dict(
        centre_px=(cx, cy),
        radius_px=radius,
        yaw_deg=yaw_deg,
        pitch_deg=pitch_deg,
        roll_deg=roll_deg,
    )

    def mapping(x, y):
        dirs = _equirect_px_to_world(x, y, width)
        return fisheye_pixels_from_directions(
            dirs,
            (src_h, src_w),
            projection,
            fov_deg,
            **kwargs,  # type: ignore[arg-type]
        )

    omega = fisheye_solid_angles(
        (src_h, src_w), projection, fov_deg, centre_px=(cx, cy), radius_px=radius
    )
    basis = np.stack(camera_basis(yaw_deg, pitch_deg, roll_deg), axis=0)

    def inverse(sx, sy):
        cam, ok = _fisheye_px_to_camera(sx, sy, projection, fov_deg, cx, cy, radius)
        x, y = equirect_pixels_from_directions(cam @ basis, width)
        return x, y, ok

    return resample_conserving_flux(
        data,
        mapping,
        (height, width),
        src_valid=src_valid,
        src_solid_angles=omega,
        dest_density=equirect_density(width),
        src_to_dest=inverse,
        dest_solid_angles=equirect_solid_angles(width),
        dest_wrap_x=True,
        supersample=supersample,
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
    height = _pano_height(width)
    scale = src_w / width

    def mapping(x, y):
        return x * scale, y * scale, np.ones(x.shape, dtype=bool)

    def inverse(sx, sy):
        return sx / scale, sy / scale, np.ones(np.shape(sx), dtype=bool)

    return resample_conserving_flux(
        data,
        mapping,
        (height, width),
        src_valid=valid,
        src_solid_angles=equirect_solid_angles(src_w),
        dest_density=equirect_density(width),
        src_to_dest=inverse,
        dest_solid_angles=equirect_solid_angles(width),
        dest_wrap_x=True,
        wrap_x=True,
        pole_rows=True,
        supersample=supersample,
    )
