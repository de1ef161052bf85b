"""Procedural scene radiance for tests and benchmarks: a daylit room with a window.

The scene is a box-shaped room seen from its middle: a window wall with a bright
sky (and the ground below the horizon) seen through the window, a sun disc of
0.5° at 1.6e9 cd/m² [Karandikar 1955, quoted in Liu 2019] seen through it, side
walls, floor and ceiling lit from the window (luminance falling off with depth),
the sun patch the window casts on the floor and walls, and a light trap (a
black-velvet cabinet) whose face sits near 0.01 cd/m².  Surfaces carry a smooth,
seeded texture so a bracket covers the whole tonal range of a camera.

Two projections are offered:

* :func:`fisheye_scene` - an equidistant ("angular", Radiance ``-vta``) 180°
  fisheye looking horizontally at the window wall, black outside the image
  circle.
* :func:`equirect_scene` - a 360° × 180° panorama in the project's convention
  (:mod:`ndfield.units`: column ``u`` looks at azimuth ``(u + 0.5) / W × 360°``
  east of north, row ``v`` at elevation ``90° − (v + 0.5) / H × 180°``).

Pixel coordinates
-----------------
``(x, y)`` positions are continuous pixel coordinates in which integer values
are pixel *centres* (OpenCV's convention): pixel ``[row, col]`` covers
``x ∈ [col − 0.5, col + 0.5]`` and ``y ∈ [row − 0.5, row + 0.5]``; row 0 is the
top of the image (up in the room for the fisheye, the zenith for the panorama).

Sun disc
--------
With ``sun_fill="area"`` (the default) every pixel the disc touches holds the
disc's share of the pixel's area times the sun radiance plus the remainder times
the background, found by supersampling directions, so the sun's flux is kept
however small the disc is in pixels.  With ``sun_fill="nearest"`` pixels whose
centre lies on the disc, and always the pixel holding the disc centre, are set to
the full sun luminance: a disc smaller than a pixel becomes exactly one pixel at
``sun_lum_cdm2`` (the "single 1.6e9 cd/m² pixel" extreme).  The disc is drawn
wherever it is asked for, even off the window (as a specular reflection would).

Luminance levels
----------------
Interior luminances scale with ``sky_lum_cdm2 / 5000`` (a daylight-factor room),
so a tiny ``sky_lum_cdm2`` with ``sun_lum_cdm2=0`` gives an all-dark scene; at the
default 5000 cd/m² sky the light trap is near ``shadow_lum_cdm2`` = 0.01 cd/m²,
walls span roughly 20-400 cd/m² and the sun patch a few thousand cd/m².
Radiance [W sr⁻¹ m⁻²] is luminance / 179 per grey channel; coloured surfaces
are tinted so that their sRGB-weighted luminance is unchanged.  The sun is grey
(same luminance under sRGB and Radiance weights).

References
----------
Liu, Y. (2019). Computing long-term daylighting simulations from high dynamic
range imagery using deep neural networks. PhD dissertation, University of
Washington (solar disc luminance 1.6e9 cd/m², ch. 2).
"""

from __future__ import annotations

import dataclasses
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from ndfield.geometry import (
    angles_from_direction,
    direction_from_angles,
    disc_solid_angle_sr,
    equirect_directions_at,
    fisheye_directions_at,
    fisheye_pixels_from_directions,
)
from ndfield.units import LUMINANCE_WEIGHTS, LUMINOUS_EFFICACY_LM_PER_W, SUN_DIAMETER_DEG

__all__ = [
    "SyntheticScene",
    "fisheye_scene",
    "equirect_scene",
    "uniform_scene",
    "fisheye_directions",
    "fisheye_pixel_from_direction",
    "SUN_LUMINANCE_CDM2",
    "FISHEYE_VIEW",
]

#: Luminance of the solar disc [cd/m²] (Karandikar 1955, as used by Liu 2019).
SUN_LUMINANCE_CDM2 = 1.6e9
#: Radiance view options of the 180° equidistant fisheye.
FISHEYE_VIEW = "-vta -vh 180 -vv 180"

_REFERENCE_SKY_CDM2 = 5000.0

# Room geometry in the room frame (right, up, forward) [m]; the camera sits at the
# origin and looks along +forward, at the window wall.
_FRONT_M = 2.5
_BACK_M = 4.0
_HALF_WIDTH_M = 2.5
_FLOOR_M = 1.2
_CEILING_M = 1.8
_WINDOW_RIGHT_M = (-1.4, 1.4)
_WINDOW_UP_M = (-0.4, 1.4)
_MULLION_HALF_M = 0.03
_TRAP_FORWARD_M = (0.2, 1.6)  # light trap on the left wall
_TRAP_UP_M = (-1.2, -0.3)

_TINTS = {
    "sky": (0.85, 1.0, 1.25),
    "ground": (1.05, 1.0, 0.85),
    "wall": (1.08, 1.0, 0.9),
    "floor": (1.1, 1.0, 0.85),
}


@dataclasses.dataclass(frozen=True)
class SyntheticScene:
    """A synthetic scene and what is known about it.

    Attributes
    ----------
    radiance : ndarray, shape (H, W, 3), float32
        Linear RGB radiance [W sr⁻¹ m⁻²] (sRGB primaries); 0 outside the valid area.
    valid_mask : ndarray, shape (H, W), bool
        Pixels that see the scene (inside the fisheye image circle; all of a panorama).
    sun_mask : ndarray, shape (H, W), bool
        Pixels that the solar disc touches (empty without a sun).
    sun_xy_px : tuple of float or None
        Centre of the solar disc in continuous pixel coordinates ``(x, y)``
        (integers are pixel centres), or None when there is no sun.
    sun_altitude_deg, sun_azimuth_deg : float or None
        Direction of the sun [deg above the horizon, deg east of north].
    projection : {"fisheye", "equirect"}
        ``"fisheye"`` is the equidistant 180° fisheye (Radiance ``-vta``).
    view : str or None
        Radiance view options (``FISHEYE_VIEW``) or None for a panorama.
    window_azimuth_deg : float
        Azimuth the window wall faces (and the fisheye looks at) [deg east of north].
    """

    radiance: NDArray[np.float32]
    valid_mask: NDArray[np.bool_]
    sun_mask: NDArray[np.bool_]
    sun_xy_px: tuple[float, float] | None
    sun_altitude_deg: float | None
    sun_azimuth_deg: float | None
    projection: str
    view: str | None
    window_azimuth_deg: float

    def luminance_cdm2(self) -> NDArray[np.float32]:
        """Luminance of every pixel [cd/m²] with sRGB weights."""
        weights = np.asarray(LUMINANCE_WEIGHTS["srgb"], dtype=np.float64)
        lum = LUMINOUS_EFFICACY_LM_PER_W * (self.radiance.astype(np.float64) @ weights)
        return lum.astype(np.float32)


# --------------------------------------------------------------------------- geometry


def fisheye_directions(
    x_px: NDArray[np.floating], y_px: NDArray[np.floating], size_px: int
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Viewing directions of an equidistant 180° fisheye of ``size_px`` × ``size_px``.

    Parameters
    ----------
    x_px, y_px : ndarray
        Continuous pixel coordinates (integers are pixel centres, row 0 is up).
    size_px : int
        Image width and height [px]; the image circle fills the square.

    Returns
    -------
    directions : ndarray, shape (..., 3)
        Unit vectors (right, up, forward) in the camera frame.
    valid : ndarray of bool
        True inside the image circle (off-axis angle ≤ 90°).

    Examples
    --------
    >>> d, ok = fisheye_directions(np.array([1.5]), np.array([1.5]), 4)
    >>> d.round(6).tolist(), ok.tolist()
    ([[0.0, 0.0, 1.0]], [True])
    """
    x = np.asarray(x_px, dtype=np.float64) + 0.5  # the geometry's pixel centres are at +0.5
    y = np.asarray(y_px, dtype=np.float64) + 0.5
    world, valid = fisheye_directions_at(x, y, size_px)  # a camera looking north, level
    return world[..., [0, 2, 1]], valid


def fisheye_pixel_from_direction(direction: NDArray[np.floating], size_px: int) -> NDArray:
    """Continuous pixel coordinates ``(x, y)`` of camera-frame directions (inverse mapping).

    Parameters
    ----------
    direction : array_like, shape (..., 3)
        Directions (right, up, forward), any length.
    size_px : int
        Image width and height [px].

    Returns
    -------
    ndarray, shape (..., 2)
        ``(x, y)`` [px]; integers are pixel centres.
    """
    d = np.asarray(direction, dtype=np.float64)
    x, y, _ = fisheye_pixels_from_directions(d[..., [0, 2, 1]], size_px)
    return np.stack([x - 0.5, y - 0.5], axis=-1)


def _equirect_directions(
    x_px: NDArray[np.floating], y_px: NDArray[np.floating], width: int, window_az_deg: float
) -> NDArray[np.float64]:
    """Room-frame directions (right, up, forward) of panorama pixel coordinates."""
    x = np.asarray(x_px, dtype=np.float64) + 0.5
    y = np.asarray(y_px, dtype=np.float64) + 0.5
    return _world_to_room(equirect_directions_at(x, y, width), window_az_deg)


def _room_axes(window_az_deg: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """World (east, north, up) vectors of the room's forward and right axes."""
    az = np.deg2rad(window_az_deg)
    forward = np.array([np.sin(az), np.cos(az), 0.0])
    right = np.array([np.cos(az), -np.sin(az), 0.0])  # forward × up
    return forward, right


def _world_to_room(world: NDArray[np.float64], window_az_deg: float) -> NDArray[np.float64]:
    forward, right = _room_axes(window_az_deg)
    return np.stack([world @ right, world[..., 2], world @ forward], axis=-1)


def _room_to_altaz(direction: NDArray[np.float64], window_az_deg: float) -> tuple[float, float]:
    forward, right = _room_axes(window_az_deg)
    d = np.asarray(direction, dtype=np.float64)
    d = d / np.linalg.norm(d)
    world = d[0] * right + d[2] * forward + np.array([0.0, 0.0, d[1]])
    azimuth, altitude = angles_from_direction(world)
    return float(altitude), float(azimuth)


def _altaz_to_room(alt_deg: float, az_deg: float, window_az_deg: float) -> NDArray[np.float64]:
    return _world_to_room(direction_from_angles(az_deg, alt_deg), window_az_deg)


# --------------------------------------------------------------------------- shading


def _texture(points: NDArray[np.float64], seed: int, amplitude: float) -> NDArray[np.float64]:
    """Smooth multiplicative texture exp(amplitude · Σ sinusoids) over room points [m]."""
    rng = np.random.default_rng(seed)
    waves = rng.normal(size=(6, 3)) * rng.uniform(1.0, 6.0, size=(6, 1))
    phases = rng.uniform(0.0, 2.0 * np.pi, size=6)
    weights = rng.uniform(0.5, 1.0, size=6)
    weights /= np.sqrt(np.sum(weights**2))
    field = np.zeros(points.shape[:-1], dtype=np.float64)
    for wave, phase, weight in zip(waves, phases, weights, strict=True):
        field += weight * np.sin(points @ wave + phase)
    return np.exp(amplitude * field)


def _tinted(lum_cdm2: NDArray[np.float64], tint: tuple[float, float, float], colour: bool):
    """Radiance (…, 3) [W sr⁻¹ m⁻²] of luminance ``lum_cdm2`` with a luminance-neutral tint."""
    rgb = np.asarray(tint if colour else (1.0, 1.0, 1.0), dtype=np.float64)
    rgb = rgb / float(rgb @ np.asarray(LUMINANCE_WEIGHTS["srgb"]))
    return lum_cdm2[..., None] / LUMINOUS_EFFICACY_LM_PER_W * rgb


def _room_radiance(
    d: NDArray[np.float64],
    *,
    sky_lum_cdm2: float,
    shadow_lum_cdm2: float,
    sun_dir: NDArray[np.float64] | None,
    sun_lum_cdm2: float,
    sun_diameter_deg: float,
    colour: bool,
    seed: int,
) -> NDArray[np.float64]:
    """Radiance seen along room-frame unit directions ``d`` (…, 3), without the sun disc."""
    s = sky_lum_cdm2 / _REFERENCE_SKY_CDM2
    surface, p = _first_surface(d)
    pr, pu, pf = p[..., 0], p[..., 1], p[..., 2]
    texture = _texture(p, seed, 0.18)
    in_window = (
        (surface == 0)
        & (pr > _WINDOW_RIGHT_M[0])
        & (pr < _WINDOW_RIGHT_M[1])
        & (pu > _WINDOW_UP_M[0])
        & (pu < _WINDOW_UP_M[1])
    )
    mullion = in_window & (np.abs(pr) < _MULLION_HALF_M)
    out = np.zeros(d.shape, dtype=np.float64)
    _paint_window(
        out,
        d,
        (in_window & ~mullion, mullion),
        texture,
        sky_lum_cdm2,
        sun_dir,
        sun_lum_cdm2,
        colour,
    )
    lum = _interior_luminance(surface, _FRONT_M - pf, s)
    if sun_dir is not None and sun_lum_cdm2 > 0 and sun_dir[2] > 0:
        lum = lum + _sun_patch(surface, p, sun_dir, sun_lum_cdm2, sun_diameter_deg)
    trap = (
        (surface == 3)
        & (pf > _TRAP_FORWARD_M[0])
        & (pf < _TRAP_FORWARD_M[1])
        & (pu > _TRAP_UP_M[0])
        & (pu < _TRAP_UP_M[1])
    )
    lum = np.where(trap, shadow_lum_cdm2 * s, lum) * texture
    floor = ~in_window & (surface == 5)
    walls = ~in_window & (surface != 5)
    out[floor] = _tinted(lum[floor], _TINTS["floor"], colour)
    out[walls] = _tinted(lum[walls], _TINTS["wall"], colour)
    return out


# Inward normals and reflectances of the room's surfaces, in the order of
# :func:`_first_surface`: front (window wall), back, right, left, ceiling, floor.
_SURFACE_NORMALS = np.array(
    [[0, 0, -1], [0, 0, 1], [-1, 0, 0], [1, 0, 0], [0, -1, 0], [0, 1, 0]], dtype=float
)
_SURFACE_REFLECTANCES = np.array([0.5, 0.5, 0.5, 0.5, 0.8, 0.2])


def _first_surface(d: NDArray[np.float64]) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """The surface each ray from the camera hits first, and where [m, room frame].

    Surfaces are 0 front, 1 back, 2 right, 3 left, 4 ceiling, 5 floor; each axis
    contributes one candidate plane, chosen by the sign of the ray.
    """
    dr, du, df = d[..., 0], d[..., 1], d[..., 2]
    tiny = 1e-12
    t_fb = np.where(df > 0, _FRONT_M, _BACK_M) / np.maximum(np.abs(df), tiny)
    t_rl = _HALF_WIDTH_M / np.maximum(np.abs(dr), tiny)
    t_cf = np.where(du > 0, _CEILING_M, _FLOOR_M) / np.maximum(np.abs(du), tiny)
    surface = np.where(df > 0, 0, 1)
    t_hit = t_fb
    side_first = t_rl < t_hit
    surface = np.where(side_first, np.where(dr > 0, 2, 3), surface)
    t_hit = np.where(side_first, t_rl, t_hit)
    vertical_first = t_cf < t_hit
    surface = np.where(vertical_first, np.where(du > 0, 4, 5), surface)
    t_hit = np.where(vertical_first, t_cf, t_hit)
    return surface, d * t_hit[..., None]


def _paint_window(
    out: NDArray[np.float64],
    d: NDArray[np.float64],
    glass_mullion: tuple[NDArray[np.bool_], NDArray[np.bool_]],
    texture: NDArray[np.float64],
    sky_lum_cdm2: float,
    sun_dir: NDArray[np.float64] | None,
    sun_lum_cdm2: float,
    colour: bool,
) -> None:
    """Paint the sky (above the horizon), ground and mullion seen through the window."""
    s = sky_lum_cdm2 / _REFERENCE_SKY_CDM2
    glass, mullion = glass_mullion
    du = d[..., 1]
    sky_gradient = 0.7 + 0.6 * np.clip(du, 0.0, 1.0)
    if sun_dir is not None and sun_lum_cdm2 > 0:
        gamma_deg = np.rad2deg(np.arccos(np.clip(d @ sun_dir, -1.0, 1.0)))
        sky_gradient = sky_gradient * (1.0 + 3.0 * np.exp(-gamma_deg / 8.0))
    sky = glass & (du >= 0)
    ground = glass & (du < 0)
    out[sky] = _tinted(sky_lum_cdm2 * sky_gradient[sky], _TINTS["sky"], colour)
    out[ground] = _tinted(0.25 * sky_lum_cdm2 * texture[ground], _TINTS["ground"], colour)
    out[mullion] = _tinted(30.0 * s * texture[mullion], _TINTS["wall"], colour)


def _interior_luminance(
    surface: NDArray[np.int64], depth_m: NDArray[np.float64], s: float
) -> NDArray[np.float64]:
    """Diffuse luminance of each surface [cd/m²], falling off with ``depth_m`` from
    the window wall; ``s`` scales the reference sky's levels."""
    lum = np.zeros(surface.shape, dtype=np.float64)
    lum = np.where(surface == 0, 40.0 * s, lum)  # backlit window wall
    lum = np.where(surface == 1, 12.0 * s, lum)  # back wall
    side = (surface == 2) | (surface == 3)
    lum = np.where(side, 320.0 * s * np.exp(-depth_m / 2.0) + 20.0 * s, lum)
    lum = np.where(surface == 4, 90.0 * s * np.exp(-depth_m / 3.0) + 15.0 * s, lum)
    return np.where(surface == 5, 60.0 * s * np.exp(-depth_m / 2.5) + 5.0 * s, lum)


def _sun_patch(
    surface: NDArray[np.int64],
    p: NDArray[np.float64],
    sun_dir: NDArray[np.float64],
    sun_lum_cdm2: float,
    sun_diameter_deg: float,
) -> NDArray[np.float64]:
    """Luminance the sun adds [cd/m²] at interior points that see it through the glass."""
    pr, pu, pf = p[..., 0], p[..., 1], p[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        step = (_FRONT_M - pf) / sun_dir[2]
    qr = pr + step * sun_dir[0]
    qu = pu + step * sun_dir[1]
    through = (
        (step > 0)
        & (qr > _WINDOW_RIGHT_M[0])
        & (qr < _WINDOW_RIGHT_M[1])
        & (np.abs(qr) >= _MULLION_HALF_M)
        & (qu > _WINDOW_UP_M[0])
        & (qu < _WINDOW_UP_M[1])
        & (surface != 0)
    )
    cos_incidence = np.clip(_SURFACE_NORMALS[surface] @ sun_dir, 0.0, 1.0)
    normal_illuminance_lux = sun_lum_cdm2 * disc_solid_angle_sr(sun_diameter_deg)
    patch = _SURFACE_REFLECTANCES[surface] / np.pi * normal_illuminance_lux * cos_incidence
    return np.where(through, patch, 0.0)


def _paint_sun(
    radiance: NDArray[np.float32],
    valid: NDArray[np.bool_],
    sun_xy: tuple[float, float],
    sun_dir: NDArray[np.float64],
    sun_lum_cdm2: float,
    sun_diameter_deg: float,
    px_per_deg: float,
    stretch: float,
    directions_of,
    sun_fill: str,
    wrap: bool = False,
) -> NDArray[np.bool_]:
    """Draw the solar disc in place; return the mask of touched pixels.

    ``wrap`` lets the disc cross the left/right edge (a 360° panorama).
    """
    height, width = radiance.shape[:2]
    sun_mask = np.zeros((height, width), dtype=bool)
    sun_rgb = sun_lum_cdm2 / LUMINOUS_EFFICACY_LM_PER_W
    radius_deg = sun_diameter_deg / 2.0
    cos_radius = np.cos(np.deg2rad(radius_deg))
    half_box = radius_deg * px_per_deg * stretch + 1.5
    first_col = int(np.floor(sun_xy[0] - half_box))
    last_col = int(np.ceil(sun_xy[0] + half_box))
    if wrap:
        cols = np.arange(first_col, last_col + 1)  # virtual columns, may leave the image
        if cols.size >= width:
            cols = np.arange(width)
        col_index = cols % width
    else:
        cols = np.arange(max(first_col, 0), min(last_col, width - 1) + 1)
        col_index = cols
    rows = np.arange(
        max(int(np.floor(sun_xy[1] - half_box)), 0),
        min(int(np.ceil(sun_xy[1] + half_box)), height - 1) + 1,
    )
    if cols.size == 0 or rows.size == 0:
        return sun_mask
    centre_col, centre_row = int(np.floor(sun_xy[0] + 0.5)), int(np.floor(sun_xy[1] + 0.5))
    if wrap:
        centre_col %= width
    centre = np.flatnonzero(col_index == centre_col), np.flatnonzero(rows == centre_row)
    if sun_fill == "nearest":
        xx, yy = np.meshgrid(cols.astype(np.float64), rows.astype(np.float64))
        inside = directions_of(xx, yy) @ sun_dir >= cos_radius
        if centre[0].size and centre[1].size:
            inside[centre[1][0], centre[0][0]] = True
        coverage = inside.astype(np.float64)
    else:
        diameter_px = max(sun_diameter_deg * px_per_deg, 1e-6)
        n = int(np.clip(np.ceil(12.0 / diameter_px), 6, 48))
        offsets = (np.arange(n) + 0.5) / n - 0.5
        xx = cols[None, :, None, None] + offsets[None, None, None, :]
        yy = rows[:, None, None, None] + offsets[None, None, :, None]
        xx, yy = np.broadcast_arrays(xx, yy)
        coverage = np.mean(directions_of(xx, yy) @ sun_dir >= cos_radius, axis=(2, 3))
        if not np.any(coverage > 0) and centre[0].size and centre[1].size:
            # A disc far smaller than the subsamples: put its flux in the centre pixel.
            pixel_deg2 = 1.0 / (px_per_deg**2 * stretch)
            disc_deg2 = np.pi * radius_deg**2
            coverage[centre[1][0], centre[0][0]] = min(disc_deg2 / pixel_deg2, 1.0)
    window = np.ix_(rows, col_index)
    coverage = coverage * valid[window]
    block = radiance[window].astype(np.float64)
    block = block * (1.0 - coverage[..., None]) + sun_rgb * coverage[..., None]
    radiance[window] = block.astype(np.float32)
    sun_mask[window] = coverage > 0
    return sun_mask


def _render_rows(directions_of, height: int, width: int, **shading):
    """Shade the room row block by row block (bounded memory); return radiance and validity."""
    radiance = np.zeros((height, width, 3), dtype=np.float32)
    valid = np.zeros((height, width), dtype=bool)
    cols = np.arange(width, dtype=np.float64)
    rows_per_block = max(1, 131072 // width)
    for row0 in range(0, height, rows_per_block):
        row1 = min(row0 + rows_per_block, height)
        rows = np.arange(row0, row1, dtype=np.float64)
        directions, ok = directions_of(cols[None, :], rows[:, None])
        rgb = _room_radiance(directions, **shading)
        rgb[~ok] = 0.0
        radiance[row0:row1] = rgb
        valid[row0:row1] = ok
    return radiance, valid


def _check_common(sun_lum_cdm2, sky_lum_cdm2, shadow_lum_cdm2, sun_diameter_deg, sun_fill):
    for name, value in (
        ("sun_lum_cdm2", sun_lum_cdm2),
        ("sky_lum_cdm2", sky_lum_cdm2),
        ("shadow_lum_cdm2", shadow_lum_cdm2),
    ):
        if not np.isfinite(value) or value < 0:
            raise ValueError(f"{name} must be finite and ≥ 0, got {value}")
    if not 0 < sun_diameter_deg < 20:
        raise ValueError(f"sun_diameter_deg must be in (0, 20), got {sun_diameter_deg}")
    if sun_fill not in ("area", "nearest"):
        raise ValueError(f"sun_fill must be 'area' or 'nearest', got {sun_fill!r}")


def fisheye_scene(
    size_px: int = 128,
    *,
    sun_xy_px: tuple[float, float] | None = None,
    sun_altitude_deg: float = 25.0,
    sun_azimuth_deg: float | None = None,
    sun_lum_cdm2: float = SUN_LUMINANCE_CDM2,
    sun_diameter_deg: float = SUN_DIAMETER_DEG,
    sun_fill: Literal["area", "nearest"] = "area",
    sky_lum_cdm2: float = _REFERENCE_SKY_CDM2,
    shadow_lum_cdm2: float = 0.01,
    window_azimuth_deg: float = 180.0,
    colour: bool = True,
    seed: int = 0,
) -> SyntheticScene:
    """Radiance of the room seen by a horizontal equidistant 180° fisheye.

    Parameters
    ----------
    size_px : int
        Width and height of the square image [px]; the image circle fills it.
    sun_xy_px : (float, float), optional
        Centre of the solar disc in pixel coordinates ``(x, y)`` [px] (integers are
        pixel centres).  Overrides ``sun_altitude_deg`` / ``sun_azimuth_deg``.
    sun_altitude_deg : float
        Sun altitude [deg above the horizon] when ``sun_xy_px`` is not given.
    sun_azimuth_deg : float, optional
        Sun azimuth [deg east of north]; default ``window_azimuth_deg + 15``.
    sun_lum_cdm2 : float
        Luminance of the solar disc [cd/m²]; 0 removes the sun (and its patch).
    sun_diameter_deg : float
        Apparent diameter of the disc [deg].
    sun_fill : {"area", "nearest"}
        How the disc is rasterised (see the module notes).
    sky_lum_cdm2 : float
        Sky luminance at mid-altitude seen through the window [cd/m²]; interior
        luminances scale with it.
    shadow_lum_cdm2 : float
        Luminance of the light trap at the reference 5000 cd/m² sky [cd/m²].
    window_azimuth_deg : float
        Azimuth the window wall faces and the camera looks at [deg east of north].
    colour : bool
        Mildly tinted surfaces (True) or a grey scene (False).
    seed : int
        Seed of the surface texture.

    Returns
    -------
    SyntheticScene
        Radiance [W sr⁻¹ m⁻²] float32 (size_px, size_px, 3), masks and sun position.

    Examples
    --------
    >>> scene = fisheye_scene(32, sun_fill="nearest")
    >>> round(float(scene.luminance_cdm2().max()) / 1.6e9, 6)
    1.0
    >>> bool(scene.radiance[0, 0].any())  # corner, outside the image circle
    False
    """
    if size_px < 4:
        raise ValueError(f"size_px must be at least 4, got {size_px}")
    _check_common(sun_lum_cdm2, sky_lum_cdm2, shadow_lum_cdm2, sun_diameter_deg, sun_fill)

    def directions_of(x, y):
        return fisheye_directions(x, y, size_px)[0]

    if sun_xy_px is not None:
        sun_xy = (float(sun_xy_px[0]), float(sun_xy_px[1]))
        sun_dir = directions_of(np.array(sun_xy[0]), np.array(sun_xy[1]))
        sun_alt, sun_az = _room_to_altaz(sun_dir, window_azimuth_deg)
    else:
        sun_az = (window_azimuth_deg + 15.0) % 360.0 if sun_azimuth_deg is None else sun_azimuth_deg
        sun_alt = float(sun_altitude_deg)
        sun_dir = _altaz_to_room(sun_alt, sun_az, window_azimuth_deg)
        xy = fisheye_pixel_from_direction(sun_dir, size_px)
        sun_xy = (float(xy[0]), float(xy[1]))
    has_sun = sun_lum_cdm2 > 0
    radiance, valid = _render_rows(
        lambda x, y: fisheye_directions(x, y, size_px),
        size_px,
        size_px,
        sky_lum_cdm2=sky_lum_cdm2,
        shadow_lum_cdm2=shadow_lum_cdm2,
        sun_dir=sun_dir if has_sun else None,
        sun_lum_cdm2=sun_lum_cdm2,
        sun_diameter_deg=sun_diameter_deg,
        colour=colour,
        seed=seed,
    )
    sun_mask = np.zeros(valid.shape, dtype=bool)
    if has_sun:
        theta = np.arccos(np.clip(sun_dir[2], -1.0, 1.0))
        stretch = theta / np.sin(theta) if theta > 1e-6 else 1.0
        sun_mask = _paint_sun(
            radiance,
            valid,
            sun_xy,
            sun_dir,
            sun_lum_cdm2,
            sun_diameter_deg,
            (size_px / 2.0) / 90.0,
            float(stretch),
            directions_of,
            sun_fill,
        )
    return SyntheticScene(
        radiance=radiance,
        valid_mask=valid,
        sun_mask=sun_mask,
        sun_xy_px=sun_xy if has_sun else None,
        sun_altitude_deg=sun_alt if has_sun else None,
        sun_azimuth_deg=sun_az if has_sun else None,
        projection="fisheye",
        view=FISHEYE_VIEW,
        window_azimuth_deg=float(window_azimuth_deg),
    )


def equirect_scene(
    width: int = 256,
    *,
    sun_altitude_deg: float = 25.0,
    sun_azimuth_deg: float | None = None,
    sun_lum_cdm2: float = SUN_LUMINANCE_CDM2,
    sun_diameter_deg: float = SUN_DIAMETER_DEG,
    sun_fill: Literal["area", "nearest"] = "area",
    sky_lum_cdm2: float = _REFERENCE_SKY_CDM2,
    shadow_lum_cdm2: float = 0.01,
    window_azimuth_deg: float = 180.0,
    colour: bool = True,
    seed: int = 0,
) -> SyntheticScene:
    """Radiance of the room as a 360° × 180° equirectangular panorama.

    Parameters
    ----------
    width : int
        Panorama width [px] (even); the height is ``width // 2``.
    sun_altitude_deg, sun_azimuth_deg : float
        Sun direction [deg above the horizon, deg east of north]; the azimuth
        defaults to ``window_azimuth_deg + 15``.
    sun_lum_cdm2, sun_diameter_deg, sun_fill, sky_lum_cdm2, shadow_lum_cdm2, colour, seed
        As in :func:`fisheye_scene`.
    window_azimuth_deg : float
        Azimuth the window wall faces [deg east of north].

    Returns
    -------
    SyntheticScene
        Radiance [W sr⁻¹ m⁻²] float32 (width // 2, width, 3); ``valid_mask`` is all True.

    Examples
    --------
    >>> pano = equirect_scene(64, sun_altitude_deg=30, sun_azimuth_deg=180)
    >>> pano.radiance.shape, [round(v, 2) for v in pano.sun_xy_px]
    ((32, 64, 3), [31.5, 10.17])
    """
    if width < 8 or width % 2:
        raise ValueError(f"width must be even and at least 8, got {width}")
    _check_common(sun_lum_cdm2, sky_lum_cdm2, shadow_lum_cdm2, sun_diameter_deg, sun_fill)
    height = width // 2
    sun_az = (window_azimuth_deg + 15.0) % 360.0 if sun_azimuth_deg is None else sun_azimuth_deg
    sun_alt = float(sun_altitude_deg)
    sun_dir = _altaz_to_room(sun_alt, sun_az, window_azimuth_deg)

    def directions_of(x, y):
        return _equirect_directions(x, y, width, window_azimuth_deg)

    has_sun = sun_lum_cdm2 > 0
    radiance, valid = _render_rows(
        lambda x, y: (directions_of(x, y), np.ones(np.broadcast(x, y).shape, dtype=bool)),
        height,
        width,
        sky_lum_cdm2=sky_lum_cdm2,
        shadow_lum_cdm2=shadow_lum_cdm2,
        sun_dir=sun_dir if has_sun else None,
        sun_lum_cdm2=sun_lum_cdm2,
        sun_diameter_deg=sun_diameter_deg,
        colour=colour,
        seed=seed,
    )
    sun_xy = ((sun_az % 360.0) / 360.0 * width - 0.5, (90.0 - sun_alt) / 180.0 * height - 0.5)
    sun_mask = np.zeros(valid.shape, dtype=bool)
    if has_sun:
        stretch = 1.0 / max(np.cos(np.deg2rad(sun_alt)), 1e-3)
        sun_mask = _paint_sun(
            radiance,
            valid,
            sun_xy,
            sun_dir,
            sun_lum_cdm2,
            sun_diameter_deg,
            width / 360.0,
            float(min(stretch, width)),
            directions_of,
            sun_fill,
            wrap=True,
        )
    return SyntheticScene(
        radiance=radiance,
        valid_mask=valid,
        sun_mask=sun_mask,
        sun_xy_px=sun_xy if has_sun else None,
        sun_altitude_deg=sun_alt if has_sun else None,
        sun_azimuth_deg=sun_az if has_sun else None,
        projection="equirect",
        view=None,
        window_azimuth_deg=float(window_azimuth_deg),
    )


def uniform_scene(
    size_px: int = 64, lum_cdm2: float = 0.0, *, projection: str = "fisheye"
) -> SyntheticScene:
    """A grey scene of one luminance (all-dark or all-saturated brackets).

    Parameters
    ----------
    size_px : int
        Fisheye width and height, or panorama width [px].
    lum_cdm2 : float
        Luminance of every valid pixel [cd/m²].
    projection : {"fisheye", "equirect"}
        Image geometry; the fisheye is black outside its image circle.

    Returns
    -------
    SyntheticScene
        Without a sun.

    Examples
    --------
    >>> float(uniform_scene(8, 179.0).radiance[4, 4, 0])
    1.0
    """
    if not np.isfinite(lum_cdm2) or lum_cdm2 < 0:
        raise ValueError(f"lum_cdm2 must be finite and ≥ 0, got {lum_cdm2}")
    if projection == "fisheye":
        coords = np.arange(size_px, dtype=np.float64)
        valid = fisheye_directions(coords[None, :], coords[:, None], size_px)[1]
        view = FISHEYE_VIEW
    elif projection == "equirect":
        valid = np.ones((size_px // 2, size_px), dtype=bool)
        view = None
    else:
        raise ValueError(f"projection must be 'fisheye' or 'equirect', got {projection!r}")
    radiance = np.zeros((*valid.shape, 3), dtype=np.float32)
    radiance[valid] = lum_cdm2 / LUMINOUS_EFFICACY_LM_PER_W
    return SyntheticScene(
        radiance=radiance,
        valid_mask=valid,
        sun_mask=np.zeros(valid.shape, dtype=bool),
        sun_xy_px=None,
        sun_altitude_deg=None,
        sun_azimuth_deg=None,
        projection=projection,
        view=view,
        window_azimuth_deg=180.0,
    )
