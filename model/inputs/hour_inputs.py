"""The physical inputs of the network for any hour: Perez sky maps and crude-model sun patches.

Both are computed, never learned (Liu 2019 feeds them to the network; here
they also decide which pixels the network needs to model at all):

* the sky map of an hour is the Perez all-weather sky and ground
  (:mod:`ndfield.model.inputs.sky_perez1993`), without the sun;
* the sun patch is the direct-sun-only panorama of the crude room model
  (:mod:`ndfield.model.inputs.sunpatch`): the sunlit surfaces, without the disc;
* the sun disc seen straight through a window (:meth:`ModelInputs.sun_disc`)
  is pure geometry and weather: a 0.5° source a million times brighter than
  the room, in one or two pixels, that no month of captures teaches a network
  to place.  It is added to the prediction and never learned;
* pixels that see the sky or the ground straight through a window (the whole
  pixel, no frame, no box in the way) are the sky map times the glazing's
  transmittance: :func:`window_view` finds them once per room and camera.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import NDArray

from ndfield.geometry import equirect_directions, equirect_directions_at, equirect_solid_angles
from ndfield.model.inputs.conditions import HourConditions
from ndfield.model.inputs.hours import conditions_sky
from ndfield.model.inputs.room import RoomModel
from ndfield.model.inputs.sky_perez1993 import sky_luminance_perez1993, sky_maps_perez1993
from ndfield.model.inputs.sun_edges import SunEdges, sun_edges
from ndfield.model.inputs.sunpatch import SunPatchRenderer, direct_sun_reaches_room
from ndfield.units import panorama_azimuth_deg, panorama_elevation_deg

__all__ = ["ModelInputs", "WindowView", "window_view"]


@dataclasses.dataclass
class WindowView:
    """Per pixel: the share of rays that leave through a window unobstructed.

    Attributes
    ----------
    fraction : (H, W) float32, 0..1
    transmittance : (H, W) float32, the glazing's visible transmittance there
    """

    fraction: NDArray[np.float32]
    transmittance: NDArray[np.float32]

    def full_pixels(self, threshold: float = 0.999) -> NDArray[np.bool_]:
        """Pixels seen entirely through glazing (no frame edge, no obstruction)."""
        return self.fraction >= threshold


def window_view(
    room: RoomModel,
    camera_m: tuple[float, float, float],
    width: int,
    height: int,
    supersample: int = 4,
) -> WindowView:
    """Which pixels look straight out through a window, from the crude model.

    A ray counts when it leaves the room box through a window rectangle and no
    box (furniture inside, an obstruction outside) intersects it.
    """
    camera = np.asarray(camera_m, dtype=np.float64)
    s = supersample
    sub = (np.arange(s) + 0.5) / s
    x_px = (np.arange(width)[:, None] + sub[None]).ravel()
    y_px = (np.arange(height)[:, None] + sub[None]).ravel()
    world = equirect_directions_at(x_px[None, :], y_px[:, None], width).reshape(-1, 3)
    d = room.to_room(world)
    size = room.size_m
    with np.errstate(divide="ignore", invalid="ignore"):
        bound = np.where(d > 0, size, 0.0)
        t_axis = np.where(d != 0, (bound - camera) / d, np.inf)
    t_exit = t_axis.min(axis=1)
    exit_point = camera + t_exit[:, None] * d
    tau = np.zeros(len(d))
    for window in room.windows:
        surface, plane, u_lo, u_hi, z_lo, z_hi = room.window_rectangle(window)
        axis = 0 if surface in (0, 1) else 1
        on_plane = np.abs(exit_point[:, axis] - plane) < 1e-9
        u = exit_point[:, 1 - axis]
        z = exit_point[:, 2]
        inside = on_plane & (u >= u_lo) & (u <= u_hi) & (z >= z_lo) & (z <= z_hi)
        tau = np.where(inside & (tau == 0), window.transmittance_at(d[:, axis]), tau)
    through = tau > 0
    for box in room.boxes:
        with np.errstate(divide="ignore", invalid="ignore"):
            t1 = (box.lo_m - camera) / d
            t2 = (box.hi_m - camera) / d
        near = np.nanmax(np.minimum(t1, t2), axis=1)
        far = np.nanmin(np.maximum(t1, t2), axis=1)
        through &= ~((far >= np.maximum(near, 0.0)) & (far > 0))
    frac = through.reshape(height, s, width, s).mean(axis=(1, 3))
    tau_px = np.where(through, tau, 0.0).reshape(height, s, width, s).sum(axis=(1, 3))
    count = through.reshape(height, s, width, s).sum(axis=(1, 3))
    transmittance = np.where(count > 0, tau_px / np.maximum(count, 1), 0.0)
    return WindowView(frac.astype(np.float32), transmittance.astype(np.float32))


class ModelInputs:
    """Sky maps and sun patches of any hours for one room, camera and resolution.

    Parameters
    ----------
    room : RoomModel
        The crude room model.
    camera_m : (x, y, z)
        Camera position in room coordinates [m].
    width : int
        Panorama width [px]; height = width / 2.
    ground_reflectance : float
        Reflectance of the outside ground for the sky maps' lower half [-].
    supersample : int
        Rays per pixel per axis for the sun patches and the crude render (2: pixel
        means, as ndfield's flux-conserving panoramas; 1: pixel centres).
    """

    def __init__(
        self,
        room: RoomModel,
        camera_m: tuple[float, float, float],
        width: int,
        ground_reflectance: float = 0.2,
        supersample: int = 2,
    ) -> None:
        self.width, self.height = width, width // 2
        self.ground_reflectance = ground_reflectance
        self.camera_m = tuple(float(v) for v in camera_m)
        self.supersample = supersample
        self.sunpatch_renderer = SunPatchRenderer(
            room, camera_m, self.width, self.height, supersample
        )
        self.window = window_view(room, camera_m, self.width, self.height)
        self.room = room
        self._window_normals, self._window_weights = _window_planes(room)

    def with_room(self, room: RoomModel, supersample: int | None = None) -> ModelInputs:
        """The same camera, width and ground for another crude room (e.g. one fitted),
        sampled as before or with ``supersample`` rays per pixel side."""
        ground = self.ground_reflectance
        rays = self.supersample if supersample is None else supersample
        return ModelInputs(room, self.camera_m, self.width, ground, rays)

    def __call__(
        self, conditions: HourConditions
    ) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        """(skymap, sunpatch), each (N, H, W) [cd/m²], for the hours; neither holds the sun disc."""
        sky = conditions_sky(conditions, self.ground_reflectance)
        skymap = sky_maps_perez1993(sky, self.width, self.height, sun="analytic")
        edn = np.where(sky.sun_visible, sky.direct_normal_lux, 0.0)
        sunpatch = self.sunpatch_renderer.render_many(
            conditions.altitude_deg, conditions.azimuth_deg, edn, disc=False
        )
        return skymap, sunpatch

    def sun_disc(self, conditions: HourConditions) -> NDArray[np.float32]:
        """The sun disc seen through the windows, (N, H, W) [cd/m²].

        Zero except in the pixels of a disc the camera sees through glazing;
        their luminance carries the transmitted direct-normal illuminance
        (Perez 1990 efficacy) of the visible part of the disc.
        """
        sky = conditions_sky(conditions, self.ground_reflectance)
        edn = np.where(sky.sun_visible, sky.direct_normal_lux, 0.0)
        return self.sunpatch_renderer.sun_disc_many(
            conditions.altitude_deg, conditions.azimuth_deg, edn
        )

    def sun_edges(self, conditions: HourConditions) -> SunEdges:
        """How far inside the windows' edges the camera sees each hour's sun
        (:mod:`~ndfield.model.inputs.sun_edges`)."""
        return sun_edges(self.room, self.camera_m, conditions.altitude_deg, conditions.azimuth_deg)

    def annotate(self, conditions: HourConditions) -> HourConditions:
        """The same hours with the illuminance their windows pass [lux].

        ``window_sky_lux`` is the sky and ground illuminance on the outside of
        each window's plane, ``window_sun_lux`` the direct-sun illuminance on
        it (zero when the beam cannot enter), both weighted by each window's
        area and transmittance.
        """
        if not self.room.windows:
            zeros = np.zeros(len(conditions))
            return dataclasses.replace(conditions, window_sky_lux=zeros, window_sun_lux=zeros)
        sky = conditions_sky(conditions, self.ground_reflectance)
        dirs, omega = _coarse_sphere()
        lum = sky_luminance_perez1993(sky, dirs)  # (N, M) sky and ground, no sun
        cos = np.maximum(dirs @ self._window_normals.T, 0.0)  # (M, K)
        e_sky = (lum * omega[None]) @ cos  # (N, K) [lux] on each window plane
        sun = sky.sun_direction
        edn = np.where(sky.sun_visible, sky.direct_normal_lux, 0.0)
        enters = direct_sun_reaches_room(self.room, conditions.altitude_deg, conditions.azimuth_deg)
        e_sun = edn[:, None] * np.maximum(sun @ self._window_normals.T, 0.0) * enters[:, None]
        return dataclasses.replace(
            conditions,
            window_sky_lux=e_sky @ self._window_weights,
            window_sun_lux=e_sun @ self._window_weights,
        )

    @staticmethod
    def pixel_directions(width: int) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Azimuth and elevation of pixel centres [deg] (project convention)."""
        return panorama_azimuth_deg(width), panorama_elevation_deg(width // 2)


def _window_planes(room: RoomModel) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Outward world normals (K, 3) of the windows and their weights τ·A / ΣA."""
    outward = {
        "left": (-1.0, 0.0, 0.0),
        "right": (1.0, 0.0, 0.0),
        "back": (0.0, -1.0, 0.0),
        "front": (0.0, 1.0, 0.0),
    }
    normals = np.array([room.to_world(outward[w.wall]) for w in room.windows]).reshape(-1, 3)
    areas = np.array([w.width_m * w.height_m for w in room.windows])
    taus = np.array([w.transmittance for w in room.windows])
    return normals, taus * areas / max(areas.sum(), 1e-12)


def _coarse_sphere(width: int = 64) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Pixel-centre directions (M, 3) and exact solid angles (M,) of a coarse panorama."""
    return equirect_directions(width).reshape(-1, 3), equirect_solid_angles(width).ravel()
