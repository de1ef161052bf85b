"""Visible transmittance of uncoated glazing at any angle of incidence (Fresnel, absorbing panes).

A glazing's datasheet gives its visible transmittance at normal incidence; at
grazing angles it falls, because more light is reflected at each surface
(Fresnel) and the path through the glass is longer.  For ``panes`` identical
uncoated panes of refractive index :data:`GLASS_INDEX` in series the
transmittance at incidence ``θ`` is, per polarisation (s, p) ::

    one pane      T = (1 − r)² d / (1 − r² d²)      R = r + (1 − r)² r d² / (1 − r² d²)
    two layers    T₁₂ = T₁ T₂ / (1 − R₁ R₂)          R₁₂ = R₁ + T₁² R₂ / (1 − R₁ R₂)

with ``r`` the Fresnel reflectance of one air–glass surface and ``d = t₀^(1/cos θ_t)``
the internal transmittance along the refracted path (interreflections between
surfaces summed incoherently); the glazing's transmittance is the mean of the
two polarisations.  The internal transmittance at normal incidence ``t₀`` is
solved so that ``T(0°)`` is the given normal transmittance.  One pane is the
model of Radiance's ``glass`` material (:func:`radiance_glass_transmissivity`
gives its parameter); ``panes = 0`` keeps the transmittance constant at every
angle (the crude model's default, an opening or an angle-independent film).

A normal transmittance above what clear panes can reach (e.g. 0.95 for one
pane, coated or low-iron glass) keeps the angular shape of the clearest panes
(``t₀ = 1``), scaled to the given value at normal incidence.

References
----------
Born, M., & Wolf, E. (1999). *Principles of Optics* (7th ed.), §1.5.
Cambridge University Press. https://doi.org/10.1017/CBO9781139644181

Rubin, M. (1985). Optical properties of soda lime silica glasses. *Solar
Energy Materials*, 12(4), 275-288. https://doi.org/10.1016/0165-1633(85)90052-8
"""

from __future__ import annotations

import functools

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "GLASS_INDEX",
    "MAX_PANES",
    "glazing_transmittance",
    "pane_transmittance",
    "radiance_glass_transmissivity",
]

#: Refractive index of soda-lime glass in the visible (Radiance's ``glass`` default).
GLASS_INDEX = 1.52
#: Most panes a window may have.
MAX_PANES = 3


def _fresnel(cos_i: NDArray[np.float64]) -> tuple[NDArray, NDArray, NDArray]:
    """Surface reflectances (s, p) and cos of the refracted angle, air into glass."""
    n = GLASS_INDEX
    cos_t = np.sqrt(1.0 - (1.0 - cos_i**2) / n**2)
    r_s = ((cos_i - n * cos_t) / (cos_i + n * cos_t)) ** 2
    r_p = ((cos_t - n * cos_i) / (cos_t + n * cos_i)) ** 2
    return r_s, r_p, cos_t


def _stack(r: NDArray[np.float64], d: NDArray[np.float64], panes: int) -> NDArray[np.float64]:
    """Transmittance of ``panes`` identical panes for one polarisation."""
    one_t = (1.0 - r) ** 2 * d / (1.0 - (r * d) ** 2)
    one_r = r + (1.0 - r) ** 2 * r * d**2 / (1.0 - (r * d) ** 2)
    t, refl = one_t, one_r
    for _ in range(panes - 1):
        t, refl = t * one_t / (1.0 - refl * one_r), refl + t**2 * one_r / (1.0 - refl * one_r)
    return t


def _unit_transmittance(cos_i: NDArray[np.float64], t0: float, panes: int) -> NDArray:
    r_s, r_p, cos_t = _fresnel(cos_i)
    d = np.power(t0, 1.0 / cos_t)
    return 0.5 * (_stack(r_s, d, panes) + _stack(r_p, d, panes))


@functools.lru_cache(maxsize=256)
def _internal_transmittance(tau_normal: float, panes: int) -> float:
    """``t₀`` with ``T(0°) = tau_normal`` (1 when clear panes cannot reach it)."""
    normal = np.ones(1)
    if _unit_transmittance(normal, 1.0, panes)[0] <= tau_normal:
        return 1.0
    lo, hi = 0.0, 1.0
    for _ in range(60):  # T(0°) rises monotonically with t₀
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _unit_transmittance(normal, mid, panes)[0] < tau_normal else (lo, mid)
    return 0.5 * (lo + hi)


def glazing_transmittance(
    tau_normal: float, cos_incidence: ArrayLike, panes: int = 1
) -> NDArray[np.float64]:
    """Visible transmittance of a glazing at the given angles of incidence.

    Parameters
    ----------
    tau_normal : float
        Transmittance at normal incidence, 0 to 1 [-].
    cos_incidence : array_like
        Cosine of the angle between the ray and the window's normal (its sign
        is ignored: either side).
    panes : int
        Identical uncoated panes, 1 to :data:`MAX_PANES`; 0 = the same
        transmittance at every angle.

    Returns
    -------
    ndarray of float64, the shape of ``cos_incidence`` [-]

    Raises
    ------
    ValueError
        For a transmittance outside [0, 1] or a pane count outside 0..MAX_PANES.

    Examples
    --------
    >>> [round(float(t), 3) for t in glazing_transmittance(0.8, [1.0, 0.5, 0.0])]
    [0.8, 0.711, 0.0]
    """
    if not (0.0 <= tau_normal <= 1.0):
        raise ValueError(f"normal transmittance must be in [0, 1], got {tau_normal}")
    if panes not in range(MAX_PANES + 1):
        raise ValueError(f"panes must be 0 to {MAX_PANES}, got {panes}")
    cos_i = np.clip(np.abs(np.asarray(cos_incidence, dtype=np.float64)), 0.0, 1.0)
    if panes == 0 or tau_normal <= 0.0:
        return np.full(cos_i.shape, float(tau_normal))
    t0 = _internal_transmittance(float(tau_normal), panes)
    normal = _unit_transmittance(np.ones(1), t0, panes)[0]
    with np.errstate(divide="ignore", invalid="ignore"):
        shape = np.where(cos_i > 0, _unit_transmittance(np.maximum(cos_i, 1e-12), t0, panes), 0.0)
    return tau_normal * shape / normal


def pane_transmittance(tau_normal: float, panes: int) -> float:
    """Normal transmittance [-] of each of ``panes`` identical panes transmitting ``tau_normal``."""
    if panes < 1:
        raise ValueError(f"panes must be at least 1, got {panes}")
    t0 = _internal_transmittance(float(tau_normal), panes)
    return float(_unit_transmittance(np.ones(1), t0, 1)[0])


def radiance_glass_transmissivity(tau_normal: float) -> float:
    """The transmissivity parameter of Radiance's ``glass`` for a pane of normal transmittance.

    From the Radiance reference manual (one pane, refractive index 1.52): the
    internal transmittance ``t₀`` of :func:`glazing_transmittance` for one pane.
    """
    tn = float(tau_normal)
    return (np.sqrt(0.8402528435 + 0.0072522239 * tn**2) - 0.9166530661) / 0.0036261119 / tn
