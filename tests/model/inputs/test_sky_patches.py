"""Tests for model/inputs/sky_patches.py."""

from __future__ import annotations

import numpy as np
import pytest

from ndfield.model.inputs.sky_patches import sky_patches_reinhart
from ndfield.model.inputs.sky_perez1993 import sky_parameters_perez1993


@pytest.mark.parametrize(("mf", "count"), [(1, 145), (2, 577), (4, 2305)])
def test_patch_counts_and_solid_angles(mf, count):
    sky = sky_patches_reinhart(mf)
    assert sky.count == count and sky.columns == count + 1
    assert sky.solid_angle_sr.sum() == pytest.approx(2 * np.pi, rel=1e-12)
    assert sky.horizontal_weight_sr.sum() == pytest.approx(np.pi, rel=1e-12)


def test_tregenza_bands_are_12_degrees_with_a_6_degree_cap():
    sky = sky_patches_reinhart(1)
    np.testing.assert_allclose(np.diff(sky.band_lo_deg), 12.0)
    assert sky.band_lo_deg[-1] == pytest.approx(84.0) and sky.band_hi_deg[-1] == 90.0
    assert sky.band_count.tolist() == [30, 30, 24, 24, 18, 12, 6, 1]
    # patches of one band have one solid angle, about 0.0433 sr on average overall
    assert sky.solid_angle_sr.mean() == pytest.approx(2 * np.pi / 145)


def test_every_sample_falls_in_its_own_patch():
    sky = sky_patches_reinhart(2)
    dirs = sky.sample_directions(3)
    np.testing.assert_array_equal(
        sky.index_of(dirs.reshape(-1, 3)), np.repeat(np.arange(sky.count), 9)
    )
    assert sky.index_of([0.3, 0.2, -0.1]) == sky.count  # below the horizon: the ground


def test_patch_centres_point_into_their_patches():
    sky = sky_patches_reinhart(1)
    np.testing.assert_array_equal(sky.index_of(sky.centre_directions()), np.arange(145))
    east_by_north = [np.sin(np.radians(84.0)), np.cos(np.radians(84.0)), 0.01]
    assert sky.index_of(east_by_north) == 7  # patches of 12° from north (centred), eastward


def test_sky_vector_carries_the_diffuse_illuminance():
    """Σ_k L_k ∫ sin(alt) dΩ is the Perez sky's diffuse horizontal illuminance."""
    params = sky_parameters_perez1993([0.0, 600.0], [200.0, 90.0], [30.0, 45.0], [180.0, 200.0],
                                      [80, 170])  # fmt: skip
    sky = sky_patches_reinhart(1)
    vector = sky.luminance(params, samples=6)
    e_dh = vector[:, :-1] @ sky.horizontal_weight_sr
    np.testing.assert_allclose(e_dh, params.diffuse_horizontal_lux, rtol=0.02)
    np.testing.assert_allclose(vector[:, -1], params.ground_lum_cdm2)


def test_bad_subdivision_is_refused():
    with pytest.raises(ValueError, match="MF"):
        sky_patches_reinhart(0)
