"""Sky subdivisions for daylight coefficients: Tregenza 145 and Reinhart MF:n patches, plus ground.

The sky hemisphere is cut into bands of equal altitude height and each band
into patches of equal azimuth width (Tregenza 1987; Reinhart & Herkel 2000):
MF:1 is Tregenza's 145 patches (7 bands of 12° with 30, 30, 24, 24, 18, 12 and
6 patches and a polar cap of radius 6°); MF:n splits every Tregenza band into n
bands of ``90 / (7n + 0.5)`` degrees, each with n times as many patches, and
keeps one polar cap of half a band's height: ``144 n² + 1`` sky patches.  One
more column, the last, is the **ground** (every direction below the
horizon), with the uniform luminance of the Perez model's ground
(:attr:`~ndfield.model.inputs.sky_perez1993.PerezSkyParameters.ground_lum_cdm2`).

Numbering (ours, not necessarily Radiance's ``reinhart.cal`` order): band by
band from the horizon up; within a band, patch 0 is centred on north and the
numbers grow eastward (the azimuth convention of :mod:`ndfield.units`); the
cap is the last sky patch.  Directions are world unit vectors (X east, Y
north, Z up).

The luminance of a patch for an hour (:meth:`SkyPatches.luminance`) is the
mean of the Perez sky (without the sun disc) over the patch: the average of
``samples × samples`` directions of equal solid angle (uniform in azimuth and
in sin(altitude)) inside it, so that ``Σ_k L_k Ω_k`` is the sky's flux to the
quadrature's accuracy.

Public objects
--------------
:class:`SkyPatches`, :func:`sky_patches_reinhart`.

References
----------
Tregenza, P. R. (1987). Subdivision of the sky hemisphere for luminance
measurements. *Lighting Research & Technology*, 19(1), 13-14.
https://doi.org/10.1177/096032718701900103
Reinhart, C. F., & Herkel, S. (2000). The simulation of annual daylight
illuminance distributions. *Energy and Buildings*, 32(2), 167-187.
https://doi.org/10.1016/S0378-7788(00)00042-6
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ndfield.model.inputs.sky_perez1993 import PerezSkyParameters, sky_luminance_perez1993

__all__ = ["SkyPatches", "sky_patches_reinhart"]

#: Patches per Tregenza band, from the horizon up (the cap excluded).
TREGENZA_COUNTS: tuple[int, ...] = (30, 30, 24, 24, 18, 12, 6)


@dataclasses.dataclass(frozen=True)
class SkyPatches:
    """A subdivision of the sky into K patches, plus one ground column.

    Attributes
    ----------
    mf : int
        Reinhart's subdivision factor (1 = Tregenza).
    band_lo_deg, band_hi_deg : (B,) altitude limits of each band [deg]
    band_count : (B,) patches in each band
    band_first : (B,) index of each band's first patch
    """

    mf: int
    band_lo_deg: NDArray[np.float64]
    band_hi_deg: NDArray[np.float64]
    band_count: NDArray[np.int64]
    band_first: NDArray[np.int64]

    @property
    def count(self) -> int:
        """K, the number of sky patches (the ground is column K)."""
        return int(self.band_count.sum())

    @property
    def columns(self) -> int:
        """K + 1: the sky patches and the ground."""
        return self.count + 1

    def _band_of_patch(self) -> NDArray[np.int64]:
        return np.repeat(np.arange(self.band_count.size), self.band_count)

    def _azimuth_limits_deg(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        band = self._band_of_patch()
        j = np.arange(self.count) - self.band_first[band]
        width = 360.0 / self.band_count[band]
        return (j - 0.5) * width, (j + 0.5) * width

    @property
    def solid_angle_sr(self) -> NDArray[np.float64]:
        """Solid angle of each sky patch (K,) [sr]; they sum to 2π."""
        band = self._band_of_patch()
        lo = np.radians(self.band_lo_deg[band])
        hi = np.radians(self.band_hi_deg[band])
        return 2.0 * np.pi / self.band_count[band] * (np.sin(hi) - np.sin(lo))

    @property
    def horizontal_weight_sr(self) -> NDArray[np.float64]:
        """``∫ sin(altitude) dΩ`` over each sky patch (K,) [sr]: its illuminance on a
        horizontal plane per cd/m² of uniform patch luminance; they sum to π."""
        band = self._band_of_patch()
        lo = np.radians(self.band_lo_deg[band])
        hi = np.radians(self.band_hi_deg[band])
        return np.pi / self.band_count[band] * (np.sin(hi) ** 2 - np.sin(lo) ** 2)

    def centre_directions(self) -> NDArray[np.float64]:
        """World unit vectors (K, 3) toward the patch centres (the cap: the zenith)."""
        band = self._band_of_patch()
        alt = np.radians(0.5 * (self.band_lo_deg[band] + self.band_hi_deg[band]))
        alt = np.where(self.band_count[band] == 1, np.pi / 2, alt)
        az_lo, az_hi = self._azimuth_limits_deg()
        az = np.radians(0.5 * (az_lo + az_hi))
        return np.stack([np.cos(alt) * np.sin(az), np.cos(alt) * np.cos(az), np.sin(alt)], -1)

    def index_of(self, directions: ArrayLike) -> NDArray[np.int64]:
        """Column of world directions (..., 3): the sky patch, or K (the ground) below 0°.

        >>> int(sky_patches_reinhart(1).index_of([0.0, 1.0, 0.01]))  # north, at the horizon
        0
        >>> int(sky_patches_reinhart(1).index_of([0.0, 0.0, 1.0]))  # the zenith: the cap
        144
        """
        d = np.asarray(directions, dtype=np.float64)
        alt = np.degrees(np.arcsin(np.clip(d[..., 2], -1.0, 1.0)))
        az = np.degrees(np.arctan2(d[..., 0], d[..., 1])) % 360.0
        band = np.searchsorted(self.band_hi_deg, alt, side="right")
        band = np.clip(band, 0, self.band_count.size - 1)
        n = self.band_count[band]
        j = np.floor(az / 360.0 * n + 0.5).astype(np.int64) % n
        return np.where(d[..., 2] < 0.0, self.count, self.band_first[band] + j)

    def sample_directions(self, samples: int) -> NDArray[np.float64]:
        """Equal-solid-angle directions (K, samples², 3) inside each sky patch."""
        if samples < 1:
            raise ValueError(f"samples per patch side must be >= 1, got {samples}")
        band = self._band_of_patch()
        sub = (np.arange(samples) + 0.5) / samples
        lo = np.sin(np.radians(self.band_lo_deg[band]))[:, None]
        hi = np.sin(np.radians(self.band_hi_deg[band]))[:, None]
        sin_alt = lo + (hi - lo) * sub[None]  # (K, s)
        az_lo, az_hi = self._azimuth_limits_deg()
        az = np.radians(az_lo[:, None] + (az_hi - az_lo)[:, None] * sub[None])  # (K, s)
        sa = np.repeat(sin_alt, samples, axis=1)
        ca = np.sqrt(np.clip(1.0 - sa**2, 0.0, 1.0))
        zz = np.tile(az, (1, samples))
        return np.stack([ca * np.sin(zz), ca * np.cos(zz), sa], axis=-1)

    def luminance(
        self, params: PerezSkyParameters, samples: int = 4, chunk_hours: int = 512
    ) -> NDArray[np.float64]:
        """The sky vector of each hour: (N, K + 1) [cd/m²].

        Columns 0..K-1 hold the mean Perez luminance of each sky patch (the sun
        disc excluded), column K the ground luminance.

        Parameters
        ----------
        params : PerezSkyParameters
            N hours.
        samples : int
            Directions per patch side for the mean (``samples²`` per patch).
        chunk_hours : int
            Hours evaluated together (memory: chunk × K × samples² doubles).
        """
        dirs = self.sample_directions(samples)
        flat = dirs.reshape(-1, 3)
        out = np.zeros((len(params), self.columns))
        for start in range(0, len(params), chunk_hours):
            sel = slice(start, start + chunk_hours)
            part = params.select(sel)
            lum = sky_luminance_perez1993(part, flat, ground=False)
            out[sel, : self.count] = lum.reshape(len(part), self.count, -1).mean(axis=2)
            out[sel, self.count] = part.ground_lum_cdm2
        return out


def sky_patches_reinhart(mf: int = 1) -> SkyPatches:
    """Reinhart's MF:n subdivision (MF:1 = Tregenza's 145 patches).

    >>> [sky_patches_reinhart(m).count for m in (1, 2, 4)]
    [145, 577, 2305]
    >>> round(float(sky_patches_reinhart(2).solid_angle_sr.sum() / np.pi), 12)
    2.0
    """
    if not (isinstance(mf, int) and 1 <= mf <= 16):
        raise ValueError(f"Reinhart subdivision MF must be an integer 1..16, got {mf!r}")
    height = 90.0 / (7 * mf + 0.5)
    rows = 7 * mf
    lo = np.arange(rows + 1) * height
    hi = np.append(lo[1 : rows + 1], 90.0)
    counts = np.array([TREGENZA_COUNTS[r // mf] * mf for r in range(rows)] + [1], dtype=np.int64)
    first = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
    return SkyPatches(mf, lo.astype(np.float64), hi.astype(np.float64), counts, first)
