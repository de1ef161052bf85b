"""Tests for ``ndfield response`` (ndfield/commands/response.py) on a synthetic card."""

from __future__ import annotations

import numpy as np
import pytest

from ndfield.capture.debevec1997 import CameraResponse
from ndfield.cli import main

synthetic_card = pytest.importorskip("ndfield.synthetic.card")


def test_response_command_recovers_card_curve(tmp_path, capsys):
    card = tmp_path / "card"
    synthetic_card.write_card(card, brackets=2, size_px=128, seed=3)
    out = tmp_path / "cam" / "camera.rsp"
    assert main(["response", str(card), "--out", str(out)]) == 0
    response = CameraResponse.load(out)
    assert "SynthCam" in response.camera
    assert len(response.provenance["files"]) == 7
    from ndfield.synthetic.camera import SyntheticCamera

    truth = SyntheticCamera().inverse_log_response()
    diff = response.log_inverse[:, 9:246] - truth[:, 9:246]
    diff -= diff.mean(axis=1, keepdims=True)
    # the issue target, on JPEG-compressed frames
    assert np.sqrt(np.mean(diff**2, axis=1)).max() <= 0.02
    assert "from 7 frames" in capsys.readouterr().out


def test_response_command_errors(tmp_path, capsys):
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["response", str(empty), "--out", str(tmp_path / "a.rsp")]) == 1
    assert "no JPEG or TIFF frames" in capsys.readouterr().err
    assert main(["response", str(tmp_path / "missing"), "--out", str(tmp_path / "a.rsp")]) == 1
    assert "not a folder" in capsys.readouterr().err
    assert not (tmp_path / "a.rsp").exists()


def test_response_command_help(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["response", "--help"])
    assert stop.value.code == 0
    assert "Debevec" in capsys.readouterr().out
