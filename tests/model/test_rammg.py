"""RAMMG contrast (Rizzi et al. 2004): known cases."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ndfield.model.rammg import level_contrast_rizzi2004, rammg_rizzi2004

D = 1 / math.sqrt(2)  # diagonal weight


def test_constant_image_is_zero():
    assert rammg_rizzi2004(np.full((32, 64), 123.0)) == 0.0
    assert rammg_rizzi2004(np.full((32, 64), 123.0), scale="luminance") == 0.0


def test_checkerboard_level_zero_analytic():
    # 1-px checkerboard of 0 and 1: every edge neighbour differs, no diagonal one does.
    # Interior pixel: 4 / (4 + 4D); border pixel: 3 / (3 + 2D); corner: 2 / (2 + D).
    n = 8
    board = (np.indices((n, n)).sum(axis=0) % 2).astype(float)
    interior, border, corner = (n - 2) ** 2, 4 * (n - 2), 4
    expected = (interior * 4 / (4 + 4 * D) + border * 3 / (3 + 2 * D) + corner * 2 / (2 + D)) / n**2
    assert float(level_contrast_rizzi2004(board)) == pytest.approx(expected, rel=1e-12)
    # Coarser levels are uniform (2x2 means of a 1-px board are all 0.5), and an
    # 8 px board only has 3 levels (8, 4, 2 px), so RAMMG = level 0 / 3.
    value = rammg_rizzi2004(board, levels=5, scale="luminance")
    assert value == pytest.approx(expected / 3, rel=1e-12)


def test_block_checkerboard_all_levels():
    # 8 px blocks: 2x2 box means keep a block board exact, so level l is the same
    # board with 8 / 2^l px blocks at 64 / 2^l px.
    size = 64
    block = 8
    yy, xx = np.indices((size, size))
    board = (((yy // block) + (xx // block)) % 2).astype(float)
    ours = rammg_rizzi2004(board, levels=4, scale="luminance")
    values = []
    for level in range(4):
        b = block >> level
        s = size >> level
        g = (((np.indices((s, s))[0] // b) + (np.indices((s, s))[1] // b)) % 2).astype(float)
        values.append(float(level_contrast_rizzi2004(g)))
    assert ours == pytest.approx(np.mean(values), rel=1e-12)
    assert values[0] < values[1] < values[2] < values[3]  # blocks shrink, edges grow


def test_log_scale_is_exposure_invariant():
    rng = np.random.default_rng(1)
    lum = 10 ** rng.uniform(0, 4, (32, 64))
    assert rammg_rizzi2004(lum) == pytest.approx(rammg_rizzi2004(lum * 37.0), rel=1e-12)
    assert rammg_rizzi2004(lum * 2, scale="luminance") == pytest.approx(
        2 * rammg_rizzi2004(lum, scale="luminance"), rel=1e-12
    )


def test_two_level_step_value():
    # A vertical step of one decade between columns 3 and 4.
    lum = np.ones((4, 8))
    lum[:, 4:] = 10.0
    got = float(level_contrast_rizzi2004(np.log10(lum)))
    # Pixels next to the step: weight 1 + 2D of 4 + 4D across it in inner rows,
    # 1 + D of 3 + 2D in the top and bottom rows; all other pixels see no contrast.
    rows_inner, rows_edge = 2, 2
    inner = (1 + 2 * D) / (4 + 4 * D)
    edge = (1 + D) / (3 + 2 * D)
    expected = 2 * (rows_inner * inner + rows_edge * edge) / lum.size
    assert got == pytest.approx(expected, rel=1e-12)


def test_mask_excludes_pixels():
    lum = np.full((16, 16), 100.0)
    lum[:, :4] = 1e5  # outside the mask: ignored entirely
    valid = np.ones((16, 16), bool)
    valid[:, :4] = False
    assert rammg_rizzi2004(lum, valid=valid) == 0.0
    assert rammg_rizzi2004(lum) > 0.0


def test_wrap_columns_joins_panorama_seam():
    lum = np.ones((8, 16))
    lum[:, 0] = 10.0  # a seam between column 0 and column 15 only with wrap-around
    assert rammg_rizzi2004(lum, levels=1, wrap_columns=True) > rammg_rizzi2004(lum, levels=1)


def test_batch_matches_single():
    rng = np.random.default_rng(5)
    stack = 10 ** rng.uniform(0, 3, (3, 32, 64))
    batch = rammg_rizzi2004(stack)
    assert batch.shape == (3,)
    for i in range(3):
        assert batch[i] == pytest.approx(rammg_rizzi2004(stack[i]), rel=1e-12)


def test_bad_input():
    with pytest.raises(ValueError, match="NaN"):
        rammg_rizzi2004(np.array([[1.0, np.nan], [1.0, 1.0]]))
    with pytest.raises(ValueError, match="levels"):
        rammg_rizzi2004(np.ones((4, 4)), levels=0)
    with pytest.raises(ValueError, match="no valid"):
        rammg_rizzi2004(np.ones((4, 4)), valid=np.zeros((4, 4), bool))
