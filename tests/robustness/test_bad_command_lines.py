"""Bad command lines, as a new user types them: every one a clear error, none a traceback.

Each case must end with a usage error (2) or a failure (1) - never another
exit status, never a traceback - print at least one line naming what is wrong,
and leave the files that were there before untouched.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pytest

from ndfield.cli import main
from ndfield.exit_status import FAILED, USAGE
from ndfield.io import ImageMeta, write_hdr
from tests.conftest import DEMO_SITE

SITE = str(DEMO_SITE)
T = "2026-03-20T12:00"


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict[str, str]:
    root = tmp_path_factory.mktemp("bad-input")
    fisheye = ImageMeta(view="-vta -vh 180 -vv 180")
    paths = {
        "fisheye": write_hdr(root / "fisheye.hdr", np.ones((16, 16, 3)), fisheye),
        "garbage_view": write_hdr(root / "gv.hdr", np.ones((16, 16, 3)), ImageMeta(view="junk")),
        "wide": write_hdr(root / "wide.hdr", np.ones((8, 24, 3))),
        "pano_3to1": write_hdr(
            root / "p31.hdr",
            np.ones((8, 24, 3)),
            ImageMeta(extra={"NDFIELD_PROJECTION": "equirect"}),
        ),
    }
    (root / "empty.hdr").write_bytes(b"")
    (root / "garbage.hdr").write_bytes(b"#?RADIANCE\n\x00\x01\x02 not a picture")
    (root / "garbage.exr").write_bytes(b"\x76\x2f\x31\x01" + bytes(40))
    (root / "garbage.toml").write_text("latitude = [\n")
    (root / "bad_site.toml").write_text('latitude = 95.0\nlongitude = 0\ntime_zone = "Mars/Base"\n')
    (root / "garbage.ndmodel").write_bytes(b"not a model")
    (root / "readings.csv").write_text("time,kind,value,phase\nyesterday,ev_lux,-5,during\n")
    (root / "a_file").write_text("keep me")
    (root / "empty_project").mkdir()
    (root / "card").mkdir()
    names = {name: str(path) for name, path in paths.items()}
    for name in (
        "empty.hdr",
        "garbage.hdr",
        "garbage.exr",
        "garbage.toml",
        "bad_site.toml",
        "garbage.ndmodel",
        "readings.csv",
        "a_file",
        "empty_project",
        "card",
    ):
        names[name.replace(".", "_")] = str(root / name)
    names["root"] = str(root)
    names["missing"] = str(root / "missing")
    return names


CASES = [
    # info
    ["info", "{missing}.hdr"],
    ["info", "{root}"],
    ["info", "{empty_hdr}"],
    ["info", "{garbage_hdr}"],
    ["info", "{garbage_exr}"],
    # dgp
    ["dgp", "{missing}.hdr"],
    ["dgp", "{garbage_view}"],
    ["dgp", "{wide}", "--views", "0"],
    ["dgp", "{pano_3to1}"],
    ["dgp", "{fisheye}", "--threshold", "nan"],
    ["dgp", "{fisheye}", "--threshold", "-5"],
    ["dgp", "{fisheye}", "--threshold", "infx"],
    ["dgp", "{fisheye}", "--threshold", "lots"],
    ["dgp", "{wide}", "--size", "100000"],
    ["dgp", "{wide}", "--yaw0", "nan"],
    ["dgp", "{wide}", "--pitch", "95"],
    ["dgp", "{wide}", "--search-radius", "-1"],
    # sky
    ["sky", "--site", SITE, "--time", "garbage", "--out", "{root}/s.hdr"],
    ["sky", "--site", SITE, "--time", "9999-12-31T23:59", "--out", "{root}/s.hdr"],
    ["sky", "--site", SITE, "--time", T, "--dni", "5000", "--dhi", "1", "--out", "{root}/s.hdr"],
    ["sky", "--site", SITE, "--time", T, "--dni", "inf", "--dhi", "1", "--out", "{root}/s.hdr"],
    ["sky", "--site", SITE, "--time", T, "--dni", "-1", "--dhi", "1", "--out", "{root}/s.hdr"],
    ["sky", "--site", SITE, "--time", T, "--dni", "100", "--out", "{root}/s.hdr"],
    ["sky", "--site", SITE, "--time", T, "--size", "7x3", "--out", "{root}/s.hdr"],
    ["sky", "--site", SITE, "--time", T, "--size", "100000x50000", "--out", "{root}/s.hdr"],
    ["sky", "--site", "{missing}.toml", "--time", T, "--out", "{root}/s.hdr"],
    ["sky", "--site", "{garbage_toml}", "--time", T, "--out", "{root}/s.hdr"],
    ["sky", "--site", "{bad_site_toml}", "--time", T, "--out", "{root}/s.hdr"],
    ["sky", "--site", SITE, "--time", T, "--out", "{root}/sky.png"],
    ["sky", "--site", SITE, "--time", T, "--out", "{root}"],
    ["sky", "--site", SITE, "--time", T, "--out", "{a_file}/s.hdr"],
    # sunpatch
    ["sunpatch", "--site", SITE, "--time", T, "--edn", "inf", "--out", "{root}/p.hdr"],
    ["sunpatch", "--site", SITE, "--time", T, "--edn", "1", "--dni", "1", "--out", "{root}/p.hdr"],
    ["sunpatch", "--site", SITE, "--time", T, "--supersample", "0", "--out", "{root}/p.hdr"],
    # plan
    ["plan", "--lat", "91", "--lon", "0"],
    ["plan", "--lat", "45", "--lon", "200"],
    ["plan", "--lat", "45", "--lon", "0", "--month", "0"],
    ["plan", "--lat", "45", "--lon", "0", "--year", "1800"],
    ["plan", "--lat", "45", "--lon", "0", "--png", "{root}/path.jpg"],
    ["plan", "--site", "{garbage_toml}"],
    # predict / glare / report / export on missing or empty projects and bad options
    ["predict", "{missing}", "--site", SITE],
    ["predict", "{empty_project}", "--site", SITE],
    ["predict", "{empty_project}", "--site", SITE, "--model", "{garbage_ndmodel}"],
    ["predict", "{empty_project}", "--site", SITE, "--from", "2026-02-30"],
    ["predict", "{empty_project}", "--site", SITE, "--from", "2026-06-02", "--to", "2026-06-01"],
    ["predict", "{empty_project}", "--site", SITE, "--chunk", "0"],
    ["predict", "{empty_project}", "--site", SITE, "--weather-year", "3000"],
    ["predict", "{empty_project}", "--site", SITE, "--out", "{a_file}"],
    ["glare", "{missing}"],
    ["glare", "{empty_project}"],
    ["glare", "{empty_project}", "--views", "0"],
    ["report", "{empty_project}"],
    ["report", "{empty_project}", "--schedule", "someday 25-26"],
    ["report", "{empty_project}", "--time-zone", "Mars/Base"],
    ["export", "{empty_project}", "--all"],
    ["export", "{empty_project}", "--time", "garbage"],
    ["export", "{empty_project}", "--index", "-1"],
    # calibrate
    ["calibrate", "{missing}"],
    ["calibrate", "{empty_project}"],
    ["calibrate", "{empty_project}", "--setup", "{garbage_toml}"],
    ["calibrate", "{empty_project}", "--setup", "{missing}.toml"],
    ["calibrate", "{empty_project}", "--width", "7"],
    # train
    ["train", "{empty_project}", "--site", SITE],
    ["train", "{empty_project}", "--site", SITE, "--budget", "soon"],
    ["train", "{empty_project}", "--site", SITE, "--kmeans", "0"],
    ["train", "{empty_project}", "--site", SITE, "--epochs", "0"],
    ["train", "{empty_project}", "--site", SITE, "--resolution", "7x3"],
    ["train", "{empty_project}", "--site", SITE, "--from", "2026-03-32"],
    ["train", "{empty_project}", "--site", SITE, "--from", "2026-03-20", "--to", "2026-03-01"],
    ["train", "{empty_project}", "--site", "{bad_site_toml}"],
    # ingest and meters
    ["ingest", "{missing}", "--out", "{root}/p1", "--tz", "UTC"],
    ["ingest", "{card}", "--out", "{root}/p2", "--tz", "Mars/Base"],
    ["ingest", "{card}", "--out", "{root}/p3", "--clock-offset", "nan"],
    ["ingest", "{card}", "--out", "{root}/p4", "--view", "-vta -vh lots"],
    ["ingest", "{card}", "--out", "{a_file}"],
    ["log", "{empty_project}", "--import-csv", "{readings_csv}"],
    ["log", "{empty_project}", "--import-csv", "{missing}.csv"],
    ["log", "{empty_project}", "--simulate", "--interval", "0"],
    ["log", "{empty_project}", "--simulate", "--count", "0"],
    ["meter", "read", "--kind", "t10a", "--simulate", "--value", "nan"],
    ["meter", "read", "--kind", "ls100", "--simulate", "--value", "-1"],
    ["meter", "read", "--kind", "t10a", "--simulate", "--timeout", "0"],
    ["meter", "read", "--kind", "t10a", "--simulate", "--retries", "0"],
    ["meter", "read", "--kind", "t10a"],
    ["meter", "read", "--kind", "t10a", "--port", "{missing}"],
    # generators
    ["synth-card", "{root}/c1", "--quality", "0"],
    ["synth-card", "{root}/c2", "--every", "soon"],
    ["synth-card", "{a_file}"],
    ["synth-site", "{root}/s1", "--site", SITE, "--year", "3000"],
    ["synth-site", "{root}/s2", "--site", SITE, "--size", "7x3"],
    ["synth-site", "{root}/s3", "--site", SITE, "--supersample", "0"],
]


def _tree(root: Path) -> dict[str, str]:
    return {
        p.relative_to(root).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


@pytest.mark.parametrize("argv", CASES, ids=[" ".join(c[:3]) for c in CASES])
def test_bad_command_line_is_a_clear_error(files, argv, capsys):
    words = [word.format(**files) for word in argv]
    before = _tree(Path(files["root"]))
    try:
        code = main(words)
    except SystemExit as exit_info:
        code = exit_info.code
    captured = capsys.readouterr()
    assert "Traceback" not in captured.err + captured.out
    assert code in (USAGE, FAILED), (code, captured.err)
    assert captured.err.strip(), "no message"
    after = _tree(Path(files["root"]))
    assert {k: v for k, v in after.items() if k in before} == before, "a file was changed"


def test_there_are_at_least_sixty_cases():
    assert len(CASES) >= 60
