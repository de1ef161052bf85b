"""How far inside a window's edges the camera sees the sun: the hours a tape measure decides.

The sun disc is in the camera's view when the line from the camera to the sun
leaves the room through a window's opening.  Where that line passes a few
centimetres from the opening's edge, whether the disc is seen, and with it
most of the hour's glare, rests on edge positions that a site file written by
eye gets wrong by 5–10 cm.  No fit to a month of captures can settle the
edges of a year: the sun crosses each edge at other azimuths in other months,
and at 128 × 64 a window 8 m away moves by a fifth of a pixel when its edge
moves 8 cm.  So such hours are marked, not guessed: on the validation room
deep_east written by eye (the window 8 cm off), one test hour in 150, its sun
5 cm beyond the real window's edge and 3 cm inside the written one, took the
year's DGP r² from 0.995 to 0.930.

For every hour, :func:`sun_edges` gives the signed distance on the window's
plane from the sun's line to the nearest edge of the opening (positive inside)
and marks the hours where, seen from the camera, the sun disc comes within the
angle that the site file's tolerance subtends at the nearest point of the
opening's outline.  Only the window openings are measured: the top of a
building outside decides in the same way whether the sun is seen, and the
room fit (:mod:`ndfield.model.learn.crude.room_fit`) places it to half a
metre only.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ndfield.geometry import direction_from_angles
from ndfield.model.inputs.room import RoomModel

__all__ = ["EDGE_TOLERANCE_M", "SUN_RADIUS_RAD", "SunEdges", "sun_edges"]

#: How far a window's edge in a site file written by hand may lie from the real one [m].
EDGE_TOLERANCE_M = 0.10
#: Angular radius of the sun disc [rad] (0.2665°).
SUN_RADIUS_RAD = 0.004651


@dataclasses.dataclass(frozen=True)
class SunEdges:
    """The sun's line against the window openings, per hour.

    Attributes
    ----------
    margin_m : ndarray (N,)
        Signed distance on the window's plane from the line camera → sun centre to
        the nearest edge of the opening [m]: positive inside it, negative outside;
        NaN where the sun is below the horizon or the line meets no window's wall.
    at_edge : ndarray (N,) bool
        Seen from the camera, the sun disc comes within the angle the tolerance
        subtends at the nearest point of the opening's outline: whether the sun is
        seen rests on the edges' positions.
    """

    margin_m: NDArray[np.float64]
    at_edge: NDArray[np.bool_]


def sun_edges(
    room: RoomModel,
    camera_m: ArrayLike,
    altitude_deg: ArrayLike,
    azimuth_deg: ArrayLike,
    *,
    tolerance_m: float = EDGE_TOLERANCE_M,
) -> SunEdges:
    """Where the camera's line to the sun passes each hour's window edges (module docstring).

    Parameters
    ----------
    room : RoomModel
        The crude room.
    camera_m : (x, y, z)
        Camera position in room coordinates [m].
    altitude_deg, azimuth_deg : array_like (N,)
        Sun position [deg] (azimuth clockwise from north).
    tolerance_m : float
        How far the site file's edges may be off [m].
    """
    alt = np.atleast_1d(np.asarray(altitude_deg, dtype=np.float64))
    az = np.atleast_1d(np.asarray(azimuth_deg, dtype=np.float64))
    camera = np.asarray(camera_m, dtype=np.float64)
    sun = room.to_room(direction_from_angles(az, alt))
    margin = np.full(len(alt), -np.inf)
    near = np.full(len(alt), np.inf)  # how close the disc's edge comes to that window's [rad]
    for window in room.windows:
        # the sun is seen through the opening it is deepest inside; outside all, the
        # nearest opening is the one whose edge decides
        m, gap_rad = _window_margin(room, window, camera, sun, tolerance_m)
        deeper = m > margin
        margin, near = np.where(deeper, m, margin), np.where(deeper, gap_rad, near)
    margin = np.where(np.isfinite(margin) & (alt >= 0.0), margin, np.nan)
    at_edge = np.isfinite(margin) & (near <= 0.0)
    return SunEdges(margin, at_edge)


def _window_margin(room, window, camera, sun, tolerance_m):
    """Signed margin [m] of the sun's line in one opening, and the angle [rad] by which the
    disc clears the nearest edge once that edge may move by ``tolerance_m`` (<= 0: it may
    not clear it)."""
    _, plane, u_lo, u_hi, z_lo, z_hi = room.window_rectangle(window)
    axis = window.normal_axis
    other = 1 - axis  # the wall's horizontal axis
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (plane - camera[axis]) / sun[:, axis]
    ahead = np.isfinite(t) & (t > 0)
    hit = camera + np.where(ahead, t, 0.0)[:, None] * sun
    u, z = hit[:, other], hit[:, 2]
    to_edge = np.stack([u - u_lo, u_hi - u, z - z_lo, z_hi - z])
    inside = to_edge.min(axis=0)
    beyond = np.hypot(
        np.maximum(u_lo - u, 0) + np.maximum(u - u_hi, 0),
        np.maximum(z_lo - z, 0) + np.maximum(z - z_hi, 0),
    )
    margin = np.where(ahead, np.where(inside > 0, inside, -beyond), -np.inf)
    # the nearest point of the opening's outline, and the angle to it from the camera
    nearest = to_edge.argmin(axis=0)  # 0, 1: the sides; 2, 3: sill and head
    edge_u = np.where(nearest == 0, u_lo, u_hi)
    edge_z = np.where(nearest == 2, z_lo, z_hi)
    on_u = nearest < 2
    q_u = np.where(inside > 0, np.where(on_u, edge_u, u), np.clip(u, u_lo, u_hi))
    q_z = np.where(inside > 0, np.where(on_u, z, edge_z), np.clip(z, z_lo, z_hi))
    q = np.empty_like(hit)
    q[:, axis], q[:, other], q[:, 2] = plane, q_u, q_z
    to_q = q - camera
    dist = np.linalg.norm(to_q, axis=1)
    cos = np.clip(np.einsum("ij,ij->i", to_q, sun) / dist, -1.0, 1.0)
    gap_rad = np.arccos(cos) - SUN_RADIUS_RAD - np.arctan(tolerance_m / dist)
    return margin, np.where(ahead, gap_rad, np.inf)
