"""Tests of :mod:`ndfield.capture.response`: responses from checked frames, drift."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from ndfield.capture.response import ResponseError, recover_card_response, response_drift
from ndfield.cli import main
from ndfield.synthetic.card import write_card
from tests.capture.test_frame_checks import _silent_damage


@pytest.fixture(scope="module")
def cards(tmp_path_factory):
    root = tmp_path_factory.mktemp("response")
    manifest = write_card(root / "clean", brackets=1, size_px=128, seed=5)
    shutil.copytree(root / "clean", root / "damaged")
    victim = root / "damaged" / manifest.brackets[0].files[4].relative_to(root / "clean")
    _silent_damage(victim)
    return root / "clean", root / "damaged", victim, manifest


def _g(made):
    return made.response.log_inverse[1, 40:220]  # the well-determined codes


def test_damaged_frame_left_out_of_the_response(cards):
    clean, damaged, victim, manifest = cards
    reference = recover_card_response(clean)
    made = recover_card_response(damaged)
    assert reference.check.dropped == {}
    assert [made.bracket.shots[i].path.name for i in made.check.dropped] == [victim.name]
    assert victim not in made.frames_used and len(made.frames_used) == 6
    assert made.response.provenance["frames_left_out"] == [victim.name]
    true_g = manifest.camera.inverse_log_response()[1, 40:220]
    true_g = true_g - true_g[128 - 40]
    assert np.max(np.abs(_g(made) - true_g)) < 0.05  # as good as from the clean card
    assert np.max(np.abs(_g(made) - _g(reference))) < 0.05


def test_cli_response_names_the_frame_left_out(cards, tmp_path, capsys):
    _, damaged, victim, _ = cards
    assert main(["response", str(damaged), "--out", str(tmp_path / "c.rsp")]) == 0
    out = capsys.readouterr().out
    assert f"left out {victim}" in out and "from 6 frames" in out


def test_not_a_folder_is_a_clear_error(tmp_path):
    with pytest.raises(ResponseError, match="not a folder"):
        recover_card_response(tmp_path / "missing")


def test_response_drift():
    assert response_drift([1.0, 4.0, 16.0], [1.0, 4.0, 16.0]) == pytest.approx(0.0)
    assert response_drift([1.0, 4.0, 16.0], [1.0, 4.0**1.2, 16.0**1.2]) == pytest.approx(0.2)
    assert response_drift([1.0, 1.2], [1.0, 1.5]) is None  # under one stop: not judged
    assert response_drift([1.0, 4.0], None) is None
