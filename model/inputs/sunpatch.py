"""Sun patches: the direct-sun-only luminance panorama of a crude room model.

A sun patch is what Radiance renders with ``-ab 0`` and the sun as the only
source (Liu 2019, ch. 5.1): for each panorama ray from the camera, the first
surface hit (inside the room, or outside through a window: ground, obstruction
boxes, sky); if the sun reaches that point (inside: through a window opening,
not blocked by boxes; outside: not blocked by the room or boxes), its
luminance is that of a Lambertian surface lit by the direct beam::

    L = E_dn · τ_sun · τ_view · cos(i) · ρ / π      [cd/m²]

with ``E_dn`` the direct-normal illuminance [lux], ``τ_sun`` the transmittance
of the window the beam came through (1 outside), ``τ_view`` that of the window
the camera looks through (1 for interior points), ``i`` the angle of incidence
and ``ρ`` the diffuse reflectance.  The sun disc itself (diameter 0.533°,
luminance ``E_dn / Ω_sun``) appears where the camera sees it through a window;
it is *splatted*: ``disc_samples`` equal-area directions across the disc each
carry ``1 / disc_samples`` of its flux into the pixel they fall in, so the
panorama's pixel-mean luminance keeps the disc's flux at any resolution and
partial occlusion by window edges is resolved.  Anti-aliasing of shadow edges:
``supersample = k`` traces k × k rays per pixel (weighted by their solid angle).

Panoramas follow :mod:`ndfield.units`: column ``u`` at azimuth
``(u + 0.5) / W · 360°`` east of north, row ``v`` at elevation
``90° − (v + 0.5) / H · 180°``.  The sun is taken as a point (its centre) for
shadow rays, as Radiance does with ``-dj 0``.  The sun's centre below the
horizon gives an all-zero patch.

Public objects
--------------
:class:`SunPatchRenderer`, :func:`sun_patch`, :func:`sun_patches`,
:func:`direct_sun_reaches_room`, :func:`sun_patch_rtrace`,
:func:`direct_normal_illuminance_lux`; the sun's diameter is
:data:`ndfield.units.SUN_DIAMETER_DEG`.

References
----------
Liu, Y. (2019). *Computing long-term daylighting simulations from high dynamic
range imagery using deep neural networks*. PhD dissertation, University of
Washington, ch. 5.
Ward, G. J. (1994). The RADIANCE lighting simulation and rendering system.
*Proc. SIGGRAPH '94*, 459-472. https://doi.org/10.1145/192161.192286
"""

from __future__ import annotations

import math
import os
import subprocess
import tempfile
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ndfield.geometry import (
    direction_from_angles,
    disc_solid_angle_sr,
    equirect_directions_at,
    equirect_pixel_index,
    equirect_solid_angles,
)
from ndfield.model.inputs.room import RadianceScene, RoomModel
from ndfield.units import LUMINANCE_WEIGHTS, LUMINOUS_EFFICACY_LM_PER_W, SUN_DIAMETER_DEG

__all__ = [
    "SunPatchRenderer",
    "direct_normal_illuminance_lux",
    "direct_sun_reaches_room",
    "sun_patch",
    "sun_patch_rtrace",
    "sun_patches",
]

_TINY = 1e-12


def direct_normal_illuminance_lux(
    dni_wm2: ArrayLike, luminous_efficacy_lm_per_w: ArrayLike
) -> NDArray[np.float64]:
    """Direct-normal illuminance [lux] from DNI [W/m²] and a luminous efficacy [lm/W].

    >>> direct_normal_illuminance_lux([800.0], 100.0).tolist()
    [80000.0]
    """
    dni = np.asarray(dni_wm2, dtype=np.float64)
    eff = np.asarray(luminous_efficacy_lm_per_w, dtype=np.float64)
    if np.any(~np.isfinite(dni)) or np.any(dni < 0):
        raise ValueError("dni_wm2 must be finite and >= 0 [W/m2]")
    if np.any(~np.isfinite(eff)) or np.any(eff < 0):
        raise ValueError("luminous_efficacy_lm_per_w must be finite and >= 0 [lm/W]")
    return dni * eff


def _panorama_rays(
    width: int, height: int, supersample: int
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """World ray directions (H, W, k*k, 3) and their weights (H, k*k), summing to 1 per pixel."""
    k = supersample
    sub = (np.arange(k) + 0.5) / k
    u = (np.arange(width)[:, None] + sub[None, :]).reshape(-1)  # (W*k)
    v = (np.arange(height)[:, None] + sub[None, :]).reshape(-1)  # (H*k)
    el = 90.0 - v / height * 180.0
    dirs = equirect_directions_at(u[None, :], v[:, None], width)  # (H*k, W*k, 3)
    dirs = (
        dirs.reshape(height, k, width, k, 3)
        .transpose(0, 2, 1, 3, 4)
        .reshape(height, width, k * k, 3)
    )
    w_el = np.cos(np.radians(el)).reshape(height, k)  # solid-angle weight per sub-row
    w = np.repeat(w_el, k, axis=1)  # (H, k*k): sub index = row_sub * k + col_sub
    w = w / w.sum(axis=1, keepdims=True)
    return dirs, w


def _default_disc_samples(width: int, height: int) -> int:
    """At least 64 disc samples and about 16 per horizon pixel the disc covers."""
    pixel_sr = (2.0 * math.pi / width) * (math.pi / height)
    return int(max(64, math.ceil(16 * disc_solid_angle_sr() / pixel_sr)))


def _disc_offsets(samples: int, diameter_deg: float) -> NDArray[np.float64]:
    """Equal-area (sunflower) points on the unit disc scaled to the sun's angular radius [rad]."""
    i = np.arange(samples) + 0.5
    r = math.radians(diameter_deg) / 2.0 * np.sqrt(i / samples)
    phi = i * math.pi * (3.0 - math.sqrt(5.0))
    return np.stack([r * np.cos(phi), r * np.sin(phi)], axis=-1)


def _disc_directions(s: NDArray[np.float64], offsets: NDArray[np.float64]) -> NDArray[np.float64]:
    """Directions (N, M, 3) across the sun disc around unit vectors s (N, 3)."""
    helper = np.where(np.abs(s[:, 2:3]) < 0.9, [[0.0, 0.0, 1.0]], [[1.0, 0.0, 0.0]])
    e1 = np.cross(s, helper)
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    e2 = np.cross(s, e1)
    a, b = offsets[:, 0], offsets[:, 1]  # small angles [rad]
    d = (
        s[:, None, :] * np.cos(np.hypot(a, b))[None, :, None]
        + e1[:, None, :] * np.sin(a)[None, :, None]
        + e2[:, None, :] * np.sin(b)[None, :, None]
    )
    return d / np.linalg.norm(d, axis=2, keepdims=True)


def _safe(d: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.where(np.abs(d) < _TINY, np.where(d < 0, -_TINY, _TINY), d)


def _slab(
    origin: NDArray[np.float64], inv_d: NDArray[np.float64], lo: ArrayLike, hi: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.int64]]:
    """Ray/box slab test: entry t, exit t and entry axis (broadcast over leading axes)."""
    t1 = (np.asarray(lo) - origin) * inv_d
    t2 = (np.asarray(hi) - origin) * inv_d
    t_near = np.minimum(t1, t2)
    t_far = np.maximum(t1, t2)
    return t_near.max(axis=-1), t_far.min(axis=-1), t_near.argmax(axis=-1)


class _Hits:
    """First hits of a set of rays from one origin (room coordinates)."""

    def __init__(self, room: RoomModel, origin: NDArray[np.float64], d: NDArray[np.float64]):
        n = len(d)
        d_safe = _safe(d)
        inv = 1.0 / d_safe
        size = room.size_m
        # Leaving the room (the camera is inside the box).
        t_axes = np.where(d_safe > 0, (size - origin) * inv, (0.0 - origin) * inv)
        axis = np.argmin(t_axes, axis=1)
        rows = np.arange(n)
        t_room = t_axes[rows, axis]
        surface = 2 * axis + (d_safe[rows, axis] > 0)
        q = origin + t_room[:, None] * d
        tau_view = np.ones(n)
        through = np.zeros(n, dtype=bool)
        for win in room.windows:
            sid, _plane, u_lo, u_hi, z_lo, z_hi = room.window_rectangle(win)
            u = q[:, 1] if sid < 2 else q[:, 0]
            inside = (surface == sid) & (u >= u_lo) & (u <= u_hi) & (q[:, 2] >= z_lo)
            inside &= q[:, 2] <= z_hi
            through |= inside
            tau_view = np.where(inside, win.transmittance_at(d[:, win.normal_axis]), tau_view)
        rho_room = np.array(
            [room.walls_reflectance] * 4 + [room.floor_reflectance, room.ceiling_reflectance]
        )
        rho = rho_room[surface]
        normal = np.zeros((n, 3))
        normal[rows, axis] = -np.sign(d_safe[rows, axis])
        hit = ~through
        exterior = np.zeros(n, dtype=bool)
        t_best = np.where(through, np.inf, t_room)
        # Ground outside, seen through a window.
        z_ground = -room.floor_height_m
        t_ground = np.where(d[:, 2] < -_TINY, (z_ground - origin[2]) / d_safe[:, 2], np.inf)
        use = through & (t_ground < t_best)
        t_best = np.where(use, t_ground, t_best)
        rho = np.where(use, room.ground_reflectance, rho)
        normal[use] = (0.0, 0.0, 1.0)
        hit |= use
        exterior |= use
        # Boxes (inside before the wall, outside only through a window).
        for box in room.boxes:
            t_in, t_out, ax = _slab(origin, inv, box.lo_m, box.hi_m)
            ok = (t_in <= t_out) & (t_in > 1e-9) & (t_in < t_best)
            ok &= (t_in < t_room) | through
            if not np.any(ok):
                continue
            t_best = np.where(ok, t_in, t_best)
            rho = np.where(ok, box.reflectance, rho)
            nrm = np.zeros((n, 3))
            nrm[rows, ax] = -np.sign(d_safe[rows, ax])
            normal[ok] = nrm[ok]
            hit |= ok
            is_out = ok & (t_in > t_room)
            exterior = np.where(ok, is_out, exterior)
            tau_view = np.where(ok & ~is_out, 1.0, tau_view)
        t = np.where(hit, t_best, 0.0)
        self.hit = hit
        self.through = through
        self.exterior = exterior
        self.tau_view = tau_view  # glazing between the camera and the hit (or the sky)
        self.point = origin + t[:, None] * d
        self.normal = normal
        self.rho = np.where(hit, rho, 0.0)


def _direct_sun(
    room: RoomModel, hits: _Hits, s: NDArray[np.float64], e_dn_lux: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Luminance (N, P) [cd/m²] of hit points lit by suns s (N, 3, room coordinates).

    Window passage is tested for every (point, sun) pair; the box shadow tests
    only for the pairs that face the sun and see it through a window.
    """
    out = np.zeros((len(s), len(hits.hit)))
    idx = np.nonzero(hits.hit & (hits.rho > 0))[0]
    if len(idx) == 0 or len(s) == 0:
        return out
    nrm = hits.normal[idx]
    ext = hits.exterior[idx]
    cos_i = nrm @ s.T  # (P, N)
    eps = 1e-7 * float(max(room.size_m.max(), 1.0))
    p_off = hits.point[idx] + eps * nrm
    inv_s = 1.0 / _safe(s)  # (N, 3)
    tau_sun = np.zeros(cos_i.shape)
    tau_sun[ext] = 1.0
    interior = np.nonzero(~ext)[0]
    p_in = p_off[interior]
    tau_in = np.zeros((len(interior), len(s)))
    outward = {0: -1.0, 1: 1.0, 2: -1.0, 3: 1.0}
    for win in room.windows:
        sid, plane, u_lo, u_hi, z_lo, z_hi = room.window_rectangle(win)
        a, ua = (0, 1) if sid < 2 else (1, 0)
        going_out = s[:, a] * outward[sid] > _TINY  # (N,)
        if not np.any(going_out) or len(interior) == 0:
            continue
        t = (plane - p_in[:, a : a + 1]) * inv_s[None, :, a]  # (P, N)
        qu = p_in[:, ua : ua + 1] + t * s[None, :, ua]
        qz = p_in[:, 2:3] + t * s[None, :, 2]
        ok = going_out[None, :] & (t > 0) & (qu >= u_lo) & (qu <= u_hi) & (qz >= z_lo)
        ok &= qz <= z_hi
        tau_in = np.where(ok, win.transmittance_at(s[:, a])[None, :], tau_in)
    tau_sun[interior] = tau_in
    # Beams heading below the ground plane never arrive.
    cand = (cos_i > 0) & (tau_sun > 0) & (s[None, :, 2] >= 0.0)
    pi, ni = np.nonzero(cand)
    if len(pi) == 0:
        return out
    o = p_off[pi]
    inv = inv_s[ni]
    free = np.ones(len(pi), dtype=bool)
    for box in room.boxes:
        t_in, t_out, _ = _slab(o, inv, box.lo_m, box.hi_m)
        free &= ~(t_out > np.maximum(t_in, 0.0))
    outside = np.nonzero(ext[pi])[0]
    if len(outside):
        t_in, t_out, _ = _slab(o[outside], inv[outside], 0.0, room.size_m)
        free[outside] &= ~(t_out > np.maximum(t_in, 0.0))
    point = idx[pi]
    value = cos_i[pi, ni] * tau_sun[pi, ni] * free
    value *= hits.tau_view[point] * hits.rho[point] / math.pi * e_dn_lux[ni]
    out[ni, point] = value
    return out


class SunPatchRenderer:
    """Sun patches of one room and camera, with the view rays traced once.

    Parameters
    ----------
    room : RoomModel
        The crude room model.
    camera_xyz_m : array_like, shape (3,)
        Camera (lens centre) position in room coordinates [m]; must be inside
        the room and outside every box.
    width, height : int
        Panorama size [px], width = 2 × height.
    supersample : int
        k: k × k rays per pixel (1 = pixel centres only).
    disc_samples : int, optional
        Directions across the sun disc that carry its flux (see module docs);
        default: 64, or about 16 per pixel the disc covers when finer.

    Examples
    --------
    >>> from ndfield.model.inputs.room import RoomModel, Window
    >>> room = RoomModel(4.0, 6.0, 3.0, 180.0, windows=(Window("front", 1, 1, 2, 1.5),))
    >>> r = SunPatchRenderer(room, (2.0, 3.0, 1.5), 32, 16)
    >>> r.render(40.0, 180.0, 80000.0).shape
    (16, 32)
    """

    def __init__(
        self,
        room: RoomModel,
        camera_xyz_m: ArrayLike,
        width: int = 128,
        height: int = 64,
        supersample: int = 1,
        disc_samples: int | None = None,
    ):
        cam = np.asarray(camera_xyz_m, dtype=np.float64).reshape(-1)
        if cam.shape != (3,) or not np.all(np.isfinite(cam)):
            raise ValueError(f"camera position must be 3 finite numbers [m], got {camera_xyz_m!r}")
        if not room.contains(cam, margin_m=1e-6):
            raise ValueError(
                f"camera position {cam.tolist()} m is not inside the room "
                f"(0..{room.width_m}, 0..{room.depth_m}, 0..{room.height_m} m, room coordinates)"
            )
        box = room.box_containing(cam)
        if box is not None:
            raise ValueError(f"camera position {cam.tolist()} m is inside box {box.name!r}")
        if width < 2 or height < 1 or width != 2 * height:
            raise ValueError(f"panorama size must be width = 2 x height, got {width}x{height}")
        if disc_samples is None:
            disc_samples = _default_disc_samples(width, height)
        if supersample < 1 or disc_samples < 1:
            raise ValueError("supersample and disc_samples must be >= 1")
        self.room = room
        self.camera_xyz_m = cam
        self.width, self.height, self.supersample = int(width), int(height), int(supersample)
        dirs, self._weights = _panorama_rays(self.width, self.height, self.supersample)
        self._hits = _Hits(room, cam, room.to_room(dirs.reshape(-1, 3)))
        self._disc = _disc_offsets(int(disc_samples), SUN_DIAMETER_DEG)
        self._pix_sr = equirect_solid_angles(self.width)[:, 0]

    def render(
        self, sun_altitude_deg: float, sun_azimuth_deg: float, e_dn_lux: float
    ) -> NDArray[np.float32]:
        """One sun patch: luminance (H, W) [cd/m²], float32.

        Parameters
        ----------
        sun_altitude_deg : float
            Sun altitude [deg]; below 0 gives zeros.
        sun_azimuth_deg : float
            Sun azimuth [degrees east of north].
        e_dn_lux : float
            Direct-normal illuminance [lux], >= 0.
        """
        return self.render_many([sun_altitude_deg], [sun_azimuth_deg], [e_dn_lux])[0]

    def render_many(
        self,
        sun_altitude_deg: ArrayLike,
        sun_azimuth_deg: ArrayLike,
        e_dn_lux: ArrayLike,
        chunk: int | None = None,
        disc: bool = True,
    ) -> NDArray[np.float32]:
        """Sun patches for N hours: luminance (N, H, W) [cd/m²], float32.

        Parameters
        ----------
        sun_altitude_deg, sun_azimuth_deg : array_like, shape (N,)
            Sun positions [deg] (azimuth east of north).
        e_dn_lux : array_like, shape (N,)
            Direct-normal illuminance [lux], >= 0.
        chunk : int, optional
            Hours traced together (default: about 250,000 ray-hour pairs).
        disc : bool
            Include the sun disc seen through the windows (:meth:`sun_disc_many`);
            False gives the sunlit surfaces alone.
        """
        alt, az, e_dn = _sun_arrays(sun_altitude_deg, sun_azimuth_deg, e_dn_lux)
        h, w, kk = self.height, self.width, self.supersample**2
        out = np.zeros((len(alt), h, w), dtype=np.float32)
        active = np.nonzero((alt >= 0.0) & (e_dn > 0))[0]
        if len(active) == 0:
            return out
        s_world = direction_from_angles(az[active], alt[active])
        s_room = self.room.to_room(s_world)
        step = chunk or max(1, 250_000 // max(int(np.count_nonzero(self._hits.hit)), 1))
        for start in range(0, len(active), step):
            sel = slice(start, start + step)
            lum = _direct_sun(self.room, self._hits, s_room[sel], e_dn[active[sel]])
            lum = lum.reshape(-1, h, w, kk)
            out[active[sel]] = np.einsum("nhwk,hk->nhw", lum, self._weights).astype(np.float32)
        if disc:
            self._splat_disc(out, active, s_world, s_room, e_dn[active])
        return out

    def sun_disc_many(
        self, sun_altitude_deg: ArrayLike, sun_azimuth_deg: ArrayLike, e_dn_lux: ArrayLike
    ) -> NDArray[np.float32]:
        """The sun disc as the camera sees it through the windows: (N, H, W) [cd/m²].

        Each of ``disc_samples`` directions across the disc that leaves the room
        through glazing unobstructed carries ``τ · E_dn / disc_samples`` into
        the pixel it falls in (divided by that pixel's solid angle), so the
        layer holds the transmitted direct-normal illuminance of the visible
        part of the disc; zero where the sun is hidden or below the horizon.
        """
        alt, az, e_dn = _sun_arrays(sun_altitude_deg, sun_azimuth_deg, e_dn_lux)
        out = np.zeros((len(alt), self.height, self.width), dtype=np.float32)
        active = np.nonzero((alt >= 0.0) & (e_dn > 0))[0]
        if len(active):
            s_world = direction_from_angles(az[active], alt[active])
            self._splat_disc(out, active, s_world, self.room.to_room(s_world), e_dn[active])
        return out

    def _splat_disc(
        self,
        out: NDArray[np.float32],
        active: NDArray[np.int64],
        s_world: NDArray[np.float64],
        s_room: NDArray[np.float64],
        e_dn: NDArray[np.float64],
    ) -> None:
        m = len(self._disc)
        dirs = _disc_directions(s_room, self._disc).reshape(-1, 3)
        hits = _Hits(self.room, self.camera_xyz_m, dirs)
        seen = ~hits.hit & hits.through
        if not np.any(seen):
            return
        seen_idx = np.nonzero(seen)[0]
        hour = active[seen_idx // m]
        pix = equirect_pixel_index(self.room.to_world(dirs[seen_idx]), self.width)
        value = e_dn[seen_idx // m] * hits.tau_view[seen_idx] / m / self._pix_sr[pix // self.width]
        flat = out.reshape(len(out), -1)
        np.add.at(flat, (hour, pix), value.astype(np.float32))


def _sun_arrays(
    sun_altitude_deg: ArrayLike, sun_azimuth_deg: ArrayLike, e_dn_lux: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Validated (N,) altitude [deg], azimuth [deg] and direct-normal illuminance [lux]."""
    alt = np.atleast_1d(np.asarray(sun_altitude_deg, dtype=np.float64))
    az = np.atleast_1d(np.asarray(sun_azimuth_deg, dtype=np.float64))
    e_dn = np.atleast_1d(np.asarray(e_dn_lux, dtype=np.float64))
    if not (alt.shape == az.shape == e_dn.shape) or alt.ndim != 1:
        raise ValueError(
            f"altitude, azimuth and e_dn_lux need one shape (N,), got "
            f"{alt.shape}, {az.shape}, {e_dn.shape}"
        )
    for name, values in (("sun_altitude_deg", alt), ("sun_azimuth_deg", az)):
        if not np.all(np.isfinite(values)):
            raise ValueError(f"{name} must be finite")
    if not np.all(np.isfinite(e_dn)) or np.any(e_dn < 0):
        raise ValueError("e_dn_lux must be finite and >= 0 [lux]")
    return alt, az, e_dn


def sun_patch(
    room: RoomModel,
    camera_xyz_m: ArrayLike,
    sun_altitude_deg: float,
    sun_azimuth_deg: float,
    e_dn_lux: float,
    width: int = 128,
    height: int = 64,
    supersample: int = 1,
) -> NDArray[np.float32]:
    """One sun patch of a crude room model: luminance (H, W) [cd/m²].

    Parameters
    ----------
    room : RoomModel
        The room.
    camera_xyz_m : array_like, shape (3,)
        Camera position in room coordinates [m].
    sun_altitude_deg, sun_azimuth_deg : float
        Sun position [deg] (azimuth east of north).
    e_dn_lux : float
        Direct-normal illuminance [lux].
    width, height : int
        Panorama size [px].
    supersample : int
        k × k rays per pixel.

    Examples
    --------
    >>> from ndfield.model.inputs.room import RoomModel
    >>> room = RoomModel(4.0, 6.0, 3.0)
    >>> float(sun_patch(room, (2, 3, 1.5), 30.0, 180.0, 8e4, 16, 8).max())  # no window
    0.0
    """
    renderer = SunPatchRenderer(room, camera_xyz_m, width, height, supersample)
    return renderer.render(sun_altitude_deg, sun_azimuth_deg, e_dn_lux)


def sun_patches(
    room: RoomModel,
    camera_xyz_m: ArrayLike,
    sun_altitude_deg: ArrayLike,
    sun_azimuth_deg: ArrayLike,
    e_dn_lux: ArrayLike,
    width: int = 128,
    height: int = 64,
    supersample: int = 1,
) -> NDArray[np.float32]:
    """Sun patches for N hours: luminance (N, H, W) [cd/m²]; see :func:`sun_patch`."""
    renderer = SunPatchRenderer(room, camera_xyz_m, width, height, supersample)
    return renderer.render_many(sun_altitude_deg, sun_azimuth_deg, e_dn_lux)


def direct_sun_reaches_room(
    room: RoomModel,
    sun_altitude_deg: ArrayLike,
    sun_azimuth_deg: ArrayLike,
    spacing_m: float = 0.05,
) -> NDArray[np.bool_]:
    """Whether direct sun enters the room through any window, per hour.

    Each window with a transmittance > 0 is sampled on a grid of points at most
    ``spacing_m`` apart (at least 3 × 3, at most 64 × 64 per window); the sun
    enters when it is above the horizon (altitude >= 0), in front of the
    window, and a beam from one sample point toward the sun's centre misses
    every box.  Sun beams through gaps narrower than ``spacing_m`` between
    obstructions may be missed.

    Parameters
    ----------
    room : RoomModel
        The room.
    sun_altitude_deg, sun_azimuth_deg : array_like, shape (N,)
        Sun positions [deg] (azimuth east of north).
    spacing_m : float
        Sample spacing on the windows [m].

    Returns
    -------
    ndarray of bool, shape (N,)
    """
    alt = np.atleast_1d(np.asarray(sun_altitude_deg, dtype=np.float64))
    az = np.atleast_1d(np.asarray(sun_azimuth_deg, dtype=np.float64))
    if alt.shape != az.shape or alt.ndim != 1:
        raise ValueError(f"altitude and azimuth need one shape (N,), got {alt.shape}, {az.shape}")
    if not (np.all(np.isfinite(alt)) and np.all(np.isfinite(az))):
        raise ValueError("sun positions must be finite [deg]")
    s = room.to_room(direction_from_angles(az, alt))
    reaches = np.zeros(len(alt), dtype=bool)
    outward = {0: -1.0, 1: 1.0, 2: -1.0, 3: 1.0}
    up = alt >= 0.0
    for win in room.windows:
        if win.transmittance <= 0:
            continue
        sid, plane, u_lo, u_hi, z_lo, z_hi = room.window_rectangle(win)
        a, ua = (0, 1) if sid < 2 else (1, 0)
        facing = up & (s[:, a] * outward[sid] > _TINY) & ~reaches
        if not np.any(facing):
            continue
        nu = int(np.clip(math.ceil((u_hi - u_lo) / spacing_m), 3, 64))
        nz = int(np.clip(math.ceil((z_hi - z_lo) / spacing_m), 3, 64))
        uu = u_lo + (np.arange(nu) + 0.5) / nu * (u_hi - u_lo)
        zz = z_lo + (np.arange(nz) + 0.5) / nz * (z_hi - z_lo)
        pts = np.zeros((nu * nz, 3))
        pts[:, a] = plane + 1e-7 * outward[sid]
        pts[:, ua] = np.repeat(uu, nz)
        pts[:, 2] = np.tile(zz, nu)
        idx = np.nonzero(facing)[0]
        step = max(1, 1_000_000 // len(pts))
        for start in range(0, len(idx), step):
            sel = idx[start : start + step]
            inv = 1.0 / _safe(s[sel])[None, :, :]
            free = np.ones((len(pts), len(sel)), dtype=bool)
            for box in room.boxes:
                t_in, t_out, _ = _slab(pts[:, None, :], inv, box.lo_m, box.hi_m)
                free &= ~(t_out > np.maximum(t_in, 0.0))
            reaches[sel] |= free.any(axis=0)
    return reaches


# -- Radiance ----------------------------------------------------------------------------

_RTRACE_OPTIONS = ("-ab", "0", "-dj", "0", "-ds", "0", "-dt", "0", "-dc", "1", "-dr", "0")
_RTRACE_OPTIONS += ("-av", "0", "0", "0", "-lr", "1", "-h")


def _radiance_bin() -> tuple[Path, dict[str, str]]:
    try:
        import pyradiance
    except ImportError as error:  # pragma: no cover - depends on the install
        raise RuntimeError(
            "rendering a Radiance scene needs the pyradiance package (pip install pyradiance)"
        ) from error
    folder = Path(pyradiance.__file__).parent / "bin"
    if not (folder / "rtrace").exists():
        raise RuntimeError(f"Radiance binaries not found in {folder}")
    env = dict(os.environ)
    env["PATH"] = f"{folder}{os.pathsep}{env.get('PATH', '')}"
    env["RAYPATH"] = f".{os.pathsep}{folder.parent / 'lib'}"
    return folder, env


def _rtrace(
    octree: Path, origins: NDArray[np.float64], dirs: NDArray[np.float64], extra: tuple[str, ...]
) -> NDArray[np.float64]:
    folder, env = _radiance_bin()
    rays = np.concatenate([origins, dirs], axis=1).astype("<f8")
    done = subprocess.run(
        [str(folder / "rtrace"), *_RTRACE_OPTIONS, *extra, "-fdd", str(octree)],
        input=rays.tobytes(),
        capture_output=True,
        env=env,
        check=False,
    )
    if done.returncode != 0:
        raise RuntimeError(f"rtrace failed: {done.stderr.decode(errors='replace').strip()}")
    rgb = np.frombuffer(done.stdout, dtype="<f8").reshape(-1, 3)
    if len(rgb) != len(rays):
        raise RuntimeError(f"rtrace returned {len(rgb)} values for {len(rays)} rays")
    return rgb


def sun_patch_rtrace(
    scene: RadianceScene,
    camera_world_m: ArrayLike,
    sun_altitude_deg: float,
    sun_azimuth_deg: float,
    e_dn_lux: float,
    width: int = 128,
    height: int = 64,
    supersample: int = 1,
    disc_samples: int | None = None,
) -> NDArray[np.float32]:
    """A sun patch of a Radiance scene, rendered with ``oconv`` and ``rtrace -ab 0``.

    The sun is a ``light`` ``source`` of diameter 0.533° and radiance
    ``E_dn / Ω_sun / 179`` [W sr⁻¹ m⁻²] (grey).  Surfaces are traced with the
    sun invisible to view rays (``-dv-``), with the shared ray pattern of
    :class:`SunPatchRenderer`; the sun disc is splatted as there, from rays
    toward ``disc_samples`` points of the disc (``-dv+``: a ray returning more
    than 0.1 % of the sun's radiance sees the disc, with transmittance
    = returned / sun radiance).  Options: ``-ab 0 -dj 0 -ds 0 -dt 0 -dc 1 -dr 0
    -av 0 0 0``.

    Parameters
    ----------
    scene : RadianceScene
        Materials and geometry in world coordinates, no sun.
    camera_world_m : array_like, shape (3,)
        Camera position in world coordinates (X east, Y north, Z up) [m].
    sun_altitude_deg, sun_azimuth_deg : float
        Sun position [deg] (azimuth east of north).
    e_dn_lux : float
        Direct-normal illuminance [lux].
    width, height, supersample, disc_samples : int
        As :class:`SunPatchRenderer`.

    Returns
    -------
    ndarray, shape (H, W)
        Luminance [cd/m²] (Radiance primaries: 179 (0.265 R + 0.670 G + 0.065 B)).
    """
    out = np.zeros((height, width), dtype=np.float32)
    if sun_altitude_deg < 0 or e_dn_lux <= 0:
        return out
    folder, env = _radiance_bin()
    if disc_samples is None:
        disc_samples = _default_disc_samples(width, height)
    cam = np.asarray(camera_world_m, dtype=np.float64).reshape(3)
    s = direction_from_angles(sun_azimuth_deg, sun_altitude_deg)
    l_sun = e_dn_lux / disc_solid_angle_sr()
    r_sun = l_sun / LUMINOUS_EFFICACY_LM_PER_W
    weights = np.array(LUMINANCE_WEIGHTS["radiance"]) * LUMINOUS_EFFICACY_LM_PER_W
    with tempfile.TemporaryDirectory(prefix="ndfield-sunpatch-") as tmp:
        sun_rad = Path(tmp) / "sun.rad"
        sun_rad.write_text(
            f"void light solar\n0\n0\n3 {r_sun:.9g} {r_sun:.9g} {r_sun:.9g}\n\n"
            f"solar source sun\n0\n0\n4 {s[0]:.12g} {s[1]:.12g} {s[2]:.12g} {SUN_DIAMETER_DEG}\n"
        )
        octree = Path(tmp) / "scene.oct"
        with open(octree, "wb") as fh:
            done = subprocess.run(
                [str(folder / "oconv"), *[str(f) for f in scene.files], str(sun_rad)],
                stdout=fh,
                stderr=subprocess.PIPE,
                env=env,
                check=False,
            )
        if done.returncode != 0:
            raise RuntimeError(f"oconv failed: {done.stderr.decode(errors='replace').strip()}")
        dirs, w = _panorama_rays(width, height, supersample)
        flat = dirs.reshape(-1, 3)
        rgb = _rtrace(octree, np.broadcast_to(cam, flat.shape), flat, ("-dv-",))
        lum = (rgb @ weights).reshape(height, width, -1)
        out[:] = np.einsum("hwk,hk->hw", lum, w)
        disc = _disc_directions(s[None, :], _disc_offsets(disc_samples, SUN_DIAMETER_DEG))[0]
        rgb = _rtrace(octree, np.broadcast_to(cam, disc.shape), disc, ("-dv+",))
        frac = (rgb @ weights) / LUMINOUS_EFFICACY_LM_PER_W / r_sun
        seen = frac > 1e-3
        if np.any(seen):
            pix = equirect_pixel_index(disc[seen], width)
            value = e_dn_lux * frac[seen] / disc_samples
            value /= equirect_solid_angles(width)[pix // width, 0]
            np.add.at(out.reshape(-1), pix, value.astype(np.float32))
    return out
