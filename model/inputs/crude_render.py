"""The crude model's render of any hour with all the light, as a daylight-coefficient operator.

For one room and camera position, everything the room does to the light from
outside is linear in that light (Tregenza & Waters 1983), so it is computed
once: the panorama of an hour is ::

    L(pixels) = D_sky · s(hour) + sun term(hour)            [cd/m²]

* ``s`` is the **sky vector** of the hour (:meth:`SkyPatches.luminance
  <ndfield.model.inputs.sky_patches.SkyPatches.luminance>`): the mean Perez
  luminance of each Reinhart MF:n sky patch and the ground luminance;
* ``D_sky`` (H·W × K+1) holds the room: sky and ground light entering the
  windows onto the patches of the room's surfaces and furniture
  (:func:`~ndfield.model.inputs.radiosity.window_transfer`), all their
  interreflections (:func:`~ndfield.model.inputs.radiosity.radiosity_operator`),
  read at each pixel's rays, plus the ground and the outside obstructions seen
  straight through the windows (an obstruction face's diffuse luminance
  ``ρ E / π`` is linear in ``s``: ``E = Σ_k s_k ∫_k max(ω · n, 0) dΩ`` over the
  sky patches plus ``π (1 − n_z) / 2 · s_ground``, for the face's normal ``n``);
* the **sun term** uses the exact sun direction of each hour, never a patch:
  the sharp sunlit surfaces seen by the camera and their interreflection (the
  direct-sun illuminance of every patch, ray traced per hour through the
  windows with the boxes' shadows, times the precomputed ``(I − ρF)⁻¹ ρ − ρ``),
  the sunlight that sunlit obstructions outside (a building across the street)
  reflect in through the windows, with all its interreflections
  (:func:`~ndfield.model.inputs.radiosity.sunlit_obstructions`), and the sun
  disc seen through the glazing; the ground seen through the windows loses
  the beam's share of its luminance where it lies in a shadow
  (:func:`~ndfield.model.inputs.radiosity.shaded_ground`);
* the sky seen straight through a window is, by default
  (``window_view="perez"``), the continuous Perez sky in each ray's direction
  times the glazing transmittance (sharp, as the captures show it);
  ``window_view="patches"`` puts it into ``D_sky`` as the patch luminance
  instead (a pure daylight-coefficient render).

Use (the API the per-hour inputs build on)::

    crude = CrudeRender.for_room(room, camera_m, width=128)   # once: the operator
    lum_cdm2 = crude.render(hours)     # (N, H, W) float32 [cd/m²], hours: HourConditions
                                       # or PerezSkyParameters

:meth:`CrudeRender.render_direct` renders the same hours without the operator
(per-hour radiosity solves, the sky looked up ray by ray), the check that the
precomputed operator is exact.  :func:`fit_glazing_transmittance` fits the
window's visible transmittance (and optionally a reflectance scale) to
calibrated captures through the operator.

The panorama follows :mod:`ndfield.units` (column ``u`` at azimuth
``(u + 0.5) / W · 360°`` east of north, row ``v`` at elevation
``90° − (v + 0.5) / H · 180°``); each pixel is the mean of ``supersample²``
rays of equal solid angle.

Public objects
--------------
:class:`CrudeRender`, :class:`GlazingFit`, :func:`fit_glazing_transmittance`.

References
----------
Tregenza, P. R., & Waters, I. M. (1983). Daylight coefficients. *Lighting
Research and Technology*, 15(2), 65-71. https://doi.org/10.1177/096032718301500201
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import sparse

from ndfield.model.inputs.conditions import HourConditions
from ndfield.model.inputs.hours import conditions_sky
from ndfield.model.inputs.radiosity import (
    check_camera,
    form_factors,
    ground_view_weight_sr,
    interior_boxes,
    make_patches,
    obstruction_irradiance_weights,
    obstruction_reflectance,
    obstruction_targets,
    patch_sun_lux,
    shaded_ground,
    shaded_ground_cdm2,
    sunlit_obstructions,
    view_rays,
    view_sun_cdm2,
    window_transfer,
)
from ndfield.model.inputs.room import RoomModel
from ndfield.model.inputs.sky_patches import SkyPatches, sky_patches_reinhart
from ndfield.model.inputs.sky_perez1993 import (
    PerezSkyParameters,
    sky_luminance_perez1993,
    sun_disc_perez1993,
)
from ndfield.model.inputs.sunpatch import SunPatchRenderer

__all__ = ["COMPONENTS", "CrudeRender", "GlazingFit", "fit_glazing_transmittance"]

#: The paths of light :meth:`CrudeRender.components` splits a render into.
COMPONENTS = ("diffuse", "sun_bounce", "sun_direct", "sun_disc")

WindowView = Literal["perez", "patches"]


class CrudeRender:
    """The crude room's full render of any hours from one camera, through a precomputed operator.

    Parameters
    ----------
    room : RoomModel
        The crude room (boxes inside are furniture, outside obstructions).
    camera_m : (x, y, z)
        Camera position, room coordinates [m], inside the room and no box.
    width : int
        Panorama width [px]; height = width / 2.
    mf : int
        Reinhart sky subdivision (1 = Tregenza's 145 patches).
    supersample : int
        Rays per pixel along each axis.
    patch_m : float
        Radiosity patch size [m].
    window_view : {"perez", "patches"}
        The sky seen straight through a window: the continuous Perez sky per
        ray (default) or the sky patches' luminance (inside ``D_sky``).
    sky_samples : int
        Directions per sky-patch side for the patch means.

    Attributes
    ----------
    d_sky : (H·W, K+1) float32, the daylight-coefficient matrix [cd/m² per cd/m²]
    build_s : float, seconds spent building the operator

    Raises
    ------
    ValueError
        For a camera outside the room or in a box, a box crossing a wall, an
        odd width or an unknown ``window_view``.
    """

    def __init__(
        self,
        room: RoomModel,
        camera_m: ArrayLike,
        width: int = 128,
        *,
        mf: int = 1,
        supersample: int = 2,
        patch_m: float = 0.5,
        window_view: WindowView = "perez",
        sky_samples: int = 4,
    ) -> None:
        start = time.perf_counter()
        camera = np.asarray(camera_m, dtype=np.float64).reshape(3)
        check_camera(room, camera, width)
        if window_view not in ("perez", "patches"):
            raise ValueError(f"window_view must be 'perez' or 'patches', got {window_view!r}")
        self.room, self.camera = room, camera
        self.width, self.height = width, width // 2
        self.window_view = window_view
        self.sky: SkyPatches = sky_patches_reinhart(mf)
        self.sky_samples = sky_samples
        self.patches = make_patches(room, patch_m)
        self.form = form_factors(room, self.patches)
        rho = self.patches.reflectance
        self._solve = np.linalg.solve(np.eye(len(rho)) - rho[:, None] * self.form, np.diag(rho))
        self.transfer = window_transfer(room, self.patches)
        self._sunlit = sunlit_obstructions(room, self.transfer)
        self.rays = view_rays(room, self.patches, camera, width, supersample)
        self._targets = obstruction_targets(np.array(interior_boxes(room)[1], dtype=np.int64))
        self._target_column = {key: k for k, key in enumerate(self._targets)}
        self._outside = self._outside_map()
        self._view = self.rays.interpolation_matrix(len(self.patches))  # (H·W, P) sparse
        self._ground = shaded_ground(room, self.transfer, self.rays)
        # sunlight's interreflection: the exitance less the direct reflection (added per ray)
        self._sun_bounce = (self._solve - np.diag(rho)).astype(np.float32)
        self.d_sky = self._daylight_coefficients()
        self._window_rays = np.flatnonzero(self.rays.sky & (self.rays.world[:, 2] >= 0.0))
        self._disc = SunPatchRenderer(room, camera, self.width, self.height, supersample=1)
        self.build_s = time.perf_counter() - start

    @classmethod
    def for_room(
        cls, room: RoomModel, camera_m: ArrayLike, width: int = 128, **options
    ) -> CrudeRender:
        """Build the operator of a room and camera (options as the constructor's)."""
        return cls(room, camera_m, width, **options)

    # -------------------------------------------------------------- the operator
    def _outside_map(self) -> NDArray[np.float64]:
        """(K+1+T, K+1): sky vector -> luminance of the sky, ground and obstruction faces."""
        k = self.sky.count
        out = np.zeros((k + 1 + len(self._targets), k + 1))
        out[: k + 1, : k + 1] = np.eye(k + 1)
        if self._targets:
            dirs = self.sky.sample_directions(self.sky_samples)  # (K, S, 3)
            omega = np.repeat(self.sky.solid_angle_sr / dirs.shape[1], dirs.shape[1])
            weights = (
                obstruction_irradiance_weights(self.room, self._targets, dirs.reshape(-1, 3), omega)
                .reshape(k, dirs.shape[1], -1)
                .sum(axis=1)
            )  # (K, T)
            rho = obstruction_reflectance(self.room, self._targets) / np.pi
            out[k + 1 :, :k] = rho[:, None] * weights.T
            out[k + 1 :, k] = rho * ground_view_weight_sr(self.room, self._targets)
        return out

    def _columns(
        self, directions: NDArray[np.float64], obstruction: NDArray, face: NDArray
    ) -> NDArray[np.int64]:
        """Column of the outside luminance each ray meets: sky patch, ground or obstruction face."""
        column = self.sky.index_of(directions)
        for (box, side), extra in self._target_column.items():
            hit = (obstruction == box) & (face == side)
            column = np.where(hit, self.sky.columns + extra, column)
        return column

    def _daylight_coefficients(self) -> NDArray[np.float32]:
        binned = self.transfer.binned(self.sky.index_of, self.sky.columns, self._target_column)
        e_per_s = binned @ self._outside  # (P, K+1) irradiance per unit sky vector
        d_sky = self._view @ (self._solve @ e_per_s) / np.pi  # (H·W, K+1)
        # the response to each obstruction face alone, for the shaded-ground correction
        faces = binned[:, self.sky.columns :]
        self._d_faces = (self._view @ (self._solve @ faces) / np.pi).astype(np.float32)
        rays = self.rays
        seen = np.flatnonzero(rays.through)
        if self.window_view == "perez":
            seen = seen[(rays.obstruction[seen] >= 0) | (rays.world[seen, 2] < 0.0)]
        target = self._columns(
            rays.world[seen], rays.obstruction[seen], rays.obstruction_face[seen]
        )
        h, s, w, _ = rays.shape
        view = sparse.csr_matrix(
            (rays.tau[seen] / (s * s), (rays.pixel[seen], target)),
            shape=(h * w, self._outside.shape[0]),
        )
        self._d_faces += (view[:, self.sky.columns :]).toarray().astype(np.float32)
        return (d_sky + view @ self._outside).astype(np.float32)

    # ------------------------------------------------------------------- per hour
    def sky_parameters(self, hours: HourConditions | PerezSkyParameters) -> PerezSkyParameters:
        """Perez parameters of the hours (conditions use the room's ground reflectance)."""
        if isinstance(hours, PerezSkyParameters):
            return hours
        return conditions_sky(hours, self.room.ground_reflectance)

    def sky_vector(self, params: PerezSkyParameters) -> NDArray[np.float64]:
        """The sky vector of each hour (N, K+1) [cd/m²] (:meth:`SkyPatches.luminance`)."""
        return self.sky.luminance(params, self.sky_samples)

    def render(
        self, hours: HourConditions | PerezSkyParameters, chunk_hours: int = 256
    ) -> NDArray[np.float32]:
        """The crude render of N hours, (N, H, W) float32 [cd/m²].

        Parameters
        ----------
        hours : HourConditions or PerezSkyParameters
            The hours (night hours give zeros).
        chunk_hours : int
            Hours rendered together (memory: about chunk × H·W × 16 bytes).
        """
        params = self.sky_parameters(hours)
        out = np.zeros((len(params), self.height, self.width), dtype=np.float32)
        for start, pieces in self._chunks(params, chunk_hours):
            lum = np.maximum(sum(pieces.values()), 0.0)
            out[start : start + len(lum)] = lum.reshape(-1, self.height, self.width)
        return out

    def components(
        self,
        hours: HourConditions | PerezSkyParameters,
        chunk_hours: int = 256,
        *,
        sun_disc: bool = True,
    ) -> dict[str, NDArray[np.float32]]:
        """The render of N hours split by the light's path, each (N, H, W) float32 [cd/m²].

        Keys (:data:`COMPONENTS`): ``"diffuse"`` (sky and ground light, seen
        through the windows or interreflected), ``"sun_bounce"`` (sunlight
        after a reflection: interreflected inside, or reflected in by sunlit
        obstructions outside), ``"sun_direct"`` (surfaces the camera sees
        lit by the sun: the sharp sun patches), ``"sun_disc"`` (the disc seen
        through the glazing).  They sum to :meth:`render` (before its clip at 0).
        ``sun_disc=False`` leaves the disc at zero without tracing it (for a
        caller that adds its own).
        """
        params = self.sky_parameters(hours)
        out = {
            key: np.zeros((len(params), self.height, self.width), dtype=np.float32)
            for key in COMPONENTS
        }
        for start, pieces in self._chunks(params, chunk_hours, sun_disc):
            for key, value in pieces.items():
                out[key][start : start + len(value)] = value.reshape(-1, self.height, self.width)
        return out

    def _chunks(self, params: PerezSkyParameters, chunk_hours: int, sun_disc: bool = True):
        """(first hour, {component: (n, H·W) [cd/m²]}) for consecutive chunks of hours."""
        for start in range(0, len(params), chunk_hours):
            part = params.select(slice(start, start + chunk_hours))
            sky = self.sky_vector(part).astype(np.float32)
            diffuse = sky @ self.d_sky.T  # (n, H·W)
            diffuse += self._window_sky(part)
            if self._targets:
                diffuse += self._shaded_ground(part).astype(np.float32) @ self._d_faces.T
            e_shadow, seen_shadow = self._ground_shadows(part)
            diffuse += self._reflected_pixels(e_shadow) + seen_shadow
            sun = self._sun_parts(part, self._sun_bounce_pixels, sun_disc)
            yield start, {"diffuse": diffuse, **sun}

    def _ground_shadows(
        self, params: PerezSkyParameters
    ) -> tuple[NDArray[np.float64], NDArray[np.float32]]:
        """The shadows on the ground seen through the windows, as corrections.

        Returns the patches' irradiance (n, P) [lux] and the pixels' luminance
        (n, H·W) [cd/m²] seen straight through a window to take off.
        """
        sun_room = self.room.to_room(params.sun_direction)
        lum = self._ground.correction_cdm2(self.room, params, sun_room)  # (n, G)
        e_patch = lum @ self._ground.patch_weights.T
        seen = (self._ground.pixel_weights @ lum.T).T.astype(np.float32)
        return e_patch, seen

    def _reflected_pixels(self, e_outside: NDArray[np.float64]) -> NDArray[np.float32]:
        """Pixels (n, H·W) [cd/m²] of the room's response to irradiance (n, P) [lux] from
        outside, all reflections included."""
        exitance = (e_outside @ self._solve.T).astype(np.float32)
        return (self._view @ exitance.T).T.astype(np.float32) / np.float32(np.pi)

    def _sun_bounce_pixels(
        self, e_sun: NDArray[np.float64], e_reflected: NDArray[np.float64]
    ) -> NDArray[np.float32]:
        """Sunlight after a reflection (n, H·W) [cd/m²].

        ``e_sun`` is the patches' direct-sun illuminance (its first reflection
        is traced per ray, so only the interreflection is added here) and
        ``e_reflected`` the illuminance they get from sunlit obstructions
        outside (n, P) [lux], all its reflections included.
        """
        lit = np.flatnonzero(e_sun.any(axis=0))
        exitance = np.zeros((e_sun.shape[0], len(self.patches)), dtype=np.float32)
        if lit.size:
            exitance += e_sun[:, lit].astype(np.float32) @ self._sun_bounce[:, lit].T  # (n, P)
        out = (self._view @ exitance.T).T.astype(np.float32) / np.float32(np.pi)
        if e_reflected.any():
            out += self._reflected_pixels(e_reflected)
        return out

    def _sun_parts(
        self, params: PerezSkyParameters, bounce: Callable, sun_disc: bool = True
    ) -> dict[str, NDArray]:
        """Everything the direct sun adds, by path, each (n, H·W) [cd/m²], exact direction.

        ``bounce(e_sun, e_reflected)`` turns the patches' direct-sun
        illuminance and the illuminance from sunlit obstructions (n, P) [lux]
        into the pixels' reflected sunlight (the operator's, or a per-hour solve).
        """
        sun = sun_disc_perez1993(params)
        sun_room = self.room.to_room(sun.direction)
        edn = sun.direct_normal_lux
        e_sun = patch_sun_lux(self.room, self.patches, sun_room, edn)
        e_reflected = self._sunlit.patch_lux(self.room, sun_room, edn)
        parts = {"sun_bounce": bounce(e_sun, e_reflected)}
        zero = np.zeros_like(parts["sun_bounce"])
        if not np.any(edn > 0):
            return {**parts, "sun_direct": zero, "sun_disc": zero}
        parts["sun_direct"] = view_sun_cdm2(self.room, self.rays, sun_room, edn)
        parts["sun_disc"] = zero
        if sun_disc:
            disc = self._disc.sun_disc_many(sun.altitude_deg, sun.azimuth_deg, edn)
            parts["sun_disc"] = disc.reshape(len(params), -1)
        return parts

    def _shaded_ground(self, params: PerezSkyParameters) -> NDArray[np.float64]:
        """Correction (n, T) [cd/m²] of the obstruction faces that look away from the sun."""
        ground = ground_view_weight_sr(self.room, self._targets)
        return shaded_ground_cdm2(self.room, self._targets, params, ground)

    def _window_sky(self, params: PerezSkyParameters) -> NDArray[np.float32]:
        """The continuous sky seen straight through the windows, (n, H·W) [cd/m²]."""
        idx = self._window_rays
        if self.window_view != "perez" or idx.size == 0:
            return np.zeros((len(params), self.height * self.width), dtype=np.float32)
        seen = sky_luminance_perez1993(params, self.rays.world[idx]) * self.rays.tau[idx][None]
        return self.rays.scatter(seen.astype(np.float32), idx)

    # ----------------------------------------------------------------- the check
    def render_direct(self, hours: HourConditions | PerezSkyParameters) -> NDArray[np.float64]:
        """The same render without the operator, (N, H, W) float64 [cd/m²] (slow: a check).

        Per hour: the outside luminance is looked up for every (patch, window)
        pair's direction, the patches' irradiance summed, the radiosity system
        ``(I − ρF) M = ρ E`` solved, and the exitance read ray by ray; the
        ground, obstructions and sky seen through the windows are looked up
        per ray.  The sun term is the same code as :meth:`render`'s.
        """
        params = self.sky_parameters(hours)
        sky = self.sky_vector(params)  # (n, K+1)
        outside = sky @ self._outside.T  # (n, K+1+T): sky, ground, obstruction faces
        if self._targets:
            outside[:, self.sky.columns :] += self._shaded_ground(params)
        tr = self.transfer
        column = self._columns(tr.direction, tr.obstruction, tr.obstruction_face)
        n, count = len(params), len(self.patches)
        e_sky = np.stack(
            [
                np.bincount(tr.patch, tr.weight * outside[t, column], minlength=count)
                for t in range(n)
            ]
        )
        e_shadow, seen_shadow = self._ground_shadows(params)
        e_sky += e_shadow
        rho = self.patches.reflectance
        system = np.eye(count) - rho[:, None] * self.form

        def bounce(e_sun: NDArray[np.float64], e_reflected: NDArray[np.float64]) -> NDArray:
            exitance = np.linalg.solve(system, (rho[None] * (e_sky + e_sun + e_reflected)).T).T
            return self._read(exitance - rho[None] * e_sun)  # the sharp sun is added per ray

        sun = sum(self._sun_parts(params, bounce).values())
        lum = sun + self._read_view(params, sky, outside) + seen_shadow
        return np.maximum(lum, 0.0).reshape(n, self.height, self.width)

    def _read(self, exitance: NDArray[np.float64]) -> NDArray[np.float64]:
        """Exitance (n, P) read bilinearly by every surface ray, pixel means (n, H·W) [cd/m²]."""
        rays = self.rays
        surface = np.flatnonzero(~rays.through)
        idx, wts = rays.interp_index[surface], rays.interp_weight[surface]
        per_ray = np.einsum("nrk,rk->nr", exitance[:, idx], wts) / np.pi
        return self._mean(per_ray, surface)

    def _read_view(
        self, params: PerezSkyParameters, sky: NDArray, outside: NDArray
    ) -> NDArray[np.float64]:
        rays = self.rays
        seen = np.flatnonzero(rays.through)
        column = self._columns(
            rays.world[seen], rays.obstruction[seen], rays.obstruction_face[seen]
        )
        lum = outside[:, column]
        if self.window_view == "perez":
            up = (rays.obstruction[seen] < 0) & (rays.world[seen, 2] >= 0.0)
            lum[:, up] = sky_luminance_perez1993(params, rays.world[seen[up]])
        return self._mean(lum * rays.tau[seen][None], seen)

    def _mean(self, per_ray: NDArray[np.float64], rays_idx: NDArray[np.int64]) -> NDArray:
        h, s, w, _ = self.rays.shape
        out = np.zeros((per_ray.shape[0], h * w))
        for t in range(per_ray.shape[0]):
            out[t] = np.bincount(self.rays.pixel[rays_idx], per_ray[t], minlength=h * w)
        return out / (s * s)


# -- fitting the glazing to captures -----------------------------------------------------


@dataclasses.dataclass(frozen=True)
class GlazingFit:
    """What :func:`fit_glazing_transmittance` found.

    Attributes
    ----------
    transmittance_scale : float
        Factor on the crude model's glazing transmittance (fitted τ = scale × given τ).
    reflectance_scale : float
        Factor on the room's interreflected light (1 when not fitted).
    rms_log10 : float
        Root-mean-square log10 residual after the fit, over the pixels used.
    pixels : int
        (hour, pixel) samples used.
    """

    transmittance_scale: float
    reflectance_scale: float
    rms_log10: float
    pixels: int

    def transmittance(self, given: float) -> float:
        """The fitted visible transmittance of a window whose crude value is ``given``."""
        return float(self.transmittance_scale * given)


def fit_glazing_transmittance(
    crude: CrudeRender,
    hours: HourConditions | PerezSkyParameters,
    captured_cdm2: ArrayLike,
    *,
    pixels: Literal["window", "room", "all"] = "window",
    fit_reflectance: bool = False,
    min_lum_cdm2: float = 1.0,
) -> GlazingFit:
    """Fit the glazing's visible transmittance to calibrated captures by least squares in log10.

    The crude render is linear in the transmittance ``τ`` of the (one-pane,
    angle-independent) glazing: everything seen straight through a window
    scales with ``τ`` and everything lit from outside too (one pass through the
    glass).  With a reflectance scale ``r`` fitted as well, the room's
    surfaces are modelled as ``τ · r`` times their crude luminance (light that
    entered through the glass and was reflected).  The fit minimises
    ``Σ (log10 L_captured − log10(scale · L_crude))²`` over the chosen pixels,
    whose optimum is closed-form: the mean log ratio.

    Parameters
    ----------
    crude : CrudeRender
        The crude model's operator (with its guessed transmittance).
    hours : HourConditions or PerezSkyParameters
        The N captured hours.
    captured_cdm2 : array_like, shape (N, H, W)
        Calibrated luminance panoramas of those hours [cd/m²].
    pixels : {"window", "room", "all"}
        Which pixels carry the fit: those seen wholly through a window (the sky
        and ground; the sun disc's pixels excluded), those wholly on the room's
        surfaces, or both.  ``fit_reflectance`` needs ``"all"``.
    fit_reflectance : bool
        Fit a reflectance scale from the room pixels as well.
    min_lum_cdm2 : float
        Pixels darker than this in the capture or the render are left out [cd/m²].

    Returns
    -------
    GlazingFit

    Raises
    ------
    ValueError
        On a shape mismatch, or when no pixel is usable (naming why).
    """
    captured = np.asarray(captured_cdm2, dtype=np.float64)
    params = crude.sky_parameters(hours)
    shape = (len(params), crude.height, crude.width)
    if captured.shape != shape:
        raise ValueError(f"captured panoramas have shape {captured.shape}, expected {shape}")
    if fit_reflectance and pixels != "all":
        raise ValueError("fit_reflectance needs pixels='all' (window and room pixels)")
    rendered = crude.render(params).astype(np.float64)
    fraction = crude.rays.pixel_mean(crude.rays.sky.astype(np.float64))
    no_sun = (
        crude._disc.sun_disc_many(
            params.sun_altitude_deg,
            params.sun_azimuth_deg,
            sun_disc_perez1993(params).direct_normal_lux,
        )
        <= 0
    )
    window = (fraction >= 1.0 - 1e-9)[None] & no_sun
    room = (crude.rays.pixel_mean((~crude.rays.through).astype(np.float64)) >= 1.0 - 1e-9)[None]
    room = np.broadcast_to(room, shape)
    masks = {"window": window, "room": room, "all": window | room}
    if pixels not in masks:
        raise ValueError(f"pixels must be 'window', 'room' or 'all', got {pixels!r}")
    ok = masks[pixels] & (captured >= min_lum_cdm2) & (rendered >= min_lum_cdm2)
    ok &= np.isfinite(captured)
    if not ok.any():
        raise ValueError(
            f"no {pixels} pixel is brighter than {min_lum_cdm2:g} cd/m2 in both the captures "
            "and the crude render (a room without windows, night hours, or the wrong camera?)"
        )
    ratio = np.log10(captured) - np.log10(np.maximum(rendered, 1e-30))
    tau_log = float(ratio[ok & window].mean()) if (ok & window).any() else float(ratio[ok].mean())
    refl_log = 0.0
    if fit_reflectance and (ok & room).any():
        refl_log = float(ratio[ok & room].mean()) - tau_log
    model = np.where(room, tau_log + refl_log, tau_log)
    rms = float(np.sqrt(np.mean((ratio - model)[ok] ** 2)))
    return GlazingFit(10.0**tau_log, 10.0**refl_log, rms, int(ok.sum()))
