"""Tests of ndfield/geometry/solid_angles.py: panorama, fisheye and projected solid angles."""

from __future__ import annotations

import numpy as np
import pytest

from ndfield import geometry as geo

WIDE = [("equidistant", 190.0), ("equisolid", 190.0), ("stereographic", 190.0)]
ALL_180 = [(name, 180.0) for name in geo.PROJECTIONS]


@pytest.mark.parametrize("projection,fov_deg", ALL_180 + WIDE + [("equidistant", 120.0)])
def test_fisheye_solid_angles_sum(projection, fov_deg):
    omega = geo.fisheye_solid_angles(97, geo.FisheyeLens(projection, fov_deg))
    expected = 2 * np.pi * (1 - np.cos(np.radians(fov_deg / 2)))
    assert omega.sum() == pytest.approx(expected, rel=1e-6)
    assert omega.min() >= 0
    if fov_deg == 180.0:
        assert omega.sum() == pytest.approx(2 * np.pi, rel=1e-9)


def test_fisheye_solid_angles_off_centre_circle():
    omega = geo.fisheye_solid_angles(
        (90, 120), geo.FisheyeLens("equisolid", 180.0, centre_px=(61.7, 44.2), radius_px=40.1)
    )
    assert omega.sum() == pytest.approx(2 * np.pi, rel=1e-9)


def test_fisheye_solid_angles_match_density():
    """Interior pixels: ω ≈ (sin t / ρ)(dt/dρ) · 1 px², to second order."""
    n = 200
    omega = geo.fisheye_solid_angles(n, geo.FisheyeLens("equidistant", 180.0))
    k = (np.pi / 2) / (n / 2)
    c = np.arange(n) + 0.5 - n / 2
    rho = np.hypot(c[None, :], c[:, None])
    density = np.sin(k * rho) / rho * k
    inner = rho < 0.9 * n / 2
    np.testing.assert_allclose(omega[inner], density[inner], rtol=1e-4)


@pytest.mark.parametrize("projection,fov_deg", ALL_180 + WIDE)
def test_projected_solid_angles_sum_to_pi(projection, fov_deg):
    weights = geo.fisheye_projected_solid_angles(64, geo.FisheyeLens(projection, fov_deg))
    assert weights.sum() == pytest.approx(np.pi, rel=1e-9)


@pytest.mark.parametrize("width", [2, 16, 128, 1000])
def test_equirect_solid_angles_sum(width):
    omega = geo.equirect_solid_angles(width)
    assert omega.shape == (width // 2, width)
    assert omega.sum() == pytest.approx(4 * np.pi, rel=1e-12)
