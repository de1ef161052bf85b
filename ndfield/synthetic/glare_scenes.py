"""Synthetic fisheye glare scenes with known sources (for tests, benchmarks, demos).

Scenes are square angular (equidistant, Radiance ``-vta``) fisheye luminance
images [cd/m²], row 0 at the top, built from a background, luminous discs
(lamps, the sun) and spherical-rectangle windows, each placed by its direction
(yaw to the right, pitch upwards from the view direction [deg]).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from ndfield.model.glare.dgp import fisheye_geometry_vta

__all__ = ["direction_yaw_pitch", "add_disc", "add_window", "random_glare_scene"]


def direction_yaw_pitch(yaw_deg: float, pitch_deg: float) -> NDArray[np.float64]:
    """Unit vector in the view frame (x right, y up, z view) for yaw right, pitch up [deg].

    >>> direction_yaw_pitch(0.0, 0.0).tolist()
    [0.0, 0.0, 1.0]
    """
    y, p = math.radians(yaw_deg), math.radians(pitch_deg)
    return np.array([math.sin(y) * math.cos(p), math.sin(p), math.cos(y) * math.cos(p)])


def add_disc(
    lum_cdm2: NDArray[np.floating],
    yaw_deg: float,
    pitch_deg: float,
    radius_deg: float,
    value_cdm2: float,
    fov_deg: float = 180.0,
) -> NDArray[np.floating]:
    """Set the pixels within ``radius_deg`` of a direction to ``value_cdm2`` (in place)."""
    geo = fisheye_geometry_vta(lum_cdm2.shape[0], fov_deg)
    d = direction_yaw_pitch(yaw_deg, pitch_deg)
    inside = geo.dirs @ d >= math.cos(math.radians(radius_deg))
    lum_cdm2[inside] = value_cdm2
    return lum_cdm2


def add_window(
    lum_cdm2: NDArray[np.floating],
    yaw_range_deg: tuple[float, float],
    pitch_range_deg: tuple[float, float],
    value_cdm2: float,
    fov_deg: float = 180.0,
) -> NDArray[np.floating]:
    """Set the pixels whose yaw and pitch fall in the ranges to ``value_cdm2`` (in place)."""
    geo = fisheye_geometry_vta(lum_cdm2.shape[0], fov_deg)
    x, y, z = geo.dirs[..., 0], geo.dirs[..., 1], geo.dirs[..., 2]
    yaw = np.degrees(np.arctan2(x, z))
    pitch = np.degrees(np.arcsin(np.clip(y, -1, 1)))
    inside = (
        (yaw >= yaw_range_deg[0])
        & (yaw <= yaw_range_deg[1])
        & (pitch >= pitch_range_deg[0])
        & (pitch <= pitch_range_deg[1])
    )
    lum_cdm2[inside] = value_cdm2
    return lum_cdm2


def random_glare_scene(
    rng: np.random.Generator, size_px: int, speckle: bool = True
) -> NDArray[np.float32]:
    """A random fisheye scene: graded background, windows, lamps and sometimes a sun.

    Backgrounds range from dim (≈ 20 cd/m²) to bright (≈ 1500 cd/m²); windows
    from 1000 to 15,000 cd/m²; discs from 1° to 15° at 2000-40,000 cd/m²;
    suns of 0.27°-1° radius at 10⁵-3·10⁷ cd/m², and sometimes a speckled
    surface whose pixels straddle the 2000 cd/m² threshold.  Without
    ``speckle`` the random draws do not depend on ``size_px``, so one seed
    gives the same scene at every resolution.
    """
    geo = fisheye_geometry_vta(size_px)
    base = 10 ** rng.uniform(1.3, 3.2)
    grad = (
        1.0 + rng.uniform(-0.6, 0.6) * geo.dirs[..., 1] + rng.uniform(-0.4, 0.4) * geo.dirs[..., 0]
    )
    lum = (base * grad).astype(np.float32)
    for _ in range(rng.integers(0, 3)):
        y0, p0 = rng.uniform(-70, 50), rng.uniform(-20, 40)
        add_window(
            lum,
            (y0, y0 + rng.uniform(10, 50)),
            (p0, p0 + rng.uniform(10, 40)),
            10 ** rng.uniform(3.0, 4.2),
        )
    for _ in range(rng.integers(0, 4)):
        add_disc(
            lum,
            rng.uniform(-80, 80),
            rng.uniform(-70, 75),
            rng.uniform(1, 15),
            10 ** rng.uniform(3.3, 4.6),
        )
    if rng.random() < 0.35:
        add_disc(
            lum,
            rng.uniform(-70, 70),
            rng.uniform(-10, 60),
            rng.uniform(0.27, 1.0),
            10 ** rng.uniform(5, 7.5),
        )
    if speckle and rng.random() < 0.25:
        # Speckle: a textured bright surface whose pixels straddle the threshold.
        noise = rng.lognormal(0.0, 0.5, lum.shape).astype(np.float32)
        patch = np.zeros(lum.shape, dtype=bool)
        c0 = rng.integers(0, size_px // 2)
        r0 = rng.integers(size_px // 4, size_px // 2)
        patch[r0 : r0 + size_px // 4, c0 : c0 + size_px // 3] = True
        lum[patch] = 1500.0 * noise[patch]
    return lum
