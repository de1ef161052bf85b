"""``ndfield calibrate`` on a small project built from scratch with known truth."""

from __future__ import annotations

import csv
import os
from datetime import datetime, timedelta, timezone

import numpy as np
import pytest

from ndfield.calibrate.illuminance import ev_fisheye_lux
from ndfield.calibrate.pipeline import calibrate_project, lens_from_view, list_captures
from ndfield.calibrate.vignetting import VignettingProfile, save_profile
from ndfield.capture.meter_log import (
    MeterRecord,
    add_reading,
    import_readings_csv,
    open_readings_db,
)
from ndfield.catalog import Catalog
from ndfield.cli import main
from ndfield.exit_status import PROBLEMS
from ndfield.geometry import FisheyeLens, fisheye_directions
from ndfield.io import ImageMeta, read_exr, read_hdr, write_exr
from ndfield.io.panorama_folder import read_index
from ndfield.units import luminance_cdm2, radiance_from_luminance

SIZE = 128  # fisheye size [px]
CARD = (20, 56, 32, 72)  # grey card box x0, y0, x1, y1 [px]
CARD_CDM2 = 150.0  # true luminance of the grey card [cd/m2]
SUN_CDM2 = 5.0e7  # true luminance of the sun disc [cd/m2]
CLIP_CDM2 = 3.0e4  # the camera's saturation in the merged capture [cd/m2]
VIG = (1.0, 0.0, -0.35 / 90.0**2)  # V(theta) = 1 - 0.35 (theta / 90 deg)^2
LENS = "Test fisheye 8mm"
ZONE = timezone(timedelta(hours=2))
T0 = datetime(2026, 6, 21, 12, 0, 0, tzinfo=ZONE)
EXPOSURES = (0.001, 0.01, 0.1)  # [s]


def _truth() -> tuple[np.ndarray, np.ndarray]:
    """True luminance [cd/m2] of a horizontal 180 deg fisheye view and its sun pixels."""
    dirs, inside = fisheye_directions(SIZE, FisheyeLens("equidistant", 180.0))
    up = dirs[..., 2]
    lum = np.where(up > 0, 3000.0 + 4000.0 * up, 900.0)
    yy, xx = np.mgrid[0:SIZE, 0:SIZE]
    lum = lum * (1.0 + 0.3 * np.sin(xx / 5.0) * np.cos(yy / 7.0))
    x0, y0, x1, y1 = CARD
    lum[y0:y1, x0:x1] = CARD_CDM2
    sun = (xx + 0.5 - 88.0) ** 2 + (yy + 0.5 - 40.0) ** 2 <= 2.5**2
    lum[sun] = SUN_CDM2
    return np.where(inside, lum, 0.0), sun


def _theta_deg() -> np.ndarray:
    dirs, _ = fisheye_directions(SIZE, FisheyeLens("equidistant", 180.0))
    return np.degrees(np.arccos(np.clip(dirs[..., 1], -1, 1)))  # camera looks north


def _capture(truth: np.ndarray, scale_error: float) -> tuple[np.ndarray, np.ndarray]:
    """What the camera records: vignetted, mis-scaled, the sun clipped."""
    vig = np.polynomial.polynomial.polyval(_theta_deg(), VIG)
    seen = truth * vig * scale_error
    overflow = seen > CLIP_CDM2
    return np.minimum(seen, CLIP_CDM2), overflow


def _write_capture(project, stem, lum, overflow, when):
    meta = ImageMeta(
        view="-vta -vh 180 -vv 180",
        capdate=when,
        extra={
            "NDFIELD_FNUMBER": "8",
            "NDFIELD_EXPOSURES": ",".join(str(e) for e in EXPOSURES),
        },
    )
    write_exr(
        project / "captures" / f"{stem}.exr",
        radiance_from_luminance(lum),
        meta,
        planes={"overflow": overflow.astype(np.float32)},
    )


def _setup_file(tmp_path, **sections) -> str:
    text = {
        "lens": 'projection = "equidistant"\nfov_deg = 180.0',
        "head": "heading_deg = 90.0",
        "grey_card": f"box = [{', '.join(str(v) for v in CARD)}]",
        "vignetting": f'profiles = "vignetting.json"\nlens = "{LENS}"',
        "panorama": "width_px = 128",
    }
    text.update(sections)
    body = "\n".join(f"[{k}]\n{v}\n" for k, v in text.items() if v is not None)
    path = tmp_path / "setup.toml"
    path.write_text(body)
    return str(path)


@pytest.fixture()
def project(tmp_path):
    """Three captures: A and B with readings (A logged, B from a CSV), C with none."""
    root = tmp_path / "project"
    (root / "captures").mkdir(parents=True)
    truth, _ = _truth()
    times = {"A": T0, "B": T0 + timedelta(minutes=10), "C": T0 + timedelta(minutes=20)}
    for stem, scale in (("A", 0.6), ("B", 1.4), ("C", 0.8)):
        lum, overflow = _capture(truth, scale)
        _write_capture(root, stem, lum, overflow, times[stem])
    ev_true = ev_fisheye_lux(truth)
    end_a = T0 + timedelta(seconds=sum(EXPOSURES))
    conn = open_readings_db(root)
    for when, kind, value, phase in (
        (T0 - timedelta(seconds=20), "grey_cdm2", CARD_CDM2 * 0.99, "before"),
        (T0 - timedelta(seconds=15), "ev_lux", ev_true * 0.995, "before"),
        (end_a + timedelta(seconds=15), "grey_cdm2", CARD_CDM2 * 1.01, "after"),
        (end_a + timedelta(seconds=20), "ev_lux", ev_true * 1.005, "after"),
    ):
        add_reading(conn, MeterRecord(when.astimezone(timezone.utc), kind, value, phase))
    conn.close()
    csv_path = tmp_path / "readings.csv"
    with open(csv_path, "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["time", "kind", "value", "phase", "note"])
        tb = times["B"]
        writer.writerow(
            [(tb - timedelta(seconds=10)).isoformat(), "grey_cdm2", CARD_CDM2, "before", ""]
        )
        writer.writerow([(tb - timedelta(seconds=5)).isoformat(), "ev_lux", ev_true, "before", ""])
        writer.writerow([(tb + timedelta(seconds=30)).isoformat(), "ev_lux", ev_true, "after", ""])
    import_readings_csv(root, csv_path)
    profile = VignettingProfile(LENS, 8.0, VIG, 90.0, 0.0, 9, "uniform field")
    save_profile(tmp_path / "vignetting.json", profile)
    return root


def test_calibrate_recovers_luminance_and_ev(project, tmp_path):
    truth, sun = _truth()
    summary = calibrate_project(project, _setup_file(tmp_path), quiet=True)
    assert summary.failed == [] and summary.exit_code == 0
    assert sorted(summary.calibrated) == ["A", "B", "C"]
    ev_true = ev_fisheye_lux(truth)
    _, inside = fisheye_directions(SIZE, FisheyeLens("equidistant", 180.0))
    for stem, scale in (("A", 0.6), ("B", 1.4)):
        rgb, meta = read_hdr(project / "calibrated" / f"{stem}.hdr")
        assert meta.view == "-vta -vh 180 -vv 180"
        lum = luminance_cdm2(rgb)
        rel = np.abs(lum / np.where(inside, truth, 1.0) - 1.0)[inside & ~sun]
        assert np.median(rel) < 0.05
        assert float(meta.extra["NDFIELD_GREY_FACTOR"]) == pytest.approx(1 / scale, rel=0.02)
        assert LENS in meta.extra["NDFIELD_VIGNETTING"]
        assert meta.extra["NDFIELD_OVERFLOW"].startswith("corrected")
        ev_after = ev_fisheye_lux(rgb)
        ev_before = float(meta.extra["NDFIELD_EV_IMAGE_LUX"])
        assert ev_after == pytest.approx(ev_true, rel=0.02)
        # before the fix the clipped sun leaves most of the illuminance out
        print(f"{stem}: Ev error before the overflow fix {100 * (ev_before / ev_true - 1):+.1f} %")
        assert ev_before < 0.8 * ev_true
    # C has no reading: calibrated without grey-card scaling and without the fix, and named
    named = {name for name, _ in summary.warnings}
    assert "C" in named
    _, meta_c = read_hdr(project / "calibrated" / "C.hdr")
    assert meta_c.extra["NDFIELD_OVERFLOW"].startswith("no_reading")
    assert "no luminance reading" in meta_c.extra["NDFIELD_GREY_CARD"]
    assert "NDFIELD_GREY_FACTOR" not in meta_c.extra


def test_panoramas_index_and_catalog(project, tmp_path):
    calibrate_project(project, _setup_file(tmp_path), quiet=True)
    records = read_index(project / "panoramas")
    assert [r.file.name for r in records] == ["A.hdr", "B.hdr", "C.hdr"]
    assert records[0].time == T0 and records[0].time.utcoffset() == timedelta(hours=2)
    rgb, meta = read_hdr(records[0].file)
    assert rgb.shape == (64, 128, 3)
    assert meta.extra["NDFIELD_PROJECTION"] == "equirect"
    assert meta.extra["NDFIELD_HEADING_DEG"] == "90"
    _, _, planes = read_exr(project / "panoramas" / "A.exr")
    valid = planes["valid"] > 0.5
    assert 0.45 < valid.mean() < 0.55  # a single 180 deg fisheye: the hidden half is invalid
    # heading 90: the camera looked east, so the panorama's west half is invalid
    assert valid[:, 32].all() and not valid[:, 96].any()
    assert np.all(rgb[~valid] == 0)
    assert records[0].valid is not None and records[0].valid.is_file()
    assert float(records[0].extra["ev_meter_lux"]) > 0
    with Catalog(project) as cat:
        rows = cat.connect().execute("SELECT * FROM calibrations ORDER BY time").fetchall()
    assert [r["status"] for r in rows] == ["done"] * 3
    assert "grey_card" in rows[0]["provenance_json"]


def test_calibrate_is_idempotent(project, tmp_path):
    setup = _setup_file(tmp_path)
    calibrate_project(project, setup, quiet=True)
    stamps = {p: p.stat().st_mtime_ns for p in (project / "panoramas").iterdir()}
    again = calibrate_project(project, setup, quiet=True)
    assert again.calibrated == [] and sorted(again.up_to_date) == ["A", "B", "C"]
    assert {p: p.stat().st_mtime_ns for p in stamps} == stamps
    # a new reading for C changes its inputs: only C is redone
    conn = open_readings_db(project)
    when = T0 + timedelta(minutes=20) - timedelta(seconds=10)
    add_reading(conn, MeterRecord(when.astimezone(timezone.utc), "grey_cdm2", CARD_CDM2, "before"))
    conn.close()
    third = calibrate_project(project, setup, quiet=True)
    assert third.calibrated == ["C"] and sorted(third.up_to_date) == ["A", "B"]
    # a deleted output is rewritten
    os.remove(project / "panoramas" / "A.hdr")
    fourth = calibrate_project(project, setup, quiet=True)
    assert fourth.calibrated == ["A"]


def test_bad_capture_is_named_and_the_rest_go_on(project, tmp_path):
    (project / "captures" / "D.exr").write_bytes(b"not an exr")
    code = main(["calibrate", str(project), "--setup", _setup_file(tmp_path), "--quiet"])
    assert code == PROBLEMS  # done, with a problem in one file
    summary = calibrate_project(project, _setup_file(tmp_path), quiet=True)
    assert any("D.exr" in name for name, _ in summary.failed)
    assert sorted(summary.up_to_date) == ["A", "B", "C"]


def test_missing_vignetting_profile_fails_the_capture(project, tmp_path):
    setup = _setup_file(tmp_path, vignetting='profiles = "vignetting.json"\nlens = "Other lens"')
    summary = calibrate_project(project, setup, quiet=True)
    assert summary.exit_code == 1 and len(summary.failed) == 3
    assert all("no vignetting profile" in reason for _, reason in summary.failed)
    assert all(reason.startswith(f"{name}.exr") for name, reason in summary.failed)


def test_without_profile_vignetting_is_skipped_and_said(project, tmp_path):
    summary = calibrate_project(project, _setup_file(tmp_path, vignetting=None), quiet=True)
    assert summary.exit_code == 0
    _, meta = read_hdr(project / "calibrated" / "A.hdr")
    assert meta.extra["NDFIELD_VIGNETTING"].startswith("not corrected")


def test_two_shot_head_is_stitched(tmp_path):
    root = tmp_path / "head"
    (root / "captures").mkdir(parents=True)
    truth, _ = _truth()
    lum, overflow = _capture(truth, 1.0)
    _write_capture(root, "S1", lum, overflow, T0)
    _write_capture(root, "S2", lum, overflow, T0 + timedelta(seconds=30))
    _write_capture(root, "S3", lum, overflow, T0 + timedelta(minutes=30))  # alone: incomplete
    setup = _setup_file(
        tmp_path,
        head="heading_deg = 0.0\nyaw_deg = [0.0, 180.0]",
        lens='projection = "equidistant"\nfov_deg = 180.0',
        grey_card=None,
        vignetting=None,
    )
    summary = calibrate_project(root, setup, quiet=True)
    assert summary.calibrated == ["S1"], summary.report()
    assert len(summary.failed) == 1 and "incomplete set" in summary.failed[0][1]
    _, _, planes = read_exr(root / "panoramas" / "S1.exr")
    assert planes["valid"].mean() > 0.99
    _, meta = read_hdr(root / "panoramas" / "S1.hdr")
    assert meta.extra["NDFIELD_CAPTURES"] == "S1.exr,S2.exr"


def test_lens_from_view():
    assert lens_from_view("-vta -vh 180 -vv 180") == ("equidistant", 180.0)
    assert lens_from_view("-vth -vh 180 -vv 180") == ("orthographic", 180.0)
    assert lens_from_view("-vtv -vh 60 -vv 40") is None
    assert lens_from_view(None) is None


def test_missing_project_raises(tmp_path):
    with pytest.raises(FileNotFoundError, match="does not exist"):
        calibrate_project(tmp_path / "nowhere")


def test_captures_come_from_the_catalog_with_bracket_end_from_exif(tmp_path):
    root = tmp_path / "catalogued"
    (root / "captures").mkdir(parents=True)
    truth, _ = _truth()
    lum, overflow = _capture(truth, 1.0)
    stem = "2026-06-21T12-00-00"
    _write_capture(root, stem, lum, overflow, T0)
    _write_capture(root, "stray", lum, overflow, T0 + timedelta(hours=1))  # not catalogued
    camera_start = datetime(2026, 6, 21, 12, 0, 0)
    frames = [("f1.jpg", 0.0, 0.001), ("f2.jpg", 5.0, 0.01), ("f3.jpg", 20.0, 2.0)]
    with Catalog(root) as cat:
        with cat.transaction() as conn:
            for name, offset, exposure in frames:
                exif = {
                    "capture_time": (camera_start + timedelta(seconds=offset)).isoformat(),
                    "exposure_s": exposure,
                }
                cat.record_source(
                    name, size_bytes=1, sha256=name, kind="jpeg", exif=exif, status="pending",
                    conn=conn,
                )  # fmt: skip
            cat.record_bracket(
                "b1", camera_body="cam", lens_model=LENS, f_number=8.0, iso=100.0,
                camera_time=camera_start.isoformat(), capture_time=T0.isoformat(),
                exposures_s=[f[2] for f in frames], output_stem=stem,
                members=[(f[0], f[0]) for f in frames], conn=conn,
            )  # fmt: skip
            cat.complete_bracket("b1", outputs=[], merge_info={}, run_id=None, conn=conn)
    captures, problems = list_captures(root)
    assert problems == [] and [c.stem for c in captures] == [stem]
    assert captures[0].time == T0 and captures[0].bracket_id == "b1"
    assert captures[0].end == T0 + timedelta(seconds=22.0)
    summary = calibrate_project(root, width_px=128, quiet=True)
    assert summary.calibrated == [stem] and summary.exit_code == 0
    assert [r.file.name for r in read_index(root / "panoramas")] == [f"{stem}.hdr"]


def _single_capture_project(tmp_path, scale, readings):
    root = tmp_path / "one"
    (root / "captures").mkdir(parents=True)
    truth, _ = _truth()
    lum, overflow = _capture(truth, scale)
    _write_capture(root, "X", lum, overflow, T0)
    conn = open_readings_db(root)
    end = T0 + timedelta(seconds=sum(EXPOSURES))
    for kind, before, after in readings:
        for when, value, phase in ((T0 - timedelta(seconds=5), before, "before"),
                                   (end + timedelta(seconds=5), after, "after")):  # fmt: skip
            add_reading(conn, MeterRecord(when.astimezone(timezone.utc), kind, value, phase))
    conn.close()
    save_profile(tmp_path / "vignetting.json", VignettingProfile(LENS, 8.0, VIG, 90.0, 0, 9, "x"))
    return root, ev_fisheye_lux(truth)


def test_grey_factor_out_of_range_is_reported(tmp_path):
    ev_true = ev_fisheye_lux(_truth()[0])
    root, _ = _single_capture_project(
        tmp_path, 0.3, [("grey_cdm2", 150, 150), ("ev_lux", ev_true, ev_true)]
    )
    summary = calibrate_project(root, _setup_file(tmp_path), quiet=True)
    assert summary.exit_code == 0
    assert any(name == "X" and "outside 0.5-2" in message for name, message in summary.warnings)
    _, meta = read_hdr(root / "calibrated" / "X.hdr")
    assert float(meta.extra["NDFIELD_GREY_FACTOR"]) == pytest.approx(1 / 0.3, rel=0.02)


def test_changing_light_is_reported(tmp_path):
    ev_true = ev_fisheye_lux(_truth()[0])
    root, _ = _single_capture_project(
        tmp_path, 1.0, [("grey_cdm2", 140, 160), ("ev_lux", ev_true, ev_true)]
    )
    summary = calibrate_project(root, _setup_file(tmp_path), quiet=True)
    messages = [m for name, m in summary.warnings if name == "X"]
    assert any("light changed" in m for m in messages)


def test_zero_illuminance_reading_fails_the_capture(tmp_path):
    root, _ = _single_capture_project(tmp_path, 1.0, [("grey_cdm2", 150, 150), ("ev_lux", 0, 0)])
    summary = calibrate_project(root, _setup_file(tmp_path), quiet=True)
    assert summary.exit_code == 1
    assert summary.failed[0][0] == "X" and "X.exr: overflow fix" in summary.failed[0][1]
    assert not (root / "panoramas" / "X.hdr").exists()


def test_shot_without_reading_borrows_the_sets_grey_factor(tmp_path):
    root = tmp_path / "head"
    (root / "captures").mkdir(parents=True)
    truth, _ = _truth()
    lum, overflow = _capture(truth, 0.6)
    _write_capture(root, "S1", lum, overflow, T0)
    _write_capture(root, "S2", lum, overflow, T0 + timedelta(seconds=30))
    conn = open_readings_db(root)
    when = (T0 - timedelta(seconds=5)).astimezone(timezone.utc)
    add_reading(conn, MeterRecord(when, "grey_cdm2", CARD_CDM2, "before"))
    conn.close()
    setup = _setup_file(tmp_path, head="yaw_deg = [0.0, 180.0]", vignetting=None)
    summary = calibrate_project(root, setup, quiet=True)
    assert summary.calibrated == ["S1"], summary.report()
    _, meta = read_hdr(root / "panoramas" / "S1.hdr")
    f1, f2 = (float(meta.extra[f"NDFIELD_GREY_FACTOR_{k}"]) for k in (0, 1))
    assert f2 == pytest.approx(f1)
    assert "mean of the other shots" in meta.extra["NDFIELD_GREY_CARD_1"]
    assert any(name == "S2" and "mean factor" in message for name, message in summary.warnings)
