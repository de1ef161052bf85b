"""Tests for ndfield/synthetic/year.py, ndfield/io/panorama_folder.py and model/inputs/hours.py."""

from __future__ import annotations

from datetime import date

import numpy as np
import pytest

from ndfield.io.panorama_folder import PanoramaFolderError, read_index, read_luminance
from ndfield.model.inputs.hours import site_daylight_hours
from ndfield.model.inputs.site import read_site
from ndfield.synthetic.year import render_site_hours
from tests.conftest import DEMO_SITE


@pytest.fixture(scope="module")
def demo_hours():
    site = read_site(DEMO_SITE)
    weather = site.weather(year=2026)
    return site, site_daylight_hours(site, weather, start=date(2026, 3, 20), end=date(2026, 3, 20))


def test_daylight_hours_have_the_sun_up(demo_hours):
    _, hours = demo_hours
    assert 10 <= len(hours) <= 14
    assert np.all(hours.conditions.altitude_deg > 0)
    assert all(t.utcoffset().total_seconds() == -5 * 3600 for t in hours.conditions.times)


def test_rendered_folder_round_trips_and_resumes(tmp_path, demo_hours):
    site, hours = demo_hours
    out = tmp_path / "synth"
    render_site_hours(site.room(), site.camera_position_m, hours, out, width=32, supersample=1)
    records = read_index(out)
    assert len(records) == len(hours)
    lum = read_luminance(records[len(records) // 2].file)
    assert lum.shape == (16, 32) and np.all(np.isfinite(lum)) and lum.max() > 100
    assert read_luminance(records[0].sunpatch).shape == (16, 32)
    stamp = records[0].file.stat().st_mtime_ns
    render_site_hours(site.room(), site.camera_position_m, hours, out, width=32, supersample=1)
    assert records[0].file.stat().st_mtime_ns == stamp  # nothing redone


def test_index_without_offset_is_rejected(tmp_path):
    (tmp_path / "index.csv").write_text("file,time\na.hdr,2026-03-20T12:30:00\n")
    with pytest.raises(PanoramaFolderError, match="line 2"):
        read_index(tmp_path)


def test_synth_site_command(tmp_path):
    from ndfield.cli import main

    out = tmp_path / "site"
    code = main(
        [
            "synth-site",
            str(out),
            "--site",
            str(DEMO_SITE),
            "--from",
            "2026-12-21",
            "--to",
            "2026-12-21",
            "--size",
            "32x16",
            "--supersample",
            "1",
            "--quiet",
        ]
    )
    assert code == 0 and len(read_index(out)) >= 8


def test_synth_site_rejects_bad_size(tmp_path, capsys):
    from ndfield.cli import main

    assert main(["synth-site", str(tmp_path), "--site", str(DEMO_SITE), "--size", "30x30"]) == 1
    assert "width = 2 x height" in capsys.readouterr().err
