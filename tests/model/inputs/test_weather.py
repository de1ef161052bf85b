"""Weather readers against pvlib's independent readers, and malformed files."""

from __future__ import annotations

import datetime as dt
import os
import warnings
from pathlib import Path

import numpy as np
import pytest

from ndfield.model.inputs.weather import (
    WeatherFormatError,
    read_epw,
    read_tmy2,
    read_tmy3,
    read_weather,
)
from tests.conftest import TESTS_DATA_DIR

EPW = TESTS_DATA_DIR / "greensboro_723170.epw"


def _pvlib_data(name: str) -> Path:
    pvlib = pytest.importorskip("pvlib")
    path = Path(os.path.dirname(pvlib.__file__)) / "data" / name
    if not path.exists():
        pytest.skip(f"pvlib has no {name}")
    return path


def _ours_minus(times, pvlib_index) -> np.ndarray:
    ours = np.array([t.timestamp() for t in times])
    theirs = np.array([t.timestamp() for t in pvlib_index.to_pydatetime()])
    return ours - theirs


def test_epw_matches_pvlib():
    iotools = pytest.importorskip("pvlib.iotools")
    ours = read_epw(EPW)
    theirs, meta = iotools.read_epw(EPW)
    assert len(ours) == len(theirs) == 8760
    for mine, col in (
        (ours.ghi_wm2, "ghi"),
        (ours.dni_wm2, "dni"),
        (ours.dhi_wm2, "dhi"),
        (ours.global_lux, "global_hor_illum"),
        (ours.direct_normal_lux, "direct_normal_illum"),
        (ours.diffuse_lux, "diffuse_horizontal_illum"),
    ):
        np.testing.assert_array_equal(mine, theirs[col].to_numpy(dtype=float))
    # pvlib stamps each record at the start of its hour; we stamp the middle
    np.testing.assert_array_equal(_ours_minus(ours.times, theirs.index), 1800.0)
    assert ours.meta.latitude_deg == meta["latitude"]
    assert ours.meta.longitude_deg == meta["longitude"]
    assert ours.meta.utc_offset_h == meta["TZ"]
    assert ours.meta.elevation_m == meta["altitude"]


def test_epw_record_hour_13_is_stamped_1230():
    data = read_epw(EPW)
    index = 12  # 1 January, hour-ending label 13
    assert data.hour[index] == 13
    assert data.times[index].isoformat() == "1988-01-01T12:30:00-05:00"
    assert data.times[23].isoformat() == "1988-01-01T23:30:00-05:00"  # hour 24 stays in its day


def test_epw_illuminance_is_lux():
    data = read_epw(EPW)
    bright = data.ghi_wm2 > 200
    efficacy = np.median(data.global_lux[bright] / data.ghi_wm2[bright])
    assert 90.0 < efficacy < 130.0


def test_tmy3_matches_pvlib_lux_file():
    iotools = pytest.importorskip("pvlib.iotools")
    path = _pvlib_data("703165TY.csv")
    ours = read_tmy3(path)
    theirs, meta = iotools.read_tmy3(path, map_variables=False)
    for mine, col in (
        (ours.ghi_wm2, "GHI (W/m^2)"),
        (ours.dni_wm2, "DNI (W/m^2)"),
        (ours.dhi_wm2, "DHI (W/m^2)"),
        (ours.global_lux, "GH illum (lx)"),
        (ours.diffuse_lux, "DH illum (lx)"),
    ):
        expected = theirs[col].to_numpy(dtype=float)
        np.testing.assert_array_equal(mine, np.where(expected < 0, np.nan, expected))
    # pvlib stamps the end of each hour; we stamp the middle
    np.testing.assert_array_equal(_ours_minus(ours.times, theirs.index), -1800.0)
    assert ours.meta.utc_offset_h == meta["TZ"] == -9.0


def test_tmy3_hundreds_of_lux_are_detected():
    path = _pvlib_data("723170TYA.CSV")
    with pytest.warns(UserWarning, match="hundreds of lux"):
        data = read_tmy3(path)
    epw = read_epw(EPW)  # converted from this file with the same factor
    np.testing.assert_array_equal(data.global_lux, epw.global_lux)
    np.testing.assert_array_equal(data.dni_wm2, epw.dni_wm2)


def test_tmy2_matches_pvlib():
    iotools = pytest.importorskip("pvlib.iotools")
    path = _pvlib_data("12839.tm2")
    ours = read_tmy2(path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        theirs, meta = iotools.read_tmy2(path)
    for mine, col, scale in (
        (ours.ghi_wm2, "GHI", 1),
        (ours.dni_wm2, "DNI", 1),
        (ours.dhi_wm2, "DHI", 1),
        (ours.global_lux, "GHillum", 100),
        (ours.direct_normal_lux, "DNillum", 100),
        (ours.diffuse_lux, "DHillum", 100),
    ):
        np.testing.assert_array_equal(mine, theirs[col].to_numpy(dtype=float) * scale)
    # pvlib puts every TMY2 record in the first record's year; so does year=1962
    assert len({t.year for t in ours.times}) > 1
    same_year = read_tmy2(path, year=1962)
    np.testing.assert_array_equal(_ours_minus(same_year.times, theirs.index), 1800.0)
    assert ours.meta.latitude_deg == pytest.approx(meta["latitude"])
    assert ours.meta.longitude_deg == pytest.approx(meta["longitude"])


def test_read_weather_dispatches_on_extension(tmp_path):
    assert read_weather(EPW).meta.file_format == "epw"
    bad = tmp_path / "weather.txt"
    bad.write_text("x")
    with pytest.raises(WeatherFormatError, match="unknown weather file type"):
        read_weather(bad)


def test_record_index_ignores_year_and_dst():
    data = read_epw(EPW)
    est = dt.datetime(2026, 3, 20, 12, 0, tzinfo=dt.timezone(dt.timedelta(hours=-5)))
    index = data.record_index(est)
    assert (data.month[index], data.day[index], data.hour[index]) == (3, 20, 13)
    edt = dt.datetime(2026, 3, 20, 13, 59, tzinfo=dt.timezone(dt.timedelta(hours=-4)))
    assert data.record_index(edt) == index
    with pytest.raises(ValueError, match="no time zone"):
        data.record_index(dt.datetime(2026, 3, 20, 12))


def test_year_override():
    data = read_epw(EPW, year=2026)
    assert {t.year for t in data.times} == {2026}
    assert data.day_of_year[0] == 1 and data.day_of_year[-1] == 365


def test_missing_values_are_nan(tmp_path):
    lines = EPW.read_text(encoding="latin-1").splitlines()
    fields = lines[20].split(",")
    fields[14] = "9999"  # DNI missing
    fields[16] = "999999"  # global illuminance missing
    lines[20] = ",".join(fields)
    path = tmp_path / "missing.epw"
    path.write_text("\n".join(lines) + "\n", encoding="latin-1")
    data = read_epw(path)
    assert np.isnan(data.dni_wm2[12]) and np.isnan(data.global_lux[12])
    assert np.count_nonzero(np.isnan(data.dni_wm2)) == 1


def _write_lines(tmp_path: Path, lines: list[str], name: str = "bad.epw") -> Path:
    path = tmp_path / name
    path.write_text("\n".join(lines) + "\n", encoding="latin-1")
    return path


def test_truncated_epw_names_last_line(tmp_path):
    lines = EPW.read_text(encoding="latin-1").splitlines()[:108]
    path = _write_lines(tmp_path, lines)
    with pytest.raises(WeatherFormatError, match=r"line 108, field DATA PERIODS.*100 records"):
        read_epw(path)


def test_malformed_field_names_line_and_field(tmp_path):
    lines = EPW.read_text(encoding="latin-1").splitlines()
    fields = lines[19].split(",")
    fields[14] = "abc"
    lines[19] = ",".join(fields)
    with pytest.raises(WeatherFormatError, match=r"bad\.epw: line 20, field 15 \(dni\)"):
        read_epw(_write_lines(tmp_path, lines))


def test_short_record_names_line(tmp_path):
    lines = EPW.read_text(encoding="latin-1").splitlines()
    lines[30] = ",".join(lines[30].split(",")[:10])
    with pytest.raises(WeatherFormatError, match="line 31"):
        read_epw(_write_lines(tmp_path, lines))


def test_missing_record_names_line(tmp_path):
    lines = EPW.read_text(encoding="latin-1").splitlines()
    del lines[50]
    with pytest.raises(WeatherFormatError, match=r"line 51, field hour"):
        read_epw(_write_lines(tmp_path, lines))


def test_bad_location_line(tmp_path):
    lines = EPW.read_text(encoding="latin-1").splitlines()
    lines[0] = "LOCATION,Somewhere,XX,USA,TMY3,1,north,-79.95,-5.0,273.0"
    with pytest.raises(WeatherFormatError, match=r"line 1, field LOCATION latitude"):
        read_epw(_write_lines(tmp_path, lines))


def test_truncated_tmy3_line(tmp_path):
    path = _pvlib_data("703165TY.csv")
    lines = path.read_text(encoding="latin-1").splitlines()[:40]
    lines[-1] = lines[-1][:25]
    with pytest.raises(WeatherFormatError, match=r"line 40"):
        read_tmy3(_write_lines(tmp_path, lines, "bad.csv"))


def test_tmy3_missing_column(tmp_path):
    path = _pvlib_data("703165TY.csv")
    lines = path.read_text(encoding="latin-1").splitlines()[:30]
    lines[1] = lines[1].replace("DNI (W/m^2)", "DNI")
    with pytest.raises(WeatherFormatError, match=r"line 2, field DNI \(W/m\^2\)"):
        read_tmy3(_write_lines(tmp_path, lines, "bad.csv"))


def test_truncated_tmy2_line(tmp_path):
    path = _pvlib_data("12839.tm2")
    lines = path.read_text(encoding="latin-1").splitlines()[:30]
    lines[-1] = lines[-1][:40]
    with pytest.raises(WeatherFormatError, match=r"line 30"):
        read_tmy2(_write_lines(tmp_path, lines, "bad.tm2"))
