"""Seeded corruptions of every reader: a clear error naming the file, or a correct result.

Never a traceback (an exception other than the reader's own error class), and
never a silent change of what the format can check: a picture keeps its size,
primaries and capture time or the read fails; a weather file keeps its hours
and physically possible values or the read fails; a set-up or site file, a
panorama index or a meter CSV is either read as valid or refused with a message
naming it.  Pixel values and free-text header values can change undetected
where the format has no checksum (RGBE, uncompressed EXR); the suite says so
rather than pretending otherwise.
"""

from __future__ import annotations

import csv
import math
from datetime import datetime, timedelta, timezone
from pathlib import Path

import numpy as np
import pytest

from ndfield.io import (
    ExrFormatError,
    HdrFormatError,
    ImageMeta,
    read_exr,
    read_hdr,
    write_exr,
    write_hdr,
)
from ndfield.io.panorama_folder import PanoramaFolderError, read_index, write_index
from ndfield.io.radiance_view import RadianceViewError, parse_view
from tests.conftest import DEMO_SITE, TESTS_DATA_DIR
from tests.robustness.fuzz import mutations, text_mutations

CASES = 60  # corruptions per reader and seed
SEEDS = (1, 2)
WHEN = datetime(2026, 3, 1, 8, 0, 5, tzinfo=timezone(timedelta(hours=1)))


def _picture() -> np.ndarray:
    rng = np.random.default_rng(0)
    return rng.lognormal(0.0, 2.0, (12, 20, 3)).astype(np.float32)


def _check_picture(rgb, meta, original: np.ndarray, label: str, signed: bool = False) -> None:
    assert rgb.shape == original.shape, label
    assert np.isfinite(rgb).all() and (signed or (rgb >= 0).all()), label
    assert meta.primaries == "radiance", label
    assert meta.capdate in (WHEN, None) or meta.capdate == WHEN, label
    if meta.view:
        try:
            parse_view(meta.view)
        except RadianceViewError:
            pass  # a consumer of the view refuses it with this message


@pytest.mark.parametrize("seed", SEEDS)
def test_rgbe_reader(tmp_path, seed):
    original = _picture()
    meta = ImageMeta(primaries="radiance", view="-vta -vh 180 -vv 180", capdate=WHEN)
    clean = write_hdr(tmp_path / "clean.hdr", original, meta).read_bytes()
    outcomes = {"error": 0, "read": 0}
    for label, data in mutations(clean, seed, CASES):
        path = tmp_path / f"{label}.hdr"
        path.write_bytes(data)
        try:
            rgb, got = read_hdr(path)
        except HdrFormatError as error:
            assert path.name in str(error), label
            outcomes["error"] += 1
            continue
        _check_picture(rgb, got, original, label)
        if got.capdate is not None:
            assert got.capdate == WHEN and got.capdate.utcoffset() == WHEN.utcoffset(), label
        outcomes["read"] += 1
    assert outcomes["error"] > 10 and outcomes["read"] > 5, outcomes


@pytest.mark.parametrize("compression", ["zip", "none"])
@pytest.mark.parametrize("seed", SEEDS)
def test_exr_reader(tmp_path, seed, compression):
    # few distinct values, so that ZIP really compresses (OpenEXR stores a chunk raw
    # when compression would not make it smaller)
    original = np.round(_picture(), 0)
    meta = ImageMeta(primaries="radiance", view="-vta -vh 180 -vv 180", capdate=WHEN)
    clean = write_exr(tmp_path / "clean.exr", original, meta, compression=compression)
    data_clean = clean.read_bytes()
    outcomes = {"error": 0, "read": 0}
    for label, data in mutations(data_clean, seed, CASES):
        path = tmp_path / f"{label}.exr"
        path.write_bytes(data)
        try:
            rgb, got, _ = read_exr(path)
        except ExrFormatError as error:
            assert path.name in str(error), label
            outcomes["error"] += 1
            continue
        # uncompressed EXR has no checksum: a flipped sign bit is a valid float
        _check_picture(rgb, got, original, label, signed=compression == "none")
        if compression == "zip":  # zlib checks every chunk: the pixels cannot change
            np.testing.assert_array_equal(rgb, original, err_msg=label)
        outcomes["read"] += 1
    assert outcomes["error"] > 10, outcomes


def _short_epw(folder: Path) -> Path:
    """The test EPW cut to its first three days (DATA PERIODS adjusted)."""
    lines = (TESTS_DATA_DIR / "greensboro_723170.epw").read_text(encoding="latin-1")
    lines = lines.splitlines()
    fields = lines[7].split(",")
    fields[6] = " 1/ 3"
    lines[7] = ",".join(fields)
    path = folder / "short.epw"
    path.write_text("\n".join(lines[: 8 + 72]) + "\n", encoding="latin-1")
    return path


@pytest.mark.parametrize("seed", SEEDS)
def test_epw_reader(tmp_path, seed):
    from ndfield.model.inputs.weather import WeatherFormatError, read_epw

    clean_path = _short_epw(tmp_path)
    clean = read_epw(clean_path)
    limits = {"ghi_wm2": 1500, "dni_wm2": 1500, "dhi_wm2": 1500, "global_lux": 200_000}
    outcomes = {"error": 0, "read": 0}
    for label, text in text_mutations(clean_path.read_text(encoding="latin-1"), seed, 2 * CASES):
        path = tmp_path / f"{label}.epw"
        path.write_text(text, encoding="utf-8")
        try:
            got = read_epw(path)
        except WeatherFormatError as error:
            assert path.name in str(error), label
            outcomes["error"] += 1
            continue
        assert got.times == clean.times, label
        for name, limit in limits.items():
            values = getattr(got, name)
            ok = np.isnan(values) | ((values >= 0) & (values <= limit))
            assert ok.all(), (label, name, values[~ok])
        outcomes["read"] += 1
    assert outcomes["error"] > 20 and outcomes["read"] > 5, outcomes


def test_tmy3_reader(tmp_path):
    pvlib = pytest.importorskip("pvlib")
    from ndfield.model.inputs.weather import WeatherFormatError, read_tmy3

    source = Path(pvlib.__file__).parent / "data" / "703165TY.csv"
    if not source.exists():
        pytest.skip("pvlib has no 703165TY.csv")
    clean_path = _narrow_tmy3(source, tmp_path / "narrow.csv")
    clean = read_tmy3(clean_path)  # a TMY3 file is a whole year: 8760 records
    text = clean_path.read_text(encoding="latin-1")
    for label, corrupt in text_mutations(text, 3, 5):
        path = tmp_path / f"{label}.csv"
        path.write_text(corrupt, encoding="utf-8")
        try:
            got = read_tmy3(path)
        except WeatherFormatError as error:
            assert path.name in str(error), label
            continue
        assert got.times == clean.times, label
        for values in (got.dni_wm2, got.dhi_wm2, got.ghi_wm2):
            assert (np.isnan(values) | ((values >= 0) & (values <= 1500))).all(), label


def _narrow_tmy3(source: Path, path: Path) -> Path:
    """The TMY3 file with only the columns the reader uses (a whole year, read fast)."""
    rows = list(csv.reader(source.read_text(encoding="latin-1").splitlines()))
    wanted = ["Date (MM/DD/YYYY)", "Time (HH:MM)", "GHI (W/m^2)", "DNI (W/m^2)"]
    wanted += ["DHI (W/m^2)", "GH illum (lx)", "DN illum (lx)", "DH illum (lx)"]
    keep = [rows[1].index(name) for name in wanted]
    lines = [",".join(rows[0])] + [",".join(row[k] for k in keep) for row in rows[1:]]
    path.write_text("\n".join(lines) + "\n", encoding="latin-1")
    return path


def _toml_cases(text: str, seed: int):
    """Line-level corruptions of a TOML file (values replaced, lines dropped or cut)."""
    yield from text_mutations(text, seed, CASES, separator="=")


def _toml_outcomes(tmp_path: Path, text: str, seed: int, read, error_class):  # noqa: ANN001
    """Read every corruption of a TOML file; yield what was read (errors must name the file)."""
    cases = list(_toml_cases(text, seed))
    cases += [(f"bytes-{k}", d) for k, d in mutations(text.encode(), seed, CASES // 2)]
    for label, corrupt in cases:
        path = tmp_path / f"{label}.toml"
        if isinstance(corrupt, bytes):
            path.write_bytes(corrupt)
        else:
            path.write_text(corrupt)
        try:
            yield label, read(path)
        except error_class as error:
            assert path.name in str(error), label


@pytest.mark.parametrize("seed", SEEDS)
def test_site_file_reader(tmp_path, seed):
    from ndfield.model.inputs.site import SiteError, read_site

    (tmp_path / "greensboro_723170.epw").symlink_to(DEMO_SITE.parent / "greensboro_723170.epw")
    for label, site in _toml_outcomes(tmp_path, DEMO_SITE.read_text(), seed, read_site, SiteError):
        assert -90 <= site.latitude_deg <= 90 and -180 <= site.longitude_deg <= 180, label
        assert 0 <= site.ground_reflectance <= 1, label


@pytest.mark.parametrize("seed", SEEDS)
def test_setup_file_reader(tmp_path, seed):
    from ndfield.calibrate.setup import SetupError, read_setup
    from tests.calibrate.test_setup import FULL

    for label, setup in _toml_outcomes(tmp_path, FULL, seed, read_setup, SetupError):
        assert math.isfinite(setup.fov_deg) and setup.fov_deg > 0, label
        assert math.isfinite(setup.nd_factor) and setup.nd_factor > 0, label


@pytest.mark.parametrize("seed", SEEDS)
def test_panorama_index_reader(tmp_path, seed):
    rows = [
        {"file": f"p{i}.hdr", "time": (WHEN + timedelta(hours=i)).isoformat(), "yaw_deg": "0"}
        for i in range(6)
    ]
    clean = write_index(tmp_path, rows).read_text()
    for label, text in text_mutations(clean, seed, CASES):
        folder = tmp_path / label
        folder.mkdir()
        (folder / "index.csv").write_text(text)
        try:
            records = read_index(folder)
        except PanoramaFolderError as error:
            assert "index.csv" in str(error), label
            continue
        for record in records:
            assert record.time.tzinfo is not None and record.file.parent == folder, label


@pytest.mark.parametrize("seed", SEEDS)
def test_meter_csv_reader(tmp_path, seed):
    from ndfield.capture.meter_log import MeterCsvError, parse_readings_csv

    lines = ["time,kind,value,phase,note"]
    for i in range(8):
        when = (WHEN + timedelta(minutes=10 * i)).isoformat()
        lines += [f"{when},ev_lux,{1200 + i},before,", f"{when},grey_cdm2,{150 + i},after,ok"]
    clean = "\n".join(lines) + "\n"
    truth = parse_readings_csv(_write(tmp_path / "clean.csv", clean))
    for label, text in text_mutations(clean, seed, CASES):
        path = _write(tmp_path / f"{label}.csv", text)
        try:
            got = parse_readings_csv(path)
        except MeterCsvError as error:
            assert path.name in str(error), label
            continue
        for record in got:
            assert record.time.tzinfo is not None and math.isfinite(record.value), label
            assert record.value >= 0, label
        assert len(got) <= len(truth) + 1, label


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path
