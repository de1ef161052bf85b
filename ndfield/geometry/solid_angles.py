"""Solid angles: of panorama and fisheye pixels, cosine-weighted, and of the sun's disc.

Contents
--------
:func:`equirect_solid_angles`
    Exact solid angle of every panorama pixel [sr]; sums to 4π.
:func:`equirect_density`
    Solid angle per unit panorama area (up to a constant), for the remapping.
:func:`fisheye_solid_angles`, :func:`fisheye_projected_solid_angles`
    Exact solid angle and cosine-weighted solid angle of every fisheye pixel [sr].
:func:`disc_solid_angle_sr`
    Solid angle of a disc of a given angular diameter (the sun's by default) [sr].

Fisheye pixels
--------------
Per-pixel solid angles are exact integrals over each pixel's footprint clipped to the image
circle, computed with Green's theorem: because the solid-angle density of a fisheye is
radially symmetric, the solid angle of any region is ``(1/2π) ∮ Ω(ρ) dφ`` along its
border, where ``Ω(ρ) = 4π sin²(t(ρ)/2)`` is the solid angle inside radius ``ρ`` (held at
its value on the circle outside it).  Each pixel edge is integrated once (analytically
outside the circle, Gauss-Legendre inside it) and shared by its two pixels, so the sum over
the picture equals the image circle's solid angle ``2π(1 − cos(fov/2))`` to rounding
(2π for 180°).  The cosine-weighted version uses ``π sin² t`` (clipped at 90°), so a
uniform sky of luminance ``L`` gives exactly ``Ev = π L``.

Panorama pixels
---------------
Panorama pixels use the analytic ``Δaz (sin el_top − sin el_bottom)``, which sums to 4π.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from ndfield.geometry.directions import _pano_height
from ndfield.geometry.fisheye import (
    DEFAULT_LENS,
    FisheyeLens,
    _as_lens,
    _dr_dt,
    _r_of_t,
    _shape,
    _t_of_r,
    radius_from_angle_px,
)
from ndfield.units import SUN_DIAMETER_DEG

__all__ = [
    "equirect_solid_angles",
    "equirect_density",
    "fisheye_solid_angles",
    "fisheye_projected_solid_angles",
    "disc_solid_angle_sr",
]

_GAUSS_NODES, _GAUSS_WEIGHTS = np.polynomial.legendre.leggauss(4)
_ROW_CHUNK = 256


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
    lens: FisheyeLens = DEFAULT_LENS,
) -> NDArray[np.float64]:
    """Solid angle of every fisheye pixel's footprint inside the image circle.

    Parameters
    ----------
    size_px, lens
        As in :func:`ndfield.geometry.fisheye_directions`.

    Returns
    -------
    ndarray, shape (H, W)
        Solid angle [sr], float64, read-only (cached).  Zero outside the circle; pixels cut
        by the circle get their inside part.  The sum is ``2π(1 − cos(fov/2))`` when the
        circle lies inside the picture.

    Examples
    --------
    >>> omega = fisheye_solid_angles(64)
    >>> bool(abs(omega.sum() / (2 * np.pi) - 1) < 1e-9)
    True
    """
    lens = _as_lens(lens)
    projection, fov_deg = lens.projection, lens.fov_deg
    height, width = _shape(size_px)
    cx, cy, radius = lens.circle(height, width)
    return _cached_integral_map(height, width, projection, float(fov_deg), cx, cy, radius, "solid")


def fisheye_projected_solid_angles(
    size_px: int | tuple[int, int],
    lens: FisheyeLens = DEFAULT_LENS,
) -> NDArray[np.float64]:
    """Cosine-weighted solid angle ``∫ max(cos t, 0) dω`` of every fisheye pixel.

    These are the weights of illuminance on a plane facing the view direction:
    ``Ev = Σ L · weight`` [lux] for luminance ``L`` [cd/m²].  The sum over a circle of
    180° or more is π.

    Parameters
    ----------
    size_px, lens
        As in :func:`ndfield.geometry.fisheye_directions`.

    Returns
    -------
    ndarray, shape (H, W)
        Projected solid angle [sr], float64, read-only (cached).
    """
    lens = _as_lens(lens)
    projection, fov_deg = lens.projection, lens.fov_deg
    height, width = _shape(size_px)
    cx, cy, radius = lens.circle(height, width)
    return _cached_integral_map(
        height, width, projection, float(fov_deg), cx, cy, radius, "projected"
    )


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


def equirect_density(
    width: int,
) -> Callable[[NDArray[np.float64], NDArray[np.float64]], NDArray[np.float64]]:
    """Panorama ``dest_density`` for :func:`ndfield.geometry.resample_conserving_flux`.

    Returns a callable ``(x, y) -> cos(elevation)``: the solid angle per unit panorama
    area up to a constant, so that each panorama pixel becomes a solid-angle mean.
    """
    height = _pano_height(width)

    def density(x: NDArray[np.float64], y: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.broadcast_to(np.maximum(np.sin(np.pi * y / height), 0.0), x.shape)

    return density


def disc_solid_angle_sr(diameter_deg: float = SUN_DIAMETER_DEG) -> float:
    """Solid angle of a disc of angular diameter ``diameter_deg`` [sr].

    ``Ω = 2π (1 − cos(d / 2))``, the value Radiance uses for a distant source.

    Parameters
    ----------
    diameter_deg : float
        Full apex angle of the disc [deg]; default the sun's mean apparent diameter,
        :data:`ndfield.units.SUN_DIAMETER_DEG`.

    Returns
    -------
    float
        Solid angle [sr].

    Examples
    --------
    >>> round(disc_solid_angle_sr() * 1e5, 3)
    6.797
    """
    return 2.0 * math.pi * (1.0 - math.cos(math.radians(diameter_deg) / 2.0))
