"""Site files: parsing, defaults, and errors that name the file and the key."""

from __future__ import annotations

import datetime as dt
from pathlib import Path

import pytest

from ndfield.model.inputs.site import SiteError, read_site, site_from_dict
from tests.conftest import TESTS_DATA_DIR

EXAMPLE = Path(__file__).resolve().parents[3] / "docs" / "examples" / "site.toml"

MINIMAL = """
latitude = 36.1
longitude = -79.95
time_zone = "America/New_York"
"""


def _write(tmp_path: Path, text: str, name: str = "site.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_example_site_reads():
    site = read_site(EXAMPLE)
    assert site.latitude_deg == 36.10 and site.longitude_deg == -79.95
    assert site.time_zone == "America/New_York"
    assert site.elevation_m == 273.0
    assert site.ground_reflectance == 0.2
    assert site.camera_position_m == (3.0, 7.0, 1.6)
    assert site.camera_heading_deg == 180.0
    assert site.weather_path == (TESTS_DATA_DIR / "greensboro_723170.epw").resolve()
    assert site.room_dict is not None and site.room_dict["width"] == 6.0
    weather = site.weather()
    assert len(weather) == 8760


def test_example_site_room_model():
    room_module = pytest.importorskip("ndfield.model.inputs.room")
    room = read_site(EXAMPLE).room()
    assert isinstance(room, room_module.RoomModel)
    assert room.width_m == 6.0 and room.ground_reflectance == 0.2


def test_minimal_site_defaults(tmp_path):
    site = read_site(_write(tmp_path, MINIMAL))
    assert site.elevation_m == 0.0
    assert site.ground_reflectance == 0.2
    assert site.weather_path is None
    assert site.camera_position_m is None
    assert site.name == "site"
    with pytest.raises(SiteError, match=r"site\.toml: key 'weather'"):
        site.weather()
    with pytest.raises(SiteError, match=r"site\.toml: no \[room\] table"):
        site.room()


def test_weather_path_is_relative_to_the_site_file(tmp_path):
    sub = tmp_path / "sites"
    sub.mkdir()
    (tmp_path / "w.epw").write_bytes((TESTS_DATA_DIR / "greensboro_723170.epw").read_bytes())
    site = read_site(_write(sub, MINIMAL + 'weather = "../w.epw"\n'))
    assert site.weather_path == (tmp_path / "w.epw").resolve()


def test_missing_weather_file_names_key(tmp_path):
    with pytest.raises(SiteError, match=r"site\.toml: key 'weather': weather file .* not exist"):
        read_site(_write(tmp_path, MINIMAL + 'weather = "nowhere.epw"\n'))


@pytest.mark.parametrize("key", ["latitude", "longitude", "time_zone"])
def test_missing_required_key(tmp_path, key):
    text = "\n".join(line for line in MINIMAL.splitlines() if not line.startswith(key))
    with pytest.raises(SiteError, match=rf"site\.toml: key '{key}': missing"):
        read_site(_write(tmp_path, text))


def test_unknown_key_is_an_error(tmp_path):
    with pytest.raises(SiteError, match=r"key 'lattitude': unknown key"):
        read_site(_write(tmp_path, MINIMAL + "lattitude = 3\n"))
    with pytest.raises(SiteError, match=r"key 'camera.headng': unknown key"):
        read_site(_write(tmp_path, MINIMAL + "[camera]\nheadng = 3\n"))


def test_bad_values_name_the_key(tmp_path):
    cases = {
        "latitude = 91": "latitude",
        'latitude = "north"': "latitude",
        "ground_reflectance = 1.5": "ground_reflectance",
        'time_zone = "Mars/Olympus"': "time_zone",
    }
    for line, key in cases.items():
        text = "\n".join(
            line if existing.startswith(line.split(" ")[0] + " ") else existing
            for existing in MINIMAL.splitlines()
        )
        if line.split(" ")[0] not in MINIMAL:
            text += "\n" + line
        with pytest.raises(SiteError, match=rf"key '{key}'"):
            read_site(_write(tmp_path, text))


def test_bad_camera_position(tmp_path):
    with pytest.raises(SiteError, match=r"key 'camera.position'"):
        read_site(_write(tmp_path, MINIMAL + "[camera]\nposition = [1, 2]\n"))


def test_invalid_toml_names_file(tmp_path):
    with pytest.raises(SiteError, match=r"site\.toml: not valid TOML"):
        read_site(_write(tmp_path, "latitude = = 3"))


def test_unreadable_file(tmp_path):
    with pytest.raises(SiteError, match="cannot read"):
        read_site(tmp_path / "absent.toml")


def test_weather_zone_mismatch_warns(tmp_path):
    epw = (TESTS_DATA_DIR / "greensboro_723170.epw").resolve()
    text = MINIMAL.replace("America/New_York", "Europe/Zurich") + f'weather = "{epw}"\n'
    site = read_site(_write(tmp_path, text))
    with pytest.warns(UserWarning, match="standard offset"):
        site.weather()


def test_localize_and_sun_position():
    site = site_from_dict({"latitude": 36.1, "longitude": -79.95, "time_zone": "America/New_York"})
    local = site.localize(dt.datetime(2026, 6, 21, 13, 0))
    assert local.utcoffset() == dt.timedelta(hours=-4)  # daylight time in June
    pos = site.sun_position([local])
    assert 70.0 < pos.altitude_deg[0] < 80.0
    assert site.standard_offset(2026) == dt.timedelta(hours=-5)
