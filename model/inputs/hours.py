"""The daylight hours of a site: times, sun positions, irradiance and Perez skies.

This joins the site file, its weather file, the sun positions and the Perez
sky parameters into one record per daylight hour - the conditions every other
model-stage step (sky maps, sun patches, the synthetic site, training,
prediction) is computed for.

A daylight hour is a weather record whose mid-hour time (EPW and TMY records
are hour-ending; see :mod:`ndfield.model.inputs.weather`) has the unrefracted sun
above ``min_altitude_deg`` (default 0°).  Hours with zero irradiance are kept:
their sky is dark, not missing.  :func:`sky_hour` gives one hour's sky as a
panorama with its provenance header (``ndfield sky``).
"""

from __future__ import annotations

import dataclasses
from datetime import date, datetime

import numpy as np
from numpy.typing import NDArray

from ndfield.model.inputs.conditions import HourConditions
from ndfield.model.inputs.site import Site
from ndfield.model.inputs.sky_perez1993 import (
    PerezSkyParameters,
    sky_maps_perez1993,
    sky_parameters_perez1993,
    sun_disc_perez1993,
)
from ndfield.model.inputs.sun import SunPosition
from ndfield.model.inputs.weather import WeatherData

__all__ = ["SiteHours", "SkyHour", "site_daylight_hours", "conditions_sky", "sky_hour"]


@dataclasses.dataclass
class SiteHours:
    """Daylight hours of a site.

    Attributes
    ----------
    conditions : HourConditions
        Times, sun altitude/azimuth [deg], DNI and DHI [W/m²].
    sky : PerezSkyParameters
        Perez parameters of the same hours (ground from the site's reflectance).
    record : ndarray (N,) int
        Index of each hour's record in the weather file.
    """

    conditions: HourConditions
    sky: PerezSkyParameters
    record: NDArray[np.int64]

    def __len__(self) -> int:
        return len(self.conditions)

    def subset(self, index: NDArray[np.int64]) -> SiteHours:
        return SiteHours(self.conditions.subset(index), self.sky.select(index), self.record[index])


def conditions_sky(conditions: HourConditions, ground_reflectance: float) -> PerezSkyParameters:
    """Perez sky parameters for hours given by their conditions."""
    doy = np.array([t.timetuple().tm_yday for t in conditions.times])
    return sky_parameters_perez1993(
        conditions.dni_wm2,
        conditions.dhi_wm2,
        conditions.altitude_deg,
        conditions.azimuth_deg,
        doy,
        ground_reflectance=ground_reflectance,
    )


def site_daylight_hours(
    site: Site,
    weather: WeatherData | None = None,
    *,
    start: date | None = None,
    end: date | None = None,
    min_altitude_deg: float = 0.0,
) -> SiteHours:
    """Every daylight hour of the site's weather file (optionally within a date range).

    Parameters
    ----------
    site : Site
        The site (position, zone, ground reflectance, weather file).
    weather : WeatherData, optional
        Already-read weather; default reads the site's file.
    start, end : date, optional
        First and last day (inclusive) in the weather file's calendar.
    min_altitude_deg : float
        Keep hours whose mid-hour sun is above this altitude [deg].
    """
    data = weather if weather is not None else site.weather()
    keep = np.ones(len(data), dtype=bool)
    if start is not None or end is not None:
        days = np.array([t.date() for t in data.times])
        if start is not None:
            keep &= days >= start
        if end is not None:
            keep &= days <= end
    index = np.flatnonzero(keep)
    times = [data.times[i] for i in index]
    sun = site.sun_position(times)
    up = sun.altitude_deg > min_altitude_deg
    index = index[up]
    conditions = HourConditions(
        times=[data.times[i] for i in index],
        altitude_deg=sun.altitude_deg[up],
        azimuth_deg=sun.azimuth_deg[up],
        dni_wm2=np.maximum(data.dni_wm2[index], 0.0),
        dhi_wm2=np.maximum(data.dhi_wm2[index], 0.0),
    )
    sky = conditions_sky(conditions, site.ground_reflectance)
    return SiteHours(conditions, sky, index)


@dataclasses.dataclass(frozen=True)
class SkyHour:
    """One hour's Perez sky at a site, as a panorama.

    Attributes
    ----------
    lum_cdm2 : ndarray (H, W)
        Equirectangular sky (and ground) luminance [cd/m²], north at the centre column.
    params : PerezSkyParameters
        The hour's Perez parameters (one hour).
    sun : SunPosition
        The sun's position (one hour).
    sun_lum_cdm2 : float
        Luminance of the sun disc [cd/m²].
    ground_reflectance : float
        The site's ground reflectance [-].
    normalisation : str
        The Perez normalisation used (:func:`sky_parameters_perez1993`).
    sun_in_map : bool
        Whether the sun disc is painted into the map.
    """

    lum_cdm2: NDArray[np.float32]
    params: PerezSkyParameters
    sun: SunPosition
    sun_lum_cdm2: float
    ground_reflectance: float
    normalisation: str
    sun_in_map: bool

    def header(self, dni_wm2: float, dhi_wm2: float, source: str) -> dict[str, str]:
        """Image header entries saying what the map holds and where its inputs came from."""
        params, position = self.params, self.sun
        return {
            "NDFIELD_PROJECTION": "equirect",
            "NDFIELD_SKY_MODEL": "perez1993",
            "NDFIELD_SKY_NORMALISATION": self.normalisation,
            "NDFIELD_DNI_WM2": f"{dni_wm2:g}",
            "NDFIELD_DHI_WM2": f"{dhi_wm2:g}",
            "NDFIELD_WEATHER": source.replace(" ", "_"),
            "NDFIELD_SUN_ALTITUDE_DEG": f"{position.altitude_deg[0]:.4f}",
            "NDFIELD_SUN_AZIMUTH_DEG": f"{position.azimuth_deg[0]:.4f}",
            "NDFIELD_SUN_LUMINANCE_CDM2": f"{self.sun_lum_cdm2:.6g}",
            "NDFIELD_SUN_IN_MAP": "disc" if self.sun_in_map else "none",
            "NDFIELD_SKY_EPSILON": f"{params.epsilon[0]:.4f}",
            "NDFIELD_SKY_DELTA": f"{params.delta[0]:.4f}",
            "NDFIELD_DIFFUSE_HORIZONTAL_LUX": f"{params.diffuse_horizontal_lux[0]:.6g}",
            "NDFIELD_GLOBAL_HORIZONTAL_LUX": f"{params.global_horizontal_lux[0]:.6g}",
            "NDFIELD_GROUND_REFLECTANCE": f"{self.ground_reflectance:g}",
        }


def sky_hour(
    site: Site,
    time: datetime,
    dni_wm2: float,
    dhi_wm2: float,
    size_px: tuple[int, int],
    *,
    normalisation: str = "exact",
    sun_in_map: bool = True,
) -> SkyHour:
    """The Perez sky of one hour at a site as a ``(width, height)`` panorama.

    ``normalisation`` as :func:`sky_parameters_perez1993`; ``sun_in_map`` paints
    the sun disc into the map (else the analytic sky only).
    """
    sun = site.sun_position([time])
    params = sky_parameters_perez1993(
        [dni_wm2],
        [dhi_wm2],
        sun.altitude_deg,
        sun.azimuth_deg,
        sun.day_of_year,
        ground_reflectance=site.ground_reflectance,
        normalisation=normalisation,
    )
    disc = sun_disc_perez1993(params, sun_altitude_deg=sun.altitude_deg)
    width, height = size_px
    mode = "disc" if sun_in_map else "analytic"
    lum = sky_maps_perez1993(params, width, height, sun=mode)[0]
    return SkyHour(
        lum,
        params,
        sun,
        float(disc.lum_cdm2[0]),
        site.ground_reflectance,
        normalisation,
        sun_in_map,
    )
