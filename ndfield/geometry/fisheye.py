"""Fisheye lenses: the projection formulas r(θ) and the image circle.

Contents
--------
:data:`PROJECTIONS`, :data:`Projection`
    The supported projections and their largest field of view [deg].
:func:`radius_from_angle_px`, :func:`angle_from_radius_deg`
    Distance from the image centre of an off-axis angle, and its inverse.
:func:`radiance_view`
    Radiance view options (``-vta -vh 180 -vv 180``) of a fisheye picture.
:class:`FisheyeLens`, :data:`DEFAULT_LENS`
    The lens geometry of a picture (projection, field of view, image circle) as one
    validated object, which every function about fisheye pictures takes.

Projections (``r`` = distance from the centre for unit focal length, ``t`` = off-axis angle)
---------------------------------------------------------------------------------------------
=================  ===================  ===========  ===============
name               r(t)                 Radiance     largest FOV
=================  ===================  ===========  ===============
``equidistant``    t                    ``-vta``     360°
``equisolid``      2 sin(t/2)           none         360°
``orthographic``   sin t                ``-vth``     180°
``stereographic``  2 tan(t/2)           ``-vts``     < 360°
=================  ===================  ===========  ===============

A fisheye's image circle has centre ``centre_px = (cx, cy)`` in continuous picture
coordinates (default ``(W/2, H/2)``, Radiance's) and radius ``radius_px`` (default
``min(W, H)/2``), which corresponds to the off-axis angle ``fov_deg / 2``.  For
``-vta -vh 180 -vv 180`` pictures this is exactly Radiance's (and evalglare's)
``t = 180° · rho / W``.
"""

from __future__ import annotations

import dataclasses
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "PROJECTIONS",
    "Projection",
    "FisheyeLens",
    "DEFAULT_LENS",
    "radius_from_angle_px",
    "angle_from_radius_deg",
    "radiance_view",
]

Projection = Literal["equidistant", "equisolid", "orthographic", "stereographic"]

#: Supported fisheye projections and their largest field of view [deg].
PROJECTIONS: dict[str, float] = {
    "equidistant": 360.0,
    "equisolid": 360.0,
    "orthographic": 180.0,
    "stereographic": 359.0,
}


def _check_projection(projection: str, fov_deg: float) -> None:
    if projection not in PROJECTIONS:
        raise ValueError(
            f"unknown fisheye projection {projection!r}; expected one of {sorted(PROJECTIONS)}"
        )
    if not (0.0 < fov_deg <= PROJECTIONS[projection]):
        raise ValueError(
            f"field of view {fov_deg} deg is outside (0, {PROJECTIONS[projection]}] "
            f"for the {projection} projection"
        )


def _r_of_t(t_rad: NDArray[np.float64], projection: str) -> NDArray[np.float64]:
    """Unit-focal radius of off-axis angle ``t_rad``."""
    if projection == "equidistant":
        return t_rad
    if projection == "equisolid":
        return 2.0 * np.sin(t_rad / 2.0)
    if projection == "orthographic":
        return np.sin(t_rad)
    return 2.0 * np.tan(t_rad / 2.0)


def _t_of_r(r: NDArray[np.float64], projection: str) -> NDArray[np.float64]:
    """Off-axis angle [rad] of unit-focal radius ``r`` (clipped to the projection's domain)."""
    if projection == "equidistant":
        return np.minimum(r, np.pi)
    if projection == "equisolid":
        return 2.0 * np.arcsin(np.clip(r / 2.0, 0.0, 1.0))
    if projection == "orthographic":
        return np.arcsin(np.clip(r, 0.0, 1.0))
    return 2.0 * np.arctan(r / 2.0)


def _dr_dt(t_rad: NDArray[np.float64], projection: str) -> NDArray[np.float64]:
    """Derivative of the unit-focal radius with respect to the off-axis angle."""
    if projection == "equidistant":
        return np.ones_like(t_rad)
    if projection == "equisolid":
        return np.cos(t_rad / 2.0)
    if projection == "orthographic":
        return np.cos(t_rad)
    return 1.0 / np.cos(t_rad / 2.0) ** 2


def radius_from_angle_px(
    theta_deg: ArrayLike,
    projection: Projection = "equidistant",
    fov_deg: float = 180.0,
    radius_px: float = 1.0,
) -> NDArray[np.float64]:
    """Distance from the image centre of a ray ``theta_deg`` off the lens axis.

    Parameters
    ----------
    theta_deg : array_like
        Off-axis angle [deg], 0 to ``fov_deg / 2``.
    projection : {"equidistant", "equisolid", "orthographic", "stereographic"}
        Fisheye projection.
    fov_deg : float
        Full field of view across the image circle [deg].
    radius_px : float
        Radius of the image circle [px].

    Returns
    -------
    ndarray
        Radius [px].

    Examples
    --------
    >>> radius_from_angle_px([45.0, 90.0], "equidistant", 180.0, 100.0).tolist()
    [50.0, 100.0]
    """
    _check_projection(projection, fov_deg)
    t = np.radians(np.asarray(theta_deg, dtype=np.float64))
    t_max = np.radians(fov_deg / 2.0)
    return radius_px * _r_of_t(t, projection) / _r_of_t(np.float64(t_max), projection)


def angle_from_radius_deg(
    rho_px: ArrayLike,
    projection: Projection = "equidistant",
    fov_deg: float = 180.0,
    radius_px: float = 1.0,
) -> NDArray[np.float64]:
    """Off-axis angle of a point ``rho_px`` from the image centre (inverse of the above).

    Parameters
    ----------
    rho_px : array_like
        Distance from the image centre [px], 0 to ``radius_px``.
    projection, fov_deg, radius_px
        As in :func:`radius_from_angle_px`.

    Returns
    -------
    ndarray
        Off-axis angle [deg].

    Examples
    --------
    >>> angle_from_radius_deg([0.0, 100.0], "orthographic", 180.0, 100.0).round(6).tolist()
    [0.0, 90.0]
    """
    _check_projection(projection, fov_deg)
    rho = np.asarray(rho_px, dtype=np.float64)
    r_max = _r_of_t(np.float64(np.radians(fov_deg / 2.0)), projection)
    return np.degrees(_t_of_r(rho / radius_px * r_max, projection))


def radiance_view(projection: Projection = "equidistant", fov_deg: float = 180.0) -> str | None:
    """Radiance view options for a fisheye picture, e.g. ``"-vta -vh 180 -vv 180"``.

    Returns ``None`` for the equisolid projection, which Radiance has no view type for.
    The options describe pictures with the default centre and radius (image circle
    inscribed in a square picture).

    >>> radiance_view("equidistant", 180)
    '-vta -vh 180 -vv 180'
    """
    from ndfield.io.radiance_view import fisheye_view

    _check_projection(projection, fov_deg)
    return fisheye_view(projection, fov_deg)


def _shape(size_px: int | tuple[int, int]) -> tuple[int, int]:
    if isinstance(size_px, (int, np.integer)):
        height = width = int(size_px)
    else:
        height, width = (int(v) for v in size_px)
    if height < 1 or width < 1:
        raise ValueError(f"picture size must be positive, got {size_px}")
    return height, width


@dataclasses.dataclass(frozen=True)
class FisheyeLens:
    """A fisheye's projection, field of view and image circle: the lens geometry of a picture.

    Parameters
    ----------
    projection : {"equidistant", "equisolid", "orthographic", "stereographic"}
        Fisheye projection (see the table in :mod:`ndfield.geometry.fisheye`).
    fov_deg : float
        Full field of view across the image circle [deg]; above 180 is allowed up to the
        projection's limit (:data:`PROJECTIONS`).
    centre_px : (float, float), optional
        Image circle centre (x, y) in continuous pixel coordinates [px]; default the
        picture centre.
    radius_px : float, optional
        Image circle radius [px]; default half the picture's shorter side.

    Raises
    ------
    ValueError
        For an unknown projection, a field of view outside ``(0, largest]``, a centre that
        is not two finite numbers or a radius that is not a finite positive number.

    Examples
    --------
    >>> lens = FisheyeLens("equisolid", 180.0, radius_px=100.0)
    >>> lens.circle(300, 400)
    (200.0, 150.0, 100.0)
    >>> FisheyeLens().radiance_view()
    '-vta -vh 180 -vv 180'
    """

    projection: Projection = "equidistant"
    fov_deg: float = 180.0
    centre_px: tuple[float, float] | None = None
    radius_px: float | None = None

    def __post_init__(self) -> None:
        _check_projection(self.projection, self.fov_deg)
        object.__setattr__(self, "fov_deg", float(self.fov_deg))
        if self.centre_px is not None:
            centre = np.asarray(self.centre_px, dtype=np.float64).reshape(-1)
            if centre.shape != (2,) or not np.all(np.isfinite(centre)):
                raise ValueError(
                    f"image circle centre must be two finite numbers (x, y) [px], "
                    f"got {self.centre_px!r}"
                )
            object.__setattr__(self, "centre_px", (float(centre[0]), float(centre[1])))
        if self.radius_px is not None:
            radius = float(self.radius_px)
            if not (np.isfinite(radius) and radius > 0):
                raise ValueError(f"image circle radius must be positive, got {self.radius_px}")
            object.__setattr__(self, "radius_px", radius)

    def circle(self, height: int, width: int) -> tuple[float, float, float]:
        """Centre (cx, cy) and radius of the image circle in a ``height × width`` picture [px]."""
        cx, cy = (width / 2.0, height / 2.0) if self.centre_px is None else self.centre_px
        radius = min(width, height) / 2.0 if self.radius_px is None else self.radius_px
        return cx, cy, radius

    def radiance_view(self) -> str | None:
        """Radiance view options of the lens (see :func:`radiance_view`)."""
        return radiance_view(self.projection, self.fov_deg)


#: Equidistant 180° lens with the image circle inscribed: Radiance's ``-vta -vh 180 -vv 180``.
DEFAULT_LENS = FisheyeLens()


def _as_lens(lens: object) -> FisheyeLens:
    """``lens`` itself, or a clear error when something else was passed."""
    if not isinstance(lens, FisheyeLens):
        raise TypeError(
            f"expected a FisheyeLens for the lens geometry, got {lens!r}; "
            "e.g. FisheyeLens('equisolid', 180.0, centre_px=(cx, cy), radius_px=r)"
        )
    return lens
