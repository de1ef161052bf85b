"""DGP as evalglare 3.06 computes it: known synthetic cases and proof against the binary."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ndfield.cli import main
from ndfield.io import ImageMeta, write_hdr
from ndfield.io.rgbe import float_to_rgbe, rgbe_to_float
from ndfield.model.glare.dgp import (
    GlareViewError,
    default_view_yaws_deg,
    dgp_batch_wienold2006,
    dgp_class,
    dgp_formula_wienold2006,
    dgp_wienold2006,
    fisheye_geometry_radiance,
    fisheye_geometry_vta,
    geometry_from_arrays,
    low_light_factor_wienold2006,
    position_index_guth_iwata,
    task_luminance,
)
from ndfield.model.glare.panorama_dgp import dgp_panoramas
from ndfield.synthetic.glare_scenes import (
    add_disc,
    add_window,
    direction_yaw_pitch,
    random_glare_scene,
)
from ndfield.units import radiance_from_luminance
from tests.conftest import requires_radiance


def rgbe_quantised(lum: np.ndarray) -> np.ndarray:
    """Grey luminance as it comes back from an RGBE file (what evalglare reads)."""
    rgb = np.repeat((lum / 179.0)[..., None], 3, axis=-1)
    return rgbe_to_float(float_to_rgbe(rgb))[..., 1].astype(np.float64) * 179.0


def disc_scene(yaw_deg=None, pitch_deg=None, size=512, bg=500.0, disc=20000.0, radius=5.0):
    lum = np.full((size, size), bg, np.float32)
    if yaw_deg is not None:
        add_disc(lum, yaw_deg, pitch_deg, radius, disc)
    return rgbe_quantised(lum)


# Published check values (reference/dgp-and-sky.md §2), evalglare 3.06 on 512 px -vta
# pictures of a 500 cd/m² background and one 20,000 cd/m² disc of 5° radius.
TABLE = [
    (None, None, 1568.4, None, 0.2511),
    (0.0, 0.0, 2031.3, 1.002, 0.3570),
    (0.0, 20.0, 2005.4, 2.134, 0.3117),
    (0.0, -20.0, 2005.4, 1.296, 0.3394),
    (30.0, 0.0, 1971.9, 1.460, 0.3311),
    (40.0, 30.0, 1877.2, 4.849, 0.2799),
    (0.0, 60.0, 1801.7, 15.98, 0.2660),
]


@pytest.mark.parametrize("yaw, pitch, ev, posindex, dgp", TABLE)
def test_published_disc_cases(yaw, pitch, ev, posindex, dgp):
    result = dgp_wienold2006(disc_scene(yaw, pitch))
    assert result.ev_lux == pytest.approx(ev, abs=0.06)
    assert result.dgp == pytest.approx(dgp, abs=6e-5)
    if posindex is None:
        assert result.sources == ()
    else:
        assert len(result.sources) == 1
        assert result.sources[0].position_index == pytest.approx(posindex, rel=6e-4)


def test_geometry_hemisphere():
    geo = fisheye_geometry_vta(256)
    assert geo.omega_total_sr == pytest.approx(2 * math.pi, rel=2e-3)
    ev_per_cdm2 = float(geo.ev_weights.astype(np.float64).sum())
    assert ev_per_cdm2 == pytest.approx(math.pi, rel=1e-3)
    # off-axis angle 180° * rho / W at pixel centres
    row, col = 128, 128 + 64  # rho = 64.5 px from the centre
    theta = math.degrees(math.acos(geo.dirs[row, col, 2]))
    assert theta == pytest.approx(180.0 * math.hypot(64.5, 0.5) / 256, abs=1e-9)
    assert not geo.valid[0, 0]  # corners lie beyond 90°


def test_uniform_view_ev_is_pi_l():
    result = dgp_wienold2006(np.full((128, 128), 100.0, np.float32))
    assert result.ev_lux == pytest.approx(100 * math.pi, rel=2e-3)
    assert result.dgp == pytest.approx(5.87e-5 * result.ev_lux + 0.159, abs=1e-12)


def test_formula_constants_and_cap():
    assert float(dgp_formula_wienold2006(0.0)) == pytest.approx(0.159)
    assert float(dgp_formula_wienold2006(1e6)) == 1.0
    ev, gs = 2000.0, 1e6
    expected = 5.87e-5 * ev + 0.092 * math.log10(1 + gs / ev**1.87) + 0.159
    assert float(dgp_formula_wienold2006(ev, gs)) == pytest.approx(expected, rel=1e-12)


def test_dgp_class_boundaries():
    classes = dgp_class([0.35, 0.3501, 0.40, 0.45, 0.4501]).tolist()
    assert classes == ["imperceptible", "perceptible", "perceptible", "disturbing", "intolerable"]


def test_position_index_values():
    assert float(position_index_guth_iwata([0.0, 0.0, 1.0])) == pytest.approx(1.0, abs=1e-3)
    up = position_index_guth_iwata(direction_yaw_pitch(0, 20))
    down = position_index_guth_iwata(direction_yaw_pitch(0, -20))
    assert up > down > 1.0  # Guth above, Iwata/Kikuchi (lower) below
    assert float(position_index_guth_iwata(direction_yaw_pitch(0, 85))) == 16.0  # the cap


def test_low_light_correction():
    lum = disc_scene(0.0, 0.0, size=256, bg=60.0, disc=6000.0)
    plain = dgp_wienold2006(lum)
    corrected = dgp_wienold2006(lum, low_light=True)
    factor = math.exp(0.024 * plain.ev_lux - 4) / (1 + math.exp(0.024 * plain.ev_lux - 4))
    assert plain.ev_lux < 1000
    assert corrected.dgp == pytest.approx(plain.dgp * factor, rel=1e-12)
    assert float(low_light_factor_wienold2006(1500.0)) == 1.0


def test_sun_is_its_own_source():
    lum = np.full((256, 256), 500.0, np.float32)
    add_window(lum, (-25, 25), (-10, 30), 5000.0)
    add_disc(lum, 10, 5, 0.6, 1e7)
    with_peaks = dgp_wienold2006(lum)
    without = dgp_wienold2006(lum, peak_extraction=False)
    assert len(without.sources) == 1
    assert len(with_peaks.sources) == 2
    sun = [s for s in with_peaks.sources if s.peak]
    assert len(sun) == 1 and sun[0].lum_cdm2 == pytest.approx(1e7, rel=1e-6)
    window = [s for s in with_peaks.sources if not s.peak][0]
    assert window.lum_cdm2 == pytest.approx(5000.0, rel=1e-6)
    assert with_peaks.dgp > without.dgp


@pytest.mark.parametrize("gap_deg, n_sources", [(5.0, 1), (5.8, 2)])
def test_merge_within_half_search_radius(gap_deg, n_sources):
    # Two 3° discs whose edges are gap_deg apart; their nearest pixel centres are
    # 5.27° (merged, < r/2 = 5.73°) or 5.98° (kept apart) apart at 512 px.
    lum = np.full((512, 512), 500.0, np.float32)
    add_disc(lum, -(gap_deg / 2 + 3), 0, 3, 20000.0)
    add_disc(lum, gap_deg / 2 + 3, 0, 3, 20000.0)
    assert len(dgp_wienold2006(lum).sources) == n_sources
    # a larger search radius joins them
    assert len(dgp_wienold2006(lum, search_radius_rad=0.25).sources) == 1


def test_source_values_are_omega_weighted():
    lum = np.full((256, 256), 100.0, np.float32)
    add_disc(lum, -8, 0, 3, 10000.0)
    add_disc(lum, -3, 0, 3, 30000.0)  # touching: one source
    geo = fisheye_geometry_vta(256)
    result = dgp_wienold2006(lum)
    assert len(result.sources) == 1
    mask = lum > 2000
    om = geo.omega_sr[mask]
    assert result.sources[0].omega_sr == pytest.approx(om.sum(), rel=1e-12)
    assert result.sources[0].lum_cdm2 == pytest.approx((lum[mask] * om).sum() / om.sum(), 1e-9)
    assert result.sources[0].n_pixels == int(mask.sum())


def test_centroid_on_pixel_row_is_not_truncated_down():
    # A two-pixel sun in one row: its centroid lies exactly on that row, and
    # evalglare evaluates P in that row (not, through rounding noise, the one below).
    lum = np.full((128, 128), 300.0, np.float32)
    lum[40, 70:72] = 1e6
    lum[40, 71] = 3e6
    geo = fisheye_geometry_vta(128)
    (sun,) = dgp_wienold2006(lum).sources
    assert sun.row == pytest.approx(40.0, abs=1e-9)
    assert sun.position_index == pytest.approx(geo.position_index[40 * 128 + 70], rel=1e-12)


def test_threshold_modes():
    lum = np.full((128, 128), 400.0, np.float32)
    add_disc(lum, 0, 0, 5, 1800.0)
    assert dgp_wienold2006(lum).sources == ()  # 1800 < 2000 fixed
    assert len(dgp_wienold2006(lum, threshold_cdm2=1500.0).sources) == 1
    rel = dgp_wienold2006(lum, threshold_factor=4.0)  # 4 x ~410 average
    assert rel.threshold_cdm2 == pytest.approx(4 * rel.av_lum_cdm2)
    assert len(rel.sources) == 1
    geo = fisheye_geometry_vta(128)
    task = float(task_luminance(lum, geo, 64, 64, 2.0))
    assert task == pytest.approx(1800.0)
    by_task = dgp_wienold2006(lum, threshold_factor=0.5, task_lum_cdm2=task)
    assert by_task.threshold_cdm2 == pytest.approx(900.0)
    assert len(by_task.sources) == 1


def test_batch_equals_single_views():
    rng = np.random.default_rng(4)
    stack = np.stack([random_glare_scene(rng, 128) for _ in range(6)])
    batch = dgp_batch_wienold2006(stack, chunk=4)
    for i in range(6):
        single = dgp_wienold2006(stack[i])
        assert batch.dgp[i] == pytest.approx(single.dgp, abs=1e-6)  # float32 sums, other order
        assert batch.n_sources[i] == len(single.sources)
    assert len(batch) == 6


def test_no_valid_pixels_is_an_error():
    lum = np.full((2, 64, 64), 300.0, np.float32)
    valid = np.ones((2, 64, 64), bool)
    valid[1] = False
    with pytest.raises(GlareViewError, match="2025-03-20 12:00 view 1"):
        dgp_batch_wienold2006(
            lum, valid=valid, labels=["2025-03-20 12:00 view 0", "2025-03-20 12:00 view 1"]
        )


def test_bad_luminance_is_an_error():
    lum = np.full((3, 64, 64), 300.0, np.float32)
    lum[1, 30, 30] = np.nan
    with pytest.raises(GlareViewError, match="view 1"):
        dgp_batch_wienold2006(lum)
    lum[1, 30, 30] = -5.0
    with pytest.raises(GlareViewError, match="negative"):
        dgp_batch_wienold2006(lum)


def test_geometry_from_arrays_matches_vta():
    geo = fisheye_geometry_vta(128)
    custom = geometry_from_arrays(geo.dirs, geo.omega_sr, geo.valid)
    rng = np.random.default_rng(9)
    lum = random_glare_scene(rng, 128)
    assert dgp_wienold2006(lum, custom).dgp == pytest.approx(dgp_wienold2006(lum).dgp, abs=1e-9)


def test_small_image_skips_peak_extraction():
    # below ~45 px for 180° evalglare's search radius is under one pixel
    lum = np.full((32, 32), 500.0, np.float32)
    lum[15:17, 15:17] = 1e6
    lum[14:18, 17:19] = 5000.0
    assert len(dgp_wienold2006(lum).sources) == 1
    big = np.repeat(np.repeat(lum, 4, axis=0), 4, axis=1)  # 128 px: the sun is split off
    assert len(dgp_wienold2006(big).sources) == 2


def test_panorama_views_uniform():
    pano = np.full((32, 64), 300.0, np.float32)
    batch = dgp_panoramas(pano, [0.0, 144.0], size_px=48)
    assert len(batch) == 2
    np.testing.assert_allclose(batch.ev_lux, 300 * math.pi, rtol=5e-3)
    assert default_view_yaws_deg().tolist() == [0, 36, 72, 108, 144, 180, 216, 252, 288, 324]


def test_panorama_invalid_view_names_hour_and_view():
    pano = np.full((2, 32, 64), 300.0, np.float32)
    valid = np.ones((2, 32, 64), bool)
    valid[1, :, 48:] = False  # hour 1 has no data in the northern half (az > 270 or < 90)
    valid[1, :, :16] = False
    with pytest.raises(GlareViewError, match=r"2025-06-21 10:00, view 0 \(yaw 0"):
        dgp_panoramas(
            pano,
            [0.0],
            size_px=32,
            valid=valid,
            hour_labels=["2025-06-21 09:00", "2025-06-21 10:00"],
        )


def test_cli_fisheye_and_panorama(tmp_path, capsys):
    import json

    lum = disc_scene(0.0, 0.0, size=128)
    fish = write_hdr(
        tmp_path / "f.hdr",
        radiance_from_luminance(lum),
        ImageMeta(primaries="radiance", view="-vta -vh 180 -vv 180"),
    )
    assert main(["dgp", str(fish), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["views"][0]["dgp"] == pytest.approx(dgp_wienold2006(lum).dgp, abs=1e-6)
    pano = write_hdr(
        tmp_path / "p.hdr",
        radiance_from_luminance(np.full((32, 64), 200.0)),
        ImageMeta(primaries="radiance", extra={"NDFIELD_PROJECTION": "equirect"}),
    )
    assert main(["dgp", str(pano), "--views", "2", "--size", "32"]) == 0
    assert len(capsys.readouterr().out.strip().splitlines()) == 2
    bare = write_hdr(tmp_path / "b.hdr", radiance_from_luminance(np.full((32, 32), 200.0)))
    assert main(["dgp", str(bare)]) == 1
    assert "VIEW" in capsys.readouterr().err
    persp = write_hdr(
        tmp_path / "v.hdr",
        radiance_from_luminance(np.full((32, 32), 200.0)),
        ImageMeta(view="-vtv -vh 60 -vv 60"),
    )
    assert main(["dgp", str(persp)]) == 1
    assert "-vtv" in capsys.readouterr().err


# ----------------------------------------------------------------- proof against evalglare


@requires_radiance
def test_against_evalglare(tmp_path):
    from tests.model.evalglare_runner import read_luminance, run_many, write_fisheye

    rng = np.random.default_rng(20261213)
    paths, lums = [], []
    for i in range(32):
        size = int(rng.choice([256, 320, 400]))
        path = write_fisheye(tmp_path / f"scene{i}.hdr", random_glare_scene(rng, size))
        paths.append(path)
        lums.append(read_luminance(path))
    reference = run_many(paths, workers=2)
    ours = [dgp_wienold2006(lum) for lum in lums]
    ref_dgp = np.array([r["dgp"] for r in reference])
    our_dgp = np.array([r.dgp for r in ours])
    delta = np.abs(our_dgp - ref_dgp)
    assert np.mean(delta <= 0.01) >= 0.95, delta
    assert np.mean(dgp_class(our_dgp) == dgp_class(ref_dgp)) >= 0.98
    ev_ref = np.array([r["E_v"] for r in reference])
    np.testing.assert_allclose([r.ev_lux for r in ours], ev_ref, rtol=1e-4)
    # the scene set spans the classes and source counts it is meant to
    assert len(set(dgp_class(ref_dgp))) >= 3
    assert max(len(r["sources"]) for r in reference) >= 3


@requires_radiance
@pytest.mark.parametrize(
    "args, options",
    [
        (("-b", "5"), {"threshold_factor": 5.0}),
        (("-b", "4000"), {"threshold_cdm2": 4000.0}),
        (("-C", "l+"), {"low_light": True}),
        (("-x",), {"peak_extraction": False}),
        (("-r", "0.1"), {"search_radius_rad": 0.1}),
    ],
)
def test_options_against_evalglare(tmp_path, args, options):
    from tests.model.evalglare_runner import read_luminance, run_many, write_fisheye

    rng = np.random.default_rng(77)
    paths, lums = [], []
    for i in range(4):
        lum = random_glare_scene(rng, 200)
        noise = rng.lognormal(0.0, 0.6, lum.shape).astype(np.float32)
        lum[60:130, 50:150] *= noise[60:130, 50:150]
        paths.append(write_fisheye(tmp_path / f"o{i}.hdr", lum))
        lums.append(read_luminance(paths[-1]))
    reference = run_many(paths, *args, workers=2)
    for lum, ref in zip(lums, reference, strict=True):
        ours = dgp_wienold2006(lum, **options)
        assert ours.dgp == pytest.approx(ref["dgp"], abs=1e-3)
        assert len(ours.sources) == len(ref["sources"])


@requires_radiance
def test_hemispherical_view_against_evalglare(tmp_path):
    from tests.model.evalglare_runner import read_luminance, run_evalglare, write_fisheye

    rng = np.random.default_rng(3)
    path = write_fisheye(tmp_path / "h.hdr", random_glare_scene(rng, 200), "-vth -vh 180 -vv 180")
    ref = run_evalglare(path)
    ours = dgp_wienold2006(read_luminance(path), fisheye_geometry_radiance(200, "h", 180.0))
    assert ours.dgp == pytest.approx(ref["dgp"], abs=1e-3)
    assert ours.ev_lux == pytest.approx(ref["E_v"], rel=1e-4)


def test_panorama_custom_projector():
    calls = []

    def projector(pano, yaw_deg, pitch_deg, size_px, valid=None):
        calls.append((yaw_deg, pitch_deg, size_px))
        return np.full((size_px, size_px), 100.0, np.float32), np.ones((size_px, size_px), bool)

    batch = dgp_panoramas(np.zeros((8, 16)), [0.0, 90.0], 5.0, 64, projector=projector)
    assert calls == [(0.0, 5.0, 64), (90.0, 5.0, 64)]
    np.testing.assert_allclose(batch.ev_lux, 100 * math.pi, rtol=5e-3)


# --------------------------------------------------------------------------- annual path
# dgp_panoramas evaluates the views without forming the fisheyes; it must give
# what projecting the full fisheyes and running dgp_batch_wienold2006 gives.

ANNUAL_YAWS = default_view_yaws_deg()


def panorama_grid(width: int) -> tuple[np.ndarray, np.ndarray]:
    """Azimuth [deg east of north] and elevation [deg] of the panorama pixel centres."""
    height = width // 2
    az = (np.arange(width) + 0.5) / width * 360.0
    el = 90.0 - (np.arange(height) + 0.5) / height * 180.0
    return np.meshgrid(az, el)


def scene_panoramas(width: int = 128) -> tuple[np.ndarray, list[str]]:
    """Hours with a sun, a bright window, speckles, a dark room, and a sun at a view's edge."""
    az, el = panorama_grid(width)
    rng = np.random.default_rng(6)
    room = (120.0 + 60.0 * np.cos(np.radians(el)) + 20.0 * np.cos(np.radians(az))).astype(
        np.float32
    )

    def near(az0, el0, half_deg):
        d_az = (az - az0 + 180.0) % 360.0 - 180.0
        return (np.abs(d_az) <= half_deg) & (np.abs(el - el0) <= half_deg)

    # a clear sky (graded through the threshold) over a bright ground, and the sun
    sun = np.where(el > 0, 1500.0 + 3500.0 * np.sin(np.radians(el)), 400.0).astype(np.float32)
    sun[near(150.0, 35.0, 1.5)] = 8e7  # 2 x 2 panorama pixels
    # a sunlit window (with a brighter pane) and a lamp in a room
    window = room.copy()
    window[near(180.0, 12.0, 18.0)] = 4500.0
    window[near(168.0, 20.0, 5.0)] = 60000.0
    window[near(300.0, 40.0, 2.0)] = 9000.0
    # many small bright patches on the walls (peaks among them)
    speckle = room.copy()
    flat = speckle.reshape(-1)
    spots = rng.choice(flat.size, size=80, replace=False)
    flat[spots] = rng.uniform(2500.0, 2e5, size=spots.size).astype(np.float32)
    # a dark hour: Ev far below 1000 lux, one dim lamp
    dark = (0.05 * room).astype(np.float32)
    dark[near(90.0, 30.0, 3.0)] = 2600.0
    # the sun on the edge of the yaw-0 and yaw-180 views, behind others
    edge = room.copy()
    edge[near(90.0, 0.0, 1.5)] = 5e7
    names = ["sun", "window", "speckle", "dark", "sun at the edge"]
    return np.stack([sun, window, speckle, dark, edge]).astype(np.float32), names


def projected_reference(pano, size_px, valid=None, yaws=ANNUAL_YAWS, **options):
    """The views projected in full, then the batch DGP: what the annual path must equal."""
    from ndfield.model.glare.panorama_dgp import _default_projector

    projector = _default_projector(pano.shape[-1], size_px)
    n_hours, n_views = pano.shape[0], len(yaws)
    views = np.empty((n_hours * n_views, size_px, size_px), np.float32)
    masks = np.empty(views.shape, bool)
    for v, yaw in enumerate(yaws):
        views[v::n_views], masks[v::n_views] = projector.project(pano, float(yaw), valid=valid)
    return dgp_batch_wienold2006(views, fisheye_geometry_vta(size_px), valid=masks, **options)


def annual_without_projection(monkeypatch, pano, size_px, yaws=ANNUAL_YAWS, **kwargs):
    """``dgp_panoramas``, failing if it fell back to projecting the fisheyes."""
    import ndfield.model.glare.panorama_dgp as glare

    def refuse(*args, **kw):
        raise AssertionError("the annual path projected the full fisheyes")

    monkeypatch.setattr(glare, "_dgp_panoramas_projected", refuse)
    return dgp_panoramas(pano, yaws, size_px=size_px, **kwargs)


def assert_same_batch(ours, ref):
    np.testing.assert_allclose(ours.dgp, ref.dgp, rtol=0, atol=1e-6)
    np.testing.assert_allclose(ours.ev_lux, ref.ev_lux, rtol=2e-6, atol=1e-9)
    np.testing.assert_allclose(ours.av_lum_cdm2, ref.av_lum_cdm2, rtol=2e-6, atol=1e-9)
    np.testing.assert_allclose(ours.threshold_cdm2, ref.threshold_cdm2, rtol=2e-6)
    np.testing.assert_array_equal(ours.n_sources, ref.n_sources)
    np.testing.assert_array_equal(ours.source_n_pixels, ref.source_n_pixels)
    np.testing.assert_array_equal(ours.source_peak, ref.source_peak)
    np.testing.assert_allclose(ours.source_lum_cdm2, ref.source_lum_cdm2, rtol=2e-6)
    np.testing.assert_allclose(ours.source_omega_sr, ref.source_omega_sr, rtol=1e-9)
    np.testing.assert_allclose(ours.source_position_index, ref.source_position_index, rtol=1e-9)
    np.testing.assert_allclose(ours.source_row, ref.source_row, atol=1e-4)
    np.testing.assert_allclose(ours.source_col, ref.source_col, atol=1e-4)


@pytest.fixture(scope="module")
def scenes():
    return scene_panoramas()


def test_annual_scenes_cover_the_cases(scenes):
    pano, _ = scenes
    ref = projected_reference(pano, 128).dgp.reshape(5, 10)
    batch = projected_reference(pano, 128, low_light=True)
    n_src = batch.n_sources.reshape(5, 10)
    peak_views = np.unique(batch.source_view[batch.source_peak]) // 10
    assert (n_src[0] > 0).any() and 0 in peak_views  # the sun as a peak
    assert n_src[2].max() >= 3  # many small sources
    assert batch.ev_lux.reshape(5, 10)[3].max() < 300  # the dark hour
    assert (n_src[3] > 0).any() and (ref[3] > batch.dgp.reshape(5, 10)[3]).all()
    # the sun is seen in the eastern views, cut at the edge of the northern and
    # southern ones, and is behind the western ones
    assert n_src[4, 1:5].min() > 0 and n_src[4, 6:].max() == 0
    npx = np.bincount(batch.source_view, weights=batch.source_n_pixels, minlength=50)
    assert 0 < npx[40] < 0.8 * npx[42] and 0 < npx[45] < 0.8 * npx[42]


@pytest.mark.parametrize(
    "options",
    [
        {},
        {"threshold_cdm2": 3000.0},
        {"threshold_factor": 4.0},
        {"threshold_factor": 3.0, "task_lum_cdm2": "per view"},
        {"low_light": True},
        {"peak_extraction": False},
        {"search_radius_rad": 0.35, "peak_limit_cdm2": 20000.0},
    ],
)
def test_annual_path_equals_projected_fisheyes(scenes, monkeypatch, options):
    pano, _ = scenes
    if options.get("task_lum_cdm2") == "per view":
        options = dict(options, task_lum_cdm2=np.linspace(150.0, 900.0, pano.shape[0] * 10))
    ours = annual_without_projection(monkeypatch, pano, 128, **options)
    assert_same_batch(ours, projected_reference(pano, 128, **options))


def test_annual_path_equals_projected_fisheyes_at_512_px(scenes, monkeypatch):
    pano, _ = scenes
    yaws = [144.0, 180.0, 216.0]  # facing the sun and the window
    ours = annual_without_projection(monkeypatch, pano[:3], 512, yaws)
    ref = projected_reference(pano[:3], 512, yaws=yaws)
    assert ref.n_sources.sum() > 10 and ref.source_n_pixels.max() > 5000
    assert_same_batch(ours, ref)


def test_annual_path_with_masks(scenes, monkeypatch):
    pano, _ = scenes
    valid = np.ones(pano.shape[1:], bool)
    valid[40:, 20:50] = False  # a hole in the panorama (the tripod, a missing capture)
    ours = annual_without_projection(monkeypatch, pano, 96, valid=valid)
    assert_same_batch(ours, projected_reference(pano, 96, valid=valid))
    per_hour = np.broadcast_to(valid, pano.shape).copy()
    per_hour[2, :, 60:90] = False  # one hour lacks the western sky as well
    ours = annual_without_projection(monkeypatch, pano, 96, valid=per_hour)
    assert_same_batch(ours, projected_reference(pano, 96, valid=per_hour))


def test_annual_path_black_panorama(monkeypatch):
    pano = np.zeros((2, 32, 64), np.float32)
    for options in ({}, {"threshold_factor": 5.0}, {"low_light": True}):
        ours = annual_without_projection(monkeypatch, pano, 48, **options)
        assert_same_batch(ours, projected_reference(pano, 48, **options))
        assert (ours.n_sources == 0).all()


def test_annual_path_negative_values_take_the_projection():
    pano = np.full((1, 32, 64), 300.0, np.float32)
    pano[0, 5, 5] = -50.0  # clipped per fisheye pixel by the projection, as before
    ours = dgp_panoramas(pano, ANNUAL_YAWS, size_px=48)
    assert_same_batch(ours, projected_reference(pano, 48))
    pano[0, 5, 5] = np.nan
    with pytest.raises(GlareViewError, match="NaN"):
        dgp_panoramas(pano, ANNUAL_YAWS, size_px=48)


# --------------------------------------------------------------------------- grouping
# The grouping is single linkage at the search half-angle; these compare it with the
# brute-force definition (every pixel pair) on cases that stress its shortcuts.


def single_linkage_reference(pix: np.ndarray, flat_dirs: np.ndarray, cos_limit: float):
    """Groups of ``pix`` joined wherever two pixel centres have ``d·d ≥ cos_limit``."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    d = flat_dirs[pix]
    ii, jj = np.nonzero(d @ d.T >= cos_limit)
    graph = coo_matrix((np.ones(ii.size), (ii, jj)), shape=(pix.size, pix.size))
    return connected_components(graph, directed=False)[1]


def same_partition(a: np.ndarray, b: np.ndarray) -> bool:
    """Whether two labelings split the items the same way (labels may be renumbered)."""
    pairs = np.unique(np.stack([a, b], axis=1), axis=0)
    return len(pairs) == len(np.unique(a)) == len(np.unique(b))


def link(pix: np.ndarray, geo, cos_limit: float, cell_pairs: bool = True) -> np.ndarray:
    from ndfield.model.glare.dgp import _link_groups

    rows, cols = np.divmod(pix, geo.size_px)
    safe = geo.safe_radius_px(math.acos(cos_limit))
    return _link_groups(rows, cols, pix, geo.flat_dirs, cos_limit, safe, cell_pairs)


@pytest.mark.parametrize("size, cos_limit", [(96, math.cos(0.1)), (200, math.cos(0.05))])
def test_grouping_many_speckled_sources(size, cos_limit):
    geo = fisheye_geometry_vta(size)
    rng = np.random.default_rng(size)
    valid = np.flatnonzero(geo.flat_valid)
    # single pixels, small clusters and a few 8-connected blobs spread over the view
    spots = rng.choice(valid, size=250, replace=False)
    blobs = [c + dr * size + dc for c in spots[:25] for dr in (0, 1) for dc in (0, 1, 2)]
    pix = np.unique(np.concatenate([spots, blobs]))
    pix = pix[geo.flat_valid[pix]]
    ref = single_linkage_reference(pix, geo.flat_dirs, cos_limit)
    assert len(np.unique(ref)) > 20  # many separate sources
    for cell_pairs in (False, True):
        assert same_partition(link(pix, geo, cos_limit, cell_pairs), ref)


def test_grouping_sources_touching_the_search_radius():
    size = 512
    geo = fisheye_geometry_vta(size)
    rows = np.arange(150, 351)
    # two filled rectangles 20 px apart (beyond the dilation shortcut, with large
    # boundaries so that they are compared through the cell search)
    left = (rows[:, None] * size + np.arange(100, 201)[None, :]).reshape(-1)
    right = (rows[:, None] * size + np.arange(221, 321)[None, :]).reshape(-1)
    pix = np.concatenate([left, right])
    facing_l = (rows[:, None] * size + np.arange(198, 201)[None, :]).reshape(-1)
    facing_r = (rows[:, None] * size + np.arange(221, 224)[None, :]).reshape(-1)
    closest = float((geo.flat_dirs[facing_l] @ geo.flat_dirs[facing_r].T).max())
    assert geo.safe_radius_px(math.acos(closest)) * 2 + 1 < 20
    joined = link(pix, geo, closest * (1 - 1e-13))
    apart = link(pix, geo, closest * (1 + 1e-13))
    assert len(np.unique(joined)) == 1
    assert same_partition(apart, np.repeat([0, 1], [101 * 201, 100 * 201]))
    # the same at the pixel scale: two single pixels at exactly the limit
    a, b = 256 * size + 256, 256 * size + 262
    dot = float(geo.flat_dirs[a] @ geo.flat_dirs[b])
    assert len(np.unique(link(np.array([a, b]), geo, dot * (1 - 1e-13)))) == 1
    assert len(np.unique(link(np.array([a, b]), geo, dot * (1 + 1e-13)))) == 2


def hard_panoramas(width: int = 128) -> np.ndarray:
    """Speckles with many peaks over a bright window, and a sun on the edge of a view."""
    az, el = panorama_grid(width)
    rng = np.random.default_rng(11)
    room = (150.0 + 50.0 * np.cos(np.radians(el))).astype(np.float32)
    speckle = room.copy()
    facing = (np.abs((az - 180.0 + 180.0) % 360.0 - 180.0) < 80) & (np.abs(el) < 60)
    spots = rng.choice(np.flatnonzero(facing), size=150, replace=False)
    speckle.reshape(-1)[spots] = rng.uniform(1900.0, 4e5, size=spots.size).astype(np.float32)
    window = (np.abs(az - 200.0) < 12) & (np.abs(el - 15.0) < 10)
    speckle[window] = np.maximum(speckle[window], 2600.0)
    edge = room.copy()
    d_az = np.abs((az - 270.0 + 180.0) % 360.0 - 180.0)  # 90 deg from the 180 deg view
    edge[(d_az <= 1.5) & (np.abs(el - 10.0) <= 1.5)] = 6e7
    edge[(np.abs(az - 200.0) < 5) & (np.abs(el) < 8)] = 55000.0  # a pane above the peak limit
    return np.stack([speckle, edge]).astype(np.float32)


def test_annual_path_hard_cases_at_512_px(monkeypatch):
    pano = hard_panoramas()
    yaws = [180.0, 200.0]
    ours = annual_without_projection(monkeypatch, pano, 512, yaws)
    ref = projected_reference(pano, 512, yaws=yaws)
    assert ref.n_sources[0] > 20 and ref.source_peak[ref.source_view == 0].sum() > 5
    assert ref.n_sources[2:].min() > 0 and ref.source_peak[ref.source_view >= 2].any()
    assert_same_batch(ours, ref)
