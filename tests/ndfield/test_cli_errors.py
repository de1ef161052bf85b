"""Expected errors reach the user as one line naming the file or option, never a traceback."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from ndfield.cli import describe_error, main
from ndfield.exit_status import BROKEN_PIPE, FAILED, OK, PROBLEMS, USAGE
from ndfield.io import write_hdr
from tests.conftest import DEMO_SITE

SKY = ["sky", "--site", str(DEMO_SITE), "--dni", "500", "--dhi", "100"]


def _usage_error(argv, capsys) -> str:
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == USAGE
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return err


@pytest.mark.parametrize("when", ["9999-12-31T23:59", "1066-10-14T09:00", "tomorrow"])
def test_sky_time_out_of_range_is_one_line(tmp_path, capsys, when):
    code = main([*SKY, "--time", when, "--out", str(tmp_path / "s.hdr")])
    err = capsys.readouterr().err
    assert code == FAILED and "--time" in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1 and not list(tmp_path.iterdir())


def test_output_extension_decides_the_format_or_is_refused(tmp_path, capsys):
    argv = [*SKY, "--time", "2026-03-20T12:00", "--out"]
    err = _usage_error([*argv, str(tmp_path / "sky.png")], capsys)
    assert ".hdr, .pic, .exr" in err and not list(tmp_path.iterdir())
    assert main([*argv, str(tmp_path / "sky.exr"), "--size", "16x8"]) == OK
    assert (tmp_path / "sky.exr").read_bytes()[:4] == b"\x76\x2f\x31\x01"  # OpenEXR magic


def test_out_naming_a_file_where_a_folder_is_wanted(tmp_path, capsys):
    taken = tmp_path / "taken"
    taken.write_text("keep me")
    for argv in (
        ["predict", str(tmp_path), "--site", str(DEMO_SITE), "--out", str(taken)],
        ["export", str(tmp_path), "--all", "--out", str(taken)],
        ["ingest", str(tmp_path), "--out", str(taken)],
        ["synth-card", str(taken)],
    ):
        assert "is a file; a folder is wanted" in _usage_error(argv, capsys)
    assert taken.read_text() == "keep me"


def test_out_naming_a_folder_where_a_picture_is_wanted(tmp_path, capsys):
    (tmp_path / "sky.hdr").mkdir()
    err = _usage_error(
        [*SKY, "--time", "2026-03-20T12:00", "--out", str(tmp_path / "sky.hdr")], capsys
    )
    assert "is a folder" in err


def test_out_in_a_read_only_folder(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr("ndfield.commands.common.os.access", lambda path, mode: False)
    err = _usage_error(
        [*SKY, "--time", "2026-03-20T12:00", "--out", str(tmp_path / "s.hdr")], capsys
    )
    assert "read-only" in err and str(tmp_path) in err


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_out_in_a_really_read_only_folder(tmp_path, capsys):
    folder = tmp_path / "ro"
    folder.mkdir(mode=0o555)
    err = _usage_error([*SKY, "--time", "2026-03-20T12:00", "--out", str(folder / "s.hdr")], capsys)
    assert "read-only" in err


def test_info_reports_each_bad_file_and_exits_with_problems(tmp_path, capsys):
    good = write_hdr(tmp_path / "good.hdr", np.ones((4, 8, 3)))
    bad = tmp_path / "bad.hdr"
    bad.write_bytes(b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 100000 +X 100000\n")
    assert main(["info", str(good), str(bad), str(tmp_path / "none.hdr")]) == PROBLEMS
    captured = capsys.readouterr()
    assert "good.hdr" in captured.out and "Traceback" not in captured.err
    assert "bad.hdr" in captured.err and "none.hdr: No such file" in captured.err


@pytest.mark.parametrize(
    "header",
    [b"-Y 0 +X 0", b"-Y -4 +X 8", b"-Y 100000 +X 100000"],
)
def test_dgp_on_impossible_header_sizes(tmp_path, capsys, header):
    path = tmp_path / "a.hdr"
    path.write_bytes(b"#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n" + header + b"\n" + bytes(64))
    assert main(["dgp", str(path)]) == FAILED
    err = capsys.readouterr().err
    assert "a.hdr" in err and "Traceback" not in err


@pytest.mark.parametrize("view", ["garbage", "-vta -vh 180 -vv wide", "-vta -vd 0 0 0"])
def test_dgp_on_a_garbage_view_header(tmp_path, capsys, view):
    from ndfield.io import ImageMeta

    path = write_hdr(tmp_path / "f.hdr", np.ones((16, 16, 3)), ImageMeta(view=view))
    assert main(["dgp", str(path)]) == FAILED
    err = capsys.readouterr().err
    assert "f.hdr" in err and "view" in err and "Traceback" not in err


def test_ingest_view_is_checked_by_the_parser(tmp_path, capsys):
    err = _usage_error(["ingest", str(tmp_path), "--view", "-vta -vh lots"], capsys)
    assert "--view" in err and "-vh lots" in err


def test_describe_error_names_the_file():
    error = PermissionError(13, "Permission denied", "/data/site-a/captures/x.hdr")
    assert describe_error(error) == "/data/site-a/captures/x.hdr: Permission denied"
    assert describe_error(ValueError("a\n  b")) == "a b"


def test_output_piped_into_a_closed_reader_ends_quietly(tmp_path):
    paths = [str(write_hdr(tmp_path / f"{i}.hdr", np.ones((4, 8, 3)))) for i in range(3)]
    process = subprocess.Popen(
        [sys.executable, "-m", "ndfield", "info", *paths],
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    process.stdout.close()  # like `| head -0`: the reader is gone before the first line
    err = process.stderr.read().decode()
    assert process.wait(timeout=60) == BROKEN_PIPE
    assert err == ""
