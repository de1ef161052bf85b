"""Tests of ndfield/geometry/fisheye.py: projection formulas and Radiance view strings."""

from __future__ import annotations

import numpy as np
import pytest

from ndfield import geometry as geo

WIDE = [("equidistant", 190.0), ("equisolid", 190.0), ("stereographic", 190.0)]
ALL_180 = [(name, 180.0) for name in geo.PROJECTIONS]


@pytest.mark.parametrize("projection,fov_deg", ALL_180 + WIDE)
def test_angle_radius_round_trip(projection, fov_deg):
    theta = np.linspace(0.0, fov_deg / 2.0, 37)
    rho = geo.radius_from_angle_px(theta, projection, fov_deg, 123.0)
    assert rho[-1] == pytest.approx(123.0, rel=1e-12)
    assert np.all(np.diff(rho) > 0)
    back = geo.angle_from_radius_deg(rho, projection, fov_deg, 123.0)
    np.testing.assert_allclose(back, theta, atol=1e-9)


def test_projection_formulas_known_values():
    # half-way radius of a 180 deg lens: equidistant 45 deg; orthographic asin(0.5) = 30 deg
    assert geo.angle_from_radius_deg(50.0, "equidistant", 180, 100) == pytest.approx(45.0)
    assert geo.angle_from_radius_deg(50.0, "orthographic", 180, 100) == pytest.approx(30.0)
    # equisolid: r = 2 sin(t/2); stereographic: r = 2 tan(t/2)
    expect = np.degrees(2 * np.arcsin(0.5 * 2 * np.sin(np.radians(45)) / 1.0 / 2 * 1.0))
    got = geo.angle_from_radius_deg(50.0, "equisolid", 180, 100)
    assert got == pytest.approx(expect, rel=1e-12)
    r = geo.radius_from_angle_px(45.0, "stereographic", 180, 100)
    assert r == pytest.approx(100 * np.tan(np.radians(22.5)) / np.tan(np.radians(45)))


def test_bad_projection_and_fov():
    with pytest.raises(ValueError, match="unknown fisheye projection"):
        geo.fisheye_directions(8, geo.FisheyeLens("fisheye"))
    with pytest.raises(ValueError, match="orthographic"):
        geo.fisheye_directions(8, geo.FisheyeLens("orthographic", 190.0))


def test_radiance_view_strings():
    assert geo.radiance_view("equidistant", 180) == "-vta -vh 180 -vv 180"
    assert geo.radiance_view("orthographic", 180) == "-vth -vh 180 -vv 180"
    assert geo.radiance_view("equisolid", 180) is None
