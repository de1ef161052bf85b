"""Tests for model/glare/annual.py: DGP of every hour and view of a prediction store."""

from __future__ import annotations

import math
from datetime import datetime, timedelta, timezone

import numpy as np
import pytest

from ndfield.model.glare.annual import (
    GlareTableError,
    glare_csv_path,
    glare_for_project,
    glare_for_store,
    read_glare_csv,
    write_glare_csv,
)
from ndfield.model.glare.dgp import GlareViewError
from ndfield.model.glare.panorama_dgp import dgp_panoramas
from ndfield.model.learn.predict import PredictionStore
from tests.model.synthetic_store import window_panorama, write_store

TZ = timezone(timedelta(hours=-5))
WINDOWS_CDM2 = [1000.0, 5000.0, 8000.0, 20000.0, 3000.0, 100.0, 12000.0]


def _times(n):
    first = datetime(2026, 3, 16, 9, 30, tzinfo=TZ)
    return [first + timedelta(hours=i) for i in range(n)]


@pytest.fixture()
def store(tmp_path):
    lum = np.stack([window_panorama(w) for w in WINDOWS_CDM2])
    flags = [i % 3 == 0 for i in range(len(WINDOWS_CDM2))]
    return PredictionStore(
        write_store(tmp_path / "predictions", _times(len(WINDOWS_CDM2)), lum, extrapolated=flags)
    )


def test_glare_matches_direct_evaluation(store):
    table = glare_for_store(store, yaw_deg=[0.0, 90.0, 180.0], size_px=64, chunk=3)
    assert table.dgp.shape == (7, 3)
    for t, window in enumerate(WINDOWS_CDM2):
        direct = dgp_panoramas(window_panorama(window), [0.0, 90.0, 180.0], size_px=64)
        np.testing.assert_allclose(table.dgp[t], direct.dgp, atol=1e-6)
        np.testing.assert_allclose(table.ev_lux[t], direct.ev_lux, rtol=1e-5)
    # The north view never sees the window; the south view orders like the window luminance.
    np.testing.assert_allclose(table.dgp[:, 0], table.dgp[0, 0], atol=1e-9)
    order = np.argsort(WINDOWS_CDM2)
    assert np.all(np.diff(table.dgp[order, 2]) >= 0)
    assert table.glare_class[0, 2] == "imperceptible"
    assert table.glare_class[2, 2] == "intolerable"
    assert table.extrapolated.tolist() == [i % 3 == 0 for i in range(7)]
    assert table.hour.tolist() == list(range(7))


def test_uniform_room_known_dgp(tmp_path):
    """A uniform 100 cd/m² surround: Ev = π·100 lux, no glare source, DGP = c1·Ev + c3."""
    lum = np.full((2, 32, 64), 100.0, np.float32)
    root = write_store(tmp_path / "p", _times(2), lum)
    table = glare_for_store(root, yaw_deg=[45.0], size_px=64)
    np.testing.assert_allclose(table.ev_lux, math.pi * 100.0, rtol=0.01)
    np.testing.assert_allclose(table.dgp, 5.87e-5 * table.ev_lux + 0.159, atol=1e-9)


def test_default_views_and_progress(tmp_path):
    lum = np.stack([window_panorama(w, height=16) for w in (1000.0, 8000.0, 3000.0)])
    root = write_store(tmp_path / "p", _times(3), lum, chunk_hours=2)
    calls = []
    table = glare_for_store(root, size_px=16, chunk=1, on_chunk=lambda d, n: calls.append((d, n)))
    assert table.n_views == 10
    np.testing.assert_allclose(np.diff(table.yaw_deg), 36.0)
    assert calls == [(1, 3), (2, 3), (3, 3)]


def test_csv_round_trip(store, tmp_path):
    table = glare_for_store(store, yaw_deg=[0.0, 180.0], size_px=16)
    path = write_glare_csv(table, tmp_path / "glare" / "dgp.csv")
    lines = path.read_text().splitlines()
    assert lines[0] == "hour,time,yaw_deg,dgp,ev_lux,glare_class,extrapolated,sun_at_edge"
    assert len(lines) == 1 + 7 * 2
    assert "nan" not in path.read_text().lower()
    back = read_glare_csv(path)
    np.testing.assert_allclose(back.dgp, table.dgp, atol=1e-5)
    np.testing.assert_allclose(back.ev_lux, table.ev_lux, atol=0.01)
    assert back.times == table.times
    assert back.extrapolated.tolist() == table.extrapolated.tolist()
    assert back.sun_at_edge.tolist() == table.sun_at_edge.tolist()
    assert not list(path.parent.glob(".*partial"))


def test_sun_at_edge_flag_travels_and_old_tables_read(tmp_path):
    times = [datetime(2026, 6, 1, 8 + h, 30, tzinfo=TZ) for h in range(3)]
    lum = np.stack([window_panorama(w) for w in (500.0, 2000.0, 8000.0)])
    root = write_store(tmp_path / "pred", times, lum, sun_at_edge=[False, True, False])
    table = glare_for_store(PredictionStore(root), yaw_deg=[180.0], size_px=16)
    assert table.sun_at_edge.tolist() == [False, True, False]
    path = write_glare_csv(table, tmp_path / "dgp.csv")
    assert read_glare_csv(path).sun_at_edge.tolist() == [False, True, False]
    # a table written before the column: read, every hour clear
    old = [",".join(line.split(",")[:-1]) for line in path.read_text().splitlines()]
    (tmp_path / "old.csv").write_text("\n".join(old) + "\n")
    back = read_glare_csv(tmp_path / "old.csv")
    assert back.sun_at_edge.tolist() == [False] * 3
    np.testing.assert_allclose(back.dgp, table.dgp, atol=1e-5)


def test_glare_for_project_writes_csv(store, tmp_path):
    table, path = glare_for_project(tmp_path, n_views=2, size_px=32)
    assert path == glare_csv_path(tmp_path) == tmp_path / "glare" / "dgp.csv"
    assert read_glare_csv(path).dgp.shape == (7, 2) == table.dgp.shape


def test_nan_hour_is_an_error_naming_hour_and_view(tmp_path):
    lum = np.stack([window_panorama(1000.0)] * 3)
    lum[1, 10, 40] = np.nan
    root = write_store(tmp_path / "p", _times(3), lum)
    with pytest.raises(
        GlareViewError, match=r"hour 1 \(2026-03-16T10:30:00-05:00\), every view: .* 1 NaN"
    ):
        glare_for_store(root, yaw_deg=[180.0], size_px=32)


def test_no_valid_pixels_is_an_error(tmp_path):
    lum = np.stack([window_panorama(1000.0)] * 2)
    root = write_store(tmp_path / "p", _times(2), lum)
    with pytest.raises(GlareViewError, match="hour 0"):
        glare_for_store(root, yaw_deg=[0.0], size_px=32, valid=np.zeros((32, 64), bool))


def test_read_missing_view_row(tmp_path, store):
    table = glare_for_store(store, yaw_deg=[0.0, 180.0], size_px=16)
    path = write_glare_csv(table, tmp_path / "dgp.csv")
    lines = path.read_text().splitlines()
    path.write_text("\n".join(lines[:-1]) + "\n")
    with pytest.raises(GlareTableError, match="hour 6 has no row for yaw 180"):
        read_glare_csv(path)


def test_read_missing_file(tmp_path):
    with pytest.raises(GlareTableError, match="ndfield glare"):
        read_glare_csv(tmp_path / "none.csv")
