"""Tests for model/glare/report.py, ``ndfield report`` and ``ndfield glare``."""

from __future__ import annotations

import csv
from datetime import datetime, timedelta, timezone
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

from ndfield.cli import main
from ndfield.io.panorama_folder import write_index, write_luminance
from ndfield.model.glare.annual import read_glare_csv
from ndfield.model.glare.report import compare_captures, match_hours, write_report
from ndfield.model.glare.summary import parse_schedule
from ndfield.model.learn.predict import PredictionStore
from tests.chromium import image_states, requires_chromium
from tests.model.synthetic_store import window_panorama, write_store

TZ = timezone(timedelta(hours=-5))
# Window luminance per hour: 8:30 -> 500, 10:30 -> 4500, 12:30 -> 12500 cd/m² ...
DAYS = (0, 1, 60)  # Mon 16 March, Tue 17 March, Fri 15 May 2026
HOURS = (8, 10, 12, 14)


def _project(root: Path, *, captures: bool = True) -> Path:
    times, lums = [], []
    for day in DAYS:
        for h in HOURS:
            times.append(datetime(2026, 3, 16, h, 30, tzinfo=TZ) + timedelta(days=day))
            lums.append(window_panorama(500.0 * (h - 7) ** 2, 16))
    lum = np.stack(lums)
    n = len(times)
    write_store(
        root / "predictions",
        times,
        lum,
        extrapolated=[i % 5 == 0 for i in range(n)],
        distance=list(np.linspace(0.0, 0.4, n)),
        sun_at_edge=[i in (3, 7) for i in range(n)],
    )
    if captures:
        (root / "panoramas").mkdir(parents=True)
        rows = []
        for i in (1, 2, 5):
            name = f"capture_{i}.hdr"
            write_luminance(root / "panoramas" / name, lum[i] * 1.05, times[i])
            rows.append({"file": name, "time": times[i].isoformat()})
        # A capture of an hour that was not predicted is left out of the comparison.
        write_luminance(root / "panoramas" / "night.hdr", lum[0], times[0] - timedelta(hours=5))
        rows.append({"file": "night.hdr", "time": (times[0] - timedelta(hours=5)).isoformat()})
        write_index(root / "panoramas", rows)
    return root


class _Images(HTMLParser):
    def __init__(self):
        super().__init__()
        self.images: list[str] = []
        self.links: list[str] = []

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        if tag == "img":
            self.images.append(attrs["src"])
        if tag == "a":
            self.links.append(attrs["href"])


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    root = _project(tmp_path_factory.mktemp("project"))
    index = write_report(
        root, n_views=4, size_px=24, fisheye_px=24, n_worst=2, hours=["2026-03-17T10:30"]
    )
    return root, index


def test_report_files_and_images_exist(report):
    root, index = report
    assert index == root / "report" / "index.html"
    parser = _Images()
    parser.feed(index.read_text(encoding="utf-8"))
    expected = {
        "class_shares.png",
        "glare_polar.png",
        "dgp_heatmaps.png",
        "extrapolation.png",
        "captures_vs_predictions.png",
    }
    assert expected <= set(parser.images)
    falsecolor = [s for s in parser.images if s.startswith("falsecolor_")]
    assert len(falsecolor) == 3  # one chosen hour and the 2 worst
    for src in parser.images + parser.links:
        assert not Path(src).is_absolute() and "/" not in src
        path = index.parent / src
        assert path.is_file() and path.stat().st_size > 0, src
        if src.endswith(".png"):
            assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_report_tables(report):
    root, index = report
    text = index.read_text(encoding="utf-8")
    assert "Annual summary" in text and "EN 17037" in text and "glare autonomy" in text
    with open(index.parent / "glare_summary.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert [float(r["yaw_deg"]) for r in rows] == [0.0, 90.0, 180.0, 270.0]
    # 3 days x 4 hours; the Friday and the Monday/Tuesday are all weekdays in 8-18.
    assert all(r["daylight_hours"] == "12" and r["occupied_hours"] == "12" for r in rows)
    north, south = rows[0], rows[2]
    assert float(north["occupied_imperceptible"]) == 1.0 and north["en17037_rating"] == "high"
    assert float(south["occupied_intolerable"]) > 0.4 and south["en17037_rating"] == "not met"
    for r in rows:
        shares = [
            float(r[f"occupied_{c}"])
            for c in ("imperceptible", "perceptible", "disturbing", "intolerable")
        ]
        assert sum(shares) == pytest.approx(1.0, abs=1e-3)
    # The glare table was computed and written into the project and the report.
    table = read_glare_csv(root / "glare" / "dgp.csv")
    assert table.dgp.shape == (12, 4)
    assert (index.parent / "dgp.csv").read_text() == (root / "glare" / "dgp.csv").read_text()
    assert "nan" not in (index.parent / "glare_summary.csv").read_text().lower()
    # the two hours whose sun passes a window edge are named, and flagged in the table
    assert "In 2 hours the camera's line to the sun passes within 10 cm" in text
    assert np.flatnonzero(table.sun_at_edge).tolist() == [3, 7]


def test_captures_against_predictions(report):
    root, _ = report
    store = PredictionStore(root / "predictions")
    cmp = compare_captures(root / "panoramas", store, [0.0, 180.0], size_px=24)
    assert cmp.unmatched == 1 and len(cmp.times) == 3
    # Captures are 5 % brighter than the predictions: DGP close, and at least as high.
    assert np.all(cmp.captured >= cmp.predicted - 1e-9)
    assert cmp.mse < 1e-3
    c, p = cmp.captured.ravel(), cmp.predicted.ravel()
    assert cmp.r2 == pytest.approx(1 - ((p - c) ** 2).sum() / ((c - c.mean()) ** 2).sum())
    rows = (root / "report" / "captures_dgp.csv").read_text().splitlines()
    assert rows[0] == "time,yaw_deg,dgp_captured,dgp_predicted" and len(rows) == 1 + 3 * 4


def test_match_hours():
    times = [datetime(2026, 3, 16, h, 30, tzinfo=TZ) for h in (8, 9, 10)]
    assert match_hours(["2026-03-16T09:30", "2026-03-16T10:40-05:00"], times) == [1, 2]
    assert match_hours(["2026-03-16T14:30+00:00"], times) == [1]
    with pytest.raises(ValueError, match="no predicted hour"):
        match_hours(["2026-03-16T15:30"], times)
    with pytest.raises(ValueError, match="ISO 8601"):
        match_hours(["noon"], times)


def test_report_without_captures_reuses_glare_table(tmp_path):
    root = _project(tmp_path, captures=False)
    main(["glare", str(root), "--views", "2", "--size", "16"])
    before = (root / "glare" / "dgp.csv").stat().st_mtime_ns
    index = write_report(
        root,
        tmp_path / "out",
        n_worst=1,
        fisheye_px=16,
        schedule=parse_schedule("mon 0-24"),
    )
    assert (root / "glare" / "dgp.csv").stat().st_mtime_ns == before
    text = index.read_text(encoding="utf-8")
    assert "Captures against predictions" not in text
    assert {row["yaw_deg"] for row in csv.DictReader(open(tmp_path / "out" / "dgp.csv"))} == {
        "0",
        "180",
    }
    with open(tmp_path / "out" / "glare_summary.csv", newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 2 and rows[0]["occupied_hours"] == "4"  # only Monday 16 March


def test_report_command(tmp_path, capsys):
    root = _project(tmp_path, captures=False)
    code = main(
        [
            "report",
            str(root),
            "--views",
            "2",
            "--size",
            "16",
            "--fisheye-px",
            "16",
            "--worst",
            "1",
            "--schedule",
            "all 9-13",
            "--hours",
            "2026-03-16T10:30,2026-03-17T12:30",
        ]
    )
    out = capsys.readouterr().out.strip()
    assert code == 0 and out.endswith("index.html") and Path(out).is_file()
    assert len(list(Path(out).parent.glob("falsecolor_*.png"))) >= 2
    assert main(["report", str(root), "--hours", "2026-07-01T12:30"]) == 1
    assert "no predicted hour" in capsys.readouterr().err
    assert main(["report", str(root), "--schedule", "mon-fri 18-8"]) == 1
    assert "--schedule" in capsys.readouterr().err
    assert main(["report", str(tmp_path / "missing")]) == 1
    assert "not a prediction store" in capsys.readouterr().err


def test_glare_command_reports_bad_hour(tmp_path, capsys):
    times = [datetime(2026, 3, 16, 9, 30, tzinfo=TZ)]
    lum = window_panorama(1000.0, 16)[None].copy()
    lum[0, 3, 3] = np.inf
    write_store(tmp_path / "predictions", times, lum)
    assert main(["glare", str(tmp_path), "--views", "2", "--size", "16"]) == 1
    err = capsys.readouterr().err
    assert "hour 0 (2026-03-16T09:30:00-05:00)" in err and "infinite" in err


@requires_chromium
def test_report_loads_in_headless_chromium(report, tmp_path):
    _, index = report
    checks = image_states(index, tmp_path / "chromium")
    assert len(checks) >= 8
    assert all(state == "ok" for state in checks.values()), checks


def test_schedule_uses_site_time_zone(tmp_path):
    from ndfield.model.glare.report import site_time_zone

    assert site_time_zone(tmp_path) is None
    (tmp_path / "site.toml").write_text(
        'name = "office"\nlatitude = 40.0\nlongitude = -75.0\ntime_zone = "America/New_York"\n'
    )
    assert site_time_zone(tmp_path) == "America/New_York"
