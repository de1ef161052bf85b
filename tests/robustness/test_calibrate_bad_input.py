"""``ndfield calibrate`` on bad projects and set-ups: named problems, never silent results."""

from __future__ import annotations

import pytest

from ndfield.calibrate.pipeline import calibrate_project
from ndfield.cli import main
from ndfield.exit_status import FAILED
from ndfield.io import read_exr, write_exr
from tests.calibrate.test_pipeline import (
    _setup_file,
    _single_capture_project,
    _truth,
    ev_fisheye_lux,
)


def _readings():
    ev_true = ev_fisheye_lux(_truth()[0])
    return [("grey_cdm2", 150, 150), ("ev_lux", ev_true, ev_true)]


@pytest.mark.parametrize("make_captures", [False, True])
def test_empty_project_fails_with_a_message(tmp_path, capsys, make_captures):
    project = tmp_path / "project"
    (project / "captures").mkdir(parents=True) if make_captures else project.mkdir()
    assert main(["calibrate", str(project), "--quiet"]) == FAILED
    err = capsys.readouterr().err
    assert "no captures" in err and "ndfield ingest" in err and "Traceback" not in err


def test_grey_card_on_the_black_corner_is_a_named_problem(tmp_path):
    root, _ = _single_capture_project(tmp_path, 1.0, _readings())
    setup = _setup_file(tmp_path, grey_card="box = [0, 0, 10, 10]")
    summary = calibrate_project(root, setup, quiet=True)
    assert summary.exit_code == FAILED and summary.calibrated == []
    assert summary.failed[0][0] == "X" and "outside the image circle" in summary.failed[0][1]
    assert not (root / "panoramas" / "X.hdr").exists()


def test_grey_factor_no_exposure_error_explains_fails_the_capture(tmp_path):
    root, _ = _single_capture_project(tmp_path, 0.05, _readings())  # factor 20
    summary = calibrate_project(root, _setup_file(tmp_path), quiet=True)
    assert summary.exit_code == FAILED
    assert "factor x20" in summary.failed[0][1] and "outside 0.1-10" in summary.failed[0][1]
    assert not (root / "calibrated" / "X.hdr").exists()


@pytest.mark.parametrize("view", ["garbage", "-vta -vh wide -vv 180", "-vta -vd 0 0 0"])
def test_garbage_view_header_is_a_named_problem(tmp_path, view):
    root, _ = _single_capture_project(tmp_path, 1.0, _readings())
    path = root / "captures" / "X.exr"
    rgb, meta, planes = read_exr(path)
    meta.view = view
    write_exr(path, rgb, meta, planes=planes)
    summary = calibrate_project(root, _setup_file(tmp_path, lens=None), quiet=True)
    assert summary.exit_code == FAILED
    assert "VIEW header" in summary.failed[0][1] and "set-up" in summary.failed[0][1]


@pytest.mark.parametrize(
    ("attribute", "value", "message"),
    [
        ("capdate", "yesterday", "bad ndfield attribute"),
        ("exposures", "0.001,fast,0.1", "NDFIELD_EXPOSURES"),
        ("exposures", "0.001,nan", "NDFIELD_EXPOSURES"),
    ],
)
def test_garbage_capture_headers_are_named_problems(tmp_path, attribute, value, message):
    root, _ = _single_capture_project(tmp_path, 1.0, _readings())
    good = root / "captures" / "X.exr"
    rgb, meta, planes = read_exr(good)
    meta.extra["NDFIELD_EXPOSURES"] = value if attribute == "exposures" else "0.01"
    write_exr(root / "captures" / "Y.exr", rgb, meta, planes=planes)
    if attribute == "capdate":
        data = (root / "captures" / "Y.exr").read_bytes()
        stamp = meta.capdate.isoformat().encode()
        (root / "captures" / "Y.exr").write_bytes(
            data.replace(stamp, value.encode().ljust(len(stamp)))
        )
    summary = calibrate_project(root, _setup_file(tmp_path), quiet=True)
    assert [name for name, _ in summary.failed] == [str(root / "captures" / "Y.exr")]
    assert message in summary.failed[0][1]
    assert summary.calibrated == ["X"]
