"""Seeded corruptions of every capture reader: a clear named problem or a right result.

Each case damages one frame of a one-bracket card (:func:`ndfield.synthetic.card.
damage_file`: scan or image data cut with a JPEG's end marker kept, flipped bits,
zeroed blocks, garbage written over the EXIF) and ingests the card.  The ingest must
return (never raise), and either name the damaged file in a problem, or give a
capture that agrees with the clean card's (the damage did not matter), never a
silently different capture.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from ndfield.capture.decode import DecodeError, load_frame
from ndfield.capture.exif import ExifError, read_shot
from ndfield.capture.ingest import ingest
from ndfield.io import read_exr
from ndfield.synthetic.card import DAMAGE_MODES, damage_file, write_card
from tests.capture.exif_fixtures import write_jpeg_card, write_true_response

CASES = [("jpeg", mode, seed) for mode in DAMAGE_MODES for seed in range(5)]
CASES += [("dng", mode, seed) for mode in DAMAGE_MODES for seed in range(3)]
CASES += [("tiff", mode, seed) for mode in DAMAGE_MODES for seed in range(2)]


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    """Clean cards of each kind, their frames, and their reference captures."""
    root = tmp_path_factory.mktemp("fuzz")
    made = {}
    for kind in ("jpeg", "dng"):
        manifest = write_card(root / kind, brackets=1, size_px=64, raw=kind == "dng", seed=1)
        made[kind] = (root / kind, manifest.brackets[0].files, None)
    rsp = write_true_response(root / "true.rsp")
    made["tiff"] = (root / "tiff", write_jpeg_card(root / "tiff", brackets=1, ext="TIF")[0], rsp)
    references = {}
    for kind, (card, _, response) in made.items():
        summary = ingest(card, root / f"ref-{kind}", quiet=True, response_path=response, tz="UTC")
        assert summary.exit_code == 0, summary.report()
        if response is None and kind == "jpeg":  # the damaged cards use the clean curve
            (response,) = (root / f"ref-{kind}" / "responses").glob("*.rsp")
        (exr,) = (root / f"ref-{kind}" / "captures").glob("*.exr")
        references[kind] = (card, made[kind][1], response, read_exr(exr)[0][..., 1])
    return references


def _agrees(capture: np.ndarray, reference: np.ndarray) -> bool:
    """Median within 3 % and 95 % of pixels within 15 %, above 1 % of the median level."""
    bright = reference > 0.01 * np.median(reference[reference > 0])
    ratio = capture[bright] / reference[bright]
    if not np.all(np.isfinite(ratio)):
        return False
    return abs(np.median(ratio) - 1.0) < 0.03 and np.percentile(np.abs(ratio - 1.0), 95) < 0.15


@pytest.mark.parametrize(("kind", "mode", "seed"), CASES)
def test_damaged_frame_is_named_or_harmless(clean, tmp_path, kind, mode, seed):
    card, files, response, reference = clean[kind]
    copy = tmp_path / "card"
    shutil.copytree(card, copy)
    victim = copy / files[seed % len(files)].relative_to(card)
    damage_file(victim, mode, seed=seed)
    summary = ingest(copy, tmp_path / "p", quiet=True, response_path=response, tz="UTC")
    named = [p for p in summary.problems if p.fatal and p.path and Path(p.path) == victim]
    assert summary.exit_code in (0, 3)
    if named:
        assert summary.exit_code == 3 and named[0].reason
        return
    assert summary.exit_code == 0, summary.report()
    (exr,) = (tmp_path / "p" / "captures").glob("*.exr")
    assert _agrees(read_exr(exr)[0][..., 1], reference), (mode, seed, summary.report())


@pytest.mark.parametrize(("kind", "mode", "seed"), CASES)
def test_readers_raise_only_their_own_errors(clean, tmp_path, kind, mode, seed):
    card, files, _, _ = clean[kind]
    victim = Path(shutil.copy(files[seed % len(files)], tmp_path / files[0].name))
    damage_file(victim, mode, seed=seed + 100)
    try:
        shot = read_shot(victim)
    except ExifError as error:
        assert error.reason
        shot = None
    try:
        frame = load_frame(victim, shot)
    except DecodeError as error:
        assert error.reason and str(victim) in str(error)
        return
    assert frame.pixels.ndim == 3 and frame.pixels.shape[2] == 3
