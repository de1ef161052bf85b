"""The fisheye geometry of a picture from its Radiance ``VIEW=`` line, as evalglare reads it.

evalglare evaluates a square picture taken with an angular (``-vta``) or
hemispherical (``-vth``) fisheye of equal horizontal and vertical field of view,
without view shift or lift; the view-up vector decides which way "up" lies in
the picture (the position index of Guth and Iwata depends on it).

Public objects
--------------
* :func:`fisheye_geometry_of_view` - geometry of a square fisheye picture and its view
* :func:`view_up_in_frame` - the up vector in the view's own (right, up, forward) frame
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ndfield.io.radiance_view import RadianceView, parse_view
from ndfield.model.glare.dgp import FisheyeGeometry, GlareViewError, fisheye_geometry_radiance

__all__ = ["fisheye_geometry_of_view", "view_up_in_frame"]


def view_up_in_frame(vd: ArrayLike, vu: ArrayLike) -> NDArray[np.float64]:
    """The view-up vector in the view's frame (right ``h``, up ``v``, forward ``d``).

    Parameters
    ----------
    vd, vu : array_like, shape (3,)
        Radiance's ``-vd`` and ``-vu`` vectors (any length, not parallel).

    Returns
    -------
    ndarray, shape (3,)
        Components of the unit up vector along ``h = d × u``, ``v = h × d`` and ``d``.

    >>> view_up_in_frame((0, 1, 0), (0, 0, 1)).round(12).tolist()
    [0.0, 1.0, 0.0]
    """
    vdir = np.asarray(vd, dtype=np.float64)
    vdir = vdir / np.linalg.norm(vdir)
    up = np.asarray(vu, dtype=np.float64)
    up = up / np.linalg.norm(up)
    hvec = np.cross(vdir, up)
    if np.linalg.norm(hvec) < 1e-9:
        raise ValueError("view up is parallel to the view direction")
    hvec /= np.linalg.norm(hvec)
    vvec = np.cross(hvec, vdir)
    return np.array([up @ hvec, up @ vvec, up @ vdir])


def fisheye_geometry_of_view(
    view: RadianceView | str, width_px: int, height_px: int, source: str = "picture"
) -> FisheyeGeometry:
    """Geometry of a square fisheye picture described by a Radiance view.

    Parameters
    ----------
    view : RadianceView or str
        The picture's view (a ``VIEW=`` value is parsed with
        :func:`ndfield.io.radiance_view.parse_view`).
    width_px, height_px : int
        Picture size [px]; must be equal.
    source : str
        Name of the picture, for messages.

    Returns
    -------
    FisheyeGeometry
        evalglare's pixel directions and solid angles, with the view's up vector.

    Raises
    ------
    GlareViewError
        A view evalglare cannot evaluate (not ``-vta``/``-vth``, unequal ``-vh``
        and ``-vv``, shifted, a picture that is not square); the message names
        ``source``.
    """
    try:
        parsed = parse_view(view) if isinstance(view, str) else view
    except ValueError as error:
        raise GlareViewError(f"{source}: {error}") from None
    text = parsed.format()
    if parsed.type not in ("a", "h"):
        raise GlareViewError(
            f"{source}: view type -vt{parsed.type} is not supported "
            "(angular -vta or hemispherical -vth fisheyes)"
        )
    if not {"vh", "vv"} <= parsed.given or parsed.vh != parsed.vv:
        raise GlareViewError(f"{source}: fisheye needs equal -vh and -vv, got {text!r}")
    if parsed.vs or parsed.vl:
        raise GlareViewError(f"{source}: shifted views (-vs/-vl) are not supported")
    if height_px != width_px:
        raise GlareViewError(f"{source}: fisheye must be square, is {width_px}x{height_px}")
    try:
        geometry = fisheye_geometry_radiance(width_px, parsed.type, parsed.vh)
    except ValueError as error:
        raise GlareViewError(f"{source}: {error}") from None
    vup = view_up_in_frame(parsed.vd, parsed.vu)
    if not np.allclose(vup, geometry.vup):
        geometry = dataclasses.replace(geometry, vup=vup)
    return geometry
