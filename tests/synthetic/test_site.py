"""Tests for ndfield/synthetic/site.py against analytic truth."""

from __future__ import annotations

import numpy as np
import pytest

from ndfield.geometry import equirect_directions_at
from ndfield.model.inputs.room import Box, RoomModel, Window
from ndfield.model.inputs.sky_perez1993 import sky_luminance_perez1993, sky_parameters_perez1993
from ndfield.model.inputs.sunpatch import SunPatchRenderer
from ndfield.synthetic.site import RoomRenderer

OFFICE = RoomModel(6.0, 14.0, 4.5, 180.0, windows=(Window("front", 0.5, 0.9, 5.0, 3.0, 0.7),))


@pytest.fixture(scope="module")
def renderer():
    return RoomRenderer(OFFICE, (3.0, 7.0, 1.6), width=32, supersample=2, patch_m=1.0)


def _params(dni, dhi, alt, az, doy=80):
    return sky_parameters_perez1993([dni], [dhi], [alt], [az], [doy])


def test_closed_room_radiosity_matches_the_integrating_sphere():
    """Uniform irradiance E in a closed room with reflectance rho: M = rho E / (1 - rho)."""
    closed = RoomModel(
        4.0, 5.0, 3.0, 180.0, walls_reflectance=0.5, ceiling_reflectance=0.5, floor_reflectance=0.5
    )
    renderer = RoomRenderer(closed, (2.0, 2.5, 1.5), width=16, supersample=1, patch_m=1.0)
    exitance = renderer._solve_matrix @ np.full(len(renderer.patches.face), 100.0)
    np.testing.assert_allclose(exitance, 0.5 * 100.0 / 0.5, rtol=1e-9)


def test_window_pixels_show_the_sky_times_transmittance(renderer):
    params = _params(0.0, 150.0, 30.0, 180.0)
    out = renderer.render(params)
    full = out.window_fraction > 0.999
    assert full.any()
    rows, cols = np.nonzero(full)
    dirs = equirect_directions_at(cols + 0.5, rows + 0.5, renderer.width)
    expected = 0.7 * sky_luminance_perez1993(params, dirs)[0]
    np.testing.assert_allclose(out.lum_cdm2[0][full], expected, rtol=0.05)


def test_sun_patch_on_the_floor_has_its_analytic_luminance(renderer):
    alt = 35.0
    params = _params(700.0, 80.0, alt, 180.0)
    out = renderer.render(params)
    edn = float(params.direct_normal_lux[0])
    expected = 0.7 * edn * np.sin(np.radians(alt)) * OFFICE.floor_reflectance / np.pi
    lit = out.sunpatch_cdm2[0][renderer.height // 2 + 2 :]  # below the horizon: the floor
    assert lit.max() == pytest.approx(expected, rel=0.02)


def test_sun_disc_carries_the_direct_normal_illuminance(renderer):
    alt = 10.0
    params = _params(600.0, 80.0, alt, 180.0)
    out = renderer.render(params)
    edges = np.radians(90.0 - np.arange(renderer.height + 1) * 180.0 / renderer.height)
    omega = (np.sin(edges[:-1]) - np.sin(edges[1:])) * 2 * np.pi / renderer.width
    disc = out.sunpatch_cdm2[0] > 1e5  # the disc's pixels; sunlit surfaces are < 1e4 cd/m²
    assert 1 <= disc.sum() <= 4  # azimuth 180 deg is a pixel edge: the disc is shared by area
    flux = (out.sunpatch_cdm2[0] * omega[:, None])[disc].sum()
    assert flux == pytest.approx(0.7 * float(params.direct_normal_lux[0]), rel=1e-3)


def test_sun_behind_the_room_gives_no_sun_patch(renderer):
    out = renderer.render(_params(800.0, 100.0, 30.0, 0.0))  # north sun, south window
    assert out.sunpatch_cdm2.max() == 0.0
    assert out.lum_cdm2.min() >= 0


def test_dark_hours_are_zero_without_nan(renderer):
    out = renderer.render(_params(0.0, 0.0, -5.0, 90.0))
    assert np.all(np.isfinite(out.lum_cdm2)) and out.lum_cdm2.max() == 0.0


def test_sun_on_the_horizon(renderer):
    out = renderer.render(_params(50.0, 20.0, 0.0, 180.0))
    assert np.all(np.isfinite(out.lum_cdm2)) and out.lum_cdm2.min() >= 0


def test_a_box_crossing_a_wall_is_refused():
    crossing = RoomModel(4.0, 5.0, 3.0, boxes=(Box((3.5, 1.0, 0.0), (1.0, 1.0, 0.7), name="desk"),))
    with pytest.raises(ValueError, match="desk.*crosses"):
        RoomRenderer(crossing, (2.0, 2.5, 1.5), width=16)


def test_camera_inside_a_box_is_refused():
    cupboard = Box((1.0, 2.0, 0.0), (2.0, 1.0, 2.0), name="cupboard")
    boxed = RoomModel(4.0, 5.0, 3.0, boxes=(cupboard,))
    with pytest.raises(ValueError, match="cupboard"):
        RoomRenderer(boxed, (2.0, 2.5, 1.5), width=16)


def test_furniture_sun_patches_match_the_sun_patch_tracer():
    """With a desk in the sun patch, the sunlit pixels are those the sun-patch tracer finds."""
    desk = Box((2.0, 11.5, 0.0), (2.0, 1.5, 0.75), reflectance=0.4, name="desk")
    furnished = RoomModel(6.0, 14.0, 4.5, 180.0, windows=OFFICE.windows, boxes=(desk,))
    params = _params(700.0, 80.0, 35.0, 180.0)
    boxed = RoomRenderer(furnished, (3.0, 7.0, 1.6), width=32, supersample=2, patch_m=1.0)
    out = boxed.render(params)
    assert np.all(np.isfinite(out.lum_cdm2)) and out.lum_cdm2.min() >= 0
    tracer = SunPatchRenderer(furnished, (3.0, 7.0, 1.6), 32, 16, supersample=4)
    edn = float(params.direct_normal_lux[0])
    theirs = tracer.render(35.0, 180.0, edn)
    ours = out.sunpatch_cdm2[0]
    lit_ours, lit_theirs = ours > 1.0, theirs > 1.0
    assert lit_ours.sum() > 20
    assert (lit_ours == lit_theirs).mean() > 0.97
    both = lit_ours & lit_theirs & (ours < 1e4)  # no sun disc
    assert np.median(ours[both] / theirs[both]) == pytest.approx(1.0, abs=0.02)
    top = 0.7 * edn * np.sin(np.radians(35.0)) * 0.4 / np.pi  # the desk top in the sun
    assert ours.max() < 1e4 or np.any(np.isclose(ours, top, rtol=0.02))


def test_camera_outside_is_refused():
    with pytest.raises(ValueError, match="inside"):
        RoomRenderer(OFFICE, (3.0, 20.0, 1.6), width=16)


def _furnished_site(tmp_path, boxes: str):
    from tests.conftest import DEMO_SITE

    text = DEMO_SITE.read_text().replace(
        'weather = "greensboro_723170.epw"',
        f'weather = "{DEMO_SITE.parent / "greensboro_723170.epw"}"',
    )
    path = tmp_path / "furnished.toml"
    path.write_text(text + boxes)
    return path


def test_synth_site_renders_a_furnished_room(tmp_path):
    from ndfield.cli import main
    from ndfield.io.panorama_folder import read_index, read_luminance

    site = _furnished_site(
        tmp_path,
        '\n[[room.boxes]]\nname = "desk"\norigin = [2.0, 11.0, 0.0]\nsize = [1.6, 0.8, 0.75]\n'
        '\n[[room.boxes]]\nname = "building"\norigin = [-20.0, 30.0, -1.0]\n'
        "size = [46.0, 12.0, 9.0]\nreflectance = 0.25\n",
    )
    out = tmp_path / "out"
    args = ["synth-site", str(out), "--site", str(site), "--from", "2026-12-21", "--to",
            "2026-12-21", "--size", "32x16", "--supersample", "1", "--quiet"]  # fmt: skip
    assert main(args) == 0
    records = read_index(out)
    assert len(records) >= 8
    lum = read_luminance(records[len(records) // 2].file)
    assert np.all(np.isfinite(lum)) and lum.max() > 100


def test_synth_site_names_a_box_that_crosses_a_wall(tmp_path, capsys):
    from ndfield.cli import main

    site = _furnished_site(
        tmp_path,
        '\n[[room.boxes]]\nname = "bench"\norigin = [5.5, 2.0, 0.0]\nsize = [1.0, 1.0, 0.5]\n',
    )
    args = ["synth-site", str(tmp_path / "out"), "--site", str(site), "--from", "2026-12-21",
            "--to", "2026-12-21", "--size", "32x16", "--quiet"]  # fmt: skip
    assert main(args) != 0
    assert "bench" in capsys.readouterr().err
