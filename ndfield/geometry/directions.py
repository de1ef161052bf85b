"""Directions: angles ↔ unit vectors, camera bases, and the pixel grids of panoramas and fisheyes.

Contents
--------
:func:`direction_from_angles`, :func:`angles_from_direction`
    Azimuth [deg east of north] and elevation [deg] ↔ unit vectors (east, north, up).
:func:`camera_basis`
    World vectors (right, up, forward) of a camera at a yaw, pitch and roll.
:func:`equirect_directions`, :func:`equirect_directions_at`, :func:`equirect_pixels_from_directions`
    Panorama pixel centres (or any continuous coordinates) ↔ world directions;
    :func:`equirect_pixel_index` the flat index of the pixel a direction falls in.
:func:`fisheye_directions`, :func:`fisheye_directions_at`, :func:`fisheye_off_axis_deg`,
:func:`fisheye_pixels_from_directions`
    Fisheye pixel centres (or any continuous coordinates) ↔ world directions and
    off-axis angles.

The conventions (world frame, camera frame, picture coordinates) are those of
:mod:`ndfield.geometry`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ndfield.geometry.fisheye import (
    DEFAULT_LENS,
    PROJECTIONS,
    FisheyeLens,
    _as_lens,
    _r_of_t,
    _shape,
    _t_of_r,
)
from ndfield.units import panorama_azimuth_deg, panorama_elevation_deg

__all__ = [
    "direction_from_angles",
    "angles_from_direction",
    "camera_basis",
    "equirect_directions",
    "equirect_directions_at",
    "equirect_pixels_from_directions",
    "equirect_pixel_index",
    "fisheye_directions",
    "fisheye_directions_at",
    "fisheye_off_axis_deg",
    "fisheye_pixels_from_directions",
]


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
    """World vectors (right, up, forward) of a camera (conventions of :mod:`ndfield.geometry`).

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
    az = panorama_azimuth_deg(width)
    el = panorama_elevation_deg(height)
    return direction_from_angles(az[None, :], el[:, None])


def equirect_pixels_from_directions(
    dirs: ArrayLike, width: int
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Continuous panorama coordinates (x, y) [px] of world directions (..., 3)."""
    height = _pano_height(width)
    az, el = angles_from_direction(dirs)
    return az / 360.0 * width, (90.0 - el) / 180.0 * height


def equirect_pixel_index(dirs: ArrayLike, width: int) -> NDArray[np.int64]:
    """Flat index ``row * width + column`` of the panorama pixel each direction falls in.

    Parameters
    ----------
    dirs : array_like, shape (..., 3)
        Directions (east, north, up); need not be normalised.
    width : int
        Panorama width [px] (height = width / 2).

    Returns
    -------
    ndarray of int64, shape (...)
        Pixel index, rows from the zenith; directions on the last edge go to the last pixel.

    Examples
    --------
    >>> equirect_pixel_index([[0.0, 0.0, 1.0], [1.0, 0.0, -1e-9]], 8).tolist()
    [0, 18]
    """
    height = _pano_height(width)
    x, y = equirect_pixels_from_directions(dirs, width)
    col = np.clip(x.astype(np.int64), 0, width - 1)
    row = np.clip(y.astype(np.int64), 0, height - 1)
    return row * width + col


def equirect_directions_at(x_px: ArrayLike, y_px: ArrayLike, width: int) -> NDArray[np.float64]:
    """World directions of continuous panorama coordinates.

    Parameters
    ----------
    x_px, y_px : array_like
        Continuous panorama coordinates [px]: pixel ``[i, j]`` covers
        ``[j, j+1] × [i, i+1]`` and its centre is ``(j + 0.5, i + 0.5)``.
    width : int
        Panorama width [px] (height = width / 2).

    Returns
    -------
    ndarray, shape (..., 3)
        Unit vectors (east, north, up), float64.

    Examples
    --------
    >>> (equirect_directions_at(2.0, 2.0, 8).round(12) + 0.0).tolist()  # east, horizon
    [1.0, 0.0, 0.0]
    """
    height = _pano_height(width)
    x = np.asarray(x_px, dtype=np.float64)
    y = np.asarray(y_px, dtype=np.float64)
    return direction_from_angles(x / width * 360.0, 90.0 - y / height * 180.0)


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
    lens: FisheyeLens = DEFAULT_LENS,
    *,
    yaw_deg: float = 0.0,
    pitch_deg: float = 0.0,
    roll_deg: float = 0.0,
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """World direction of every pixel centre of a fisheye picture.

    Parameters
    ----------
    size_px : int or (int, int)
        Picture size: one number for a square picture, or (height, width) [px].
    lens : FisheyeLens
        Projection, field of view and image circle (default :data:`DEFAULT_LENS`,
        equidistant 180° inscribed).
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
    height, width = _shape(size_px)
    x = np.arange(width, dtype=np.float64)[None, :] + 0.5
    y = np.arange(height, dtype=np.float64)[:, None] + 0.5
    x, y = np.broadcast_arrays(x, y)
    orientation = dict(yaw_deg=yaw_deg, pitch_deg=pitch_deg, roll_deg=roll_deg)
    return fisheye_directions_at(x, y, (height, width), lens, **orientation)


def fisheye_directions_at(
    x_px: ArrayLike,
    y_px: ArrayLike,
    size_px: int | tuple[int, int],
    lens: FisheyeLens = DEFAULT_LENS,
    *,
    yaw_deg: float = 0.0,
    pitch_deg: float = 0.0,
    roll_deg: float = 0.0,
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """World directions of continuous fisheye picture coordinates.

    Parameters
    ----------
    x_px, y_px : array_like
        Continuous picture coordinates [px] (pixel ``[i, j]`` centre is
        ``(j + 0.5, i + 0.5)``).
    size_px, lens, yaw_deg, pitch_deg, roll_deg
        As in :func:`fisheye_directions`.

    Returns
    -------
    dirs : ndarray, shape (..., 3)
        Unit vectors (east, north, up), float64.
    inside : ndarray of bool, shape (...)
        Point inside the image circle.

    Examples
    --------
    >>> dirs, inside = fisheye_directions_at([32.0], [32.0], 64)  # the centre looks north
    >>> (dirs.round(12) + 0.0).tolist(), inside.tolist()
    ([[0.0, 1.0, 0.0]], [True])
    """
    lens = _as_lens(lens)
    height, width = _shape(size_px)
    cx, cy, radius = lens.circle(height, width)
    x = np.asarray(x_px, dtype=np.float64)
    y = np.asarray(y_px, dtype=np.float64)
    cam, ok = _fisheye_px_to_camera(x, y, lens.projection, lens.fov_deg, cx, cy, radius)
    basis = np.stack(camera_basis(yaw_deg, pitch_deg, roll_deg), axis=0)  # rows r, u, f
    return cam @ basis, ok


def fisheye_off_axis_deg(
    size_px: int | tuple[int, int],
    lens: FisheyeLens = DEFAULT_LENS,
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Off-axis angle of every fisheye pixel centre (cheaper than full directions).

    Parameters
    ----------
    size_px, lens
        As in :func:`fisheye_directions`.

    Returns
    -------
    theta_deg : ndarray, shape (H, W)
        Angle from the lens axis [deg] (clipped to the projection's domain outside the
        circle).
    inside : ndarray of bool, shape (H, W)
        Pixel centre inside the image circle.
    """
    lens = _as_lens(lens)
    projection, fov_deg = lens.projection, lens.fov_deg
    height, width = _shape(size_px)
    cx, cy, radius = lens.circle(height, width)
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
    lens: FisheyeLens = DEFAULT_LENS,
    *,
    yaw_deg: float = 0.0,
    pitch_deg: float = 0.0,
    roll_deg: float = 0.0,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_]]:
    """Continuous picture coordinates where world directions land in a fisheye picture.

    Parameters
    ----------
    dirs : array_like, shape (..., 3)
        Directions (east, north, up); need not be normalised.
    size_px, lens, yaw_deg, pitch_deg, roll_deg
        As in :func:`fisheye_directions`.

    Returns
    -------
    x, y : ndarray, shape (...)
        Continuous coordinates [px] (pixel ``[i, j]`` centre is ``(j + 0.5, i + 0.5)``).
    inside : ndarray of bool, shape (...)
        Direction within the field of view.
    """
    lens = _as_lens(lens)
    projection, fov_deg = lens.projection, lens.fov_deg
    height, width = _shape(size_px)
    cx, cy, radius = lens.circle(height, width)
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
