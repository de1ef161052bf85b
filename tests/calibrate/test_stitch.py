"""Stitching fisheyes into panoramas: accuracy, seams, north, refinement, single shot."""

from __future__ import annotations

import numpy as np
import pytest

from ndfield.calibrate.illuminance import ev_panorama_lux
from ndfield.calibrate.stitch import (
    RotationRefinement,
    rotation_angles_deg,
    shot_rotation,
    stitch_fisheyes,
)
from ndfield.geometry import (
    FisheyeLens,
    direction_from_angles,
    equirect_directions,
    equirect_solid_angles,
    fisheye_to_panorama,
    panorama_resize,
    panorama_to_fisheye,
)

WIDTH = 256  # output panorama width [px]
SIZE = 256  # fisheye size [px]
FOV = 190.0  # [deg]
LENS = FisheyeLens("equidistant", FOV)
HEADING = 30.0  # [deg east of north]


def _scene(width: int = 1024, seed: int = 3) -> np.ndarray:
    """Sky brighter than the ground, covered with random cells of a 3-D grid (texture).

    The cells are cut from a grid over the direction vectors, so the texture is equally
    fine everywhere on the sphere (an equirectangular grid would crowd at the poles).
    """
    rng = np.random.default_rng(seed)
    dirs = equirect_directions(width)
    base = np.where(dirs[..., 2] > 0, 3000.0 + 5000.0 * dirs[..., 2], 800.0)
    tex = np.zeros(dirs.shape[:2])
    for cells, amp in ((30, 0.6), (8, 1.0)):
        idx = np.minimum(((dirs + 1.0) / 2.0 * cells).astype(int), cells - 1)
        values = rng.random((cells, cells, cells))
        tex += amp * values[idx[..., 0], idx[..., 1], idx[..., 2]]
    lum = base * np.exp(1.2 * (tex - tex.mean()))  # [cd/m2]
    return np.repeat((lum / 179.0)[..., None], 3, axis=-1).astype(np.float32)


@pytest.fixture(scope="module")
def truth() -> np.ndarray:
    return _scene()


@pytest.fixture(scope="module")
def reference(truth) -> np.ndarray:
    return panorama_resize(truth, WIDTH)[0]


def _shots(pano, yaws, errors=None, heading=HEADING, size=SIZE):
    errors = errors or [0.0] * len(yaws)
    return [
        panorama_to_fisheye(pano, heading + y + e, 0.0, size, LENS, supersample=4)[0]
        for y, e in zip(yaws, errors, strict=True)
    ]


def _rel_error(result, reference):
    return np.abs(result.pano[..., 1] / reference[..., 1] - 1.0)


def _seam_band(yaws, heading=HEADING, half_width_deg=2.0):
    """Pixels within ``half_width_deg`` of a seam (equal off-axis angle in two shots)."""
    dirs = equirect_directions(WIDTH)
    fwd = [direction_from_angles(heading + y, 0.0) for y in yaws]
    theta = np.stack([np.degrees(np.arccos(np.clip(dirs @ f, -1, 1))) for f in fwd])
    order = np.sort(theta, axis=0)
    seen_twice = order[1] < FOV / 2.0
    return seen_twice & (np.abs(order[1] - order[0]) < 2 * half_width_deg)


def _far_from_seams(yaws, heading=HEADING, feather_deg=10.0):
    dirs = equirect_directions(WIDTH)
    fwd = [direction_from_angles(heading + y, 0.0) for y in yaws]
    theta = np.stack([np.degrees(np.arccos(np.clip(dirs @ f, -1, 1))) for f in fwd])
    in_ramp = (theta > FOV / 2.0 - feather_deg) & (theta < FOV / 2.0)
    return ~np.any(in_ramp, axis=0)


@pytest.mark.parametrize("yaws", [[0.0, 180.0], [0.0, 120.0, 240.0]], ids=["2x180", "3x120"])
def test_stitch_matches_true_panorama(truth, reference, yaws):
    result = stitch_fisheyes(_shots(truth, yaws), yaws, WIDTH, lens=LENS, heading_deg=HEADING)
    assert result.valid.all()
    assert result.pano.dtype == np.float32 and np.all(result.pano >= 0)
    err = _rel_error(result, reference)
    away = _far_from_seams(yaws)
    assert np.median(err[away]) < 0.05
    assert np.median(err) < 0.05
    # no visible seam: the error along the seams, weighted by solid angle (the pole rows
    # of a panorama are slivers), is no worse than twice the error elsewhere
    seam = _seam_band(yaws)
    omega = equirect_solid_angles(WIDTH)
    assert seam.sum() > 100
    err_seam = np.average(err[seam], weights=omega[seam])
    err_else = np.average(err[~seam], weights=omega[~seam])
    assert err_seam <= 2.0 * err_else
    for got, want in zip(result.yaw_deg, [(HEADING + y) % 360 for y in yaws], strict=True):
        assert abs((got - want + 180) % 360 - 180) < 0.2


def test_seam_is_continuous_across_the_overlap(truth):
    """A uniform scene stitched from two shots is uniform (no step at the seams)."""
    flat = np.full((256, 512, 3), 10.0, dtype=np.float32)
    result = stitch_fisheyes(
        _shots(flat, [0.0, 180.0]),
        [0.0, 180.0],
        WIDTH,
        lens=LENS,
        refine=None,
    )
    assert np.allclose(result.pano[result.valid], 10.0, rtol=1e-4)


def test_north_alignment_and_flux_of_the_sun():
    """A 0.5 deg sun lands at its azimuth and elevation, and Ev survives the stitch."""
    width = 1024
    pano = np.full((width // 2, width, 3), 20.0, dtype=np.float32)
    sun = direction_from_angles(100.0, 20.0)
    pano[equirect_directions(width) @ sun > np.cos(np.radians(0.5))] = 1e6
    yaws = [0.0, 180.0]
    heading = 75.0  # the sun is 25 deg right of the first shot's axis
    shots = _shots(pano, yaws, heading=heading, size=384)
    result = stitch_fisheyes(shots, yaws, WIDTH, lens=LENS, heading_deg=heading, refine=None)
    row, col = np.unravel_index(np.argmax(result.pano[..., 1]), result.valid.shape)
    az = (col + 0.5) / WIDTH * 360.0
    el = 90.0 - (row + 0.5) / (WIDTH // 2) * 180.0
    assert abs(az - 100.0) < 1.5 and abs(el - 20.0) < 1.5
    for yaw in (100.0, 180.0, 10.0):
        ev_true = ev_panorama_lux(pano, yaw, 20.0)
        assert ev_panorama_lux(result.pano, yaw, 20.0) == pytest.approx(ev_true, rel=0.02)
    # the same shots with the heading forgotten put the sun 75 deg too far west
    wrong = stitch_fisheyes(shots, yaws, WIDTH, lens=LENS, heading_deg=0.0, refine=None)
    col_wrong = np.argmax(wrong.pano[..., 1].max(axis=0))
    assert abs((col - col_wrong) - 75.0 / 360.0 * WIDTH) <= 1.0


def test_small_yaw_error_refined_by_feature_matching(truth, reference):
    yaws, errors = [0.0, 120.0, 240.0], [0.0, 2.0, -1.5]
    shots = _shots(truth, yaws, errors)
    plain = stitch_fisheyes(shots, yaws, WIDTH, lens=LENS, heading_deg=HEADING, refine=None)
    assert not plain.refined and plain.corrections_deg == (0.0, 0.0, 0.0)
    refined = stitch_fisheyes(shots, yaws, WIDTH, lens=LENS, heading_deg=HEADING)
    assert refined.refined
    for got, y, e in zip(refined.yaw_deg, yaws, errors, strict=True):
        assert abs((got - (HEADING + y + e) + 180) % 360 - 180) < 0.2
    assert min(refined.inliers.values()) >= 12
    err_plain = np.median(_rel_error(plain, reference))
    err_refined = np.median(_rel_error(refined, reference))
    assert err_refined < 0.05
    assert err_refined < 0.6 * err_plain


def test_full_refinement_recovers_pitch_and_roll(truth, reference):
    """dof="full" also corrects a shot tilted by 1 deg and one rolled by 1 deg."""
    yaws = [0.0, 120.0, 240.0]
    errors = [(0.0, 0.0, 0.0), (2.0, 1.0, 0.0), (-1.5, 0.0, 1.0)]  # yaw, pitch, roll [deg]
    shots = [
        panorama_to_fisheye(
            truth, HEADING + y + e[0], e[1], SIZE, LENS, roll_deg=e[2], supersample=4
        )[0]
        for y, e in zip(yaws, errors, strict=True)
    ]
    full = RotationRefinement("full")
    result = stitch_fisheyes(shots, yaws, WIDTH, lens=LENS, heading_deg=HEADING, refine=full)
    for k, (y, e) in enumerate(zip(yaws, errors, strict=True)):
        assert abs((result.yaw_deg[k] - (HEADING + y + e[0]) + 180) % 360 - 180) < 0.2
        assert result.pitch_deg[k] == pytest.approx(e[1], abs=0.2)
        assert result.roll_deg[k] == pytest.approx(e[2], abs=0.2)
    assert np.median(_rel_error(result, reference)) < 0.02


def test_refinement_beyond_the_limit_is_refused(truth):
    yaws = [0.0, 120.0, 240.0]
    shots = _shots(truth, yaws, [0.0, 3.0, 0.0])
    result = stitch_fisheyes(
        shots,
        yaws,
        WIDTH,
        lens=LENS,
        heading_deg=HEADING,
        refine=RotationRefinement(max_deg=1.0),
    )
    assert any("allowed" in note for note in result.notes)
    assert result.corrections_deg[1] == 0.0
    assert result.yaw_deg[1] == pytest.approx((HEADING + 120.0) % 360)


def test_single_fisheye_marks_hidden_half_invalid(truth, reference):
    shot = _shots(truth, [0.0])
    result = stitch_fisheyes(shot, [0.0], WIDTH, lens=LENS, heading_deg=HEADING)
    omega = equirect_solid_angles(WIDTH)
    seen = omega[result.valid].sum() / omega.sum()
    assert seen == pytest.approx((1 - np.cos(np.radians(FOV / 2))) / 2, abs=0.01)
    behind = direction_from_angles(HEADING + 180.0, 0.0)
    dirs = equirect_directions(WIDTH)
    assert not result.valid[dirs @ behind > 0.2].any()
    assert np.all(result.pano[~result.valid] == 0)
    assert np.median(_rel_error(result, reference)[result.valid]) < 0.05


def test_single_shot_warp_equals_fisheye_to_panorama(truth):
    shot = _shots(truth, [0.0], heading=60.0)[0]
    result = stitch_fisheyes([shot], [0.0], WIDTH, lens=LENS, heading_deg=60.0)
    pano, valid = fisheye_to_panorama(shot, WIDTH, LENS, yaw_deg=60.0)
    assert np.array_equal(valid, result.valid)
    assert np.allclose(pano[valid], result.pano[valid], rtol=1e-5)


def test_rotation_angles_round_trip():
    for yaw, pitch, roll in [(0, 0, 0), (123.0, 10.0, -4.0), (300.0, -35.0, 12.0)]:
        got = rotation_angles_deg(shot_rotation(yaw, pitch, roll))
        assert got == pytest.approx((yaw, pitch, roll), abs=1e-9)


def test_stitch_rejects_mismatched_yaws(truth):
    shots = _shots(truth, [0.0])
    with pytest.raises(ValueError, match="yaw"):
        stitch_fisheyes(shots, [0.0, 180.0], WIDTH, lens=LENS)
    with pytest.raises(ValueError, match="no fisheye"):
        stitch_fisheyes([], [], WIDTH, lens=LENS)
    with pytest.raises(ValueError, match="even"):
        stitch_fisheyes(shots, [0.0], 255, lens=LENS)
