"""End to end: synth-site -> train -> predict through the command line, on a tiny room."""

from __future__ import annotations

import numpy as np
import pytest

from ndfield.cli import main
from ndfield.geometry import equirect_solid_angles
from ndfield.io.panorama_folder import read_index, read_luminance
from ndfield.model.inputs.hours import site_daylight_hours
from ndfield.model.inputs.site import read_site
from ndfield.model.inputs.sun_edges import sun_edges
from ndfield.model.learn.metrics import log10_errors
from ndfield.model.learn.model_file import TrainedModel
from ndfield.model.learn.predict import PredictionStore
from tests.conftest import DEMO_SITE


@pytest.mark.parametrize("target", ["path_gains", "absolute"])
def test_train_and_predict_commands_beat_the_mean(tmp_path, target):
    """The default (path gains, no network) and Liu's network, through the commands."""
    project = tmp_path / "project"
    base = ["--site", str(DEMO_SITE), "--size", "32x16", "--supersample", "1", "--quiet"]
    assert (
        main(["synth-site", str(project), "--from", "2026-03-01", "--to", "2026-03-14", *base]) == 0
    )
    assert (
        main(
            [
                "train",
                str(project),
                "--site",
                str(DEMO_SITE),
                "--resolution",
                "32x16",
                "--epochs",
                "12",
                "--target",
                target,
                "--quiet",
            ]
        )
        == 0
    )
    model = TrainedModel.load(project / "model.ndmodel")
    assert model.target == target and model.info["window_features"]
    year = site_daylight_hours(read_site(DEMO_SITE)).conditions
    assert model.info["year_hours"] == len(year)
    site_room = read_site(DEMO_SITE)
    edges = sun_edges(
        site_room.room(), site_room.camera_position_m, year.altitude_deg, year.azimuth_deg
    )
    assert model.info["sun_at_edge_hours"] == int(edges.at_edge.sum())
    if target == "absolute":
        assert model.info["sun_branch"] and model.info["epochs"] == 12
    else:
        assert model.net is None and model.info["epochs"] == 0
    truth_dir = tmp_path / "truth"
    assert (
        main(["synth-site", str(truth_dir), "--from", "2026-03-20", "--to", "2026-03-21", *base])
        == 0
    )
    assert (
        main(
            [
                "predict",
                str(project),
                "--site",
                str(DEMO_SITE),
                "--from",
                "2026-03-20",
                "--to",
                "2026-03-21",
                "--weather-year",
                "2026",
                "--quiet",
            ]
        )
        == 0
    )
    store = PredictionStore(project / "predictions")
    truth = np.stack([read_luminance(r.file) for r in read_index(truth_dir)])
    pred = np.stack([store.read(i) for i in range(len(store))])
    assert pred.shape == truth.shape
    omega = equirect_solid_angles(32)
    ours = log10_errors(pred, truth, omega)["log10_mse"]
    mean = log10_errors(np.broadcast_to(model.avg_cdm2, truth.shape), truth, omega)["log10_mse"]
    assert ours < (0.5 if target == "absolute" else 0.05) * mean, (ours, mean)
    # each hour's sun against the window edges, as the site's crude room has them
    site = read_site(DEMO_SITE)
    alt = [float(row["altitude_deg"]) for row in store.index]
    az = [float(row["azimuth_deg"]) for row in store.index]
    edges = sun_edges(site.room(), site.camera_position_m, alt, az)
    written = [float(row["sun_edge_m"] or "nan") for row in store.index]
    np.testing.assert_allclose(written, edges.margin_m, rtol=1e-3, atol=1e-3)  # angles to 1e-4°
    assert store.sun_at_edge.tolist() == edges.at_edge.tolist()


def test_train_with_a_bad_selection_is_a_clear_error(tmp_path, capsys):
    project = tmp_path / "p"
    assert (
        main(
            [
                "synth-site",
                str(project),
                "--site",
                str(DEMO_SITE),
                "--from",
                "2026-03-01",
                "--to",
                "2026-03-02",
                "--size",
                "16x8",
                "--supersample",
                "1",
                "--quiet",
            ]
        )
        == 0
    )
    code = main(
        [
            "train",
            str(project),
            "--site",
            str(DEMO_SITE),
            "--set",
            "month:6",
            "--resolution",
            "16x8",
            "--quiet",
        ]
    )
    assert code == 1 and "no hours" in capsys.readouterr().err


def test_sun_disc_pixels_grow_by_a_pixel_and_wrap_round_in_azimuth():
    from ndfield.model.learn.workflow import sun_disc_pixels

    disc = np.zeros((2, 8, 16), dtype=np.float32)
    disc[0, 3, 0] = 5e7  # on the panorama's seam
    near = sun_disc_pixels(disc)
    assert near[0, 2:5][:, [15, 0, 1]].all() and near[0].sum() == 9
    assert not near[1].any()
    assert sun_disc_pixels(disc, margin_px=0).sum() == 1


def test_train_summary_names_the_hours_whose_sun_grazes_a_window_edge():
    from ndfield.commands.train import _sun_at_edge_lines

    (line,) = _sun_at_edge_lines({"sun_at_edge_hours": 150, "year_hours": 4397})
    assert line.startswith("150 of the year's 4397 daylight hours have the sun within 10 cm")
    assert _sun_at_edge_lines({"sun_at_edge_hours": 0, "year_hours": 4397}) == []
    assert _sun_at_edge_lines({}) == []  # a model file written before the count
