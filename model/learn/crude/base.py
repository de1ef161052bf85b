"""The crude render as the base a log-ratio network corrects (``TrainOptions(target="log_ratio")``).

With the ``log_ratio`` target the network learns ``log10(L_captured / L_crude)``
per pixel and hour, and prediction returns ``L_crude × 10^(network)``: the
crude model's full render of the hour (:class:`~ndfield.model.inputs.crude_render.CrudeRender`,
all the light, interreflections included) carries the physics, the network only
what the crude model gets wrong (glazing, reflectances, furniture).

* The sun disc seen through the glazing is left out of the base: it comes from
  physics and is added on top of every prediction, as with the absolute target.
* Both luminances are clipped at :data:`BASE_FLOOR_CDM2` (1 cd/m²) before the
  ratio is taken: darker pixels are black to any glare or daylight metric, and
  an unlit crude pixel must not turn a small error into a huge ratio.
* The ratio is mapped linearly to network units over ±:data:`RATIO_SPAN_DECADES`
  decades (:class:`LogRatioTarget`).

With ``path_gains`` the crude render's light paths are re-weighted by gains
fitted to the captures (:mod:`ndfield.model.learn.crude.path_gains`) and no network
is trained; ``path_gains_net`` trains the log-ratio network on that render.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ndfield.model.inputs.conditions import HourConditions
from ndfield.model.inputs.crude_render import CrudeRender
from ndfield.model.inputs.room import RoomModel
from ndfield.model.learn.crude.path_gains import PathGains

__all__ = ["BASE_FLOOR_CDM2", "RATIO_SPAN_DECADES", "LogRatioTarget", "CrudeBase", "TARGETS"]

#: Training targets of ``TrainOptions.target``: the network's absolute log luminance, its
#: log ratio to the crude render, the crude render's fitted path gains alone, or a network
#: on the log ratio to the path-gains render.
TARGETS = ("absolute", "log_ratio", "path_gains", "path_gains_net")
#: Floor of both luminances before their ratio is taken [cd/m²].
BASE_FLOOR_CDM2 = 1.0
#: The network's output spans log10 ratios of ± this many decades.
RATIO_SPAN_DECADES = 3.0


@dataclasses.dataclass(frozen=True)
class LogRatioTarget:
    """``log10(L / L_crude)`` in network units: ``0.5 + r / (2 span)``, clipped to [0, 1].

    >>> t = LogRatioTarget()
    >>> t.forward([100.0], [10.0]).tolist(), t.apply([0.5], [40.0]).tolist()
    ([0.6666666865348816], [40.0])
    """

    floor_cdm2: float = BASE_FLOOR_CDM2
    span_decades: float = RATIO_SPAN_DECADES

    def forward(self, lum_cdm2: ArrayLike, base_cdm2: ArrayLike) -> NDArray[np.float32]:
        """Captured and base luminance [cd/m²] -> network units in [0, 1]."""
        top = np.maximum(np.asarray(lum_cdm2, dtype=np.float64), self.floor_cdm2)
        bottom = np.maximum(np.asarray(base_cdm2, dtype=np.float64), self.floor_cdm2)
        ratio = np.log10(top / bottom)
        return np.clip(0.5 + ratio / (2 * self.span_decades), 0.0, 1.0).astype(np.float32)

    def apply(self, units: ArrayLike, base_cdm2: ArrayLike) -> NDArray[np.float32]:
        """Network units and base luminance [cd/m²] -> predicted luminance [cd/m²]."""
        y = np.clip(np.asarray(units, dtype=np.float64), 0.0, 1.0)
        ratio = (y - 0.5) * 2 * self.span_decades
        base = np.maximum(np.asarray(base_cdm2, dtype=np.float64), self.floor_cdm2)
        return (base * np.power(10.0, ratio)).astype(np.float32)


class CrudeBase:
    """The crude render of any hours without the sun disc, (N, H, W) float32 [cd/m²].

    Parameters
    ----------
    room : RoomModel
        The crude room model.
    camera_m : (x, y, z)
        Camera position, room coordinates [m].
    width : int
        Panorama width [px]; height = width / 2.
    gains : PathGains, optional
        Path gains fitted to the captures (:mod:`ndfield.model.learn.crude.path_gains`):
        the base is then the crude render with its paths re-weighted.
    supersample : int
        Rays per pixel side: 2 renders pixel means, 1 samples pixel centres
        (how the captures sample the scene, :mod:`~ndfield.model.learn.crude.room_fit`).
    """

    def __init__(
        self,
        room: RoomModel,
        camera_m: ArrayLike,
        width: int,
        gains: PathGains | None = None,
        supersample: int = 2,
    ) -> None:
        camera = tuple(float(c) for c in np.asarray(camera_m, dtype=np.float64).reshape(3))
        self.render = _operator(room, camera, width, supersample)
        self.gains = gains

    def __call__(self, conditions: HourConditions) -> NDArray[np.float32]:
        parts = self.render.components(conditions, sun_disc=False)
        if self.gains is not None:
            return self.gains.apply(parts)
        return np.maximum(sum(parts.values()), 0.0).astype(np.float32)


@functools.lru_cache(maxsize=4)
def _operator(
    room: RoomModel, camera_m: tuple[float, float, float], width: int, supersample: int
) -> CrudeRender:
    """The daylight-coefficient operator of a room and camera, built once per process."""
    return CrudeRender.for_room(room, camera_m, width, supersample=supersample)
