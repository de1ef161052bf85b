"""Perez 1993 sky maps: physics checks, stability, and proof against gendaylit + rtrace."""

from __future__ import annotations

import datetime as dt
import subprocess
from pathlib import Path

import numpy as np
import pytest

from ndfield.geometry import direction_from_angles, equirect_solid_angles
from ndfield.model.inputs.sky_perez1993 import (
    EPSILON_BIN_EDGES,
    _epsilon_bin,
    _panorama_directions,
    _quadrature_exact,
    _quadrature_gendaylit,
    _relative_luminance,
    sky_luminance_perez1993,
    sky_maps_perez1993,
    sky_parameters_perez1993,
    sun_disc_perez1993,
)
from ndfield.model.inputs.sun import hourly_times, sun_position
from tests.conftest import radiance_env, radiance_tool, requires_radiance


def _integrate_horizontal(lum: np.ndarray) -> np.ndarray:
    """∫ L cos ζ dω over the upper hemisphere of equirectangular maps (N, H, W) [lux]."""
    _, height, width = lum.shape
    omega = equirect_solid_angles(width)[:, 0]
    el = np.radians(90.0 - (np.arange(height) + 0.5) * 180.0 / height)
    weight = np.where(el > 0, omega * np.sin(el), 0.0)
    return np.einsum("nhw,h->n", lum.astype(np.float64), weight)


# ---------------------------------------------------------------- physics, no Radiance


def test_exact_normalisation_integrates_to_diffuse_illuminance():
    p = sky_parameters_perez1993(
        [0.0, 300.0, 800.0, 300.0],
        [150.0, 250.0, 90.0, 60.0],
        [42.0, 42.0, 65.0, 7.4],
        [180.0, 150.0, 200.0, 130.0],
        [79, 79, 172, 355],
    )
    maps = sky_maps_perez1993(p, 1440, 720)
    edh = _integrate_horizontal(maps)
    np.testing.assert_allclose(edh, p.diffuse_horizontal_lux, rtol=2e-3)


def test_quadrature_grid_is_exact_for_uniform_sky():
    _, weight = _quadrature_exact()
    assert weight.sum() == pytest.approx(np.pi, rel=1e-12)


def test_normalisation_integral_matches_dense_grid():
    rng = np.random.default_rng(5)
    n = 30
    alt = np.concatenate([rng.uniform(0, 90, n - 4), [0.0, 0.5, 89.5, 90.0]])
    p = sky_parameters_perez1993(
        rng.uniform(0, 1000, n), rng.uniform(1, 500, n), alt, 0.0, rng.integers(1, 366, n)
    )
    dirs, weight = _quadrature_exact()
    ours = p.diffuse_horizontal_lux / p.scale_cdm2
    for i in range(n):
        sun = direction_from_angles(0.0, p.sun_altitude_deg[i])
        lv = _relative_luminance(p.coefficients[i : i + 1], dirs[None, :, 2], (dirs @ sun)[None])
        assert float(lv[0] @ weight) == pytest.approx(ours[i], rel=5e-4)


def test_gendaylit_quadrature_has_145_points():
    theta, phi, weight = _quadrature_gendaylit()
    assert theta.size == phi.size == weight.size == 145


def test_ground_is_lambertian_under_global_illuminance():
    p = sky_parameters_perez1993([600.0], [100.0], [30.0], [180.0], [172], ground_reflectance=0.3)
    expected = (p.diffuse_horizontal_lux + p.direct_normal_lux * np.sin(np.radians(30.0))) * 0.3
    assert p.ground_lum_cdm2[0] == pytest.approx(expected[0] / np.pi)
    maps = sky_maps_perez1993(p, 32, 16)
    np.testing.assert_allclose(maps[0, 8:], p.ground_lum_cdm2[0], rtol=1e-6)


@pytest.mark.parametrize("size", [(128, 64), (1440, 720)])
def test_sun_disc_conserves_direct_illuminance(size):
    width, height = size
    p = sky_parameters_perez1993(
        [700.0, 200.0], [120.0, 80.0], [35.0, 5.0], [160.0, 250.0], [100, 300]
    )
    sun = sun_disc_perez1993(p)
    with_sun = sky_maps_perez1993(p, width, height, sun="disc").astype(np.float64)
    without = sky_maps_perez1993(p, width, height, sun="analytic").astype(np.float64)
    omega = equirect_solid_angles(width)[:, 0]
    flux = np.einsum("nhw,h->n", with_sun - without, omega)
    np.testing.assert_allclose(flux, sun.direct_normal_lux, rtol=1e-4)
    assert sun.solid_angle_sr == pytest.approx(6.7967e-5, rel=1e-3)
    # the added flux sits at the sun
    for i in range(2):
        row, col = np.unravel_index(np.argmax(with_sun[i] - without[i]), (height, width))
        d = _panorama_directions(width, height)[row * width + col]
        assert np.degrees(np.arccos(d @ sun.direction[i])) < 180.0 / height


def test_dni_zero_dhi_zero_gives_zero_sky_without_nan():
    p = sky_parameters_perez1993([0.0], [0.0], [30.0], [180.0], [172])
    maps = sky_maps_perez1993(p, 32, 16, sun="disc")
    assert np.all(np.isfinite(maps)) and np.all(maps == 0.0)
    assert sun_disc_perez1993(p).lum_cdm2[0] == 0.0


def test_dhi_zero_with_beam_keeps_sun_and_ground():
    p = sky_parameters_perez1993([800.0], [0.0], [50.0], [180.0], [172])
    maps = sky_maps_perez1993(p, 32, 16, sun="analytic")
    assert np.all(np.isfinite(maps))
    assert np.all(maps[0, :8] == 0.0) and np.all(maps[0, 8:] > 0.0)
    assert sun_disc_perez1993(p).lum_cdm2[0] > 1e8


def test_sun_on_horizon():
    p = sky_parameters_perez1993([50.0, 0.0], [30.0, 30.0], [0.0, 0.0], [90.0, 270.0], [80, 80])
    maps = sky_maps_perez1993(p, 64, 32, sun="disc")
    assert np.all(np.isfinite(maps)) and np.all(maps >= 0)
    assert np.all(maps[:, :16] > 0)
    assert sun_disc_perez1993(p).lum_cdm2[0] > 0  # DNI 50 at the horizon is still a sun


def test_sun_below_horizon_keeps_diffuse_sky_but_no_sun():
    p = sky_parameters_perez1993([100.0], [20.0], [-2.0], [90.0], [80])
    sun = sun_disc_perez1993(p)
    assert sun.lum_cdm2[0] == 0.0 and not p.sun_visible[0]
    maps = sky_maps_perez1993(p, 64, 32, sun="disc")
    assert np.all(np.isfinite(maps)) and np.all(maps[0, :16] > 0)
    assert _integrate_horizontal(sky_maps_perez1993(p, 720, 360))[0] == pytest.approx(
        p.diffuse_horizontal_lux[0], rel=3e-3
    )


def test_epsilon_bin_edges():
    edges = EPSILON_BIN_EDGES[:-1]
    assert _epsilon_bin(edges).tolist() == list(range(8))
    assert _epsilon_bin(edges[1:] - 1e-9).tolist() == list(range(7))
    # skies exactly at and just below every edge are finite and positive
    zenith = np.radians(40.0)
    kappa = 1.041 * zenith**3
    eps = np.concatenate([edges, edges[1:] - 1e-6, [12.5]])
    dhi = np.full(eps.size, 100.0)
    dni = dhi * (eps * (1 + kappa) - kappa - 1)
    p = sky_parameters_perez1993(dni, dhi, 50.0, 180.0, 172)
    np.testing.assert_allclose(p.epsilon[:-1], eps[:-1], rtol=1e-9)
    assert p.epsilon[-1] < 12.01  # clamped
    maps = sky_maps_perez1993(p, 32, 16)
    assert np.all(np.isfinite(maps)) and np.all(maps[:, :8] > 0)


def test_delta_raised_inside_coefficients_only():
    # 1.065 < eps < 2.8 with a tiny delta: coefficients use delta = 0.2, efficacy uses 0.01
    zenith = np.radians(40.0)
    kappa = 1.041 * zenith**3
    dni = 1.0 * (2.0 * (1 + kappa) - kappa - 1)
    p = sky_parameters_perez1993([dni], [1.0], [50.0], [180.0], [172])
    q = sky_parameters_perez1993([dni * 20], [20.0], [50.0], [180.0], [172])
    assert p.delta[0] == 0.01 and q.delta[0] < 0.2
    np.testing.assert_allclose(p.coefficients, q.coefficients, rtol=1e-12)


@pytest.mark.parametrize("lat", [0.0, 66.5, -66.5, 80.0, -80.0])
def test_latitudes_give_finite_maps(lat):
    times = hourly_times(dt.date(2026, 6, 19), dt.date(2026, 6, 23), "UTC")
    times += hourly_times(dt.date(2026, 12, 19), dt.date(2026, 12, 23), "UTC")
    sun = sun_position(times, lat, 10.0)
    dni = np.where(sun.altitude_deg > 0, 500.0, 0.0)
    dhi = np.where(sun.altitude_deg > -6, 80.0, 0.0)
    p = sky_parameters_perez1993(dni, dhi, sun.altitude_deg, sun.azimuth_deg, sun.day_of_year)
    maps = sky_maps_perez1993(p, 32, 16, sun="disc")
    assert np.all(np.isfinite(maps)) and np.all(maps >= 0)
    assert maps.max() < 1.6e9


def test_vectorised_equals_one_hour_at_a_time():
    rng = np.random.default_rng(3)
    n = 40
    alt = rng.uniform(0, 85, n)
    p = sky_parameters_perez1993(
        rng.uniform(0, 900, n),
        rng.uniform(0, 400, n),
        alt,
        rng.uniform(0, 360, n),
        rng.integers(1, 366, n),
    )
    together = sky_maps_perez1993(p, 32, 16, sun="disc")
    for i in (0, 17, 39):
        alone = sky_maps_perez1993(p.select(slice(i, i + 1)), 32, 16, sun="disc")
        np.testing.assert_array_equal(together[i], alone[0])


@pytest.mark.parametrize("size", [(32, 16), (14, 7)])
def test_maps_equal_luminance_at_pixel_centres(size):
    width, height = size
    p = sky_parameters_perez1993(
        [0.0, 500.0, 800.0], [200.0, 150.0, 60.0], [20.0, 45.0, 70.0], [90.0, 180.0, 250.0], 100
    )
    maps = sky_maps_perez1993(p, width, height)
    direct = sky_luminance_perez1993(p, _panorama_directions(width, height))
    np.testing.assert_allclose(maps.reshape(3, -1), direct, rtol=1e-6)


def test_luminance_formula_on_tiny_case():
    coef = np.array([[-1.0, -0.32, 10.0, -3.0, 0.45]])
    lv = _relative_luminance(coef, np.array([[1.0]]), np.array([[1.0]]))
    expected = (1 - np.exp(-0.32)) * (1 + 10.0 + 0.45)
    assert lv[0, 0] == pytest.approx(expected)


# ---------------------------------------------------------------- gendaylit + rtrace

#: (month, day, hour standard time, DNI, DHI, kind) at 47.6 N 122.3 W, UTC-8.
GENDAYLIT_HOURS = [
    (3, 20, 12, 0.0, 150.0, "overcast"),
    (3, 20, 12, 300.0, 250.0, "intermediate"),
    (9, 22, 15, 600.0, 100.0, "intermediate-clear"),
    (6, 21, 12, 800.0, 90.0, "clear"),
    (12, 21, 9, 300.0, 60.0, "low sun"),
    (6, 21, 6, 150.0, 40.0, "low sun"),
]
LAT, LON_W, MER_W = 47.6, 122.3, 120.0


def _gendaylit(month: int, day: int, hour: float, dni: float, dhi: float) -> tuple[str, list]:
    args = [
        radiance_tool("gendaylit"),
        str(month),
        str(day),
        str(hour),
        "-y",
        "2026",
        "-a",
        str(LAT),
        "-o",
        str(LON_W),
        "-m",
        str(MER_W),
        "-W",
        str(dni),
        str(dhi),
    ]
    out = subprocess.run(args, capture_output=True, text=True, env=radiance_env(), check=True)
    lines = out.stdout.splitlines()
    values = next(line for line in lines if line.startswith("10 ")).split()[1:]
    return out.stdout, [float(v) for v in values]


def _rtrace_sky(scene: str, dirs: np.ndarray, folder: Path) -> np.ndarray:
    """gendaylit's sky (without its sun) evaluated with rtrace in ``dirs`` [cd/m²]."""
    blocks = [b for b in scene.split("\n\n") if "skyfunc" in b and "brightfunc" in b]
    text = blocks[0] + (
        "\n\nskyfunc glow skyglow\n0\n0\n4 1 1 1 0\n\nskyglow source sky\n0\n0\n4 0 0 1 360\n"
    )
    env = radiance_env()
    octree = folder / "sky.oct"
    with open(octree, "wb") as handle:
        subprocess.run(
            [radiance_tool("oconv"), "-"], input=text.encode(), stdout=handle, env=env, check=True
        )
    rays = np.concatenate([np.zeros_like(dirs), dirs], axis=1).astype(np.float32)
    out = subprocess.run(
        [radiance_tool("rtrace"), "-h", "-ab", "0", "-ff", str(octree)],
        input=rays.tobytes(),
        capture_output=True,
        env=env,
        check=True,
    ).stdout
    rgb = np.frombuffer(out, dtype=np.float32).reshape(-1, 3)
    return 179.0 * rgb[:, 0].astype(np.float64)


def _ours_at_gendaylit_sun(values: list, month: int, day: int, dni: float, dhi: float, norm: str):
    sx, sy, sz = values[7:10]
    alt = np.degrees(np.arcsin(sz))
    az = np.degrees(np.arctan2(sx, sy)) % 360.0
    doy = dt.date(2026, month, day).timetuple().tm_yday
    return sky_parameters_perez1993([dni], [dhi], [alt], [az], [doy], normalisation=norm)


@pytest.fixture(scope="module")
def gendaylit_runs(tmp_path_factory):
    try:
        radiance_env()
    except RuntimeError:
        pytest.skip("pyradiance (Radiance binaries) not installed")
    folder = tmp_path_factory.mktemp("gendaylit")
    dirs = _panorama_directions(128, 64)
    runs = []
    for month, day, hour, dni, dhi, kind in GENDAYLIT_HOURS:
        scene, values = _gendaylit(month, day, hour, dni, dhi)
        theirs = _rtrace_sky(scene, dirs, folder)
        runs.append((month, day, dni, dhi, kind, values, theirs, scene))
    return dirs, runs


@requires_radiance
def test_coefficients_match_gendaylit(gendaylit_runs):
    _, runs = gendaylit_runs
    for month, day, dni, dhi, kind, values, _, _ in runs:
        p = _ours_at_gendaylit_sun(values, month, day, dni, dhi, "gendaylit")
        np.testing.assert_allclose(
            p.coefficients[0], values[2:7], rtol=2e-3, atol=2e-4, err_msg=kind
        )
        assert p.scale_cdm2[0] / 179.0 == pytest.approx(values[0], rel=3e-3), kind


@requires_radiance
def test_maps_match_gendaylit_rtrace(gendaylit_runs):
    """Median per-pixel difference above 15° altitude within 2 % for every sky type."""
    dirs, runs = gendaylit_runs
    above = dirs[:, 2] > np.sin(np.radians(15.0))
    exact_diffs = []
    for month, day, dni, dhi, kind, values, theirs, _ in runs:
        p = _ours_at_gendaylit_sun(values, month, day, dni, dhi, "gendaylit")
        ours = sky_luminance_perez1993(p, dirs)[0]
        rel = ours[above] / theirs[above] - 1.0
        assert np.median(np.abs(rel)) < 0.02, kind  # measured: < 0.03 %
        assert np.max(np.abs(rel)) < 0.02, kind  # measured: < 0.8 % (horizon blend at 15°)
        q = _ours_at_gendaylit_sun(values, month, day, dni, dhi, "exact")
        exact = sky_luminance_perez1993(q, dirs)[0]
        exact_rel = exact[above] / theirs[above] - 1.0
        # exact normalisation: the same shape, brighter by gendaylit's integration deficit
        factor = q.scale_cdm2[0] / p.scale_cdm2[0]
        assert 1.0 <= factor < 1.035, kind
        np.testing.assert_allclose(exact[above] / ours[above], factor, rtol=1e-9)
        exact_diffs.append(exact_rel)
    assert np.median(np.abs(np.concatenate(exact_diffs))) < 0.02  # measured: about 1 %


@requires_radiance
def test_diffuse_illuminance_matches_gendaylit(gendaylit_runs, tmp_path):
    _, runs = gendaylit_runs
    theta, phi, weight = _quadrature_gendaylit()
    dirs, qweight = _quadrature_exact()
    for month, day, dni, dhi, kind, values, _, scene in runs:
        p = _ours_at_gendaylit_sun(values, month, day, dni, dhi, "exact")
        # gendaylit's nominal E_dh: A1 · 179 · Σ lv cos θ · 2π/145 with its printed a..e
        sun = np.array(values[7:10])
        pts = direction_from_angles(np.degrees(phi), 90.0 - np.degrees(theta))
        zen = np.degrees(np.arccos(sun[2]))
        tilt = direction_from_angles(0.0, 90.0 - zen)
        cos_gamma = pts @ tilt
        lv = _relative_luminance(np.array([values[2:7]]), pts[None, :, 2], cos_gamma[None])
        nominal = values[0] * 179.0 * float(lv[0] @ weight)
        assert p.diffuse_horizontal_lux[0] == pytest.approx(nominal, rel=5e-3), kind
        # the sky gendaylit renders integrates to 96-100 % of it; ours to 100 %
        rendered = float(_rtrace_sky(scene, dirs, tmp_path) @ qweight)
        assert 0.96 < rendered / nominal < 1.0, kind
        ours = float(sky_luminance_perez1993(p, dirs)[0] @ qweight)
        assert ours == pytest.approx(p.diffuse_horizontal_lux[0], rel=1e-3)


# ---------------------------------------------------------------- command line


def test_sky_command_writes_map(tmp_path):
    from ndfield.cli import main
    from ndfield.io import read_hdr
    from ndfield.units import luminance_cdm2

    site = tmp_path / "site.toml"
    site.write_text(
        'latitude = 36.1\nlongitude = -79.95\ntime_zone = "America/New_York"\n'
        "ground_reflectance = 0.25\n"
        f'weather = "{(Path(__file__).parents[2] / "data" / "greensboro_723170.epw").as_posix()}"\n'
    )
    out = tmp_path / "sky.hdr"
    code = main(
        [
            "sky",
            "--site",
            str(site),
            "--time",
            "2026-03-20T12:00:00-05:00",
            "--dni",
            "700",
            "--dhi",
            "120",
            "--size",
            "64x32",
            "--out",
            str(out),
        ]
    )
    assert code == 0
    rgb, meta = read_hdr(out)
    assert rgb.shape == (32, 64, 3)
    assert meta.extra["NDFIELD_DNI_WM2"] == "700"
    time = dt.datetime(2026, 3, 20, 12, tzinfo=dt.timezone(dt.timedelta(hours=-5)))
    sun = sun_position([time], 36.1, -79.95)
    p = sky_parameters_perez1993(
        [700.0],
        [120.0],
        sun.altitude_deg,
        sun.azimuth_deg,
        sun.day_of_year,
        ground_reflectance=0.25,
    )
    expected = sky_maps_perez1993(p, 64, 32, sun="disc")[0]
    np.testing.assert_allclose(luminance_cdm2(rgb, "radiance"), expected, rtol=0.01)
    # from the weather file: hour-ending record 13 of 20 March
    out2 = tmp_path / "sky2.hdr"
    assert (
        main(
            [
                "sky",
                "--site",
                str(site),
                "--time",
                "2026-03-20T12:00:00-05:00",
                "--size",
                "32x16",
                "--out",
                str(out2),
            ]
        )
        == 0
    )
    _, meta2 = read_hdr(out2)
    assert meta2.extra["NDFIELD_DNI_WM2"] == "739" and meta2.extra["NDFIELD_DHI_WM2"] == "271"


def test_sky_command_errors(tmp_path, capsys):
    from ndfield.cli import main

    site = tmp_path / "site.toml"
    site.write_text('latitude = 36.1\nlongitude = -79.95\ntime_zone = "America/New_York"\n')
    out = str(tmp_path / "sky.hdr")
    base = ["sky", "--site", str(site), "--time", "2026-03-20T12:00:00", "--out", out]
    assert main(base + ["--dni", "700"]) == 1
    assert main(base) == 1  # no weather file
    assert "key 'weather'" in capsys.readouterr().err
    assert main(base + ["--dni", "1", "--dhi", "1", "--size", "100x100"]) == 1
