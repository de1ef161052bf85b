"""Tests for model/glare/export.py and ``ndfield export``."""

from __future__ import annotations

from datetime import datetime, timedelta, timezone

import numpy as np
import pytest

from ndfield.cli import main
from ndfield.io import read_hdr
from ndfield.model.glare.export import ExportError, export_hours, fisheye_view_string, hours_at
from ndfield.model.glare.panorama_dgp import dgp_panoramas
from ndfield.model.learn.predict import PredictionStore
from ndfield.units import luminance_cdm2
from tests.conftest import requires_radiance
from tests.model.synthetic_store import window_panorama, write_store

ZONE = timezone(timedelta(hours=-5))
TIMES = [datetime(2026, 6, 21, 9 + i, 30, tzinfo=ZONE) for i in range(3)]


@pytest.fixture()
def store(tmp_path):
    lum = np.stack([window_panorama(w) for w in (1000.0, 5000.0, 8000.0)])
    lum[2, 20, 40] = 1.6e9  # a sun pixel
    root = write_store(
        tmp_path / "predictions", TIMES, lum, extrapolated=[False, False, True],
        sun_at_edge=[False, False, True],
    )  # fmt: skip
    return PredictionStore(root), lum


def test_panorama_round_trip_keeps_luminance_and_time(store, tmp_path):
    predictions, lum = store
    (path,) = export_hours(predictions, tmp_path / "out", [2])
    assert path.name == "2026-06-21T11-30-00.hdr"
    rgb, meta = read_hdr(path)
    back = luminance_cdm2(rgb, "radiance")
    np.testing.assert_allclose(back, lum[2], rtol=0.01)  # RGBE's 1 % steps, sun included
    assert meta.capdate.replace(tzinfo=None) == TIMES[2].replace(tzinfo=None)
    assert meta.extra["NDFIELD_PROJECTION"] == "equirect"
    assert meta.extra["NDFIELD_EXTRAPOLATED"] == "1"
    assert meta.extra["NDFIELD_SUN_AT_EDGE"] == "1"


def test_fisheye_view_strings_point_where_asked():
    assert fisheye_view_string(0.0).endswith("-vd 0 1 0 -vu 0 0 1")
    assert "-vd 1 0 0" in fisheye_view_string(90.0)
    assert "-vd 0 0 1 -vu 0 -1 0" in fisheye_view_string(0.0, 90.0)


def test_hours_are_found_by_local_time(store):
    predictions, _ = store
    assert hours_at(predictions, ["2026-06-21T10:30", "2026-06-21T11"]) == [1, 2]
    with pytest.raises(ExportError, match="2026-06-22T10:30"):
        hours_at(predictions, ["2026-06-22T10:30"])
    with pytest.raises(ExportError, match="matches 3 hours"):
        hours_at(predictions, ["2026-06-21"])


@requires_radiance
def test_exported_view_gives_evalglare_our_dgp(store, tmp_path):
    from tests.model.evalglare_runner import run_evalglare

    predictions, lum = store
    files = export_hours(predictions, tmp_path / "out", [1], view_yaws_deg=[180.0], size_px=128)
    view = files[1]
    assert view.name == "2026-06-21T10-30-00_yaw180.0_pitch+00.0.hdr"
    _, meta = read_hdr(view)
    assert meta.view.startswith("-vta -vh 180 -vv 180")
    theirs = run_evalglare(view)
    ours = dgp_panoramas(lum[1], [180.0], size_px=128).dgp[0]
    assert abs(theirs["dgp"] - ours) <= 0.01, (theirs["dgp"], ours)


def test_export_command_and_its_errors(store, tmp_path, capsys):
    predictions, _ = store
    project = predictions.root.parent
    assert main(["export", str(project), "--all", "--quiet", "--format", "exr"]) == 0
    assert len(list((project / "export").glob("*.exr"))) == 3
    assert main(["export", str(project), "--time", "2027-01-01T12:00"]) != 0
    assert "2027-01-01T12:00" in capsys.readouterr().err
    assert main(["export", str(tmp_path / "nowhere"), "--all"]) != 0
    assert "not a prediction store" in capsys.readouterr().err
