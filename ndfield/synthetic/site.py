"""Physically based luminance panoramas of a crude room: the truth for tests and demos.

For every hour, the panorama seen from the camera position inside a room with
windows, furniture and outside obstructions (the ``[room] boxes``) is rendered
from

* **direct sun** through the windows: sharp, per ray, ``E_dn · τ · cos θ · ρ / π``,
  with the shadows of the boxes inside and outside;
* **the sky and the ground** seen through the windows, from the Perez
  all-weather model (:mod:`ndfield.model.inputs.sky_perez1993`) evaluated in each
  ray's direction, times the glazing transmittance; outside obstructions seen
  through a window have the diffuse luminance ``ρ E / π`` of the sky and
  ground their faces see (:func:`~ndfield.model.inputs.radiosity.obstruction_irradiance_weights`
  over the sky map), plus their sunlit part;
* **the sun disc** seen through a window, its transmitted direct-normal
  illuminance shared by area among the pixels the disc covers (flux conserving,
  splatted as :meth:`ndfield.model.inputs.sunpatch.SunPatchRenderer.sun_disc_many` does);
* **diffuse interreflection** by the stage's radiosity
  (:mod:`ndfield.model.inputs.radiosity`) on a patch grid of the six room
  surfaces and the furniture's faces: exitance ``M = (I − ρF)⁻¹ ρ E`` with
  ``E`` the direct sun and sky irradiance of each patch.  The sky irradiance
  comes from a 64-row equirectangular lookup map of the continuous Perez sky
  (2.8° cells); the inverse is computed once per room, so a year of hours is a
  few matrix products.

The physics lives in the stage; this module only chooses the continuous sky
(the crude-model render, :mod:`ndfield.model.inputs.crude_render`, uses sky
patches instead).  What it leaves out, on purpose (it is a *crude* truth,
checked against ``rtrace -ab 4`` in ``benchmarks/synth_vs_radiance.py``):
specular reflection, angle-dependent glazing transmittance, and light
reflected back into the room from outside surfaces other than the ground and
the obstructions (whose sunlit faces reflect into the room,
:func:`~ndfield.model.inputs.radiosity.sunlit_obstructions`; the ground's
shadows are traced, :func:`~ndfield.model.inputs.radiosity.shaded_ground`).

All geometry uses the room coordinates of :mod:`ndfield.model.inputs.room`; the
panoramas use the project's convention (:mod:`ndfield.units`).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import NDArray

from ndfield.geometry import equirect_directions, equirect_pixel_index, equirect_solid_angles
from ndfield.model.inputs.radiosity import (
    SURFACES,
    check_camera,
    form_factors,
    interior_boxes,
    make_patches,
    obstruction_irradiance_weights,
    obstruction_reflectance,
    obstruction_targets,
    patch_sun_lux,
    radiosity_operator,
    shaded_ground,
    shaded_ground_cdm2,
    sunlit_obstructions,
    view_rays,
    view_sun_cdm2,
    window_transfer,
)
from ndfield.model.inputs.room import RoomModel
from ndfield.model.inputs.sky_perez1993 import (
    PerezSkyParameters,
    sky_luminance_perez1993,
    sun_disc_perez1993,
)
from ndfield.model.inputs.sunpatch import SunPatchRenderer

__all__ = ["RoomRenderer", "RenderedHours", "SURFACES"]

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


class RoomRenderer:
    """Renders hourly panoramas of one room from one camera position.

    Parameters
    ----------
    room : RoomModel
        The room; boxes inside it are furniture, boxes outside obstructions
        (a box may not cross a wall).
    camera_m : (x, y, z)
        Camera position in room coordinates [m], strictly inside the room and
        outside every box.
    width : int
        Panorama width [px] (height = width / 2).
    supersample : int
        Rays per pixel along each axis (``supersample²`` rays, equal solid angle).
    patch_m : float
        Radiosity patch size [m].

    Raises
    ------
    ValueError
        For a camera outside the room or inside a box, a box crossing a wall,
        or a bad width.
    """

    def __init__(
        self,
        room: RoomModel,
        camera_m: tuple[float, float, float],
        width: int = 128,
        supersample: int = 3,
        patch_m: float = 0.5,
    ) -> None:
        camera = np.asarray(camera_m, dtype=np.float64)
        check_camera(room, camera, width)
        self.room = room
        self.camera = camera
        self.width, self.height = width, width // 2
        self._disc_renderer: SunPatchRenderer | None = None
        self.patches = make_patches(room, patch_m)
        self._solve_matrix = radiosity_operator(self.patches, form_factors(room, self.patches))
        self._transfer = window_transfer(room, self.patches)
        self._targets = obstruction_targets(np.array(interior_boxes(room)[1], dtype=np.int64))
        self._sky_weights = self._transfer.binned(
            lambda d: equirect_pixel_index(d, 2 * _LOOKUP_HEIGHT),
            2 * _LOOKUP_HEIGHT * _LOOKUP_HEIGHT,
            {key: k for k, key in enumerate(self._targets)},
        ).astype(np.float32)
        self._lookup_dirs = equirect_directions(2 * _LOOKUP_HEIGHT).reshape(-1, 3)
        self._target_weights = obstruction_irradiance_weights(
            room,
            self._targets,
            self._lookup_dirs,
            equirect_solid_angles(2 * _LOOKUP_HEIGHT).ravel(),
        )
        self._prepare_rays(supersample)
        self._sunlit = sunlit_obstructions(room, self._transfer)
        self._ground = shaded_ground(room, self._transfer, self.rays)

    def _prepare_rays(self, supersample: int) -> None:
        rays = view_rays(self.room, self.patches, self.camera, self.width, supersample)
        self.rays = rays
        h, w = self.height, self.width
        self.window_fraction = rays.pixel_mean(rays.through.astype(np.float64))
        with np.errstate(invalid="ignore"):
            tau = rays.pixel_mean(rays.tau) / np.maximum(self.window_fraction, 1e-12)
        self.window_transmittance = np.where(self.window_fraction > 0, tau, 0.0).astype(np.float32)
        self._opaque = np.flatnonzero(~rays.through)
        self._sky_rays = np.flatnonzero(rays.sky)
        self._obst_rays = np.flatnonzero(rays.obstruction >= 0)
        smooth = rays.interpolation_matrix(len(self.patches)).T.toarray()
        self._smooth_to_pixel = smooth.astype(np.float32).reshape(len(self.patches), h * w)

    # ------------------------------------------------------------------ per hour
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
        p, rays = self.patches, self.rays
        # outside irradiance of the patches: direct sun (sub-sampled) + sky through windows
        e_sun_patch = patch_sun_lux(self.room, p, sun_room, edn)
        lookup_lum = sky_luminance_perez1993(params, self._lookup_dirs)  # (n, L)
        face_lum = self._obstruction_lum(lookup_lum, params)
        outside = np.concatenate([lookup_lum, face_lum], axis=1)
        e_sky_patch = outside.astype(np.float32) @ self._sky_weights.T  # (n, P)
        # sunlight reflected in by sunlit obstructions; the ground's shadows taken off
        e_sky_patch += self._sunlit.patch_lux(self.room, sun_room, edn)
        shadow_cdm2 = self._ground.correction_cdm2(self.room, params, sun_room)  # (n, G)
        e_sky_patch += shadow_cdm2 @ self._ground.patch_weights.T
        exitance = (e_sun_patch + e_sky_patch) @ self._solve_matrix.T  # (n, P)
        indirect = exitance - p.reflectance[None] * e_sun_patch  # sharp sun added per ray
        lum = (indirect.astype(np.float32) @ self._smooth_to_pixel) / np.float32(np.pi)
        # sharp direct sun on the surfaces, ray by ray
        sunpatch = view_sun_cdm2(self.room, rays, sun_room, edn)
        if self._obst_rays.size:
            lum += rays.scatter(self._obstruction_diffuse(face_lum), self._obst_rays)
        lum += sunpatch
        lum += (self._ground.pixel_weights @ shadow_cdm2.T).T.astype(np.float32)
        if self._sky_rays.size:
            seen = sky_luminance_perez1993(params, rays.world[self._sky_rays])
            seen *= rays.tau[self._sky_rays][None]
            lum += rays.scatter(seen.astype(np.float32), self._sky_rays)
        lum_px = lum.reshape(n, self.height, self.width)
        sun_px = sunpatch.reshape(n, self.height, self.width)
        self._add_sun_discs(lum_px, sun_px, sun)
        return RenderedHours(
            lum_cdm2=np.maximum(lum_px, 0).astype(np.float32),
            sunpatch_cdm2=np.maximum(sun_px, 0).astype(np.float32),
            window_fraction=self.window_fraction.astype(np.float32),
            window_transmittance=self.window_transmittance,
        )

    def _obstruction_lum(
        self, lookup_lum: NDArray[np.float64], params: PerezSkyParameters
    ) -> NDArray[np.float64]:
        """Diffuse luminance (n, T) of every obstruction face [cd/m²], from the sky map."""
        rho = obstruction_reflectance(self.room, self._targets)
        lum = (lookup_lum @ self._target_weights) * rho[None] / np.pi
        ground = self._target_weights[self._lookup_dirs[:, 2] < 0].sum(axis=0)
        return lum + shaded_ground_cdm2(self.room, self._targets, params, ground)

    def _obstruction_diffuse(self, face_lum: NDArray[np.float64]) -> NDArray[np.float32]:
        """Diffuse luminance (n, R') of the obstruction rays, times the glazing [cd/m²]."""
        rays, idx = self.rays, self._obst_rays
        column = {key: k for k, key in enumerate(self._targets)}
        which = [column[(int(b), int(f))] for b, f in zip(
            rays.obstruction[idx], rays.obstruction_face[idx], strict=True
        )]  # fmt: skip
        return (face_lum[:, which] * rays.tau[idx][None]).astype(np.float32)

    def _add_sun_discs(self, lum: NDArray, sunpatch: NDArray, sun) -> None:
        """Add each visible sun disc, splatted as the crude model's sun patches splat it.

        The disc's directions that leave through glazing unobstructed carry its
        transmitted direct-normal illuminance into the pixels they fall in
        (:meth:`SunPatchRenderer.sun_disc_many`), so a disc straddling a pixel or
        a window edge is shared by area, as a camera's pixels would share it.
        """
        if self._disc_renderer is None:
            self._disc_renderer = SunPatchRenderer(
                self.room, self.camera, self.width, self.height, supersample=1
            )
        disc = self._disc_renderer.sun_disc_many(
            sun.altitude_deg, sun.azimuth_deg, sun.direct_normal_lux
        )
        lum += disc
        sunpatch += disc
