"""One hour's sky at a site: the panorama carries the illuminance its parameters say."""

from datetime import datetime
from zoneinfo import ZoneInfo

import numpy as np
import pytest

from ndfield.geometry import equirect_directions, equirect_solid_angles
from ndfield.model.inputs.hours import sky_hour
from ndfield.model.inputs.site import site_from_dict

SITE = site_from_dict({"latitude": 36.1, "longitude": -79.95, "time_zone": "America/New_York"})
NOON = datetime(2026, 6, 21, 13, 30, tzinfo=ZoneInfo("America/New_York"))


def _horizontal_lux(lum_cdm2: np.ndarray) -> float:
    width = lum_cdm2.shape[1]
    up = equirect_directions(width)[..., 2]
    return float(np.sum(lum_cdm2 * np.clip(up, 0.0, None) * equirect_solid_angles(width)))


@pytest.mark.parametrize("sun_in_map", [True, False])
def test_the_map_holds_the_horizontal_illuminance_of_its_sky(sun_in_map):
    sky = sky_hour(SITE, NOON, 700.0, 120.0, (256, 128), sun_in_map=sun_in_map)
    expected = (
        sky.params.global_horizontal_lux[0] if sun_in_map else sky.params.diffuse_horizontal_lux[0]
    )
    assert _horizontal_lux(sky.lum_cdm2) == pytest.approx(expected, rel=0.03)
    assert sky.sun.altitude_deg[0] > 70.0  # near the solstice noon at 36° N


def test_the_header_names_the_hour_and_its_inputs():
    sky = sky_hour(SITE, NOON, 0.0, 250.0, (64, 32), sun_in_map=False)
    header = sky.header(0.0, 250.0, "command line")
    assert header["NDFIELD_SUN_IN_MAP"] == "none"
    assert header["NDFIELD_WEATHER"] == "command_line"
    assert float(header["NDFIELD_DHI_WM2"]) == 250.0
    assert float(header["NDFIELD_GROUND_REFLECTANCE"]) == SITE.ground_reflectance
    assert float(header["NDFIELD_SUN_ALTITUDE_DEG"]) == pytest.approx(sky.sun.altitude_deg[0], 1e-4)
