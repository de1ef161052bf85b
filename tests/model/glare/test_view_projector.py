"""Tests for model/glare/view_projector.py against ndfield.geometry.panorama_to_fisheye."""

from __future__ import annotations

import numpy as np
import pytest

from ndfield.geometry import panorama_to_fisheye
from ndfield.model.glare.view_projector import FisheyeViewProjector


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


def dense_operator_by_definition(width, size_px, yaw, pitch, s=3):
    """The resampling matrix summed sub-sample by sub-sample (no vectorised coalescing)."""
    from ndfield.geometry import camera_basis, equirect_pixels_from_directions

    h = width // 2
    right, up, forward = camera_basis(yaw, pitch)
    dense = np.zeros((size_px * size_px, width * h))
    r = size_px / 2.0
    for i in range(size_px):
        for j in range(size_px):
            for a in range(s):
                for b in range(s):
                    x, y = j + (b + 0.5) / s, i + (a + 0.5) / s
                    dx, dy = x - r, r - y
                    rho = np.hypot(dx, dy)
                    if rho > r:
                        continue
                    theta = rho / r * np.pi / 2
                    d = np.sin(theta) / rho if rho > 0 else 0.0
                    cam = np.array([dx * d, dy * d, np.cos(theta)])
                    world = cam[0] * right + cam[1] * up + cam[2] * forward
                    sx, sy = equirect_pixels_from_directions(world, width)
                    fx, fy = float(sx) - 0.5, min(max(float(sy) - 0.5, 0.0), h - 1.0)
                    x0, y0 = int(np.floor(fx)), int(np.floor(fy))
                    ax, ay = fx - x0, fy - y0
                    dens = np.sin(theta) / theta if theta > 0 else 1.0
                    for yy, xx, wgt in (
                        (y0, x0, (1 - ax) * (1 - ay)),
                        (y0, x0 + 1, ax * (1 - ay)),
                        (min(y0 + 1, h - 1), x0, (1 - ax) * ay),
                        (min(y0 + 1, h - 1), x0 + 1, ax * ay),
                    ):
                        dense[i * size_px + j, yy * width + xx % width] += wgt * dens
    sums = dense.sum(axis=1, keepdims=True)
    return dense / np.where(sums > 0, sums, 1.0)


def as_dense(op):
    dense = np.zeros((op.n_fisheye, op.n_panorama))
    rows = np.repeat(np.arange(op.n_fisheye), np.diff(op.indptr))
    np.add.at(dense, (rows, op.indices), op.data)
    return dense


@pytest.mark.parametrize("yaw, pitch", [(0.0, 0.0), (123.0, 10.0), (350.0, 80.0), (45.0, -85.0)])
def test_operator_equals_its_definition(yaw, pitch):
    # includes views across the panorama seam (columns wrap) and over both poles
    op = FisheyeViewProjector(16, 12).operator(yaw, pitch)
    np.testing.assert_allclose(
        as_dense(op), dense_operator_by_definition(16, 12, yaw, pitch), atol=1e-12
    )


def test_operator_rows_are_convex_and_unique():
    op = FisheyeViewProjector(64, 96).operator(200.0, 20.0)
    assert (op.data > 0).all()
    counts = np.diff(op.indptr)
    sums = np.add.reduceat(op.data, op.indptr[:-1][counts > 0])
    np.testing.assert_allclose(sums, 1.0, rtol=1e-12)
    assert op.circle.reshape(-1)[counts == 0].sum() == 0  # every pixel of the circle is fed
    for i in np.flatnonzero(counts > 0)[::37]:
        cols = op.indices[op.indptr[i] : op.indptr[i + 1]]
        assert (np.diff(cols) > 0).all()


def test_transpose_apply_gives_weighted_view_sums():
    pano = _smooth_panorama() * np.random.default_rng(3).uniform(0.5, 2.0, (32, 64))
    projector = FisheyeViewProjector(64, 80)
    view, ok = projector.project(pano.astype(np.float32), 30.0)
    w = np.random.default_rng(4).uniform(0.0, 1.0, 80 * 80) * ok.reshape(-1)
    pano_w = projector.operator(30.0).transpose_apply(w)
    assert pano_w.shape == (32 * 64,)
    np.testing.assert_allclose(pano_w @ pano.reshape(-1), w @ view.reshape(-1), rtol=1e-6)


def test_rows_near_cover_every_fed_pixel_and_values_match():
    projector = FisheyeViewProjector(64, 100)
    op = projector.operator(90.0, 5.0)
    rng = np.random.default_rng(5)
    pano = rng.uniform(0.0, 100.0, 32 * 64).astype(np.float32)
    for hot in (np.array([0]), np.array([5 * 64 + 20, 5 * 64 + 21]), rng.choice(2048, 40)):
        indicator = np.zeros((32 * 64, 1), np.float32)
        indicator[hot] = 1.0
        fed = np.flatnonzero(op.apply(indicator)[:, 0] > 0)
        near = op.rows_near(hot)
        assert np.isin(fed, near).all() and (np.diff(near) > 0).all()
        full = op.apply(pano[:, None])[:, 0]
        np.testing.assert_allclose(op.row_values(near, pano), full[near], rtol=1e-5, atol=1e-4)
    assert op.rows_near(np.zeros(0, int)).size == 0


def test_view_mask_is_the_projection_mask():
    projector = FisheyeViewProjector(64, 48)
    valid = np.ones((32, 64), bool)
    valid[10:20, 30:50] = False
    _, ok = projector.project(_smooth_panorama(), 250.0, valid=valid)
    np.testing.assert_array_equal(projector.view_mask(250.0, 0.0, valid), ok)
    np.testing.assert_array_equal(projector.view_mask(250.0), projector.operator(250.0).circle)


@pytest.mark.parametrize("width, size_px", [(64, 100), (128, 512), (64, 37)])
def test_values_near_equal_rows_near_and_row_values(width, size_px):
    projector = FisheyeViewProjector(width, size_px)
    rng = np.random.default_rng(size_px)
    pano = rng.uniform(0.0, 5000.0, width * width // 2).astype(np.float32)
    for yaw, pitch in ((0.0, 0.0), (117.0, 20.0)):
        op = projector.operator(yaw, pitch)
        for hot in (np.array([3]), rng.choice(pano.size, 60), np.flatnonzero(pano > 4000)):
            rows, values = op.values_near(hot, pano)
            near = op.rows_near(hot)
            np.testing.assert_array_equal(rows, near)
            np.testing.assert_array_equal(values, op.row_values(near, pano))  # bit for bit
    rows, values = op.values_near(np.zeros(0, int), pano)
    assert rows.size == 0 and values.size == 0
