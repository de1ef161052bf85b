"""Tests for model/view_projector.py against ndfield.projections.panorama_to_fisheye."""

from __future__ import annotations

import numpy as np
import pytest

from ndfield.model.view_projector import FisheyeViewProjector
from ndfield.projections import panorama_to_fisheye


def _smooth_panorama(width=64):
    height = width // 2
    el = np.radians(90 - (np.arange(height) + 0.5) / height * 180)[:, None]
    az = np.radians((np.arange(width) + 0.5) / width * 360)[None, :]
    return (1000 + 800 * np.sin(el) + 300 * np.cos(az) * np.cos(el)).astype(np.float32)


@pytest.mark.parametrize("yaw", [0.0, 36.0, 180.0, 300.0])
def test_matches_the_general_projection(yaw):
    pano = _smooth_panorama()
    ours, ok = FisheyeViewProjector(64, 96).project(pano, yaw)
    ref, ref_ok = panorama_to_fisheye(pano, yaw, 0.0, 96)
    both = ok & ref_ok
    assert both.sum() > 0.7 * 96 * 96
    rel = np.abs(ours[both] - ref[both]) / ref[both]
    # identical sampling except next to the poles, where the general projection
    # continues across the pole and this one clamps to the last row
    assert np.median(rel) < 1e-3 and np.percentile(rel, 98) < 0.01 and rel.max() < 0.05


def test_batched_equals_single_and_marks_invalid_pixels():
    pano = np.stack([_smooth_panorama(), 2 * _smooth_panorama()])
    valid = np.ones(pano.shape[1:], dtype=bool)
    valid[:, 32:] = False  # the western half holds no data
    projector = FisheyeViewProjector(64, 48)
    views, ok = projector.project(pano, 90.0, valid=valid)
    single, _ = projector.project(pano[1], 90.0, valid=valid)
    np.testing.assert_allclose(views[1], single, rtol=1e-6)
    east, east_ok = projector.project(pano, 270.0, valid=valid)
    assert ok.any() and not east_ok.any() and east.max() == 0.0
    assert np.all(views >= 0)


def test_wrong_size_is_refused():
    with pytest.raises(ValueError):
        FisheyeViewProjector(64, 48).project(np.zeros((16, 32)), 0.0)
