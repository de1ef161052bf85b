"""DGP of realistic room views against evalglare 3.06: the demo office, rendered hour by hour.

The synthetic-site renderer (:class:`ndfield.synthetic.site.RoomRenderer`)
gives physically based panoramas of the embedded demo office (a 6 m × 14 m
south-facing room with one large window) for hours chosen from its weather
year: winter sun seen through the window, sun patches on the floor, bright and
dim overcast skies, low morning and evening sun, broken cloud.  Horizontal
180° angular fisheyes are cut from each panorama with the cached sparse
projector that :func:`ndfield.model.glare.panorama_dgp.dgp_panoramas` uses, facing the
window, obliquely towards it, sideways and away from it, and written as
Radiance pictures; evalglare reads those files, ndfield reads the same
quantised pixels back.
"""

from __future__ import annotations

from datetime import date

import numpy as np
import pytest

from ndfield.model.glare.dgp import dgp_batch_wienold2006, dgp_class
from ndfield.model.glare.panorama_dgp import _default_projector, dgp_panoramas
from ndfield.model.glare.view_projector import FisheyeViewProjector
from ndfield.model.inputs.hours import site_daylight_hours
from ndfield.model.inputs.site import read_site
from ndfield.synthetic.site import RoomRenderer
from tests.conftest import DEMO_SITE, requires_radiance

PANO_WIDTH = 256
VIEW_PX = 256
#: window (south), obliquely towards it, sideways (east, west), the back wall (north)
YAWS_DEG = (180.0, 144.0, 90.0, 270.0, 0.0)


def _pick(hours, mask: np.ndarray, score: np.ndarray, what: str) -> int:
    """The hour with the highest ``score`` among ``mask``."""
    if not mask.any():
        raise AssertionError(f"the demo weather year has no hour with {what}")
    return int(np.flatnonzero(mask)[np.argmax(score[mask])])


def choose_hours(hours) -> dict[str, int]:
    """Varied hours of the demo year: named index into ``hours``."""
    c = hours.conditions
    month = np.array([t.month for t in c.times])
    alt, az, dni, dhi = c.altitude_deg, c.azimuth_deg, c.dni_wm2, c.dhi_wm2
    winter = np.isin(month, (12, 1))
    # the window spans about ±32° in azimuth and up to 34° in altitude from the camera
    in_window = (np.abs(az - 180.0) < 25.0) & (alt < 32.0)
    clear = dni > 500.0
    overcast = dni < 5.0
    return {
        "winter sun in the window": _pick(hours, winter & in_window & clear, dni, "winter sun"),
        "late-autumn sun just above the window head": _pick(
            hours, (month == 11) & (np.abs(az - 205.0) < 8.0) & clear, dni, "autumn sun"
        ),
        "January morning sun in the window": _pick(
            hours, (month == 1) & (np.abs(az - 155.0) < 8.0) & (alt < 32.0) & clear, dni, "sun"
        ),
        "summer noon sun patch": _pick(
            hours, (month == 6) & (np.abs(az - 180.0) < 20.0) & clear, dni, "summer noon"
        ),
        "equinox morning sun patch": _pick(
            hours, (month == 3) & (np.abs(az - 135.0) < 15.0) & clear, dni, "equinox morning"
        ),
        "bright overcast": _pick(hours, overcast, dhi, "overcast"),
        "dim overcast": _pick(hours, overcast & (dhi > 20.0), -np.abs(dhi - 60.0), "dim sky"),
        "low morning sun": _pick(hours, (alt < 10.0) & (az < 130.0) & (dni > 150.0), dni, "dawn"),
        "low evening sun": _pick(hours, (alt < 10.0) & (az > 230.0) & (dni > 150.0), dni, "dusk"),
        "broken cloud at noon": _pick(
            hours,
            (np.abs(az - 180.0) < 30.0) & (dni > 150.0) & (dni < 450.0),
            dhi,
            "broken cloud",
        ),
    }


@pytest.fixture(scope="module")
def office_panoramas():
    """(names, panoramas (T, 128, 256) [cd/m²]) of the chosen hours of the demo office."""
    site = read_site(DEMO_SITE)
    hours = site_daylight_hours(
        site, site.weather(year=2026), start=date(2026, 1, 1), end=date(2026, 12, 31)
    )
    chosen = choose_hours(hours)
    index = np.array(list(chosen.values()))
    assert np.unique(index).size == index.size, chosen
    # a 1 m radiosity grid: the interreflected light is smooth, and the test stays fast
    renderer = RoomRenderer(
        site.room(), site.camera_position_m, width=PANO_WIDTH, supersample=2, patch_m=1.0
    )
    lum = renderer.render(hours.sky.select(index)).lum_cdm2
    labels = [f"{name} ({hours.conditions.times[i]:%Y-%m-%d %H:%M})" for name, i in chosen.items()]
    return labels, lum


@pytest.fixture(scope="module")
def office_views(office_panoramas, tmp_path_factory):
    """The fisheye views as written (RGBE), read back, and evalglare's results on them."""
    from tests.model.evalglare_runner import read_luminance, run_many, write_fisheye

    labels, lum = office_panoramas
    folder = tmp_path_factory.mktemp("office_views")
    # the projector dgp_panoramas uses by default (cached), so both tests share its operators
    projector = _default_projector(PANO_WIDTH, VIEW_PX)
    assert isinstance(projector, FisheyeViewProjector)
    views = np.stack([projector.project(lum, yaw)[0] for yaw in YAWS_DEG], axis=1)  # (T, V, S, S)
    paths, names = [], []
    for t, label in enumerate(labels):
        for v, yaw in enumerate(YAWS_DEG):
            paths.append(write_fisheye(folder / f"h{t:02d}_yaw{yaw:03.0f}.hdr", views[t, v]))
            names.append(f"{label}, yaw {yaw:g}")
    read_back = np.stack([read_luminance(p).astype(np.float32) for p in paths])
    reference = run_many(paths, workers=2)
    return names, read_back, reference


@requires_radiance
def test_office_views_against_evalglare(office_views):
    names, lum, reference = office_views
    ours = dgp_batch_wienold2006(lum, labels=names)
    ref_dgp = np.array([r["dgp"] for r in reference])
    delta = np.abs(ours.dgp - ref_dgp)
    worst = names[int(np.argmax(delta))]
    assert np.mean(delta <= 0.01) >= 0.95, (worst, np.sort(delta)[-5:])
    assert np.mean(dgp_class(ours.dgp) == dgp_class(ref_dgp)) >= 0.98
    np.testing.assert_allclose(ours.ev_lux, [r["E_v"] for r in reference], rtol=1e-4)
    n_ref = np.array([len(r["sources"]) for r in reference])
    assert np.mean(ours.n_sources == n_ref) >= 0.95
    # the set is the realistic spread it is meant to be: every class, views with
    # and without glare sources, and the sun itself seen through the window
    assert set(dgp_class(ref_dgp)) == {"imperceptible", "perceptible", "disturbing", "intolerable"}
    assert (n_ref == 0).any() and (n_ref >= 2).any()
    assert max(s["lum"] for r in reference for s in r["sources"]) > 1e6  # a sun disc


@requires_radiance
def test_office_annual_path_against_evalglare(office_panoramas, office_views):
    """``dgp_panoramas`` on the unquantised panoramas (what a year runs) agrees too."""
    labels, lum = office_panoramas
    _, _, reference = office_views
    batch = dgp_panoramas(lum, list(YAWS_DEG), size_px=VIEW_PX, hour_labels=labels)
    ref_dgp = np.array([r["dgp"] for r in reference])
    delta = np.abs(batch.dgp - ref_dgp)  # both hour-major, views in YAWS_DEG order
    assert np.mean(delta <= 0.01) >= 0.95, np.sort(delta)[-5:]
    assert np.mean(dgp_class(batch.dgp) == dgp_class(ref_dgp)) >= 0.98
    np.testing.assert_allclose(batch.ev_lux, [r["E_v"] for r in reference], rtol=5e-3)
