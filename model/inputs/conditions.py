"""The sun and weather of a list of hours: what every later step is computed from."""

from __future__ import annotations

import dataclasses
from datetime import datetime

import numpy as np
from numpy.typing import NDArray

__all__ = ["HourConditions"]


@dataclasses.dataclass
class HourConditions:
    """Sun and weather of N hours.

    Attributes
    ----------
    times : list of datetime
        tz-aware times of the hours.
    altitude_deg, azimuth_deg : ndarray (N,)
        Sun altitude [deg] and azimuth [deg east of north].
    dni_wm2, dhi_wm2 : ndarray (N,)
        Direct-normal and diffuse-horizontal irradiance [W/m²].
    window_sky_lux, window_sun_lux : ndarray (N,), optional
        Illuminance the windows pass into the room [lux] from the sky and
        ground, and from the sun (area- and transmittance-weighted over the
        windows; see :meth:`ndfield.model.inputs.hour_inputs.ModelInputs.annotate`).  Physics
        gives the room's overall brightness this way, so the network need not
        learn it from DNI, DHI and the sun position.
    """

    times: list[datetime]
    altitude_deg: NDArray[np.float64]
    azimuth_deg: NDArray[np.float64]
    dni_wm2: NDArray[np.float64]
    dhi_wm2: NDArray[np.float64]
    window_sky_lux: NDArray[np.float64] | None = None
    window_sun_lux: NDArray[np.float64] | None = None

    def __post_init__(self) -> None:
        n = len(self.times)
        names = ["altitude_deg", "azimuth_deg", "dni_wm2", "dhi_wm2"]
        names += [k for k in ("window_sky_lux", "window_sun_lux") if getattr(self, k) is not None]
        for name in names:
            value = np.asarray(getattr(self, name), dtype=np.float64)
            if value.shape != (n,):
                raise ValueError(f"{name} has shape {value.shape}, expected ({n},)")
            if not np.all(np.isfinite(value)):
                raise ValueError(f"{name} has NaN or infinite values")
            setattr(self, name, value)

    def __len__(self) -> int:
        return len(self.times)

    @property
    def has_window_features(self) -> bool:
        return self.window_sky_lux is not None and self.window_sun_lux is not None

    def subset(self, index: NDArray[np.int64]) -> HourConditions:
        def pick(values: NDArray[np.float64] | None) -> NDArray[np.float64] | None:
            return None if values is None else values[index]

        return HourConditions(
            [self.times[i] for i in index],
            self.altitude_deg[index],
            self.azimuth_deg[index],
            self.dni_wm2[index],
            self.dhi_wm2[index],
            pick(self.window_sky_lux),
            pick(self.window_sun_lux),
        )
