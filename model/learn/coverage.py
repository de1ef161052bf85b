"""How far an hour lies from the conditions the training captures covered.

Every predicted hour gets a distance to its nearest training hour in the
space of (sun altitude, sun azimuth, DNI, DHI), each scaled to [0, 1] over its
fixed physical range, and an extrapolation flag.  The flag is raised when the
distance exceeds ``factor`` times the typical spacing of the training hours
themselves (the 95th percentile of each training hour's distance to its
nearest other training hour), or when the hour's sun lies outside the
altitude/azimuth range the training sun paths covered.  A month of captures
around an equinox covers much of the year's sun positions; a December month
does not, and the flag says so hour by hour.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import NDArray

from ndfield.model.inputs.conditions import HourConditions
from ndfield.model.learn.dataset import normalised_conditions
from ndfield.model.learn.preprocess import FeatureRanges

__all__ = ["TrainingCoverage"]


@dataclasses.dataclass
class TrainingCoverage:
    """The training hours' conditions, normalised, and the flagging rule."""

    points: NDArray[np.float32]  # (N, 4 or 6) scaled al, az, dni, dhi (+ window features)
    spacing: float
    factor: float = 2.0
    altitude_range_deg: tuple[float, float] = (0.0, 90.0)
    azimuth_range_deg: tuple[float, float] = (0.0, 360.0)

    @classmethod
    def from_conditions(
        cls, conditions: HourConditions, ranges: FeatureRanges, factor: float = 2.0
    ) -> TrainingCoverage:
        points = normalised_conditions(conditions, ranges)
        if len(points) < 2:
            spacing = 0.05
        else:
            nearest = _nearest_distance(points, points, exclude_self=True)
            spacing = float(max(np.percentile(nearest, 95), 1e-3))
        return cls(
            points=points,
            spacing=spacing,
            factor=factor,
            altitude_range_deg=(
                float(conditions.altitude_deg.min()),
                float(conditions.altitude_deg.max()),
            ),
            azimuth_range_deg=(
                float(conditions.azimuth_deg.min()),
                float(conditions.azimuth_deg.max()),
            ),
        )

    def assess(
        self, conditions: HourConditions, ranges: FeatureRanges
    ) -> tuple[NDArray[np.float32], NDArray[np.bool_]]:
        """Distance to the nearest training hour and the extrapolation flag per hour."""
        query = normalised_conditions(conditions, ranges)
        distance = _nearest_distance(query, self.points)
        sun_outside = (
            (conditions.altitude_deg < self.altitude_range_deg[0] - 1.0)
            | (conditions.altitude_deg > self.altitude_range_deg[1] + 1.0)
            | (conditions.azimuth_deg < self.azimuth_range_deg[0] - 1.0)
            | (conditions.azimuth_deg > self.azimuth_range_deg[1] + 1.0)
        )
        flag = (distance > self.factor * self.spacing) | sun_outside
        return distance.astype(np.float32), flag

    def to_dict(self) -> dict[str, object]:
        return {
            "points": self.points.tolist(),
            "spacing": self.spacing,
            "factor": self.factor,
            "altitude_range_deg": list(self.altitude_range_deg),
            "azimuth_range_deg": list(self.azimuth_range_deg),
        }

    @classmethod
    def from_dict(cls, data: dict[str, object]) -> TrainingCoverage:
        return cls(
            points=np.asarray(data["points"], dtype=np.float32),
            spacing=float(data["spacing"]),
            factor=float(data["factor"]),
            altitude_range_deg=tuple(data["altitude_range_deg"]),
            azimuth_range_deg=tuple(data["azimuth_range_deg"]),
        )


def _nearest_distance(
    query: NDArray[np.float32], points: NDArray[np.float32], exclude_self: bool = False
) -> NDArray[np.float64]:
    """Euclidean distance from each query row to its nearest point (chunked)."""
    out = np.empty(len(query))
    for start in range(0, len(query), 2048):
        block = query[start : start + 2048].astype(np.float64)
        d2 = ((block[:, None, :] - points[None, :, :].astype(np.float64)) ** 2).sum(axis=2)
        if exclude_self:
            idx = np.arange(start, start + len(block))
            d2[np.arange(len(block)), idx] = np.inf
        out[start : start + len(block)] = np.sqrt(d2.min(axis=1))
    return out
