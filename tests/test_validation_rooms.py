"""Validation rooms (benchmarks/validation_rooms.py): crude site files, hours, sun pixels."""

from __future__ import annotations

import numpy as np
import pytest

from benchmarks import validation_rooms as vr
from ndfield.geometry import direction_from_angles, equirect_pixel_index
from ndfield.model.inputs.site import read_site


@pytest.mark.parametrize("name", sorted(vr.ROOMS))
def test_both_crude_models_are_valid_site_files_that_differ(tmp_path, name):
    room = vr.ROOMS[name]
    exact = read_site(vr.write_site(room, "exact", tmp_path)).room()
    by_eye = read_site(vr.write_site(room, "by_eye", tmp_path)).room()
    assert exact != by_eye
    assert len(by_eye.boxes) <= len(exact.boxes)
    tau = [w.transmittance for w in exact.windows], [w.transmittance for w in by_eye.windows]
    assert all(b > a for a, b in zip(*tau, strict=True))  # glazing guessed high


@pytest.mark.parametrize("name", sorted(vr.ROOMS))
def test_truth_scene_has_glass_and_mullions(tmp_path, name):
    room = vr.ROOMS[name]
    crude = read_site(vr.write_site(room, "exact", tmp_path)).room()
    scene = vr.truth_scene(room, crude)
    assert "void glass" in scene and "void trans" not in scene
    n_boxes = len(crude.boxes) + len(room.mullions)
    assert f"box{n_boxes - 1}_00" in scene and f"box{n_boxes}_00" not in scene


def test_glass_transmissivity_gives_the_normal_transmittance():
    from ndfield.model.inputs.glazing import radiance_glass_transmissivity

    # Radiance: Tn = tn * (sqrt(0.8402528435 + 0.0072522239 tn^-2) - 0.9166530661) / 0.0036261119
    # inverted; a 0.88 clear pane has transmissivity 0.96
    assert radiance_glass_transmissivity(0.88) == pytest.approx(0.96, abs=0.002)


@pytest.mark.parametrize("name", sorted(vr.ROOMS))
def test_exact_model_names_the_pane_and_by_eye_does_not(tmp_path, name):
    room = vr.ROOMS[name]
    exact = read_site(vr.write_site(room, "exact", tmp_path)).room()
    by_eye = read_site(vr.write_site(room, "by_eye", tmp_path)).room()
    assert [w.panes for w in exact.windows] == [1] and [w.panes for w in by_eye.windows] == [0]


def test_room_hours_are_march_and_a_stratified_rest(tmp_path):
    site = read_site(vr.write_site(vr.ROOMS["south36"], "exact", tmp_path))
    hours, train, test = vr.room_hours(site)
    months = np.array([t.month for t in hours.conditions.times])
    assert set(months[train]) == {3} and len(test) == vr.N_TEST_HOURS
    assert 3 not in set(months[test]) and len(set(months[test])) == 11
    assert np.all(hours.conditions.altitude_deg[np.concatenate([train, test])] > 5.0)


def test_the_nine_day_set_is_three_days_around_each_solstice_and_the_equinox(tmp_path):
    site = read_site(vr.write_site(vr.ROOMS["south36"], "exact", tmp_path))
    hours, train, _ = vr.room_hours(site)
    nine = vr.nine_day_hours(hours)
    days = {(t.month, t.day) for t in np.array(hours.conditions.times)[nine]}
    assert days == {
        (m, d) for m, first, last in vr.SHORT_PERIODS["9-day"] for d in range(first, last + 1)
    }
    march = np.array([t.month == 3 for t in np.array(hours.conditions.times)[nine]])
    assert np.isin(nine[march], train).all()  # the March days come with the month's renders


@pytest.mark.parametrize("month", sorted(vr.MONTH_ROLES))
def test_a_further_month_renders_only_the_hours_no_other_role_holds(tmp_path, month):
    site = read_site(vr.write_site(vr.ROOMS["west55"], "exact", tmp_path))
    hours, train, test = vr.room_hours(site)
    whole = vr.month_hours(hours, month)
    only = vr._month_only(hours, month, train, test)
    assert {t.month for t in np.array(hours.conditions.times)[whole]} == {month}
    held = np.concatenate([test, vr.nine_day_hours(hours)])
    # the month's test and 9-day hours are rendered already; together they make the month
    assert not np.isin(only, held).any()
    assert np.array_equal(np.union1d(only, np.intersect1d(whole, held)), whole)


@pytest.mark.parametrize("altitude_deg", [0.5, 12.0, 45.0, 80.0])
def test_sun_pixels_cover_the_whole_disc(altitude_deg):
    rng = np.random.default_rng(0)
    for azimuth_deg in rng.uniform(0, 360, 20):
        pixels = set(vr._sun_pixels(altitude_deg, azimuth_deg, vr.WIDTH))
        # points on the disc's rim and centre
        angle = np.linspace(0, 2 * np.pi, 64)
        r = vr.SUN_DIAMETER_DEG / 2
        el = altitude_deg + r * np.sin(angle)
        az = azimuth_deg + r * np.cos(angle) / np.cos(np.radians(altitude_deg))
        dirs = direction_from_angles(np.append(az, azimuth_deg), np.append(el, altitude_deg))
        index = equirect_pixel_index(dirs, vr.WIDTH)
        rows, cols = np.divmod(index, vr.WIDTH)
        assert set(zip(rows.tolist(), cols.tolist(), strict=True)) <= pixels


def test_grazing_sun_hours_are_those_the_window_meets_edge_on(tmp_path):
    site = read_site(vr.write_site(vr.ROOMS["south36"], "exact", tmp_path))
    hours, _, test = vr.room_hours(site)
    c = hours.conditions
    grazing = vr.grazing_sun(site, hours)
    # the south window's normal points at azimuth 180: incidence from the sun's direction
    alt, az = np.radians(c.altitude_deg), np.radians(c.azimuth_deg)
    cos_i = -np.cos(alt) * np.cos(az)
    expected = (cos_i < np.cos(np.radians(vr.GRAZING_DEG))) & (c.dni_wm2 > 0)
    np.testing.assert_array_equal(grazing, expected)
    assert 0 < grazing[test].sum() < len(test)


def test_the_furnished_model_adds_what_the_warning_asked_for(tmp_path):
    room = vr.ROOMS["south36"]
    by_eye = read_site(vr.write_site(room, "by_eye", tmp_path)).room()
    furnished = read_site(vr.write_site(room, "by_eye_furnished", tmp_path)).room()
    assert len(furnished.boxes) == len(by_eye.boxes) + 1
    assert furnished.windows == by_eye.windows
    with pytest.raises(ValueError, match="by_eye_furnished"):
        vr.crude_site_text(room, "furnished")


def test_packed_renders_read_back_exactly_with_np_load(tmp_path):
    logs = np.random.default_rng(0).normal(2.0, 1.5, (3, 8, 16)).astype(np.float16)
    path = tmp_path / "renders.npz"
    vr._save_npz_lzma(path, log10_cdm2=logs, role=np.array(["train", "december", "test"]))
    with np.load(path) as data:
        assert np.array_equal(data["log10_cdm2"], logs) and data["log10_cdm2"].dtype == np.float16
        assert data["role"].tolist() == ["train", "december", "test"]
