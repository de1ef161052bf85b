"""The daylight hours of a site: times, sun positions, irradiance and Perez skies.

This joins the site file, its weather file, the sun positions and the Perez
sky parameters into one record per daylight hour - the conditions every other
model-stage step (sky maps, sun patches, the synthetic site, training,
prediction) is computed for.

A daylight hour is a weather record whose mid-hour time (EPW and TMY records
are hour-ending; see :mod:`ndfield.model.inputs.weather`) has the unrefracted sun
above ``min_altitude_deg`` (default 0°).  Hours with zero irradiance are kept:
their sky is dark, not missing.
"""

from __future__ import annotations

import dataclasses
from datetime import date

import numpy as np
from numpy.typing import NDArray

from ndfield.model.inputs.conditions import HourConditions
from ndfield.model.inputs.site import Site
from ndfield.model.inputs.sky_perez1993 import PerezSkyParameters, sky_parameters_perez1993
from ndfield.model.inputs.weather import WeatherData

__all__ = ["SiteHours", "site_daylight_hours", "conditions_sky"]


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
