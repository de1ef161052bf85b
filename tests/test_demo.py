"""The demo pipeline end to end, at toy sizes (the real demo runs in minutes)."""

from __future__ import annotations

import json
from datetime import date

from ndfield.synthetic.demo import DemoSettings, run_demo


def test_demo_runs_every_stage_and_scores_against_truth(tmp_path):
    settings = DemoSettings(
        capture_from=date(2026, 3, 19),
        capture_to=date(2026, 3, 21),
        fisheye_px=64,
        panorama_px=64,
        resolution="32x16",
        train_budget="10m",
        train_epochs=6,
        glare_size_px=64,
        evaluate_every=60,
    )
    lines: list[str] = []
    summary = run_demo(tmp_path, settings, say=lines.append)
    report = tmp_path / "project" / "report" / "index.html"
    assert report.exists() and "<img" in report.read_text()
    assert (tmp_path / "project" / "glare" / "dgp.csv").exists()
    saved = json.loads((tmp_path / "evaluation.json").read_text())
    assert saved["hours_compared"] == summary["hours_compared"] > 10
    # three days of captures and a few seconds of training: far from the paper's numbers,
    # but a working pipeline is well below the error of predicting nothing (log10 MSE ~ 4)
    assert summary["log10_mse"] < 0.5
    assert 0.0 <= summary["dgp_mse"] < 0.05
    assert any("calibrate done" in line for line in lines)
