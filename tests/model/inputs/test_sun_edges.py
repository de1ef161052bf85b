"""Tests of the sun's line against the window edges (ndfield.model.inputs.sun_edges)."""

from __future__ import annotations

import numpy as np
import pytest

from ndfield.geometry import angles_from_direction
from ndfield.model.inputs.room import RoomModel, Window
from ndfield.model.inputs.sun_edges import EDGE_TOLERANCE_M, sun_edges
from ndfield.model.inputs.sunpatch import SunPatchRenderer

CAM = np.array([3.0, 5.0, 1.5])  # room coordinates [m]; the opening is 5 m away
# front wall (y = 10 m) facing south; the opening spans x 2-4 m, z 1-2 m
ROOM = RoomModel(6.0, 10.0, 3.0, 180.0, windows=(Window("front", 2.0, 1.0, 2.0, 1.0, 0.6),))


def _sun_toward(points_room_m) -> tuple[np.ndarray, np.ndarray]:
    """Sun (altitude, azimuth) [deg] whose line from the camera meets these room points."""
    d = np.atleast_2d(points_room_m) - CAM
    az, alt = angles_from_direction(ROOM.to_world(d / np.linalg.norm(d, axis=1, keepdims=True)))
    return alt, az


@pytest.mark.parametrize(
    ("point", "margin_m", "at_edge"),
    [
        ((3.0, 10.0, 1.5), 0.5, False),  # the centre: half a metre to the top and sill
        ((3.0, 10.0, 1.97), 0.03, True),  # 3 cm below the head
        ((4.05, 10.0, 1.5), -0.05, True),  # 5 cm beyond the side: the tape decides
        ((4.5, 10.0, 1.5), -0.5, False),  # half a metre beyond: hidden whatever the tape
        ((4.03, 10.0, 2.04), -0.05, True),  # beyond a corner: the distance to the corner
    ],
)
def test_margin_on_the_window_plane(point, margin_m, at_edge):
    alt, az = _sun_toward(point)
    edges = sun_edges(ROOM, CAM, alt, az)
    assert edges.margin_m[0] == pytest.approx(margin_m, abs=1e-9)
    assert bool(edges.at_edge[0]) is at_edge


def test_tolerance_and_night():
    alt, az = _sun_toward([(3.0, 10.0, 1.8), (3.0, 10.0, 1.5)])
    wide = sun_edges(ROOM, CAM, alt, az, tolerance_m=0.3)  # 20 cm from the head
    assert wide.at_edge.tolist() == [True, False]
    assert not sun_edges(ROOM, CAM, alt, az).at_edge.any()
    # below the horizon, behind the window wall: no line, no flag
    night = sun_edges(ROOM, CAM, [-5.0, 30.0], [180.0, 0.0])
    assert np.isnan(night.margin_m).all() and not night.at_edge.any()


def test_margin_sign_agrees_with_the_rendered_sun_disc():
    """Away from the edges, the sun disc is drawn exactly when the line passes inside."""
    rng = np.random.default_rng(3)
    points = np.column_stack(
        [rng.uniform(1.0, 5.0, 400), np.full(400, 10.0), rng.uniform(0.5, 2.5, 400)]
    )
    alt, az = _sun_toward(points)
    edges = sun_edges(ROOM, CAM, alt, az, tolerance_m=0.0)
    disc = SunPatchRenderer(ROOM, CAM, 128, 64).sun_disc_many(alt, az, np.full(len(alt), 8e4))
    seen = disc.reshape(len(alt), -1).sum(axis=1) > 0
    clear = ~edges.at_edge
    assert clear.sum() > 300 and edges.at_edge.sum() > 0
    assert np.array_equal(seen[clear], edges.margin_m[clear] > 0)
    # the flagged band is about a disc radius plus the tolerance wide on the plane
    wide = sun_edges(ROOM, CAM, alt, az)
    assert np.all(np.abs(wide.margin_m[wide.at_edge]) < EDGE_TOLERANCE_M + 0.05)
