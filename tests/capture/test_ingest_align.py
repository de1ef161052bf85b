"""``ingest --align`` on handheld synthetic cards, scored against the true radiance."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest

from ndfield.capture.ingest import ingest
from ndfield.catalog import Catalog
from ndfield.io import read_exr, read_hdr
from ndfield.units import luminance_cdm2


def _errors(manifest, project, erode_px=4, max_contrast=None):
    """Median and p95 relative luminance error vs truth (one scale fitted by the median).

    Pixels: inside the image circle eroded by ``erode_px`` (which also leaves out
    the shifted-in frame edges), not saturated in every exposure.  With
    ``max_contrast``, only pixels whose true luminance varies by at most that
    factor over their 5x5 neighbourhood (away from edges, where the sub-pixel
    part of a handheld shift that whole-pixel alignment leaves dominates).
    """
    bracket = manifest.brackets[0]
    truth, _, planes = read_exr(bracket.truth_radiance_path)
    lum_truth = luminance_cdm2(truth) * manifest.camera.vignetting(truth.shape[:2])
    stem = bracket.capture_time.strftime("%Y-%m-%dT%H-%M-%S")
    rgb, _ = read_hdr(project / "captures" / f"{stem}.hdr")
    kernel = np.ones((2 * erode_px + 1,) * 2, np.uint8)
    valid = cv2.erode((planes["valid"] > 0).astype(np.uint8), kernel) > 0
    usable = valid & (planes["overflow"] == 0) & (lum_truth > 0)
    if max_contrast is not None:
        lum32 = lum_truth.astype(np.float32)
        low = cv2.erode(lum32, np.ones((5, 5), np.uint8))
        high = cv2.dilate(lum32, np.ones((5, 5), np.uint8))
        usable &= high <= max_contrast * np.maximum(low, 1e-30)
    ratio = luminance_cdm2(rgb)[usable] / lum_truth[usable]
    rel = np.abs(ratio / np.median(ratio) - 1.0)
    return float(np.median(rel)), float(np.percentile(rel, 95))


@pytest.mark.parametrize("raw", [False, True], ids=["jpeg", "dng"])
def test_ingest_align_handheld_card_vs_truth(tmp_path, raw):
    from ndfield.synthetic.card import write_card

    card = tmp_path / "card"
    manifest = write_card(card, brackets=1, handheld=True, size_px=256, seed=0, raw=raw)
    errors = {}
    for align in (False, True):
        project = tmp_path / f"align-{align}"
        summary = ingest(card, project, quiet=True, align=align, tz="UTC")
        assert summary.ok, summary.report()
        errors[align] = (_errors(manifest, project), _errors(manifest, project, max_contrast=2.0))
    (plain_med, plain_p95), _ = errors[False]
    (med, p95), (smooth_med, smooth_p95) = errors[True]
    # (these hold for seeds 0-2 at 128 and 256 px, see benchmarks/align.py)
    assert med < 0.03 and med < plain_med + 0.005, errors
    assert p95 < plain_p95, errors
    # away from strong edges the tolerance holds; at edges the sub-pixel
    # remainder of the shift (up to 0.5 px) is what is left
    assert smooth_med < 0.03 and smooth_p95 < 0.08, errors


def test_ingest_align_records_shifts(tmp_path):
    from ndfield.synthetic.card import write_card

    card = tmp_path / "card"
    manifest = write_card(card, brackets=1, handheld=True, size_px=128, seed=1, raw=True)
    summary = ingest(card, tmp_path / "proj", quiet=True, align=True, tz="UTC")
    assert summary.ok, summary.report()
    bracket = manifest.brackets[0]
    order = np.argsort(bracket.exposures_s)
    true = np.array([(-dy, -dx) for dx, dy in (bracket.shifts_px[i] for i in order)])
    warnings = [p.reason for p in summary.problems if "aligned:" in p.reason]
    assert len(warnings) == 1 and "IMG_0001.DNG" in warnings[0]
    with Catalog(tmp_path / "proj") as cat:
        (row,) = cat.brackets()
    info = json.loads(row["merge_json"])
    assert info["align"] is True
    shifts = np.array(info["shifts"])  # (dy, dx) per frame, shortest exposure first
    assert shifts[3].tolist() == [0, 0]
    assert np.abs(shifts - np.rint(true)).max() <= 1
