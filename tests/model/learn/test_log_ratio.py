"""Tests for the log-ratio target (model/learn/crude_base.py): the network corrects the crude."""

from __future__ import annotations

import dataclasses
from datetime import datetime, timedelta, timezone

import numpy as np
import pytest

from ndfield.geometry import equirect_solid_angles
from ndfield.model.inputs.conditions import HourConditions
from ndfield.model.inputs.hour_inputs import ModelInputs
from ndfield.model.inputs.hours import conditions_sky
from ndfield.model.inputs.room import RoomModel, Window
from ndfield.model.learn.crude.base import LogRatioTarget
from ndfield.model.learn.dataset import TrainingSet
from ndfield.model.learn.metrics import log10_errors
from ndfield.model.learn.model_file import TrainedModel
from ndfield.model.learn.network import NetworkShape
from ndfield.model.learn.predict import predict_arrays, predict_hours
from ndfield.model.learn.train import PRESETS, Preset
from ndfield.model.learn.workflow import TrainOptions, crude_base, train_model
from ndfield.synthetic.site import RoomRenderer

WIDTH = 16
CAMERA = (2.0, 2.0, 1.2)
#: the captures' room: glazing 0.5, walls 0.7; the crude model says 0.7 and 0.5
TRUE_ROOM = RoomModel(
    4.0, 5.0, 3.0, 180.0, windows=(Window("front", 0.5, 0.8, 3.0, 1.6, 0.5),), walls_reflectance=0.7
)
CRUDE_ROOM = dataclasses.replace(
    TRUE_ROOM, windows=(Window("front", 0.5, 0.8, 3.0, 1.6, 0.7),), walls_reflectance=0.5
)


def _hours(n: int, seed: int) -> HourConditions:
    rng = np.random.default_rng(seed)
    start = datetime(2026, 3, 1, 8, tzinfo=timezone.utc)
    times = [start + timedelta(hours=int(h)) for h in rng.integers(0, 2000, n)]
    return HourConditions(
        times,
        rng.uniform(10, 60, n),
        rng.uniform(120, 240, n),
        rng.uniform(0, 800, n),
        rng.uniform(30, 300, n),
    )


@pytest.fixture(autouse=True)
def tiny_preset(monkeypatch):
    monkeypatch.setitem(
        PRESETS, "tiny", Preset(NetworkShape(32, 2, 16, 32), 15, 20_000, 2048, 512, 10, 15)
    )


@pytest.fixture(scope="module")
def setting():
    inputs = ModelInputs(CRUDE_ROOM, CAMERA, WIDTH, CRUDE_ROOM.ground_reflectance)
    renderer = RoomRenderer(TRUE_ROOM, CAMERA, WIDTH, supersample=2, patch_m=0.5)
    hours = _hours(36, seed=1)
    truth = renderer.render(conditions_sky(hours, TRUE_ROOM.ground_reflectance)).lum_cdm2
    return inputs, hours, truth.astype(np.float32)


def _train_and_score(setting, target: str):
    inputs, hours, truth = setting
    train, test = np.arange(28), np.arange(28, 36)
    omega = equirect_solid_angles(WIDTH)
    sky, sun = inputs(hours.subset(train))
    valid = np.ones(omega.shape, dtype=bool)
    data = TrainingSet(hours.subset(train), truth[train], sky, sun, valid, omega)
    options = TrainOptions(width=WIDTH, preset="tiny", target=target)
    model, _ = train_model(data, inputs, options)
    sub = inputs.annotate(hours.subset(test))
    skymap, sunpatch = inputs(sub)
    base = crude_base(inputs)(sub)
    pred = predict_arrays(
        model, sub, skymap, sunpatch, sun_disc_cdm2=inputs.sun_disc(sub), crude_cdm2=base
    )
    crude_alone = base + inputs.sun_disc(sub)
    scores = log10_errors(pred, truth[test], omega)
    return model, scores, log10_errors(crude_alone, truth[test], omega)


def test_log_ratio_network_beats_the_wrong_crude_render(setting, tmp_path):
    model, net, crude = _train_and_score(setting, "log_ratio")
    assert crude["log10_mse"] > 0.005  # the crude model is wrong enough to need correcting
    assert net["log10_mse"] < 0.5 * crude["log10_mse"], (net, crude)
    assert model.target == "log_ratio" and model.info["target"] == "log_ratio"
    loaded = TrainedModel.load(model.save(tmp_path / "m.ndmodel"))
    assert loaded.target == "log_ratio" and loaded.ratio == model.ratio


def test_crude_base_without_the_disc_is_the_render_less_its_sun(setting):
    inputs, hours, _ = setting
    base = crude_base(inputs)(hours)
    full = crude_base(inputs).render.render(hours)
    assert base.shape == full.shape and np.all(base <= full + 1e-4)
    assert np.all(base >= 0) and (full - base).max() > 1e3  # some hour sees the disc


def test_log_ratio_model_needs_the_crude_render(setting, tmp_path):
    inputs, hours, truth = setting
    omega = equirect_solid_angles(WIDTH)
    sky, sun = inputs(hours)
    data = TrainingSet(hours, truth, sky, sun, np.ones(omega.shape, dtype=bool), omega)
    options = TrainOptions(width=WIDTH, preset="tiny", max_epochs=1, target="log_ratio")
    model, _ = train_model(data, inputs, options)
    sub = inputs.annotate(hours)
    with pytest.raises(ValueError, match="crude render"):
        predict_arrays(model, sub, sky, sun)
    base = crude_base(inputs)
    store = predict_hours(model, sub, inputs, tmp_path / "year", crude_base=base, chunk_hours=8)
    expected = predict_arrays(model, sub, sky, sun, crude_cdm2=base(sub))
    np.testing.assert_allclose(store.read(3), expected[3], rtol=1e-5)
    with pytest.raises(ValueError, match="unknown target"):
        train_model(data, inputs, dataclasses.replace(options, target="ratio"))


def test_ratio_target_round_trips_and_floors():
    t = LogRatioTarget()
    base = np.array([0.0, 0.5, 10.0, 1e4])
    lum = np.array([3.0, 0.2, 25.0, 2e3])
    back = t.apply(t.forward(lum, base), base)
    np.testing.assert_allclose(back, np.maximum(lum, 1.0), rtol=1e-5)


def _score_target(setting, target: str):
    """Train ``target``; score it and the crude render alone on the held-out hours."""
    inputs, hours, truth = setting
    train, test = np.arange(28), np.arange(28, 36)
    omega = equirect_solid_angles(WIDTH)
    sky, sun = inputs(hours.subset(train))
    data = TrainingSet(
        hours.subset(train), truth[train], sky, sun, np.ones(omega.shape, dtype=bool), omega
    )
    model, log = train_model(data, inputs, TrainOptions(width=WIDTH, preset="tiny", target=target))
    sub = inputs.annotate(hours.subset(test))
    skymap, sunpatch = inputs(sub)
    base = crude_base(inputs, model.path_gains)(sub)
    pred = predict_arrays(
        model, sub, skymap, sunpatch, sun_disc_cdm2=inputs.sun_disc(sub), crude_cdm2=base
    )
    crude_alone = crude_base(inputs)(sub) + inputs.sun_disc(sub)
    return (
        model,
        log,
        log10_errors(pred, truth[test], omega),
        log10_errors(crude_alone, truth[test], omega),
    )


def test_path_gains_correct_the_wrong_crude_model_without_a_network(setting, tmp_path):
    """Glazing 0.7 for 0.5 and walls 0.5 for 0.7: the fitted gains find the room, no network."""
    model, log, fitted, crude = _score_target(setting, "path_gains")
    assert model.net is None and model.target == "path_gains"
    assert fitted["log10_mse"] < 0.2 * crude["log10_mse"], (fitted, crude)
    window = setting[0].window.full_pixels()
    # the sky through the window: gain 0.5 / 0.7 for the glazing guessed too clear
    assert np.median(model.path_gains.gains["diffuse"][window]) == pytest.approx(0.71, abs=0.05)
    assert log.stopped_because == "fitted, no network"
    loaded = TrainedModel.load(model.save(tmp_path / "gains.ndmodel"))
    assert loaded.net is None and loaded.path_gains.ridge_h == model.path_gains.ridge_h
    for key, gains in model.path_gains.gains.items():
        np.testing.assert_array_equal(loaded.path_gains.gains[key], gains)


def _path_gains_on_every_hour(setting) -> TrainedModel:
    inputs, hours, truth = setting
    omega = equirect_solid_angles(WIDTH)
    sky, sun = inputs(hours)
    data = TrainingSet(hours, truth, sky, sun, np.ones(omega.shape, dtype=bool), omega)
    return train_model(data, inputs, TrainOptions(width=WIDTH, target="path_gains"))[0]


def test_path_gains_model_predicts_a_store_and_refuses_no_render(setting, tmp_path):
    inputs, hours, _ = setting
    model = _path_gains_on_every_hour(setting)
    sky, sun = inputs(hours)
    sub = inputs.annotate(hours)
    with pytest.raises(ValueError, match="crude render"):
        predict_arrays(model, sub, sky, sun)
    base = crude_base(inputs, model.path_gains)
    store = predict_hours(
        model, sub, inputs, tmp_path / "year", crude_base=base, sun_disc=inputs.sun_disc,
        chunk_hours=8,
    )  # fmt: skip
    expected = model.path_gains.apply(
        {**base.render.components(sub), "sun_disc": inputs.sun_disc(sub)}
    )
    np.testing.assert_allclose(store.read(5), expected[5], rtol=1e-5, atol=1e-3)
    with pytest.raises(ValueError, match="path gains"):
        dataclasses.replace(model, path_gains=None)


def test_a_network_on_the_path_gains_render_keeps_their_gain(setting):
    model, _, both, crude = _score_target(setting, "path_gains_net")
    assert model.net is not None and model.path_gains is not None
    assert both["log10_mse"] < 0.5 * crude["log10_mse"], (both, crude)


def test_a_store_is_rebuilt_when_the_crude_room_changes(setting, tmp_path):
    """Same model and hours, another crude room: no chunk of the old store is reused."""
    inputs, hours, _ = setting
    model = _path_gains_on_every_hour(setting)
    sub = inputs.annotate(hours)
    other = ModelInputs(TRUE_ROOM, CAMERA, WIDTH, TRUE_ROOM.ground_reflectance)
    for room_inputs in (inputs, other):
        base = crude_base(room_inputs, model.path_gains)
        store = predict_hours(
            model, sub, room_inputs, tmp_path / "year", crude_base=base,
            sun_disc=room_inputs.sun_disc, chunk_hours=8,
        )  # fmt: skip
    expected = model.path_gains.apply(
        {**crude_base(other).render.components(sub), "sun_disc": other.sun_disc(sub)}
    )
    np.testing.assert_allclose(store.read(2), expected[2], rtol=1e-5, atol=1e-3)
