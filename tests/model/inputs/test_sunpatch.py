"""Tests of sun patches (ndfield.model.inputs.sunpatch): analytic truth and rtrace -ab 0."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ndfield.geometry import direction_from_angles, disc_solid_angle_sr
from ndfield.model.inputs.room import Box, RadianceScene, RoomModel, Window
from ndfield.model.inputs.sunpatch import (
    SunPatchRenderer,
    direct_normal_illuminance_lux,
    direct_sun_reaches_room,
    sun_patch,
    sun_patch_rtrace,
    sun_patches,
)
from ndfield.units import panorama_azimuth_deg, panorama_elevation_deg
from tests.conftest import requires_radiance

E_DN = 80000.0  # direct-normal illuminance [lux]
CAM = np.array([3.0, 5.0, 1.5])  # room coordinates [m]
W, H = 128, 64


def _room(wall="front", tau=0.6, boxes=(), front_azimuth=180.0, floor_height=0.0, **refl):
    return RoomModel(
        6.0,
        10.0,
        3.0,
        front_azimuth,
        windows=(Window(wall, 2.0, 1.0, 2.0, 1.0, tau),),
        boxes=boxes,
        floor_height_m=floor_height,
        **refl,
    )


def _pixel_rays_room(room, width=W, height=H):
    az = panorama_azimuth_deg(width)
    el = panorama_elevation_deg(height)
    return room.to_room(direction_from_angles(az[None, :], el[:, None]))


def _floor_hits(room, cam=CAM, width=W, height=H):
    """Where each pixel-centre ray meets the floor plane z = 0 (NaN if it rises), [m]."""
    d = _pixel_rays_room(room, width, height)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(d[..., 2] < 0, -cam[2] / d[..., 2], np.nan)
    return cam + t[..., None] * d


def _solid_angle(width=W, height=H):
    edges = np.radians(90.0 - np.arange(height + 1) / height * 180.0)
    return (2 * np.pi / width * (np.sin(edges[:-1]) - np.sin(edges[1:])))[:, None]


# Sun 45 deg up, straight out of each wall; the 2 m x 1 m window at sill 1 m lights
# the floor at a distance of 1..2 m from the wall (the hand-computed patches below).
PATCHES = {
    "front": (0.0, (2.0, 4.0), (8.0, 9.0)),  # (sun azimuth offset, x range, y range)
    "back": (180.0, (2.0, 4.0), (1.0, 2.0)),
    "left": (270.0, (1.0, 2.0), (2.0, 4.0)),
    "right": (90.0, (4.0, 5.0), (6.0, 8.0)),
}


def _through_window(room, cam=CAM, width=W, height=H, margin=0.0):
    """Pixel-centre rays that leave through the (single) window, farther than margin inside."""
    d = _pixel_rays_room(room, width, height)
    sid, plane, u_lo, u_hi, z_lo, z_hi = room.window_rectangle(room.windows[0])
    a, ua = (0, 1) if sid < 2 else (1, 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (plane - cam[a]) / d[..., a]
    q = cam + t[..., None] * d
    ok = (t > 0) & (q[..., ua] > u_lo + margin) & (q[..., ua] < u_hi - margin)
    return ok & (q[..., 2] > z_lo + margin) & (q[..., 2] < z_hi - margin)


@pytest.mark.parametrize("wall", sorted(PATCHES))
def test_sun_through_window_onto_floor(wall):
    """Floor patch and the sunlit ground outside: positions and luminance by hand."""
    az_offset, (x0, x1), (y0, y1) = PATCHES[wall]
    room = _room(wall)
    lum = sun_patch(room, CAM, 45.0, 180.0 + az_offset, E_DN)
    hit = _floor_hits(room)
    margin = 0.03
    inside = (hit[..., 0] > x0 + margin) & (hit[..., 0] < x1 - margin)
    inside &= (hit[..., 1] > y0 + margin) & (hit[..., 1] < y1 - margin)
    near = (hit[..., 0] > x0 - margin) & (hit[..., 0] < x1 + margin)
    near &= (hit[..., 1] > y0 - margin) & (hit[..., 1] < y1 + margin)
    cos_i = math.sin(math.radians(45.0))
    assert inside.sum() >= 10
    np.testing.assert_allclose(lum[inside], E_DN * 0.6 * cos_i * 0.2 / math.pi, rtol=1e-5)
    # Through the window: the sunlit ground (the sky is black, the sun is not in view).
    ground = _through_window(room, margin=0.03) & np.isfinite(hit[..., 0])
    assert ground.sum() >= 3
    np.testing.assert_allclose(lum[ground], 0.6 * E_DN * cos_i * 0.2 / math.pi, rtol=1e-5)
    rest = ~near & ~_through_window(room, margin=-0.03)
    assert np.all(lum[rest] == 0.0)


def test_orientation_rotates_the_panorama():
    south = sun_patch(_room(front_azimuth=180.0), CAM, 40.0, 200.0, E_DN)
    east = sun_patch(_room(front_azimuth=90.0), CAM, 40.0, 110.0, E_DN)
    # Turning the room and the sun by -90 deg shifts the panorama by -W/4 columns.
    np.testing.assert_allclose(np.roll(south, -W // 4, axis=1), east, rtol=1e-4, atol=1e-3)
    assert south.max() > 0


def test_sun_behind_room_gives_no_patch():
    room = _room()
    lum = sun_patch(room, CAM, 30.0, 0.0, E_DN)  # sun in the north, window faces south
    assert np.all(lum[~_through_window(room, margin=-0.05)] == 0.0)  # nothing inside
    assert not direct_sun_reaches_room(room, [30.0], [0.0])[0]
    # Outside, the ground beyond the room's own shadow is sunlit (cos 60 deg).
    assert lum.max() == pytest.approx(0.6 * E_DN * 0.5 * 0.2 / math.pi, rel=1e-5)
    dark_ground = RoomModel(6.0, 10.0, 3.0, 180.0, room.windows, ground_reflectance=0.0)
    assert np.all(sun_patch(dark_ground, CAM, 30.0, 0.0, E_DN) == 0.0)


def test_obstruction_shadows_the_window():
    wall = Box((-5.0, 11.0, 0.0), (16.0, 1.0, 10.0), 0.3, "wall across the street")
    room = _room(boxes=(wall,))
    assert np.all(sun_patch(room, CAM, 45.0, 180.0, E_DN) == 0.0)
    assert not direct_sun_reaches_room(room, [45.0], [180.0])[0]
    assert direct_sun_reaches_room(room, [85.0], [180.0])[0]  # a high sun clears it


def test_low_obstruction_shadows_half_the_patch():
    # A 2.5 m high box 1 m out shades the window below z = 1.5 m at 45 deg:
    # only the floor at y = 8 .. 8.5 m stays lit.
    room = _room(boxes=(Box((-5.0, 11.0, 0.0), (16.0, 1.0, 2.5), 0.3),))
    lum = sun_patch(room, CAM, 45.0, 180.0, E_DN)
    hit = _floor_hits(room)
    lit = lum > 0
    assert lit.sum() >= 5
    assert np.all(hit[lit][:, 1] > 7.97) and np.all(hit[lit][:, 1] < 8.53)
    full = sun_patch(_room(), CAM, 45.0, 180.0, E_DN)
    assert (full > 0).sum() > 1.5 * lit.sum()


def test_interior_box_casts_shadow_and_is_lit():
    desk = Box((2.5, 8.2, 0.0), (1.0, 0.5, 0.5), 0.4, "desk")
    room = _room(boxes=(desk,))
    lum = sun_patch(room, CAM, 45.0, 180.0, E_DN, width=512, height=256)
    # The desk top (normal +z, cos 45 deg) is lit with its own reflectance.
    top = E_DN * 0.6 * math.sin(math.radians(45.0)) * 0.4 / math.pi
    assert np.any(np.isclose(lum, top, rtol=1e-5))
    hit = _floor_hits(room, width=512, height=256)
    behind = (hit[..., 0] > 2.6) & (hit[..., 0] < 3.4) & (hit[..., 1] > 8.0) & (hit[..., 1] < 8.2)
    # Floor just behind the desk (toward the room) lies in its shadow (y = 7.7 .. 8.2 m).
    assert behind.sum() >= 1 and np.all(lum[behind] == 0.0)


def test_sun_on_horizon():
    room = _room(tau=1.0)
    lum = sun_patch(room, CAM, 0.0, 180.0, E_DN, supersample=2)
    assert np.all(np.isfinite(lum))
    d = _pixel_rays_room(room)
    # The back wall (y = 0) opposite the window gets the horizontal beam at normal incidence.
    t = -CAM[1] / np.where(d[..., 1] < 0, d[..., 1], np.nan)
    p = CAM + t[..., None] * d
    on_patch = (np.abs(p[..., 0] - 3.0) < 0.9) & (np.abs(p[..., 2] - 1.5) < 0.4)
    lum1 = sun_patch(room, CAM, 0.0, 180.0, E_DN)
    np.testing.assert_allclose(lum1[on_patch], E_DN * 0.5 / math.pi, rtol=1e-5)
    hit = _floor_hits(room)
    floor = np.isfinite(hit[..., 0]) & (hit[..., 1] < 9.9) & (hit[..., 1] > 0.1)
    floor &= (hit[..., 0] > 0.1) & (hit[..., 0] < 5.9)
    assert np.all(lum1[floor] == 0.0)  # grazing on the floor: cos = 0
    # Half the disc is seen above the infinite ground plane.
    disc = (lum1 * _solid_angle())[lum1 > 1e6].sum()
    assert 0.4 * E_DN < disc < 0.6 * E_DN


@pytest.mark.parametrize(("alt", "e_dn"), [(-5.0, E_DN), (-0.01, E_DN), (30.0, 0.0)])
def test_no_sun_gives_zero(alt, e_dn):
    lum = sun_patch(_room(), CAM, alt, 180.0, e_dn)
    assert lum.dtype == np.float32 and lum.shape == (H, W)
    assert np.all(lum == 0.0)


def test_sun_disc_carries_its_flux_at_any_resolution():
    black = {f"{s}_reflectance": 0.0 for s in ("walls", "floor", "ceiling", "ground")}
    room = _room(tau=0.6, **black)
    # From (3, 5, 1.5) the window centre (3, 10, 1.5) is straight south, 5 m away;
    # a sun 3 deg up lies well inside the opening.
    for width in (64, 128, 1024):
        lum = sun_patch(room, CAM, 3.0, 180.0, E_DN, width=width, height=width // 2)
        assert np.all(np.isfinite(lum))
        flux = (lum * _solid_angle(width, width // 2)).sum()
        assert flux == pytest.approx(E_DN * 0.6, rel=1e-4)
        assert (lum > 0).sum() >= (4 if width == 1024 else 1)
    # At 0.23 deg pixels, the pixel under the disc centre is covered: its luminance is
    # tau E_dn / Omega_sun, up to the sampling of the disc (16 samples a pixel).
    u, v, width = 768, 378, 1536
    az, el = (u + 0.5) / width * 360.0, 90.0 - (v + 0.5) / (width // 2) * 180.0
    lum = sun_patch(room, CAM, el, az, E_DN, width=width, height=width // 2)
    assert lum[v, u] == pytest.approx(E_DN * 0.6 / disc_solid_angle_sr(), rel=0.15)
    assert 5 <= (lum > 0).sum() <= 12


def test_supersampling_converges_to_the_patch_flux():
    room = _room(ground_reflectance=0.0)  # only the floor patch is lit
    # Illuminance at the camera from the floor patch x 2..4, y 8..9 (midpoint rule).
    xs = 2.0 + (np.arange(400) + 0.5) / 400 * 2.0
    ys = 8.0 + (np.arange(200) + 0.5) / 200 * 1.0
    dx, dy = xs[:, None] - CAM[0], ys[None, :] - CAM[1]
    r2 = dx**2 + dy**2 + CAM[2] ** 2
    lum_patch = E_DN * 0.6 * math.sin(math.radians(45.0)) * 0.2 / math.pi
    truth = (lum_patch * CAM[2] / np.sqrt(r2) / r2).sum() * (2.0 / 400) * (1.0 / 200)
    errors = []
    for k in (1, 8):
        lum = sun_patch(room, CAM, 45.0, 180.0, E_DN, supersample=k)
        errors.append(abs((lum * _solid_angle()).sum() / truth - 1))
    assert errors[1] < 0.01  # 9 % at k = 1
    assert errors[1] < errors[0]


def test_batched_equals_single_and_skips_night():
    room = _room(boxes=(Box((1.0, 6.0, 0.0), (1.0, 1.0, 1.0)),))
    alt = np.array([45.0, -10.0, 20.0, 10.0])
    az = np.array([180.0, 180.0, 150.0, 230.0])
    e_dn = np.array([E_DN, E_DN, 50000.0, 0.0])
    many = sun_patches(room, CAM, alt, az, e_dn, supersample=2)
    renderer = SunPatchRenderer(room, CAM, supersample=2)
    assert many.shape == (4, H, W)
    for i in range(4):
        np.testing.assert_allclose(many[i], renderer.render(alt[i], az[i], e_dn[i]), rtol=1e-6)
    np.testing.assert_allclose(renderer.render_many(alt, az, e_dn, chunk=1), many, rtol=1e-6)
    assert np.all(many[1] == 0) and np.all(many[3] == 0) and many[0].max() > 0
    assert np.all(np.isfinite(many))


def test_direct_sun_reaches_room_per_hour():
    room = _room()
    alt = np.array([45.0, 45.0, -1.0, 0.0, 60.0, 60.0])
    az = np.array([180.0, 0.0, 180.0, 180.0, 85.0, 95.0])
    # South window: south sun yes, north no, night no, horizon yes, sun 5 deg
    # north of due east behind the window's plane: no, 5 deg south of east: yes.
    assert direct_sun_reaches_room(room, alt, az).tolist() == [
        True,
        False,
        False,
        True,
        False,
        True,
    ]
    closed = _room(tau=0.0)
    assert not direct_sun_reaches_room(closed, [45.0], [180.0])[0]


def test_bad_inputs_are_rejected():
    room = _room()
    with pytest.raises(ValueError, match="not inside the room"):
        SunPatchRenderer(room, (3.0, 11.0, 1.5))
    with pytest.raises(ValueError, match="inside box"):
        SunPatchRenderer(_room(boxes=(Box((2, 4, 0), (2, 2, 2), name="cabinet"),)), CAM)
    with pytest.raises(ValueError, match="width = 2 x height"):
        SunPatchRenderer(room, CAM, 100, 64)
    with pytest.raises(ValueError, match="e_dn_lux"):
        sun_patch(room, CAM, 30.0, 180.0, -1.0)
    with pytest.raises(ValueError, match="finite"):
        sun_patch(room, CAM, float("nan"), 180.0, E_DN)


def test_no_nan_anywhere_in_the_sky():
    room = _room(boxes=(Box((1.0, 6.0, 0.0), (1.0, 1.0, 1.0)), Box((-3, 12, 0), (4, 2, 6))))
    alt = np.array([90.0, 89.99, 0.0, 45.0, 45.0, 10.0, 60.0])
    az = np.array([0.0, 360.0, 0.0, 359.999, 180.0, 179.99, 270.0])
    lum = sun_patches(room, CAM, alt, az, np.full(alt.shape, E_DN), supersample=2)
    assert np.all(np.isfinite(lum)) and np.all(lum >= 0)


def test_reaches_room_agrees_with_sun_patches():
    room = _room(boxes=(Box((-1.0, 11.0, 0.0), (3.5, 1.0, 2.6)),))
    rng = np.random.default_rng(3)
    alt = rng.uniform(0.5, 85.0, 120)
    az = rng.uniform(0.0, 360.0, 120)
    lum = sun_patches(room, CAM, alt, az, np.full(120, E_DN), width=256, height=128)
    interior = ~_through_window(room, width=256, height=128, margin=-0.05)
    lit_inside = (lum[:, interior] > 0).any(axis=1)
    reaches = direct_sun_reaches_room(room, alt, az)
    assert np.all(reaches[lit_inside])  # never says "no sun" when a patch is drawn
    assert 10 < reaches.sum() < 110
    # Sunny hours have a patch; the exceptions are slivers (grazing or very high
    # sun) thinner than a pixel.
    assert (lit_inside[reaches]).mean() > 0.85


def test_direct_normal_illuminance_from_dni():
    np.testing.assert_allclose(direct_normal_illuminance_lux([0.0, 850.0], 93.0), [0, 79050])
    with pytest.raises(ValueError, match="dni_wm2"):
        direct_normal_illuminance_lux([-1.0], 93.0)


# -- Radiance rtrace -ab 0 on the same geometry ------------------------------------------


def _radiance_room(tau):
    return RoomModel(
        6.0,
        14.0,
        4.5,
        200.0,
        windows=(
            Window("front", 0.5, 0.3, 5.0, 3.5, tau, "south"),
            Window("left", 3.0, 1.0, 2.0, 1.5, tau, "east"),
        ),
        boxes=(
            Box((1.0, 9.0, 0.0), (1.6, 0.8, 0.75), 0.4, "desk"),
            Box((-6.0, 18.0, -1.0), (10.0, 3.0, 5.0), 0.35, "building"),
        ),
        walls_reflectance=0.5,
        ceiling_reflectance=0.8,
        floor_reflectance=0.2,
        ground_reflectance=0.25,
        floor_height_m=1.0,
    )


def _away_from_edges(lit: np.ndarray) -> np.ndarray:
    """Pixels whose 8 neighbours (wrapping in azimuth) share their lit/unlit class."""
    same = np.ones_like(lit)
    padded = np.pad(lit, ((1, 1), (0, 0)), mode="edge")
    for dv in (-1, 0, 1):
        for du in (-1, 0, 1):
            shifted = np.roll(padded, du, axis=1)[1 + dv : 1 + dv + lit.shape[0]]
            same &= shifted == lit
    return same


@requires_radiance
@pytest.mark.parametrize("tau", [1.0, 0.6])
def test_against_rtrace_ab0(tmp_path, tau):
    """Same pixels lit (>= 98 % away from edges) and lit luminance within 2 % (median).

    The scene is the same room written with room_to_radiance: plastic (Lambertian)
    surfaces, holes for open windows or `trans` glazing with full specular
    transmission (constant transmittance, passes shadow rays), a `light` sun
    `source` of 0.533 deg; `rtrace -ab 0 -dj 0` with rays along our pixel centres.
    """
    room = _radiance_room(tau)
    scene = RadianceScene.from_room(room, tmp_path / "room.rad")
    cam = np.array([3.0, 6.0, 1.6])
    discs = []
    for alt, az in ((30.0, 180.0), (15.0, 235.0), (50.0, 150.0), (8.0, 110.0), (6.0, 205.0)):
        ours = sun_patch(room, cam, alt, az, E_DN)
        theirs = sun_patch_rtrace(scene, room.to_world(cam), alt, az, E_DN)
        assert np.all(np.isfinite(theirs))
        lit_ours, lit_theirs = ours > 0, theirs > 0
        keep = _away_from_edges(lit_ours) & _away_from_edges(lit_theirs)
        assert (lit_ours == lit_theirs)[keep].mean() >= 0.98, (alt, az)
        both = lit_ours & lit_theirs & (theirs < 1e6)
        assert both.sum() >= 20, (alt, az)
        assert np.median(np.abs(ours[both] / theirs[both] - 1)) < 0.02, (alt, az)
        # The sun disc (when seen) carries the same flux in both.
        omega = np.broadcast_to(_solid_angle(), ours.shape)
        disc_ours = (ours * omega)[ours > 1e6].sum()
        disc_theirs = (theirs * omega)[theirs > 1e6].sum()
        assert disc_ours == pytest.approx(disc_theirs, rel=0.02, abs=1.0), (alt, az)
        discs.append(disc_theirs)
    # At 6 deg / 205 deg the disc is seen, its edge clipped by the building.
    assert 0.9 * tau * E_DN < max(discs) < tau * E_DN


# -- ndfield sunpatch ----------------------------------------------------------------------

SITE_TOML = """
latitude = 36.10
longitude = -79.95
time_zone = "America/New_York"

[camera]
position = [3.0, 5.0, 1.5]
heading = 180.0

[room]
width = 6.0
depth = 10.0
height = 3.0
front_azimuth = 180.0

[room.reflectance]
ground = 0.0

[[room.windows]]
wall = "front"
offset = 2.0
sill = 1.0
width = 2.0
height = 1.0
transmittance = 0.6
"""


def test_command_writes_the_sun_patch(tmp_path):
    import datetime as dt

    from ndfield.cli import main
    from ndfield.io import read_image
    from ndfield.model.inputs.site import read_site
    from ndfield.units import luminance_cdm2

    site_path = tmp_path / "site.toml"
    site_path.write_text(SITE_TOML)
    out = tmp_path / "sun.hdr"
    time = "2026-03-20T12:00:00-05:00"
    code = main(
        ["sunpatch", "--site", str(site_path), "--time", time, "--edn", "80000"]
        + ["--size", "64x32", "--supersample", "1", "--out", str(out)]
    )
    assert code == 0
    rgb, meta = read_image(out)
    assert rgb.shape == (32, 64, 3)
    site = read_site(site_path)
    sun = site.sun_position([dt.datetime.fromisoformat(time)])
    expected = sun_patch(
        site.room(), (3.0, 5.0, 1.5), sun.altitude_deg[0], sun.azimuth_deg[0], 80000.0, 64, 32
    )
    lum = luminance_cdm2(rgb, "radiance")
    np.testing.assert_allclose(lum, expected, rtol=0.01, atol=1e-3)  # RGBE: 1 % steps
    assert meta.extra["NDFIELD_DIRECT_NORMAL_LUX"] == "80000"
    assert lum.max() > 0


def test_command_errors_are_named(tmp_path, capsys):
    from ndfield.cli import main

    site_path = tmp_path / "site.toml"
    site_path.write_text(SITE_TOML.replace("offset = 2.0", "offset = 5.0"))
    code = main(
        [
            "sunpatch",
            "--site",
            str(site_path),
            "--time",
            "2026-03-20T12:00:00",
            "--edn",
            "80000",
            "--out",
            str(tmp_path / "x.hdr"),
        ]
    )
    assert code == 1
    assert "outside its wall" in capsys.readouterr().err
    site_path.write_text(SITE_TOML.replace("position = [3.0, 5.0, 1.5]", "position = [3, 12, 1]"))
    code = main(
        [
            "sunpatch",
            "--site",
            str(site_path),
            "--time",
            "2026-03-20T12:00:00",
            "--dni",
            "500",
            "--out",
            str(tmp_path / "x.hdr"),
        ]
    )
    assert code == 1
    assert "--dhi" in capsys.readouterr().err
    assert not (tmp_path / "x.hdr").exists()


def test_sun_disc_layer_is_the_disc_part_of_the_patch():
    room = _room(tau=0.6)
    renderer = SunPatchRenderer(room, CAM, supersample=2)
    alt = np.array([3.0, 45.0, 20.0, -5.0])  # disc in the window; floor patch only; night
    az = np.array([180.0, 180.0, 0.0, 180.0])
    e_dn = np.full(4, E_DN)
    whole = renderer.render_many(alt, az, e_dn)
    surfaces = renderer.render_many(alt, az, e_dn, disc=False)
    disc = renderer.sun_disc_many(alt, az, e_dn)
    np.testing.assert_allclose(surfaces + disc, whole, rtol=1e-6, atol=1e-3)
    # the low sun is seen through the glazing with its transmitted flux, nothing else
    assert (disc[0] * _solid_angle()).sum() == pytest.approx(E_DN * 0.6, rel=1e-4)
    assert np.all(disc[1:] == 0)
    assert surfaces[0].max() < 1e5 and surfaces[1].max() > 0
