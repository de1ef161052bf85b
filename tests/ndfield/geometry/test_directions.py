"""Tests of ndfield/geometry/directions.py: angles, camera bases, pixel grids."""

from __future__ import annotations

import numpy as np
import pytest

from ndfield import geometry as geo

WIDE = [("equidistant", 190.0), ("equisolid", 190.0), ("stereographic", 190.0)]
ALL_180 = [(name, 180.0) for name in geo.PROJECTIONS]


@pytest.mark.parametrize("projection,fov_deg", ALL_180 + WIDE)
def test_pixel_direction_round_trip(projection, fov_deg):
    lens = geo.FisheyeLens(projection, fov_deg, centre_px=(40.3, 38.9), radius_px=36.5)
    kw = dict(yaw_deg=123.0, pitch_deg=35.0, roll_deg=7.0)
    dirs, valid = geo.fisheye_directions((80, 84), lens, **kw)
    np.testing.assert_allclose(np.linalg.norm(dirs, axis=-1), 1.0, atol=1e-12)
    x, y, inside = geo.fisheye_pixels_from_directions(dirs, (80, 84), lens, **kw)
    jj, ii = np.meshgrid(np.arange(84) + 0.5, np.arange(80) + 0.5)
    assert np.all(inside[valid])
    np.testing.assert_allclose(x[valid], jj[valid], atol=1e-7)
    np.testing.assert_allclose(y[valid], ii[valid], atol=1e-7)


def test_image_convention_row0_is_up_col0_is_left():
    dirs, _ = geo.fisheye_directions(
        101, geo.FisheyeLens("equidistant", 180.0), yaw_deg=0.0, pitch_deg=0.0
    )
    np.testing.assert_allclose(dirs[50, 50], [0, 1, 0], atol=0.02)  # centre looks north
    assert dirs[0, 50, 2] > 0.99  # top row looks up
    assert dirs[50, 0, 0] < -0.99  # left column looks west (camera faces north)
    assert dirs[50, 100, 0] > 0.99  # right column looks east


def test_camera_basis_conventions():
    right, up, forward = geo.camera_basis(90.0, 0.0)
    np.testing.assert_allclose(forward, [1, 0, 0], atol=1e-12)  # yaw 90 = east
    np.testing.assert_allclose(right, [0, -1, 0], atol=1e-12)  # right of east is south
    right, up, forward = geo.camera_basis(0.0, 90.0)
    np.testing.assert_allclose(forward, [0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(up, [0, -1, 0], atol=1e-12)  # tilted back: top to the south
    right, up, forward = geo.camera_basis(0.0, 0.0, roll_deg=90.0)
    np.testing.assert_allclose(up, [1, 0, 0], atol=1e-12)  # clockwise roll: up to the right


def test_equirect_directions_convention():
    dirs = geo.equirect_directions(8)
    az, el = geo.angles_from_direction(dirs)
    assert az[0, 0] == pytest.approx(22.5)  # column 0 centre: (0 + 0.5) / 8 * 360
    assert el[0, 0] == pytest.approx(67.5)  # row 0 centre: 90 - 0.5 / 4 * 180
    assert az[3, 7] == pytest.approx(337.5)
    assert el[3, 7] == pytest.approx(-67.5)
    x, y = geo.equirect_pixels_from_directions(dirs, 8)
    np.testing.assert_allclose(x, np.broadcast_to(np.arange(8)[None, :] + 0.5, x.shape), atol=1e-9)
    np.testing.assert_allclose(y, np.broadcast_to(np.arange(4)[:, None] + 0.5, y.shape), atol=1e-9)
