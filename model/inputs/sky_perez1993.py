"""Perez all-weather sky luminance maps (Perez, Seals & Michalsky 1993).

For every hour the sky is described by its clearness ε and brightness Δ,
computed from the direct-normal and diffuse-horizontal irradiance, the sun's
zenith angle and the day of the year; ε selects one of eight bins whose
coefficients give the five parameters ``a … e`` of the luminance distribution

    lv(ζ, γ) = (1 + a·exp(b / cos ζ)) · (1 + c·exp(d·γ) + e·cos²γ)

(ζ: zenith angle of the sky element, γ: its angle from the sun).  The relative
distribution is scaled so that it integrates to the diffuse horizontal
illuminance obtained from the Perez et al. (1990) luminous efficacy model
(precipitable water W = 2 cm, as Radiance's ``gendaylit``).  The sun is a disc
of 0.533° diameter (as ``gendaylit``) whose luminance is the direct-normal
illuminance divided by the disc's solid angle.  Below the horizon the ground is
a Lambertian plane lit by the global horizontal illuminance:
``L_ground = E_gh · ρ / π``.

Public objects
--------------
* :class:`PerezSkyParameters` - per-hour ε, Δ, coefficients and normalisation
* :class:`SunDisc` - the sun of each hour (direction, luminance, solid angle)
* :func:`sky_parameters_perez1993` - ε, Δ, ``a … e`` and scale for each hour
* :func:`sky_luminance_perez1993` - sky luminance in arbitrary directions
* :func:`sky_maps_perez1993` - equirectangular maps (N, H, W) [cd/m²]
* :func:`iter_sky_maps_perez1993` - the same in chunks of hours
* :func:`sun_disc_perez1993` - the sun description of each hour
* :func:`luminous_efficacy_perez1990` - diffuse and direct efficacies [lm/W]
* :func:`sky_clearness_perez1993`, :func:`sky_brightness_perez1993`
* :func:`air_mass_kasten1989`, :func:`eccentricity_spencer1971`

Conventions and choices
-----------------------
* Directions use the project's axes: x east, y north, z up; azimuth in
  degrees east of north (:mod:`ndfield.units`), equirectangular maps in the
  project's panorama convention.
* ε is clamped to [1, 12.01) and Δ to [0.01, 0.6] as in ``gendaylit``; Δ is
  raised to at least 0.2 for 1.065 < ε < 2.8 inside the luminance
  coefficients (not in the efficacies), and bin 1 uses the exceptional
  forms of c and d, as in ``gendaylit`` and the paper.
* **Normalisation.**  ``normalisation="exact"`` (default) integrates
  ``lv·cos ζ`` over the sky hemisphere with a Gauss-Legendre product rule
  refined around the sun (relative error about 1e-5), so the sky's diffuse
  horizontal illuminance equals the efficacy-model value.  ``normalisation="gendaylit"`` reproduces
  ``gendaylit``'s sum over the 145 Tregenza patch centres (weight 2π/145
  each), which makes the rendered sky integrate to only 97–99 % of the
  nominal value; use it to reproduce ``gendaylit``.
* ``gendaylit`` blends the sky into its ground brightness near the horizon
  (perezlum.cal); we do not: the sky is pure Perez down to the horizon
  (cos ζ limited to ≥ 0.01 inside ``exp(b / cos ζ)``, as perezlum.cal), and
  the ground starts at the horizon.
* ``gendaylit`` caps the solar altitude at 87°; we do not.
* A sun below the horizon has no beam (its disc luminance is 0).  If the
  diffuse irradiance is still positive (hour-averaged weather records around
  sunrise), the sky is evaluated with the sun on the horizon (altitude 0°),
  so twilight hours keep their diffuse light instead of being dropped.
* Air mass is Kasten & Young (1989); ``gendaylit`` uses Kasten (1966), which
  differs by < 0.3 % for zenith angles up to 88°.
* DHI = 0 gives a zero sky (the sun and the ground stay as the beam makes
  them); no NaN or Inf is ever returned.

References
----------
.. [1] Perez, R., Seals, R., Michalsky, J. (1993). All-weather model for sky
   luminance distribution - preliminary configuration and validation.
   Solar Energy 50(3), 235-245. doi:10.1016/0038-092X(93)90017-I
.. [2] Perez, R., Ineichen, P., Seals, R., Michalsky, J., Stewart, R. (1990).
   Modeling daylight availability and irradiance components from direct and
   global irradiance. Solar Energy 44(5), 271-289.
   doi:10.1016/0038-092X(90)90055-H
.. [3] Kasten, F., Young, A. T. (1989). Revised optical air mass tables and
   approximation formula. Applied Optics 28(22), 4735-4738.
   doi:10.1364/AO.28.004735
.. [4] Spencer, J. W. (1971). Fourier series representation of the position
   of the sun. Search 2(5), 172.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ndfield.geometry import (
    direction_from_angles,
    disc_solid_angle_sr,
    equirect_directions,
    equirect_solid_angles,
)
from ndfield.units import SUN_DIAMETER_DEG

__all__ = [
    "EPSILON_BIN_EDGES",
    "PEREZ1993_COEFFICIENTS",
    "SOLAR_CONSTANT_WM2",
    "PerezSkyParameters",
    "SunDisc",
    "air_mass_kasten1989",
    "eccentricity_spencer1971",
    "sky_clearness_perez1993",
    "sky_brightness_perez1993",
    "luminous_efficacy_perez1990",
    "sky_parameters_perez1993",
    "sky_luminance_perez1993",
    "sun_disc_perez1993",
    "direct_normal_lux_perez1990",
    "sky_maps_perez1993",
    "iter_sky_maps_perez1993",
]

#: Solar constant used for Δ [W/m²] (as gendaylit).
SOLAR_CONSTANT_WM2 = 1367.0

#: Lower edges of the eight sky-clearness bins, then the upper limit of bin 8.
EPSILON_BIN_EDGES = np.array([1.0, 1.065, 1.230, 1.500, 1.950, 2.800, 4.500, 6.200, 12.01])

_EPSILON_MAX = 12.01 - 1e-9
_DELTA_MIN, _DELTA_MAX = 0.01, 0.6
_PRECIPITABLE_WATER_CM = 2.0
_COS_ZETA_MIN = 0.01

#: Perez et al. (1993) Table 1: for each ε bin (8) and parameter a, b, c, d, e (5),
#: the four values x1..x4 of ``x1 + x2·Z + Δ·(x3 + x4·Z)`` (Z: solar zenith [rad]).
#: Bin 1's c and d rows use the exceptional forms (see :func:`_coefficients`).
PEREZ1993_COEFFICIENTS = np.array(
    [
        [
            [1.3525, -0.2576, -0.2690, -1.4366],
            [-0.7670, 0.0007, 1.2734, -0.1233],
            [2.8000, 0.6004, 1.2375, 1.0000],
            [1.8734, 0.6297, 0.9738, 0.2809],
            [0.0356, -0.1246, -0.5718, 0.9938],
        ],
        [
            [-1.2219, -0.7730, 1.4148, 1.1016],
            [-0.2054, 0.0367, -3.9128, 0.9156],
            [6.9750, 0.1774, 6.4477, -0.1239],
            [-1.5798, -0.5081, -1.7812, 0.1080],
            [0.2624, 0.0672, -0.2190, -0.4285],
        ],
        [
            [-1.1000, -0.2515, 0.8952, 0.0156],
            [0.2782, -0.1812, -4.5000, 1.1766],
            [24.7219, -13.0812, -37.7000, 34.8438],
            [-5.0000, 1.5218, 3.9229, -2.6204],
            [-0.0156, 0.1597, 0.4199, -0.5562],
        ],
        [
            [-0.5484, -0.6654, -0.2672, 0.7117],
            [0.7234, -0.6219, -5.6812, 2.6297],
            [33.3389, -18.3000, -62.2500, 52.0781],
            [-3.5000, 0.0016, 1.1477, 0.1062],
            [0.4659, -0.3296, -0.0876, -0.0329],
        ],
        [
            [-0.6000, -0.3566, -2.5000, 2.3250],
            [0.2937, 0.0496, -5.6812, 1.8415],
            [21.0000, -4.7656, -21.5906, 7.2492],
            [-3.5000, -0.1554, 1.4062, 0.3988],
            [0.0032, 0.0766, -0.0656, -0.1294],
        ],
        [
            [-1.0156, -0.3670, 1.0078, 1.4051],
            [0.2875, -0.5328, -3.8500, 3.3750],
            [14.0000, -0.9999, -7.1406, 7.5469],
            [-3.4000, -0.1078, -1.0750, 1.5702],
            [-0.0672, 0.4016, 0.3017, -0.4844],
        ],
        [
            [-1.0000, 0.0211, 0.5025, -0.5119],
            [-0.3000, 0.1922, 0.7023, -1.6317],
            [19.0000, -5.0000, 1.2438, -1.9094],
            [-4.0000, 0.0250, 0.3844, 0.2656],
            [1.0468, -0.3788, -2.4517, 1.4656],
        ],
        [
            [-1.0500, 0.0289, 0.4260, 0.3590],
            [-0.3250, 0.1156, 0.7781, 0.0025],
            [31.0625, -14.5000, -46.1148, 55.3750],
            [-7.2312, 0.4050, 13.3500, 0.6234],
            [1.5000, -0.6426, 1.8564, 0.5636],
        ],
    ]
)

# Perez et al. (1990) Table 4: luminous efficacy a + b·W + c·cos Z + d·ln Δ
# (diffuse horizontal) and a + b·W + c·exp(5.73·Z − 5) + d·Δ (direct normal)
# per ε bin; columns a, b, c, d.
_DIFFUSE_EFFICACY = np.array(
    [
        [97.24, -0.46, 12.00, -8.91],
        [107.22, 1.15, 0.59, -3.95],
        [104.97, 2.96, -5.53, -8.77],
        [102.39, 5.59, -13.95, -13.90],
        [100.71, 5.94, -22.75, -23.74],
        [106.42, 3.83, -36.15, -28.83],
        [141.88, 1.90, -53.24, -14.03],
        [152.23, 0.35, -45.27, -7.98],
    ]
)
_DIRECT_EFFICACY = np.array(
    [
        [57.20, -4.55, -2.98, 117.12],
        [98.99, -3.46, -1.21, 12.38],
        [109.83, -4.90, -1.71, -8.81],
        [110.34, -5.84, -1.99, -4.56],
        [106.36, -3.97, -1.75, -6.16],
        [107.19, -1.25, -1.51, -26.73],
        [105.75, 0.77, -1.26, -34.44],
        [101.18, 1.58, -1.10, -8.29],
    ]
)

Normalisation = Literal["exact", "gendaylit"]
SunMode = Literal["analytic", "disc"]


def _as_float_array(values: ArrayLike, name: str) -> NDArray[np.float64]:
    array = np.atleast_1d(np.asarray(values, dtype=np.float64))
    if array.ndim != 1:
        raise ValueError(f"{name} must be a scalar or a 1-D array, got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} contains NaN or Inf")
    return array


def air_mass_kasten1989(zenith_deg: ArrayLike) -> NDArray[np.float64]:
    """Relative optical air mass (Kasten & Young 1989).

    Parameters
    ----------
    zenith_deg : array_like
        Solar zenith angle [deg]; values above 90° are treated as 90°.

    Returns
    -------
    ndarray
        Relative air mass [-] (about 38 at the horizon).

    Examples
    --------
    >>> round(float(air_mass_kasten1989(0.0)[0]), 4)
    0.9997
    """
    zenith = np.minimum(np.atleast_1d(np.asarray(zenith_deg, dtype=np.float64)), 90.0)
    return 1.0 / (np.cos(np.radians(zenith)) + 0.50572 * (96.07995 - zenith) ** -1.6364)


def eccentricity_spencer1971(day_of_year: ArrayLike) -> NDArray[np.float64]:
    """Eccentricity correction factor (R0/R)² of the Earth's orbit (Spencer 1971).

    Parameters
    ----------
    day_of_year : array_like
        Day of the year, 1 = 1 January [-].

    Returns
    -------
    ndarray
        (R0/R)² [-], between about 0.967 and 1.035.
    """
    angle = 2.0 * np.pi * (np.atleast_1d(np.asarray(day_of_year, dtype=np.float64)) - 1.0) / 365
    return (
        1.00011
        + 0.034221 * np.cos(angle)
        + 0.00128 * np.sin(angle)
        + 0.000719 * np.cos(2 * angle)
        + 0.000077 * np.sin(2 * angle)
    )


def sky_clearness_perez1993(
    dni_wm2: ArrayLike, dhi_wm2: ArrayLike, sun_zenith_deg: ArrayLike
) -> NDArray[np.float64]:
    """Sky clearness ε, clamped to [1, 12.01).

    ``ε = ((DHI + DNI)/DHI + 1.041 Z³) / (1 + 1.041 Z³)`` with Z the solar
    zenith angle in radians.  DHI = 0 gives the clearest bin (ε → 12.01).

    Parameters
    ----------
    dni_wm2, dhi_wm2 : array_like
        Direct-normal and diffuse-horizontal irradiance [W/m²].
    sun_zenith_deg : array_like
        Solar zenith angle [deg] (limited to 90°).

    Returns
    -------
    ndarray
        ε [-].
    """
    dni = np.maximum(np.asarray(dni_wm2, dtype=np.float64), 0.0)
    dhi = np.maximum(np.asarray(dhi_wm2, dtype=np.float64), 0.0)
    z3 = 1.041 * np.radians(np.minimum(np.asarray(sun_zenith_deg, dtype=np.float64), 90.0)) ** 3
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(dhi > 0, (dhi + dni) / np.where(dhi > 0, dhi, 1.0), np.inf)
    epsilon = (ratio + z3) / (1.0 + z3)
    epsilon = np.where(np.isfinite(epsilon), epsilon, _EPSILON_MAX)
    return np.atleast_1d(np.clip(epsilon, 1.0, _EPSILON_MAX))


def sky_brightness_perez1993(
    dhi_wm2: ArrayLike, sun_zenith_deg: ArrayLike, day_of_year: ArrayLike
) -> NDArray[np.float64]:
    """Sky brightness Δ = DHI · m / (1367 W/m² · E0), clamped to [0.01, 0.6].

    Parameters
    ----------
    dhi_wm2 : array_like
        Diffuse-horizontal irradiance [W/m²].
    sun_zenith_deg : array_like
        Solar zenith angle [deg] (limited to 90°).
    day_of_year : array_like
        Day of the year for the eccentricity E0 [-].

    Returns
    -------
    ndarray
        Δ [-].
    """
    dhi = np.maximum(np.asarray(dhi_wm2, dtype=np.float64), 0.0)
    delta = (
        dhi
        * air_mass_kasten1989(sun_zenith_deg)
        / (SOLAR_CONSTANT_WM2 * eccentricity_spencer1971(day_of_year))
    )
    return np.clip(delta, _DELTA_MIN, _DELTA_MAX)


def _epsilon_bin(epsilon: NDArray[np.float64]) -> NDArray[np.intp]:
    """Bin index 0..7 of each ε (bin k holds edges[k] <= ε < edges[k+1])."""
    return np.clip(np.searchsorted(EPSILON_BIN_EDGES, epsilon, side="right") - 1, 0, 7)


def luminous_efficacy_perez1990(
    epsilon: ArrayLike, delta: ArrayLike, sun_zenith_deg: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Diffuse-horizontal and direct-normal luminous efficacy (Perez et al. 1990).

    Uses precipitable water W = 2 cm, as ``gendaylit``.

    Parameters
    ----------
    epsilon, delta : array_like
        Sky clearness ε and brightness Δ [-] (already clamped).
    sun_zenith_deg : array_like
        Solar zenith angle [deg].

    Returns
    -------
    diffuse_lm_per_w, direct_lm_per_w : ndarray
        Efficacies [lm/W]; the direct one is limited to ≥ 0.
    """
    eps = np.asarray(epsilon, dtype=np.float64)
    dlt = np.asarray(delta, dtype=np.float64)
    zenith_rad = np.radians(np.minimum(np.asarray(sun_zenith_deg, dtype=np.float64), 90.0))
    k = _epsilon_bin(eps)
    w = _PRECIPITABLE_WATER_CM
    dif = _DIFFUSE_EFFICACY[k]
    diffuse = dif[..., 0] + dif[..., 1] * w + dif[..., 2] * np.cos(zenith_rad)
    diffuse = diffuse + dif[..., 3] * np.log(dlt)
    dirc = _DIRECT_EFFICACY[k]
    direct = dirc[..., 0] + dirc[..., 1] * w + dirc[..., 2] * np.exp(5.73 * zenith_rad - 5.0)
    direct = np.maximum(direct + dirc[..., 3] * dlt, 0.0)
    return np.atleast_1d(diffuse), np.atleast_1d(direct)


def _coefficients(
    epsilon: NDArray[np.float64], delta: NDArray[np.float64], zenith_rad: NDArray[np.float64]
) -> NDArray[np.float64]:
    """The five Perez coefficients a..e (N, 5) as gendaylit computes them."""
    k = _epsilon_bin(epsilon)
    delta = np.where((epsilon > 1.065) & (epsilon < 2.8), np.maximum(delta, 0.2), delta)
    x = PEREZ1993_COEFFICIENTS[k]  # (N, 5, 4)
    z = zenith_rad[:, None]
    dl = delta[:, None]
    coef = x[..., 0] + x[..., 1] * z + dl * (x[..., 2] + x[..., 3] * z)
    first = k == 0
    if np.any(first):
        x0 = x[first]
        d0 = delta[first]
        z0 = zenith_rad[first]
        coef[first, 2] = (
            np.exp((d0 * (x0[:, 2, 0] + x0[:, 2, 1] * z0)) ** x0[:, 2, 2]) - x0[:, 2, 3]
        )
        coef[first, 3] = -np.exp(d0 * (x0[:, 3, 0] + x0[:, 3, 1] * z0)) + x0[:, 3, 2]
        coef[first, 3] += d0 * x0[:, 3, 3]
    return coef


def _relative_luminance(
    coef: NDArray[np.float64], cos_zeta: NDArray[np.float64], cos_gamma: NDArray[np.float64]
) -> NDArray[np.float64]:
    """lv for coefficients (N, 5) and cosines broadcast as (N, M)."""
    a, b, c, d, e = (coef[:, i : i + 1] for i in range(5))
    cz = np.maximum(cos_zeta, _COS_ZETA_MIN)
    cg = np.clip(cos_gamma, -1.0, 1.0)
    gradation = 1.0 + a * np.exp(b / cz)
    indicatrix = 1.0 + c * np.exp(d * np.arccos(cg)) + e * cg * cg
    return gradation * indicatrix


def _quadrature_exact() -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Directions (M, 3) and weights cos ζ·dω (M,) of a 1° × 2° hemisphere grid.

    A plain reference grid (weights sum to π exactly), used to integrate maps
    and other tools' skies; the normalisation uses :func:`_normalisation_integral`.
    """
    edges_deg = np.arange(0.0, 91.0, 1.0)
    edges = np.radians(edges_deg)
    alt_deg = 0.5 * (edges_deg[:-1] + edges_deg[1:])
    az = np.arange(1.0, 360.0, 2.0)
    dirs = direction_from_angles(az[None, :], alt_deg[:, None])
    # ∫ cos ζ dω over a band = ∫ sin(alt) cos(alt) dalt dφ = (sin² top − sin² bottom)/2 dφ
    weight = 0.5 * (np.sin(edges[1:]) ** 2 - np.sin(edges[:-1]) ** 2) * np.radians(2.0)
    return dirs.reshape(-1, 3), np.repeat(weight, az.size)


def _gauss_panels(
    low: NDArray[np.float64], high: NDArray[np.float64], breaks: NDArray[np.float64], order: int
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Gauss-Legendre nodes and weights (N, P·order) on [low, high] split at ``breaks``."""
    x, w = np.polynomial.legendre.leggauss(order)
    x, w = 0.5 * (x + 1.0), 0.5 * w
    edges = np.concatenate(
        [low[:, None], np.clip(breaks, low[:, None], high[:, None]), high[:, None]], axis=1
    )
    start, stop = edges[:, :-1, None], edges[:, 1:, None]
    nodes = (start + (stop - start) * x).reshape(low.size, -1)
    return nodes, ((stop - start) * w).reshape(low.size, -1)


def _normalisation_integral(
    coef: NDArray[np.float64], zenith_rad: NDArray[np.float64]
) -> NDArray[np.float64]:
    """∫ lv cos ζ dω over the sky hemisphere for each hour (N,).

    Product Gauss-Legendre rule in μ = cos ζ and in the azimuth φ measured
    from the sun (the distribution is symmetric in ±φ), with panels split at
    the sun (μ = cos Z ± 0.05, φ = 0.067, 0.2 rad) where the circumsolar term
    has its cusp: 1728 points per hour, relative error about 1e-5 against a
    0.25° × 0.5° grid.
    """
    n = zenith_rad.size
    mu_sun = np.cos(zenith_rad)
    mu, w_mu = _gauss_panels(
        np.zeros(n), np.ones(n), np.stack([mu_sun - 0.05, mu_sun, mu_sun + 0.05], axis=1), 12
    )
    phi, w_phi = _gauss_panels(np.zeros(1), np.full(1, np.pi), np.array([[0.2 / 3, 0.2]]), 12)
    phi, w_phi = phi[0], 2.0 * w_phi[0]
    sin_mu = np.sqrt(np.clip(1.0 - mu * mu, 0.0, 1.0))
    sin_sun = np.sqrt(np.clip(1.0 - mu_sun * mu_sun, 0.0, 1.0))
    cos_gamma = (mu * mu_sun[:, None])[:, :, None] + (sin_mu * sin_sun[:, None])[
        :, :, None
    ] * np.cos(phi)[None, None, :]
    k, m = mu.shape[1], phi.size
    mu_full = np.broadcast_to(mu[:, :, None], (n, k, m)).reshape(n, -1)
    lv = _relative_luminance(coef, mu_full, cos_gamma.reshape(n, -1)).reshape(n, k, m)
    return np.einsum("nij,ni,j->n", lv, w_mu * mu, w_phi)


def _quadrature_gendaylit() -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Zenith angles [rad], azimuth offsets [rad] and weights of gendaylit's 145 points."""
    bands = ((84, 30), (72, 30), (60, 24), (48, 24), (36, 18), (24, 12), (12, 6), (0, 1))
    theta, phi = [], []
    for zenith_deg, count in bands:
        theta += [zenith_deg] * count
        phi += list(np.arange(count) * 360.0 / count)
    theta_rad = np.radians(np.array(theta, dtype=np.float64))
    weight = np.cos(theta_rad) * 2.0 * np.pi / 145.0
    return theta_rad, np.radians(np.array(phi, dtype=np.float64)), weight


@dataclasses.dataclass(frozen=True)
class PerezSkyParameters:
    """Per-hour parameters of the Perez all-weather sky (all arrays of shape (N,)).

    Attributes
    ----------
    sun_altitude_deg, sun_azimuth_deg : ndarray
        Sun position used for the sky [deg] (altitude limited to ≥ 0 for the
        sky shape; see the module notes); azimuth east of north.
    sun_visible : ndarray of bool
        True where the real sun is at or above the horizon (it has a beam).
    epsilon, delta : ndarray
        Clamped sky clearness and brightness [-].
    epsilon_bin : ndarray of int
        Bin index 0..7 (bin 1 of the paper is index 0).
    coefficients : ndarray, shape (N, 5)
        The Perez coefficients a, b, c, d, e [-].
    scale_cdm2 : ndarray
        Factor turning the relative distribution lv into luminance [cd/m²]
        (gendaylit's A1 × 179).
    diffuse_horizontal_lux, direct_normal_lux, global_horizontal_lux : ndarray
        Illuminances from the efficacy model [lux]; global = diffuse +
        direct · sin(altitude).
    ground_lum_cdm2 : ndarray
        Luminance of the ground below the horizon [cd/m²].
    """

    sun_altitude_deg: NDArray[np.float64]
    sun_azimuth_deg: NDArray[np.float64]
    sun_visible: NDArray[np.bool_]
    epsilon: NDArray[np.float64]
    delta: NDArray[np.float64]
    epsilon_bin: NDArray[np.intp]
    coefficients: NDArray[np.float64]
    scale_cdm2: NDArray[np.float64]
    diffuse_horizontal_lux: NDArray[np.float64]
    direct_normal_lux: NDArray[np.float64]
    global_horizontal_lux: NDArray[np.float64]
    ground_lum_cdm2: NDArray[np.float64]

    def __len__(self) -> int:
        return int(self.epsilon.size)

    def select(self, index: slice | NDArray[np.intp]) -> PerezSkyParameters:
        """The parameters of a subset of hours."""
        return PerezSkyParameters(
            **{f.name: getattr(self, f.name)[index] for f in dataclasses.fields(self)}
        )

    @property
    def sun_direction(self) -> NDArray[np.float64]:
        """Unit vectors (N, 3) towards the sun used for the sky (east, north, up)."""
        return direction_from_angles(self.sun_azimuth_deg, self.sun_altitude_deg)


@dataclasses.dataclass(frozen=True)
class SunDisc:
    """The sun of each hour, to render as a disc or keep analytic.

    Attributes
    ----------
    direction : ndarray, shape (N, 3)
        Unit vector towards the sun (east, north, up), real position.
    altitude_deg, azimuth_deg : ndarray, shape (N,)
        Real sun position [deg], azimuth east of north.
    lum_cdm2 : ndarray, shape (N,)
        Disc luminance [cd/m²]; 0 when the sun is below the horizon or DNI = 0.
    direct_normal_lux : ndarray, shape (N,)
        Direct-normal illuminance ``lum_cdm2 · solid_angle_sr`` [lux].
    solid_angle_sr : float
        Solid angle of the disc [sr].
    diameter_deg : float
        Apparent diameter [deg].
    """

    direction: NDArray[np.float64]
    altitude_deg: NDArray[np.float64]
    azimuth_deg: NDArray[np.float64]
    lum_cdm2: NDArray[np.float64]
    direct_normal_lux: NDArray[np.float64]
    solid_angle_sr: float
    diameter_deg: float


def sky_parameters_perez1993(
    dni_wm2: ArrayLike,
    dhi_wm2: ArrayLike,
    sun_altitude_deg: ArrayLike,
    sun_azimuth_deg: ArrayLike,
    day_of_year: ArrayLike,
    ground_reflectance: float = 0.2,
    normalisation: Normalisation = "exact",
) -> PerezSkyParameters:
    """Perez 1993 sky parameters for N hours.

    Parameters
    ----------
    dni_wm2 : array_like, shape (N,)
        Direct-normal irradiance [W/m²] (negative values are treated as 0).
    dhi_wm2 : array_like, shape (N,)
        Diffuse-horizontal irradiance [W/m²] (negative values are treated as 0).
    sun_altitude_deg, sun_azimuth_deg : array_like, shape (N,)
        Unrefracted sun position [deg], azimuth east of north.
    day_of_year : array_like, shape (N,)
        Day of the year (1 = 1 January) for the orbit eccentricity [-].
    ground_reflectance : float
        Ground reflectance ρ [-], 0 to 1.
    normalisation : {"exact", "gendaylit"}
        How the relative distribution is scaled to the diffuse horizontal
        illuminance (see the module notes).

    Returns
    -------
    PerezSkyParameters

    Examples
    --------
    >>> p = sky_parameters_perez1993([700.0], [120.0], [41.5], [174.4], [79])
    >>> int(p.epsilon_bin[0]), round(float(p.epsilon[0]), 2)
    (6, 4.58)
    """
    dni = np.maximum(_as_float_array(dni_wm2, "dni_wm2"), 0.0)
    dhi = np.maximum(_as_float_array(dhi_wm2, "dhi_wm2"), 0.0)
    alt_real = _as_float_array(sun_altitude_deg, "sun_altitude_deg")
    az = _as_float_array(sun_azimuth_deg, "sun_azimuth_deg")
    doy = _as_float_array(day_of_year, "day_of_year")
    n = np.broadcast_shapes(dni.shape, dhi.shape, alt_real.shape, az.shape, doy.shape)
    dni, dhi, alt_real, az, doy = (
        np.broadcast_to(v, n).copy() for v in (dni, dhi, alt_real, az, doy)
    )
    if not 0.0 <= ground_reflectance <= 1.0:
        raise ValueError(f"ground_reflectance must be within [0, 1], got {ground_reflectance}")
    if normalisation not in ("exact", "gendaylit"):
        raise ValueError(f"normalisation must be 'exact' or 'gendaylit', got {normalisation!r}")

    visible = alt_real >= 0.0
    dni = np.where(visible, dni, 0.0)
    alt = np.clip(alt_real, 0.0, 90.0)
    zenith_deg = 90.0 - alt
    zenith_rad = np.radians(zenith_deg)
    epsilon = sky_clearness_perez1993(dni, dhi, zenith_deg)
    delta = sky_brightness_perez1993(dhi, zenith_deg, doy)
    diffuse_eff, direct_eff = luminous_efficacy_perez1990(epsilon, delta, zenith_deg)
    edh_lux = dhi * diffuse_eff
    edn_lux = dni * direct_eff
    coef = _coefficients(epsilon, delta, zenith_rad)

    if normalisation == "exact":
        integral = np.empty(n)
        for start in range(0, n[0], 1024):
            part = slice(start, start + 1024)
            integral[part] = _normalisation_integral(coef[part], zenith_rad[part])
    else:
        theta, phi, weight = _quadrature_gendaylit()
        cz = np.cos(zenith_rad)[:, None]
        sz = np.sin(zenith_rad)[:, None]
        cos_gamma = cz * np.cos(theta)[None, :] + sz * np.sin(theta)[None, :] * np.cos(phi)
        lv = _relative_luminance(coef, np.cos(theta)[None, :], cos_gamma)
        integral = lv @ weight
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = np.where(integral > 0, edh_lux / np.where(integral > 0, integral, 1.0), 0.0)
    egh_lux = edh_lux + edn_lux * np.sin(np.radians(alt))
    ground = egh_lux * ground_reflectance / np.pi
    return PerezSkyParameters(
        sun_altitude_deg=alt,
        sun_azimuth_deg=az,
        sun_visible=visible,
        epsilon=epsilon,
        delta=delta,
        epsilon_bin=_epsilon_bin(epsilon),
        coefficients=coef,
        scale_cdm2=scale,
        diffuse_horizontal_lux=edh_lux,
        direct_normal_lux=edn_lux,
        global_horizontal_lux=egh_lux,
        ground_lum_cdm2=ground,
    )


def sky_luminance_perez1993(
    params: PerezSkyParameters, directions: ArrayLike, ground: bool = True
) -> NDArray[np.float64]:
    """Sky (and ground) luminance of N hours in M directions, without the sun.

    Parameters
    ----------
    params : PerezSkyParameters
        N hours.
    directions : array_like, shape (M, 3)
        Unit vectors (east, north, up).
    ground : bool
        If True, directions below the horizon get the ground luminance;
        otherwise they get 0.

    Returns
    -------
    ndarray, shape (N, M)
        Luminance [cd/m²], float64.
    """
    dirs = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
    cos_gamma = params.sun_direction @ dirs.T
    lv = _relative_luminance(params.coefficients, dirs[None, :, 2], cos_gamma)
    lum = lv * params.scale_cdm2[:, None]
    below = dirs[None, :, 2] < 0.0
    floor = params.ground_lum_cdm2[:, None] if ground else 0.0
    return np.where(below, floor, lum)


def sun_disc_perez1993(
    params: PerezSkyParameters,
    sun_altitude_deg: ArrayLike | None = None,
    diameter_deg: float = SUN_DIAMETER_DEG,
) -> SunDisc:
    """The sun of each hour: direction, disc luminance and solid angle.

    Parameters
    ----------
    params : PerezSkyParameters
        N hours.
    sun_altitude_deg : array_like, optional
        Real (unclamped) altitude [deg] to report; defaults to the sky's.
    diameter_deg : float
        Apparent diameter of the disc [deg].

    Returns
    -------
    SunDisc
        ``lum_cdm2 = E_dn / Ω``, with E_dn the direct-normal illuminance from
        the Perez 1990 direct efficacy [lux].
    """
    omega = disc_solid_angle_sr(diameter_deg)
    edn = np.where(params.sun_visible, params.direct_normal_lux, 0.0)
    alt = params.sun_altitude_deg if sun_altitude_deg is None else np.asarray(sun_altitude_deg)
    alt = np.asarray(alt, dtype=np.float64)
    return SunDisc(
        direction=direction_from_angles(params.sun_azimuth_deg, alt),
        altitude_deg=alt,
        azimuth_deg=params.sun_azimuth_deg.copy(),
        lum_cdm2=edn / omega,
        direct_normal_lux=edn,
        solid_angle_sr=omega,
        diameter_deg=float(diameter_deg),
    )


def _panorama_directions(width: int, height: int) -> NDArray[np.float64]:
    if width != 2 * height or height < 1:
        raise ValueError(f"an equirectangular map needs width = 2 × height, got {width}x{height}")
    return equirect_directions(width).reshape(-1, 3)


def _add_sun(maps: NDArray[np.float64], sun: SunDisc, dirs: NDArray[np.float64]) -> None:
    """Add each hour's sun flux to the pixels of its disc (energy conserving)."""
    _, height, width = maps.shape
    omega_row = equirect_solid_angles(width)[:, 0]
    flux = sun.lum_cdm2 * sun.solid_angle_sr  # [lux at normal incidence] = cd/m² · sr
    cos_radius = np.cos(np.radians(sun.diameter_deg / 2.0))
    for i in np.flatnonzero(flux > 0):
        inside = np.flatnonzero(dirs @ sun.direction[i] >= cos_radius)
        if inside.size == 0:
            row = int(np.clip((90.0 - sun.altitude_deg[i]) / 180.0 * height, 0, height - 1))
            col = int(np.clip(sun.azimuth_deg[i] % 360.0 / 360.0 * width, 0, width - 1))
            inside = np.array([row * width + col])
        rows = inside // width
        total_omega = omega_row[rows].sum()
        maps[i].reshape(-1)[inside] += flux[i] / total_omega


def _map_luminance(
    params: PerezSkyParameters, dirs: NDArray[np.float64], width: int, height: int
) -> NDArray[np.float64]:
    """Sky and ground maps (N, H, W) [cd/m²]: the same values as
    :func:`sky_luminance_perez1993` at the pixel centres, with the gradation
    term evaluated once per row and the sky only above the horizon."""
    n = len(params)
    upper = height // 2  # rows 0 .. H/2-1 are above the horizon (H even or odd)
    sky_dirs = dirs[: upper * width]
    coef = params.coefficients
    a, b, c, d, e = (coef[:, i : i + 1] for i in range(5))
    cos_zeta = np.maximum(sky_dirs[::width, 2], _COS_ZETA_MIN)  # (upper,)
    gradation = 1.0 + a * np.exp(b / cos_zeta[None, :])  # (N, upper)
    cos_gamma = np.clip(params.sun_direction @ sky_dirs.T, -1.0, 1.0)
    indicatrix = 1.0 + c * np.exp(d * np.arccos(cos_gamma)) + e * cos_gamma * cos_gamma
    out = np.empty((n, height, width))
    out[:, :upper] = (
        indicatrix.reshape(n, upper, width) * (gradation * params.scale_cdm2[:, None])[:, :, None]
    )
    lower = out[:, upper:]
    lower[...] = params.ground_lum_cdm2[:, None, None]
    if height % 2:  # the middle row looks at the horizon itself: sky (cos ζ limited)
        mid = dirs[upper * width : (upper + 1) * width]
        out[:, upper] = sky_luminance_perez1993(params, mid, ground=False)
    return out


def iter_sky_maps_perez1993(
    params: PerezSkyParameters,
    width: int,
    height: int,
    sun: SunMode = "analytic",
    chunk_hours: int = 256,
) -> Iterator[tuple[slice, NDArray[np.float32]]]:
    """Equirectangular sky maps of N hours, in chunks.

    Parameters
    ----------
    params : PerezSkyParameters
        N hours.
    width, height : int
        Map size [px], width = 2 × height (project panorama convention).
    sun : {"analytic", "disc"}
        ``"analytic"`` leaves the sun out of the maps (see
        :func:`sun_disc_perez1993`); ``"disc"`` adds its flux to the pixels
        whose centres lie within the disc (or, when none does, to the pixel
        containing the sun's centre), conserving the direct illuminance.
    chunk_hours : int
        Hours per chunk.

    Yields
    ------
    slice, ndarray (n, H, W) float32
        The hours of the chunk and their luminance [cd/m²].
    """
    if sun not in ("analytic", "disc"):
        raise ValueError(f"sun must be 'analytic' or 'disc', got {sun!r}")
    dirs = _panorama_directions(width, height)
    disc = sun_disc_perez1993(params) if sun == "disc" else None
    n = len(params)
    for start in range(0, n, max(1, int(chunk_hours))):
        part = slice(start, min(start + max(1, int(chunk_hours)), n))
        lum = _map_luminance(params.select(part), dirs, width, height)
        if disc is not None:
            sub = SunDisc(
                direction=disc.direction[part],
                altitude_deg=disc.altitude_deg[part],
                azimuth_deg=disc.azimuth_deg[part],
                lum_cdm2=disc.lum_cdm2[part],
                direct_normal_lux=disc.direct_normal_lux[part],
                solid_angle_sr=disc.solid_angle_sr,
                diameter_deg=disc.diameter_deg,
            )
            _add_sun(lum, sub, dirs)
        yield part, lum.astype(np.float32)


def sky_maps_perez1993(
    params: PerezSkyParameters,
    width: int = 128,
    height: int = 64,
    sun: SunMode = "analytic",
) -> NDArray[np.float32]:
    """Equirectangular sky maps of N hours, (N, H, W) float32 [cd/m²].

    See :func:`iter_sky_maps_perez1993` for the parameters; this collects
    every chunk into one array.

    Examples
    --------
    >>> p = sky_parameters_perez1993([0.0], [100.0], [30.0], [180.0], [172])
    >>> maps = sky_maps_perez1993(p, 16, 8)
    >>> maps.shape, maps.dtype.name, bool(maps[0, :4].min() > 0)
    ((1, 8, 16), 'float32', True)
    """
    out = np.empty((len(params), height, width), dtype=np.float32)
    for part, maps in iter_sky_maps_perez1993(params, width, height, sun=sun):
        out[part] = maps
    return out


def direct_normal_lux_perez1990(
    dni_wm2: ArrayLike,
    dhi_wm2: ArrayLike,
    altitude_deg: ArrayLike,
    azimuth_deg: ArrayLike,
    day_of_year: ArrayLike,
) -> NDArray[np.float64]:
    """Direct-normal illuminance [lux] of N hours through the Perez (1990) direct efficacy.

    The same E_dn as the sun discs of :func:`sun_disc_perez1993` (0 where the sun
    is below the horizon), for renderers that need the direct sun alone.

    Parameters
    ----------
    dni_wm2, dhi_wm2 : array_like, shape (N,)
        Direct-normal and diffuse-horizontal irradiance [W/m²].
    altitude_deg, azimuth_deg : array_like, shape (N,)
        Sun altitude [deg] and azimuth [deg east of north].
    day_of_year : array_like, shape (N,)
        Day of the year (1-366) [-].

    Returns
    -------
    ndarray, shape (N,)
        Direct-normal illuminance [lux].

    >>> float(direct_normal_lux_perez1990([0.0], [100.0], [30.0], [180.0], [172])[0])
    0.0
    """
    params = sky_parameters_perez1993(dni_wm2, dhi_wm2, altitude_deg, azimuth_deg, day_of_year)
    return np.where(params.sun_visible, params.direct_normal_lux, 0.0)
