"""Physically based luminance panoramas of a crude room: the truth for tests and demos.

For every hour, the panorama seen from the camera position inside a box room
with windows is rendered from

* **direct sun** through the windows: sharp, per ray, ``E_dn · τ · cos θ · ρ / π``;
* **the sky and the ground** seen through the windows, from the Perez
  all-weather model (:mod:`ndfield.model.inputs.sky_perez1993`) evaluated in each
  ray's direction, times the glazing transmittance;
* **the sun disc** seen through a window, its transmitted direct-normal
  illuminance shared by area among the pixels the disc covers (flux conserving,
  splatted as :meth:`ndfield.model.inputs.sunpatch.SunPatchRenderer.sun_disc_many` does);
* **diffuse interreflection** by a radiosity solve on a patch grid of the six
  room surfaces: exitance ``M = (I − ρF)⁻¹ ρ E`` with ``E`` the direct sun and
  sky irradiance of each patch and ``F`` the patch-to-patch form factors
  (point-to-area with sub-sampling, rows normalised so a closed box conserves
  energy; energy leaving through a window is lost).  The inverse is computed
  once per room, so a year of hours is a few matrix products.

What it leaves out, on purpose (it is a *crude* truth, checked against
``rtrace -ab 4`` in ``benchmarks/synth_vs_radiance.py``): furniture and
outside obstruction boxes (a room with boxes is refused), specular
reflection, angle-dependent glazing transmittance, and light reflected back
into the room from outside surfaces other than the ground luminance seen
through the windows.

All geometry uses the room coordinates of :mod:`ndfield.model.inputs.room`; the
panoramas use the project's convention (:mod:`ndfield.units`).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numpy.typing import NDArray

from ndfield.geometry import equirect_directions, equirect_pixel_index
from ndfield.model.inputs.room import RoomModel
from ndfield.model.inputs.sky_perez1993 import (
    PerezSkyParameters,
    sky_luminance_perez1993,
    sun_disc_perez1993,
)
from ndfield.model.inputs.sunpatch import SunPatchRenderer

__all__ = ["RoomRenderer", "RenderedHours", "SURFACES"]

#: The six room surfaces, in face-id order: (name, axis, at max side?).
SURFACES: tuple[tuple[str, int, bool], ...] = (
    ("left", 0, False),
    ("right", 0, True),
    ("back", 1, False),
    ("front", 1, True),
    ("floor", 2, False),
    ("ceiling", 2, True),
)
#: (u axis, v axis) spanning each face.
_FACE_UV = ((1, 2), (1, 2), (0, 2), (0, 2), (0, 1), (0, 1))
_LOOKUP_HEIGHT = 64  # sky lookup map for patch irradiance (2.8 deg pixels)


@dataclasses.dataclass
class RenderedHours:
    """Rendered panoramas of N hours (all (N, H, W) float32 [cd/m²]).

    Attributes
    ----------
    lum_cdm2 : the full luminance (sun, sky, interreflection).
    sunpatch_cdm2 : the direct-sun-only part (sun patches and the sun disc),
        what Radiance renders with ``-ab 0`` and only the sun.
    window_fraction : (H, W) share of each pixel's rays that leave through a window.
    window_transmittance : (H, W) glazing transmittance those rays pass.
    """

    lum_cdm2: NDArray[np.float32]
    sunpatch_cdm2: NDArray[np.float32]
    window_fraction: NDArray[np.float32]
    window_transmittance: NDArray[np.float32]


@dataclasses.dataclass
class _Patches:
    face: NDArray[np.int64]  # (P,)
    centre: NDArray[np.float64]  # (P, 3)
    normal: NDArray[np.float64]  # (P, 3)
    area: NDArray[np.float64]  # (P,)
    reflectance: NDArray[np.float64]  # (P,) 0 for window openings
    opening: NDArray[np.bool_]  # (P,)
    samples: NDArray[np.float64]  # (P, S, 3) sub-sample points
    grid: list[tuple[int, int, int, float, float]]  # per face: first, nu, nv, du, dv


class RoomRenderer:
    """Renders hourly panoramas of one room from one camera position.

    Parameters
    ----------
    room : RoomModel
        The room (no boxes).
    camera_m : (x, y, z)
        Camera position in room coordinates [m], strictly inside the room.
    width : int
        Panorama width [px] (height = width / 2).
    supersample : int
        Rays per pixel along each axis (``supersample²`` rays, equal solid angle).
    patch_m : float
        Radiosity patch size [m].
    """

    def __init__(
        self,
        room: RoomModel,
        camera_m: tuple[float, float, float],
        width: int = 128,
        supersample: int = 3,
        patch_m: float = 0.5,
    ) -> None:
        if room.boxes:
            raise ValueError(
                "the synthetic site renders empty box rooms only; remove the [room] boxes"
            )
        camera = np.asarray(camera_m, dtype=np.float64)
        if not room.contains(camera, margin_m=1e-3):
            raise ValueError(f"camera position {tuple(camera)} m is not inside the room")
        if width < 4 or width % 2:
            raise ValueError(f"panorama width must be even and >= 4, got {width}")
        self.room = room
        self.camera = camera
        self.width, self.height = width, width // 2
        self.size = room.size_m
        self._disc_renderer: SunPatchRenderer | None = None
        self.windows = [(w, room.window_rectangle(w)) for w in room.windows]
        self.patches = self._make_patches(patch_m)
        self._solve_matrix = self._radiosity_operator()
        self._sky_weights, self._lookup_dirs = self._patch_sky_weights()
        self._prepare_rays(supersample)

    # ------------------------------------------------------------------ geometry
    def _surface_reflectance(self, face: int) -> float:
        if face == 4:
            return self.room.floor_reflectance
        if face == 5:
            return self.room.ceiling_reflectance
        return self.room.walls_reflectance

    def _make_patches(self, patch_m: float) -> _Patches:
        faces, centres, normals, areas, refl, opening, samples, grid = (
            [],
            [],
            [],
            [],
            [],
            [],
            [],
            [],
        )
        sub = (np.arange(2) + 0.5) / 2.0
        for face, (_, axis, at_max) in enumerate(SURFACES):
            ua, va = _FACE_UV[face]
            nu = max(1, math.ceil(self.size[ua] / patch_m))
            nv = max(1, math.ceil(self.size[va] / patch_m))
            du, dv = self.size[ua] / nu, self.size[va] / nv
            grid.append((len(faces), nu, nv, du, dv))
            normal = np.zeros(3)
            normal[axis] = -1.0 if at_max else 1.0
            for iv in range(nv):
                for iu in range(nu):
                    centre = np.zeros(3)
                    centre[axis] = self.size[axis] if at_max else 0.0
                    centre[ua], centre[va] = (iu + 0.5) * du, (iv + 0.5) * dv
                    pts = np.repeat(centre[None], 4, axis=0)
                    su, sv = np.meshgrid(sub, sub, indexing="ij")
                    pts[:, ua] = (iu + su.ravel()) * du
                    pts[:, va] = (iv + sv.ravel()) * dv
                    is_open = self._window_at(np.array([face]), centre[None])[0] >= 0
                    faces.append(face)
                    centres.append(centre)
                    normals.append(normal)
                    areas.append(du * dv)
                    refl.append(0.0 if is_open else self._surface_reflectance(face))
                    opening.append(is_open)
                    samples.append(pts)
        return _Patches(
            np.array(faces),
            np.array(centres),
            np.array(normals),
            np.array(areas),
            np.array(refl),
            np.array(opening),
            np.array(samples),
            grid,
        )

    def _exit(self, origin: NDArray, direction: NDArray) -> tuple[NDArray, NDArray]:
        """Face id and point where rays from inside the box leave it."""
        with np.errstate(divide="ignore", invalid="ignore"):
            bound = np.where(direction > 0, self.size, 0.0)
            t_axis = np.where(direction != 0, (bound - origin) / direction, np.inf)
        t_axis = np.where(t_axis < 0, np.inf, t_axis)
        axis = np.argmin(t_axis, axis=-1)
        t = np.take_along_axis(t_axis, axis[..., None], axis=-1)
        positive = np.take_along_axis(direction, axis[..., None], axis=-1)[..., 0] > 0
        face = 2 * axis + positive.astype(np.int64)
        return face, origin + t * direction

    def _window_at(self, face: NDArray, point: NDArray) -> NDArray[np.int64]:
        """Index of the window containing each point on its face, or -1."""
        index = np.full(face.shape, -1, dtype=np.int64)
        for k, (_, (surface, _, u_lo, u_hi, z_lo, z_hi)) in enumerate(self.windows):
            u = point[..., 1] if surface in (0, 1) else point[..., 0]
            z = point[..., 2]
            inside = (face == surface) & (u >= u_lo) & (u <= u_hi) & (z >= z_lo) & (z <= z_hi)
            index = np.where(inside & (index < 0), k, index)
        return index

    def _transmittance(self, window_index: NDArray[np.int64]) -> NDArray[np.float64]:
        taus = np.array([w.transmittance for w, _ in self.windows] + [0.0])
        return taus[window_index]  # -1 picks the trailing 0

    # ---------------------------------------------------------------- radiosity
    def _radiosity_operator(self) -> NDArray[np.float64]:
        """(I − ρF)⁻¹ ρ: patch irradiance from outside -> patch exitance."""
        p = self.patches
        count = len(p.face)
        form = np.zeros((count, count))
        pts = p.samples.reshape(-1, 3)  # emitter sub-samples
        owner = np.repeat(np.arange(count), p.samples.shape[1])
        sub_area = np.repeat(p.area / p.samples.shape[1], p.samples.shape[1])
        for i in range(count):
            delta = pts - p.centre[i]
            r2 = np.einsum("ij,ij->i", delta, delta)
            cos_i = delta @ p.normal[i]
            cos_j = -np.einsum("ij,ij->i", delta, p.normal[owner])
            ok = (owner != i) & (p.face[owner] != p.face[i]) & (cos_i > 0) & (cos_j > 0)
            contrib = np.where(
                ok, cos_i * cos_j * sub_area / (np.pi * np.maximum(r2, 1e-9) ** 2), 0
            )
            form[i] = np.bincount(owner, weights=contrib, minlength=count)
        form /= np.maximum(form.sum(axis=1, keepdims=True), 1e-12)  # closed box: rows sum to 1
        rho = p.reflectance
        return np.linalg.solve(np.eye(count) - rho[:, None] * form, np.diag(rho))

    def _patch_sky_weights(self) -> tuple[NDArray[np.float32], NDArray[np.float64]]:
        """Irradiance of each patch per unit luminance of each sky-lookup pixel."""
        p = self.patches
        height = _LOOKUP_HEIGHT
        width = 2 * height
        weights = np.zeros((len(p.face), height * width), dtype=np.float64)
        cells = []
        for window, (surface, plane, u_lo, u_hi, z_lo, z_hi) in self.windows:
            nu = max(2, math.ceil((u_hi - u_lo) / 0.2))
            nz = max(2, math.ceil((z_hi - z_lo) / 0.2))
            uu, zz = np.meshgrid(
                u_lo + (np.arange(nu) + 0.5) * (u_hi - u_lo) / nu,
                z_lo + (np.arange(nz) + 0.5) * (z_hi - z_lo) / nz,
                indexing="ij",
            )
            pts = np.zeros((uu.size, 3))
            axis = 0 if surface in (0, 1) else 1
            pts[:, axis] = plane
            pts[:, 1 - axis] = uu.ravel()
            pts[:, 2] = zz.ravel()
            normal_out = np.zeros(3)
            normal_out[axis] = 1.0 if surface in (1, 3) else -1.0
            area = (u_hi - u_lo) * (z_hi - z_lo) / uu.size
            cells.append((pts, normal_out, area, window.transmittance, surface))
        receivers = p.samples  # (P, 4, 3)
        for pts, normal_out, area, tau, surface in cells:
            delta = pts[None, None] - receivers[:, :, None]  # (P, 4, K, 3)
            r2 = np.einsum("pskc,pskc->psk", delta, delta)
            direction = delta / np.sqrt(r2)[..., None]
            cos_r = np.einsum("pskc,pc->psk", direction, p.normal)
            cos_w = direction @ normal_out
            ok = (cos_r > 0) & (cos_w > 0) & (p.face[:, None, None] != surface)
            w = np.where(ok, tau * cos_r * cos_w * area / r2, 0.0) / receivers.shape[1]
            world = self.room.to_world(direction)
            pix = equirect_pixel_index(world, width)
            for patch in range(len(p.face)):
                np.add.at(weights[patch], pix[patch].ravel(), w[patch].ravel())
        lookup = equirect_directions(width).reshape(-1, 3)
        return weights.astype(np.float32), lookup

    # -------------------------------------------------------------- camera rays
    def _prepare_rays(self, supersample: int) -> None:
        h, w, s = self.height, self.width, supersample
        su = (np.arange(s) + 0.5) / s
        col = (np.arange(w)[:, None] + su[None]).ravel() / w  # (w*s,)
        az = np.radians(col * 360.0)
        # equal solid angle: uniform in sin(elevation) within each row
        edges = np.sin(np.radians(90.0 - np.arange(h + 1) * 180.0 / h))
        sin_el = (edges[:-1, None] + (edges[1:] - edges[:-1])[:, None] * su[None]).ravel()
        cos_el = np.sqrt(np.clip(1 - sin_el**2, 0, 1))
        world = np.stack(
            [
                cos_el[:, None] * np.sin(az)[None],
                cos_el[:, None] * np.cos(az)[None],
                np.repeat(sin_el[:, None], az.size, axis=1),
            ],
            axis=-1,
        )  # (h*s, w*s, 3)
        room_dirs = self.room.to_room(world)
        face, point = self._exit(np.broadcast_to(self.camera, room_dirs.shape), room_dirs)
        window = self._window_at(face, point)
        self._ray_shape = (h, s, w, s)
        self._ray_world = world.reshape(-1, 3)
        self._ray_face = face.ravel()
        self._ray_point = point.reshape(-1, 3)
        self._ray_window = window.ravel()
        self._ray_tau = self._transmittance(window).ravel()
        self._through = np.flatnonzero(self._ray_window >= 0)
        self._interp = self._interpolation(self._ray_face, self._ray_point)
        normals = np.zeros((face.size, 3))
        for f, (_, axis, at_max) in enumerate(SURFACES):
            normals[self._ray_face == f, axis] = -1.0 if at_max else 1.0
        self._ray_normal = normals
        self._ray_rho = np.array([self._surface_reflectance(f) for f in range(6)])[self._ray_face]
        self.window_fraction = self._pixel_mean((self._ray_window >= 0).astype(np.float64))
        with np.errstate(invalid="ignore"):
            tau = self._pixel_mean(self._ray_tau) / np.maximum(self.window_fraction, 1e-12)
        self.window_transmittance = np.where(self.window_fraction > 0, tau, 0.0).astype(np.float32)
        rows = np.arange(h * s)[:, None] // s
        cols = np.arange(w * s)[None, :] // s
        ray_pixel = (rows * w + cols).ravel()
        self._opaque = np.flatnonzero(self._ray_window < 0)
        self._opaque_pixel = ray_pixel[self._opaque]
        self._through_pixel = ray_pixel[self._through]
        idx, wts = self._interp
        smooth = np.zeros((len(self.patches.face), h * w), dtype=np.float64)
        for k in range(4):
            np.add.at(smooth, (idx[self._opaque, k], self._opaque_pixel), wts[self._opaque, k])
        self._smooth_to_pixel = (smooth / (s * s)).astype(np.float32)
        edges_el = np.radians(90.0 - np.arange(h + 1) * 180.0 / h)
        self._pixel_omega = (np.sin(edges_el[:-1]) - np.sin(edges_el[1:])) * 2 * np.pi / w

    def _interpolation(self, face: NDArray, point: NDArray) -> tuple[NDArray, NDArray]:
        """Bilinear patch indices (R, 4) and weights (R, 4) for hit points."""
        index = np.zeros((face.size, 4), dtype=np.int64)
        weight = np.zeros((face.size, 4))
        for f in range(6):
            sel = np.flatnonzero(face == f)
            if sel.size == 0:
                continue
            first, nu, nv, du, dv = self.patches.grid[f]
            ua, va = _FACE_UV[f]
            fu = np.clip(point[sel, ua] / du - 0.5, 0, nu - 1)
            fv = np.clip(point[sel, va] / dv - 0.5, 0, nv - 1)
            iu0 = np.minimum(np.floor(fu).astype(np.int64), max(nu - 2, 0))
            iv0 = np.minimum(np.floor(fv).astype(np.int64), max(nv - 2, 0))
            au, av = fu - iu0, fv - iv0
            iu1, iv1 = np.minimum(iu0 + 1, nu - 1), np.minimum(iv0 + 1, nv - 1)
            corners = (
                (iu0, iv0, (1 - au) * (1 - av)),
                (iu1, iv0, au * (1 - av)),
                (iu0, iv1, (1 - au) * av),
                (iu1, iv1, au * av),
            )
            for k, (iu, iv, wk) in enumerate(corners):
                patch = first + iv * nu + iu
                index[sel, k] = patch
                weight[sel, k] = np.where(self.patches.opening[patch], 0.0, wk)
        total = weight.sum(axis=1, keepdims=True)
        weight = np.where(total > 0, weight / np.maximum(total, 1e-12), 0.0)
        return index, weight

    def _pixel_mean(self, values: NDArray) -> NDArray[np.float64]:
        """Average ray values (..., R) over each pixel's rays -> (..., H, W)."""
        h, s, w, _ = self._ray_shape
        shaped = values.reshape(values.shape[:-1] + (h, s, w, s))
        return shaped.mean(axis=(-3, -1))

    # ------------------------------------------------------------------ per hour
    def _sun_irradiance(
        self, points: NDArray, normals: NDArray, sun_room: NDArray, edn_lux: NDArray
    ) -> NDArray[np.float64]:
        """Direct-sun illuminance [lux] at surface points for n suns: (n, R).

        In a convex box a ray from inside leaves through a window exactly when it
        crosses that window's rectangle ahead of its start, so each window is one
        plane test (no search over faces).
        """
        out = np.zeros((sun_room.shape[0], points.shape[0]))
        for k in np.flatnonzero(edn_lux > 0):
            s = sun_room[k]
            cos = normals @ s
            facing = cos > 0
            if not facing.any():
                continue
            tau = np.zeros(points.shape[0])
            for window, (surface, plane, u_lo, u_hi, z_lo, z_hi) in self.windows:
                axis = 0 if surface in (0, 1) else 1
                if abs(s[axis]) < 1e-12:
                    continue
                t = (plane - points[:, axis]) / s[axis]
                u = points[:, 1 - axis] + t * s[1 - axis]
                z = points[:, 2] + t * s[2]
                through = (t > 1e-9) & (u >= u_lo) & (u <= u_hi) & (z >= z_lo) & (z <= z_hi)
                tau = np.where(through & (tau == 0), window.transmittance, tau)
            out[k] = np.where(facing, edn_lux[k] * tau * cos, 0.0)
        return out

    def render(self, params: PerezSkyParameters) -> RenderedHours:
        """Render the hours described by Perez sky parameters (sun below horizon -> no beam).

        Parameters
        ----------
        params : PerezSkyParameters
            N hours (from :func:`~ndfield.model.inputs.sky_perez1993.sky_parameters_perez1993`).

        Returns
        -------
        RenderedHours
        """
        n = len(params)
        sun = sun_disc_perez1993(params)
        sun_room = self.room.to_room(sun.direction)
        edn = sun.direct_normal_lux
        p = self.patches
        # outside irradiance of the patches: direct sun (sub-sampled) + sky through windows
        sub_pts = p.samples.reshape(-1, 3)
        sub_normals = np.repeat(p.normal, p.samples.shape[1], axis=0)
        e_sun_patch = self._sun_irradiance(sub_pts, sub_normals, sun_room, edn)
        e_sun_patch = e_sun_patch.reshape(n, len(p.face), -1).mean(axis=2)
        lookup_lum = sky_luminance_perez1993(params, self._lookup_dirs)  # (n, L)
        e_sky_patch = lookup_lum.astype(np.float32) @ self._sky_weights.T  # (n, P)
        exitance = (e_sun_patch + e_sky_patch) @ self._solve_matrix.T  # (n, P)
        indirect = exitance - p.reflectance[None] * e_sun_patch  # sharp sun added per ray
        lum = (indirect.astype(np.float32) @ self._smooth_to_pixel) / np.float32(np.pi)
        # sharp direct sun on the surfaces, ray by ray
        e_sun_ray = self._sun_irradiance(
            self._ray_point[self._opaque], self._ray_normal[self._opaque], sun_room, edn
        )
        direct = (self._ray_rho[self._opaque][None] * e_sun_ray / np.pi).astype(np.float32)
        sunpatch = self._scatter(direct, self._opaque_pixel)
        lum += sunpatch
        if self._through.size:
            outside = sky_luminance_perez1993(params, self._ray_world[self._through])
            outside *= self._ray_tau[self._through][None]
            lum += self._scatter(outside.astype(np.float32), self._through_pixel)
        lum_px = lum.reshape(n, self.height, self.width)
        sun_px = sunpatch.reshape(n, self.height, self.width)
        self._add_sun_discs(lum_px, sun_px, sun, sun_room)
        return RenderedHours(
            lum_cdm2=np.maximum(lum_px, 0).astype(np.float32),
            sunpatch_cdm2=np.maximum(sun_px, 0).astype(np.float32),
            window_fraction=self.window_fraction.astype(np.float32),
            window_transmittance=self.window_transmittance,
        )

    def _scatter(self, values: NDArray[np.float32], pixel: NDArray[np.int64]) -> NDArray:
        """Average per-ray values (n, R') into pixels (n, H*W) given each ray's pixel."""
        rays_per_pixel = self._ray_shape[1] * self._ray_shape[3]
        out = np.zeros((values.shape[0], self.height * self.width), dtype=np.float32)
        for k in range(values.shape[0]):
            out[k] = np.bincount(pixel, weights=values[k], minlength=out.shape[1])
        return out / np.float32(rays_per_pixel)

    def _add_sun_discs(self, lum: NDArray, sunpatch: NDArray, sun, sun_room: NDArray) -> None:
        """Add each visible sun disc, splatted as the crude model's sun patches splat it.

        The disc's directions that leave through glazing unobstructed carry its
        transmitted direct-normal illuminance into the pixels they fall in
        (:meth:`SunPatchRenderer.sun_disc_many`), so a disc straddling a pixel or
        a window edge is shared by area, as a camera's pixels would share it.
        """
        del sun_room  # the disc renderer derives the room directions itself
        if self._disc_renderer is None:
            self._disc_renderer = SunPatchRenderer(
                self.room, self.camera, self.width, self.height, supersample=1
            )
        disc = self._disc_renderer.sun_disc_many(
            sun.altitude_deg, sun.azimuth_deg, sun.direct_normal_lux
        )
        lum += disc
        sunpatch += disc
