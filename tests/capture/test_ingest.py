"""End-to-end tests of ``ndfield ingest`` (:func:`ndfield.capture.ingest.ingest`)."""

from __future__ import annotations

import hashlib
import os
import shutil
import signal
import subprocess
import sys
import time
from datetime import datetime
from pathlib import Path

import cv2
import numpy as np
import pytest

from ndfield.capture.ingest import IngestError, ingest, nominal_scale
from ndfield.catalog import Catalog
from ndfield.cli import main
from ndfield.io import read_exr, read_hdr
from tests.capture.exif_fixtures import (
    BRACKET_LABELS,
    bracket_codes,
    truth_luminance,
    write_dng_card,
    write_jpeg_card,
    write_tagged_image,
    write_true_response,
)

REPO = Path(__file__).resolve().parents[2]


def _tree_hashes(root: Path) -> dict[str, str]:
    return {
        p.relative_to(root).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def _captures(project: Path) -> dict[str, str]:
    return _tree_hashes(project / "captures")


def _lum_errors(lum: np.ndarray, truth: np.ndarray, mask: np.ndarray) -> tuple[float, float]:
    ratio = lum[mask] / truth[mask]
    rel = np.abs(ratio / np.median(ratio) - 1.0)
    return float(np.median(rel)), float(np.percentile(rel, 95))


@pytest.fixture
def rsp(tmp_path):
    """The exact response of the test camera (recovering it costs seconds)."""
    return write_true_response(tmp_path / "true.rsp")


def test_ingest_jpeg_card_writes_captures_matching_truth(tmp_path):
    card, project = tmp_path / "card", tmp_path / "proj"
    write_jpeg_card(card, brackets=2, height=96, width=192)
    summary = ingest(card, project, tz="Europe/Zurich", quiet=True)
    assert summary.ok, summary.report()
    assert (summary.brackets_found, summary.brackets_merged) == (2, 2)
    names = sorted(_captures(project))
    assert names == [
        "2026-03-01T08-00-00.exr", "2026-03-01T08-00-00.hdr", "2026-03-01T08-00-00.overflow.png",
        "2026-03-01T09-00-00.exr", "2026-03-01T09-00-00.hdr", "2026-03-01T09-00-00.overflow.png",
    ]  # fmt: skip
    rgb, meta = read_hdr(project / "captures" / "2026-03-01T08-00-00.hdr")
    assert meta.view == "-vta -vh 180 -vv 180"
    assert meta.capdate.isoformat() == "2026-03-01T08:00:00+01:00"
    assert meta.extra["NDFIELD_CAMERA"] == "NDcam Fisheye One #0042"
    assert meta.extra["NDFIELD_SOURCES"].split(",")[0] == "DCIM/100NDCAM/IMG_0001.JPG"
    assert float(meta.extra["NDFIELD_EXPOSURES"].split(",")[0]) == pytest.approx(2.0**-13)
    truth = truth_luminance(96, 192)
    lum = 179.0 * rgb[..., 1]
    # usable: not saturated in every frame (< 10^6 cd/m²), not black in every frame
    usable = (truth < 0.9e6) & (truth > 3.0)
    median, p95 = _lum_errors(lum, truth, usable)
    assert median < 0.03 and p95 < 0.08
    # the nominal K = 12.5 scale lands within a factor 2 of the truth here
    assert 0.5 < np.median(lum[usable] / truth[usable]) < 2.0
    exr, _, planes = read_exr(project / "captures" / "2026-03-01T08-00-00.exr")
    assert np.all(np.isfinite(exr))
    # overflow: saturated (code >= 250) even at 2^-13 s: the sun and the 10^6 cd/m² column
    np.testing.assert_array_equal(planes["overflow"] > 0, truth > 0.95e6)
    assert (project / "responses" / "NDcam_Fisheye-One_0042.rsp").is_file()


def test_ingest_idempotent_rerun(tmp_path, rsp):
    card, project = tmp_path / "card", tmp_path / "proj"
    write_jpeg_card(card, brackets=2)
    first = ingest(card, project, response_path=rsp, quiet=True, tz="UTC")
    before = _tree_hashes(project / "captures")
    mtimes = {p: p.stat().st_mtime_ns for p in (project / "captures").iterdir()}
    second = ingest(card, project, response_path=rsp, quiet=True, tz="UTC")
    assert second.ok and first.ok
    assert (second.brackets_merged, second.brackets_skipped) == (0, 2)
    assert second.outputs == []
    assert _tree_hashes(project / "captures") == before
    assert {p: p.stat().st_mtime_ns for p in (project / "captures").iterdir()} == mtimes
    # a deleted output is redone, the rest is not
    (project / "captures" / "2026-03-01T09-00-00.exr").unlink()
    third = ingest(card, project, response_path=rsp, quiet=True, tz="UTC")
    assert (third.brackets_merged, third.brackets_skipped) == (1, 1)
    assert _tree_hashes(project / "captures") == before


def test_ingest_card_unchanged_and_read_only(tmp_path, rsp):
    card, project = tmp_path / "card", tmp_path / "proj"
    write_jpeg_card(card, brackets=1)
    (card / "MISC").mkdir()
    (card / "MISC" / "notes.txt").write_text("not an image")
    before = _tree_hashes(card)
    modes = {p: p.stat().st_mode for p in card.rglob("*")}
    for p in card.rglob("*"):
        p.chmod(0o555 if p.is_dir() else 0o444)
    card.chmod(0o555)
    try:
        summary = ingest(card, project, response_path=rsp, quiet=True, tz="UTC")
    finally:
        card.chmod(0o755)
        for p, mode in modes.items():
            p.chmod(mode)
    assert summary.ok and summary.files_ignored == 1
    assert _tree_hashes(card) == before  # nothing changed, nothing added


def test_project_inside_card_refused(tmp_path):
    write_jpeg_card(tmp_path / "card", brackets=1)
    with pytest.raises(IngestError, match="inside the card"):
        ingest(tmp_path / "card", tmp_path / "card" / "proj", quiet=True, tz="UTC")
    with pytest.raises(IngestError, match="does not exist"):
        ingest(tmp_path / "nope", tmp_path / "proj", quiet=True, tz="UTC")
    with pytest.raises(IngestError, match="not a folder"):
        ingest(
            tmp_path / "card" / "DCIM" / "100NDCAM" / "IMG_0001.JPG",
            tmp_path / "p",
            quiet=True,
            tz="UTC",
        )
    with pytest.raises(IngestError, match="time zone"):
        ingest(tmp_path / "card", tmp_path / "proj", tz="Mars/Olympus", quiet=True)


def test_empty_card_is_a_problem(tmp_path):
    (tmp_path / "card" / "DCIM").mkdir(parents=True)
    summary = ingest(tmp_path / "card", tmp_path / "p", quiet=True, tz="UTC")
    assert summary.exit_code == 1 and "no camera images" in summary.report()


def test_ingest_faulty_card_names_every_problem(tmp_path, rsp):
    card, project = tmp_path / "card", tmp_path / "proj"
    files = write_jpeg_card(card, brackets=4, every_s=600)
    d = card / "DCIM" / "100NDCAM"
    # bracket 1: a truncated frame (the other six still merge)
    truncated = files[0][3]
    data = truncated.read_bytes()
    os.chmod(truncated, 0o644)
    truncated.write_bytes(data[: len(data) // 2])
    # bracket 2: one frame without ExposureTime, one at another aperture
    pixels = np.full((24, 48, 3), 100, np.uint8)
    write_tagged_image(files[1][2], exposure=None, when="2026:03:01 08:10:02", pixels=pixels)
    write_tagged_image(
        files[1][4], exposure=(1, 30), fnumber=(8, 1), when="2026:03:01 08:10:04", pixels=pixels
    )
    # bracket 3: a duplicate exposure time
    write_tagged_image(files[2][5], exposure=(1, 30), when="2026:03:01 08:20:05", pixels=pixels)
    # a lone shot, and a file that is not a JPEG at all
    write_tagged_image(d / "IMG_0900.JPG", when="2026:03:01 12:00:00")
    (d / "IMG_0901.JPG").write_bytes(b"\xff\xd8garbage")
    summary = ingest(card, project, response_path=rsp, quiet=True, tz="UTC")
    assert summary.exit_code == 3  # done, with problems in some files
    assert (summary.brackets_found, summary.brackets_merged) == (4, 4)
    report = summary.report()
    expected = {
        truncated.name: "truncated",
        files[1][2].name: "missing ExposureTime",
        files[1][4].name: "apertures",
        files[2][5].name: "duplicate exposure time",
        "IMG_0900.JPG": "lone shot",
        "IMG_0901.JPG": "no EXIF",
    }
    for name, reason in expected.items():
        lines = [line for line in report.splitlines() if name in line]
        assert lines and reason in " ".join(lines), (name, report)
    with Catalog(project) as cat:
        statuses = {Path(r["rel_path"]).name: r["status"] for r in cat.sources()}
        assert sum(s == "ingested" for s in statuses.values()) == 6 + 5 + 6 + 7
        for name in expected:
            assert statuses[name] == "problem", name
        assert len(cat.problems(summary.run_id)) >= len(expected)


def test_cli_ingest_exit_codes(tmp_path, capsys, rsp):
    card = tmp_path / "card"
    write_jpeg_card(card, brackets=1)
    args = ["--out", str(tmp_path / "p"), "--response", str(rsp), "--quiet", "--tz", "UTC"]
    assert main(["ingest", str(card), *args]) == 0
    out = capsys.readouterr().out
    assert "1 found, 1 merged" in out and "status: ok" in out
    write_tagged_image(card / "DCIM" / "100NDCAM" / "IMG_0500.JPG", when="2026:03:02 10:00:00")
    assert main(["ingest", str(card), *args]) == 3  # a lone shot is a problem, not a failure
    out = capsys.readouterr().out
    assert "IMG_0500.JPG: lone shot" in out and "PROBLEMS" in out
    missing = ["ingest", str(tmp_path / "missing"), "--out", str(tmp_path / "q"), "--tz", "UTC"]
    assert main(missing) == 1
    err = capsys.readouterr().err
    assert "does not exist" in err and "Traceback" not in err


def test_clock_offset_and_time_zone_name_outputs(tmp_path, rsp):
    card = tmp_path / "card"
    write_jpeg_card(card, brackets=1)
    summary = ingest(
        card, tmp_path / "p", response_path=rsp, tz="America/New_York", clock_offset_s=-90,
        quiet=True,
    )  # fmt: skip
    hdr = [p for p in summary.outputs if p.suffix == ".hdr"][0]
    assert hdr.name == "2026-03-01T07-58-30.hdr"
    _, meta = read_hdr(hdr)
    assert meta.capdate.utcoffset().total_seconds() == -5 * 3600


def test_stored_and_given_response_reused(tmp_path):
    card = tmp_path / "card"
    write_jpeg_card(card, brackets=1)
    ingest(card, tmp_path / "p", quiet=True, tz="UTC")
    rsp = tmp_path / "p" / "responses" / "NDcam_Fisheye-One_0042.rsp"
    card2 = tmp_path / "card2"
    write_jpeg_card(card2, brackets=1, start=datetime(2026, 3, 2, 8, 0, 0))
    ingest(card2, tmp_path / "p", quiet=True, tz="UTC")
    with Catalog(tmp_path / "p") as cat:
        sources = [r["merge_json"] for r in cat.brackets()]
    assert "recovered" in sources[0] and "stored responses/" in sources[1]
    summary = ingest(card2, tmp_path / "q", response_path=rsp, quiet=True, tz="UTC")
    assert summary.ok and not (tmp_path / "q" / "responses").exists()
    with pytest.raises(IngestError, match="bad.rsp"):
        (tmp_path / "bad.rsp").write_text("{}")
        ingest(card2, tmp_path / "r", response_path=tmp_path / "bad.rsp", quiet=True, tz="UTC")


def test_nominal_scale_mid_grey():
    from ndfield.capture.debevec1997 import linear_response

    # a linear 8-bit camera: code 118 is exp(g(118)) = 118/128 of the g(128) = 0 level
    scale = nominal_scale(linear_response(), linear=False)
    rsp = linear_response()
    v_mid = float(np.exp(rsp.log_inverse[1, 118]))
    assert scale == pytest.approx(12.5 / (100 * v_mid * 179))
    assert nominal_scale(None, linear=True) == pytest.approx(12.5 / (100 * 0.65 * 12.5 / 78 * 179))


def _run_cli(card: Path, project: Path, rsp: Path) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=str(REPO))
    args = ["ingest", str(card), "--out", str(project), "--response", str(rsp), "--quiet"]
    args += ["--tz", "UTC"]
    return subprocess.Popen(
        [sys.executable, "-m", "ndfield", *args],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )


def test_ingest_killed_mid_run_is_completed_by_next_run(tmp_path, rsp):
    card = tmp_path / "card"
    n_brackets = 16
    write_jpeg_card(card, brackets=n_brackets, height=64, width=128)
    killed = tmp_path / "killed"
    proc = _run_cli(card, killed, rsp)
    deadline = time.monotonic() + 60
    captures = killed / "captures"
    while time.monotonic() < deadline and proc.poll() is None:
        if captures.is_dir() and any(captures.glob("*.hdr")):
            break
        time.sleep(0.002)
    proc.send_signal(signal.SIGKILL)
    assert proc.wait() == -signal.SIGKILL
    partial = _captures(killed) if captures.is_dir() else {}
    assert 0 < len(partial) < 3 * n_brackets  # killed after the first output, before the last
    # whatever is there under a real name is complete (atomic renames)
    for name in partial:
        if name.endswith(".hdr"):
            read_hdr(captures / name)
    resumed = ingest(card, killed, response_path=rsp, quiet=True, tz="UTC")
    assert resumed.ok and resumed.brackets_merged >= 1
    assert any("did not finish (killed)" in p.reason for p in resumed.problems)
    assert not list(captures.glob(".*.partial"))
    clean = tmp_path / "clean"
    ingest(card, clean, response_path=rsp, quiet=True, tz="UTC")
    assert _captures(killed) == _captures(clean)
    assert len(_captures(clean)) == 3 * n_brackets
    with Catalog(killed) as cat:
        assert {r["status"] for r in cat.brackets()} == {"done"}
        assert [r["status"] for r in cat.runs()] == ["killed", "ok"]


def test_ingest_dng_card_matches_truth(tmp_path):
    card, project = tmp_path / "card", tmp_path / "proj"
    write_dng_card(card, brackets=1)
    summary = ingest(card, project, quiet=True, tz="UTC")
    assert summary.ok, summary.report()
    rgb, meta = read_hdr(project / "captures" / "2026-03-01T08-00-00.hdr")
    assert meta.extra["NDFIELD_INPUT"] == "raw-linear"
    assert not (project / "responses").exists()  # raw needs no response curve
    truth = truth_luminance(32, 64)
    lum = 179.0 * rgb[..., 1]
    usable = truth < 0.95e6  # not saturated in every frame
    median, p95 = _lum_errors(lum, truth, usable)
    assert median < 0.03 and p95 < 0.08
    _, _, planes = read_exr(project / "captures" / "2026-03-01T08-00-00.exr")
    # overflow: at the white level even at 2^-13 s (sun, 10^6 cd/m² column), grown to
    # the 2x2 neighbourhoods that demosaicing mixes
    at_white = (truth >= 1e6).astype(np.uint8)
    grown = cv2.dilate(at_white, np.ones((3, 3), np.uint8)) > 0
    np.testing.assert_array_equal(planes["overflow"] > 0, grown)


# ------------------------------------------------------------------ synthetic camera cards


def _truth_errors(manifest, project: Path, erode_px: int = 0) -> tuple[float, float]:
    """Median and 95th-percentile relative luminance error against truth (one scale)."""
    from ndfield.units import luminance_cdm2

    bracket = manifest.brackets[0]
    truth, _, planes = read_exr(bracket.truth_radiance_path)
    # the captures still carry the lens vignetting (the calibrate stage removes it)
    vignetting = manifest.camera.vignetting(truth.shape[:2])
    lum_truth = luminance_cdm2(truth) * vignetting
    stem = bracket.capture_time.strftime("%Y-%m-%dT%H-%M-%S")
    rgb, _ = read_hdr(project / "captures" / f"{stem}.hdr")
    valid = (planes["valid"] > 0).astype(np.uint8)
    if erode_px:
        valid = cv2.erode(valid, np.ones((2 * erode_px + 1,) * 2, np.uint8))
    usable = (valid > 0) & (planes["overflow"] == 0) & (lum_truth > 0)
    return _lum_errors(luminance_cdm2(rgb), lum_truth, usable)


def test_ingest_synthetic_jpeg_card_vs_truth(tmp_path):
    from ndfield.synthetic.card import write_card

    manifest = write_card(tmp_path / "card", brackets=1, size_px=128, seed=3)
    summary = ingest(tmp_path / "card", tmp_path / "proj", quiet=True, tz="UTC")
    assert summary.ok, summary.report()
    median, p95 = _truth_errors(manifest, tmp_path / "proj")
    assert median < 0.03 and p95 < 0.08, (median, p95)


def test_ingest_synthetic_dng_card_vs_truth(tmp_path):
    from ndfield.synthetic.card import write_card

    manifest = write_card(tmp_path / "card", brackets=1, size_px=128, raw=True, seed=3)
    summary = ingest(tmp_path / "card", tmp_path / "proj", quiet=True, tz="UTC")
    assert summary.ok, summary.report()
    # demosaicing mixes the black outside the image circle into its rim: leave 2 px out
    median, p95 = _truth_errors(manifest, tmp_path / "proj", erode_px=2)
    assert median < 0.03 and p95 < 0.08, (median, p95)


def test_ingest_raw_plus_jpeg_card_merges_raw(tmp_path):
    from ndfield.synthetic.card import write_card

    write_card(tmp_path / "card", brackets=1, size_px=64, raw=True, raw_plus_jpeg=True)
    summary = ingest(tmp_path / "card", tmp_path / "proj", quiet=True, tz="UTC")
    assert summary.ok and summary.brackets_merged == 1, summary.report()
    _, meta = read_hdr(summary.outputs[0])
    assert meta.extra["NDFIELD_INPUT"] == "raw-linear"
    assert sum("JPEG twin" in p.reason for p in summary.problems) == 7


@pytest.mark.parametrize("raw", [False, True], ids=["jpeg", "dng"])
def test_ingest_synthetic_faulty_card(tmp_path, raw):
    from ndfield.synthetic.card import write_faulty_card

    manifest = write_faulty_card(tmp_path / "card", raw=raw, size_px=64)
    summary = ingest(tmp_path / "card", tmp_path / "proj", quiet=True, tz="UTC")
    assert summary.exit_code == 3
    # sound, truncated (6 frames left), missing time, mixed f, mixed ISO, unordered, sound
    assert summary.brackets_merged == 7 and summary.brackets_failed == 0
    fatal = {Path(p.path).name: p.reason for p in summary.problems if p.fatal}
    for bracket in manifest.brackets:
        if bracket.fault in (None, "unordered"):
            assert not {f.name for f in bracket.files} & set(fatal), bracket.fault
        else:
            for victim in bracket.fault_files:
                assert victim.name in fatal, (bracket.fault, summary.report())
    # a camera's centre-out order (0, -, +, ...) is merged in exposure order, without a note
    assert not [p for p in summary.problems if "exposure order" in p.reason]


def test_cli_time_zone_from_site_file(tmp_path, rsp):
    card = tmp_path / "card"
    write_jpeg_card(card, brackets=1)
    site = REPO / "docs" / "examples" / "site.toml"
    args = ["ingest", str(card), "--out", str(tmp_path / "p"), "--response", str(rsp)]
    assert main([*args, "--site", str(site), "--quiet"]) == 0
    _, meta = read_hdr(tmp_path / "p" / "captures" / "2026-03-01T08-00-00.hdr")
    assert meta.capdate.utcoffset().total_seconds() == -5 * 3600  # America/New_York


def _run_on_terminal(args: list[str]) -> str:
    import fcntl
    import pty
    import struct
    import termios

    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 120, 0, 0))
    env = dict(os.environ, PYTHONPATH=str(REPO), COLUMNS="120")
    proc = subprocess.Popen(
        [sys.executable, "-m", "ndfield", *args], stdin=slave, stdout=slave, stderr=slave, env=env
    )
    os.close(slave)
    out = b""
    while True:
        try:
            chunk = os.read(master, 4096)
        except OSError:
            break
        if not chunk:
            break
        out += chunk
    os.close(master)
    assert proc.wait() == 0
    return out.decode("utf-8", "replace")


def test_progress_bar_on_a_terminal_and_quiet(tmp_path, rsp):
    card = tmp_path / "card"
    write_jpeg_card(card, brackets=2)
    common = ["ingest", str(card), "--response", str(rsp), "--tz", "UTC"]
    shown = _run_on_terminal([*common, "--out", str(tmp_path / "a")])
    assert "merging" in shown and "2/2" in shown and "reading" in shown and "14/14" in shown
    quiet = _run_on_terminal([*common, "--out", str(tmp_path / "b"), "--quiet"])
    assert "merging" not in quiet and "status: ok" in quiet


def test_unwritable_output_fails_one_bracket_only(tmp_path, rsp):
    card, project = tmp_path / "card", tmp_path / "proj"
    write_jpeg_card(card, brackets=2)
    (project / "captures" / "2026-03-01T08-00-00.hdr").mkdir(parents=True)  # blocks the rename
    summary = ingest(card, project, response_path=rsp, quiet=True, tz="UTC")
    assert summary.exit_code == 3
    assert (summary.brackets_merged, summary.brackets_failed) == (1, 1)
    failed = [p for p in summary.problems if p.fatal]
    assert len(failed) == 1 and "IMG_0001.JPG" in failed[0].path
    assert "not ingested" in failed[0].reason
    assert (project / "captures" / "2026-03-01T09-00-00.exr").is_file()
    shutil.rmtree(project / "captures" / "2026-03-01T08-00-00.hdr")
    again = ingest(card, project, response_path=rsp, quiet=True, tz="UTC")
    assert again.ok and (again.brackets_merged, again.brackets_skipped) == (1, 1)


def test_daylight_saving_ambiguity_is_a_warning(tmp_path, rsp):
    card = tmp_path / "card"
    # 2026-10-25 02:30 happens twice in Europe/Zurich
    write_jpeg_card(card, brackets=1, start=datetime(2026, 10, 25, 2, 30, 0))
    summary = ingest(card, tmp_path / "p", response_path=rsp, tz="Europe/Zurich", quiet=True)
    assert summary.ok
    assert any("occurs twice" in p.reason and not p.fatal for p in summary.problems)
    _, meta = read_hdr(tmp_path / "p" / "captures" / "2026-10-25T02-30-00.hdr")
    assert meta.capdate.utcoffset().total_seconds() == 2 * 3600


def test_two_cameras_same_second_get_distinct_names(tmp_path, rsp):
    card = tmp_path / "card"
    write_jpeg_card(card / "A", brackets=1)
    from PIL import Image

    for i, path in enumerate(sorted((card / "A").rglob("*.JPG"))):
        write_tagged_image(
            card / "B" / path.name, serial="0099", exposure=BRACKET_LABELS[i],
            when=f"2026:03:01 08:00:{i:02d}", pixels=np.asarray(Image.open(path)),
        )  # fmt: skip
    summary = ingest(card, tmp_path / "p", response_path=rsp, quiet=True, tz="UTC")
    assert summary.ok and summary.brackets_merged == 2
    names = sorted(p.name for p in summary.outputs if p.suffix == ".hdr")
    assert names[0] == "2026-03-01T08-00-00.hdr" and names[1].startswith("2026-03-01T08-00-00_")


def test_cli_ingest_refuses_to_guess_the_time_zone(tmp_path, capsys, rsp):
    card = tmp_path / "card"
    write_jpeg_card(card, brackets=1)
    project = tmp_path / "p"
    assert main(["ingest", str(card), "--out", str(project), "--quiet"]) == 1
    err = capsys.readouterr().err
    assert "--tz" in err and "time zone" in err and "Traceback" not in err
    assert not (project / "captures").exists()


@pytest.mark.parametrize(
    ("option", "value", "code"),
    [
        ("--clock-offset", "nan", 2),
        ("--clock-offset", "inf", 2),
        ("--bracket-gap", "0", 2),
        ("--bracket-gap", "-5", 2),
        # the parser checks --view with ndfield.io.radiance_view: a usage error
        ("--view", "garbage", 2),
        ("--view", "-vta -vh abc -vv 180", 2),
        ("--view", "-vta -vh 400", 2),
    ],
)
def test_cli_ingest_bad_option_values_are_clear_errors(tmp_path, capsys, rsp, option, value, code):
    card = tmp_path / "card"
    write_jpeg_card(card, brackets=1)
    project = tmp_path / "p"
    args = ["ingest", str(card), "--out", str(project), "--tz", "UTC", "--quiet"]
    if code == 2:  # argparse refuses the value
        with pytest.raises(SystemExit) as caught:
            main([*args, f"{option}={value}"])
        assert caught.value.code == 2
    else:
        assert main([*args, f"{option}={value}"]) == code
    err = capsys.readouterr().err
    assert option.lstrip("-").split("-")[0] in err and "Traceback" not in err
    assert not (project / "captures").exists()


# -- nothing lost at re-ingest --------------------------------------------------------


def _done_stems(project: Path) -> list[str]:
    with Catalog(project) as cat:
        return [r["output_stem"] for r in cat.done_brackets()]


@pytest.mark.parametrize("edit", ["deleted", "replaced"])
def test_reingest_after_a_frame_changed_updates_the_capture_in_place(tmp_path, rsp, edit):
    card, project = tmp_path / "card", tmp_path / "proj"
    files = write_jpeg_card(card, brackets=2)
    assert ingest(card, project, response_path=rsp, quiet=True, tz="UTC").exit_code == 0
    before = _captures(project)
    victim = files[0][6]
    os.chmod(victim, 0o644)
    if edit == "deleted":
        victim.unlink()
    else:  # another shot under the same name (same time and exposure, another scene)
        write_tagged_image(
            victim,
            exposure=(1, 2),
            when="2026:03:01 08:00:06",
            pixels=np.full((24, 48, 3), 60, np.uint8),
        )
    summary = ingest(card, project, response_path=rsp, quiet=True, tz="UTC")
    assert summary.brackets_merged == 1 and summary.brackets_skipped == 1
    assert any("updated in place" in p.reason for p in summary.problems)
    assert _done_stems(project) == ["2026-03-01T08-00-00", "2026-03-01T09-00-00"]
    after = _captures(project)
    assert sorted(after) == sorted(before)  # the same files, no "_<id>" twin
    assert after["2026-03-01T08-00-00.hdr"] != before["2026-03-01T08-00-00.hdr"]
    assert after["2026-03-01T09-00-00.hdr"] == before["2026-03-01T09-00-00.hdr"]
    _, meta = read_hdr(project / "captures" / "2026-03-01T08-00-00.hdr")
    sources = meta.extra["NDFIELD_SOURCES"].split(",")
    assert victim.relative_to(card).as_posix() not in sources or edit == "replaced"
    with Catalog(project) as cat:
        statuses = sorted(r["status"] for r in cat.brackets())
        assert statuses == ["done", "done", "superseded"]
    again = ingest(card, project, response_path=rsp, quiet=True, tz="UTC")  # and now it is stable
    assert again.brackets_skipped == 2 and _captures(project) == after


def test_another_card_reusing_file_names_is_not_an_edit(tmp_path, rsp):
    first, second, project = tmp_path / "a", tmp_path / "b", tmp_path / "proj"
    from datetime import datetime as dt

    write_jpeg_card(first, brackets=1)
    write_jpeg_card(second, brackets=1, start=dt(2026, 3, 2, 8, 0, 0))  # same IMG_0001...
    ingest(first, project, response_path=rsp, quiet=True, tz="UTC")
    summary = ingest(second, project, response_path=rsp, quiet=True, tz="UTC")
    assert not any("updated in place" in p.reason for p in summary.problems)
    assert _done_stems(project) == ["2026-03-01T08-00-00", "2026-03-02T08-00-00"]


def test_run_of_a_dead_process_is_marked_killed(tmp_path, rsp):
    card, project = tmp_path / "card", tmp_path / "proj"
    write_jpeg_card(card, brackets=1)
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    with Catalog(project) as cat:
        cat.connect().execute(
            "INSERT INTO runs(command, started_utc, options_json, pid) "
            "VALUES ('ingest', '2026-03-01T07:00:00+00:00', '{}', ?)",
            (dead.pid,),
        )
        live = (
            cat.connect()
            .execute(
                "INSERT INTO runs(command, started_utc, options_json, pid, host) "
                "VALUES ('ingest', '2026-03-01T07:00:00+00:00', '{}', ?, 'another-machine')",
                (dead.pid,),
            )
            .lastrowid
        )
    summary = ingest(card, project, response_path=rsp, quiet=True, tz="UTC")
    assert summary.exit_code == 0
    assert any("run 1 started" in p.reason and "killed" in p.reason for p in summary.problems)
    with Catalog(project) as cat:
        status = {r["run_id"]: r["status"] for r in cat.runs()}
    assert status[1] == "killed" and status[live] == "running" and status[summary.run_id] == "ok"


def test_card_of_one_lone_frame_is_a_problem_not_a_failure(tmp_path, capsys):
    card = tmp_path / "card"
    write_tagged_image(card / "DCIM" / "100NDCAM" / "IMG_0001.JPG")
    args = ["ingest", str(card), "--out", str(tmp_path / "p"), "--tz", "UTC", "--quiet"]
    assert main(args) == 3
    out = capsys.readouterr().out
    assert "IMG_0001.JPG: lone shot" in out and "PROBLEMS" in out


def test_tone_mapped_jpegs_name_the_camera_and_recommend_raw(tmp_path, rsp):
    card = tmp_path / "card"
    lum = truth_luminance(48, 96)
    yy, xx = np.mgrid[0:48, 0:96]
    for i, label in enumerate(BRACKET_LABELS):  # a phone: local gain differs per frame
        gain = np.exp(0.5 * np.sin(2 * np.pi * (xx / 96 + 0.37 * i) + yy / 48))[..., None]
        codes = np.clip(bracket_codes(lum, 2.0 ** (-13 + 2 * i)) * gain, 0, 255).astype(np.uint8)
        write_tagged_image(
            card / "DCIM" / "100APPLE" / f"IMG_{i + 1:04d}.JPG", exposure=label,
            when=f"2026:03:01 08:00:{2 * i:02d}", pixels=codes,
        )  # fmt: skip
    summary = ingest(card, tmp_path / "p", response_path=rsp, quiet=True, tz="UTC")
    assert summary.brackets_merged == 1
    warning = [p for p in summary.problems if "not photometric" in p.reason]
    assert len(warning) == 1 and not warning[0].fatal and warning[0].path is None
    assert "(run): camera NDcam Fisheye One #0042" in summary.report()
    assert "NDcam Fisheye One #0042" in warning[0].reason and "RAW" in warning[0].reason
    assert summary.consistency[0][1].median > 0.10
