"""Tests for model/learn/predict.py and model/learn/model_file.py."""

from __future__ import annotations

import numpy as np
import pytest

from ndfield.model.inputs.conditions import HourConditions
from ndfield.model.learn.coverage import TrainingCoverage
from ndfield.model.learn.dataset import build_feature_table, split_hours
from ndfield.model.learn.model_file import ModelFileError, TrainedModel
from ndfield.model.learn.network import NetworkShape
from ndfield.model.learn.predict import PredictionStore, predict_hours
from ndfield.model.learn.preprocess import FeatureRanges, LuminanceTransform
from ndfield.model.learn.train import Preset, predict_table, train_network
from tests.model.toy_room import toy_room


@pytest.fixture(scope="module")
def trained():
    data = toy_room(n_hours=20)
    transform = LuminanceTransform(gamma=1.5)
    ranges = FeatureRanges()
    train, val = split_hours(20, 0.2)
    avg = data.average_cdm2(train)

    def table(index):
        return data.feature_table(index, data.valid, avg, transform, ranges)

    net, _ = train_network(
        table(train), table(val), Preset(NetworkShape(16, 1, 8, 16), 2, 4096, 1024, 512, 10, 5)
    )
    sky = np.zeros(data.valid.shape, dtype=bool)
    sky[0, :] = True  # the top row sees the sky straight through a window
    model = TrainedModel(
        net=net,
        transform=transform,
        ranges=ranges,
        valid=data.valid,
        sky_pixels=sky,
        sky_transmittance=np.full(data.valid.shape, 0.6, dtype=np.float32),
        avg_cdm2=avg,
        coverage=TrainingCoverage.from_conditions(data.conditions.subset(train), ranges),
        info={"preset": "tiny"},
    )
    return data, model


def _inputs(data):
    def inputs(part: HourConditions):
        index = [data.conditions.times.index(t) for t in part.times]
        return data.skymap_cdm2[index], data.sunpatch_cdm2[index]

    return inputs


def test_model_file_round_trip(tmp_path, trained):
    data, model = trained
    path = model.save(tmp_path / "room.ndmodel")
    back = TrainedModel.load(path)
    table = _toy_table(data, model)
    np.testing.assert_array_equal(predict_table(back.net, table), predict_table(model.net, table))
    assert back.info == {"preset": "tiny"} and back.transform == model.transform


def test_unreadable_model_file_is_named(tmp_path):
    bad = tmp_path / "bad.ndmodel"
    bad.write_bytes(b"nope")
    with pytest.raises(ModelFileError, match="bad.ndmodel"):
        TrainedModel.load(bad)


def test_store_holds_every_hour_in_chunks(tmp_path, trained):
    data, model = trained
    store = predict_hours(model, data.conditions, _inputs(data), tmp_path / "pred", chunk_hours=7)
    assert len(store) == 20 and len(list((tmp_path / "pred" / "chunks").iterdir())) == 3
    again = PredictionStore(tmp_path / "pred")
    lum = again.read(5)
    assert lum.shape == data.valid.shape and lum.dtype == np.float32
    assert np.all(np.isfinite(lum)) and lum.min() >= 0
    # sky pixels come from the sky map times the transmittance, not the network
    np.testing.assert_allclose(lum[0], 0.6 * data.skymap_cdm2[5, 0], rtol=1e-6)


def test_interrupted_prediction_resumes(tmp_path, trained):
    data, model = trained
    out = tmp_path / "pred"
    predict_hours(model, data.conditions, _inputs(data), out, chunk_hours=7)
    first = (out / "chunks" / "lum_00000.npy").stat().st_mtime_ns
    (out / "chunks" / "lum_00002.npy").unlink()
    calls = []

    def counting(part):
        calls.append(len(part))
        return _inputs(data)(part)

    predict_hours(model, data.conditions, counting, out, chunk_hours=7)
    assert calls == [6]  # only the missing last chunk was recomputed
    assert (out / "chunks" / "lum_00000.npy").stat().st_mtime_ns == first


def test_hour_outside_training_is_flagged(tmp_path, trained):
    data, model = trained
    odd = HourConditions(
        [data.conditions.times[0]],
        np.array([85.0]),
        np.array([10.0]),
        np.array([1300.0]),
        np.array([650.0]),
    )

    def inputs(part):
        return data.skymap_cdm2[:1], data.sunpatch_cdm2[:1]

    store = predict_hours(model, odd, inputs, tmp_path / "odd")
    assert store.extrapolated.tolist() == [True]


def _toy_table(data, model):
    return build_feature_table(
        data.valid,
        data.conditions,
        data.skymap_cdm2,
        data.sunpatch_cdm2,
        model.avg_cdm2,
        data.solid_angle_sr,
        model.transform,
        model.ranges,
    )


def test_prediction_in_passes_equals_one_pass(trained, monkeypatch):
    import ndfield.model.learn.train as train_module

    data, model = trained
    table = _toy_table(data, model)
    whole = predict_table(model.net, table)
    monkeypatch.setattr(train_module, "ROWS_PER_PASS", 7)  # passes that cut hours apart
    np.testing.assert_allclose(predict_table(model.net, table, chunk=50), whole, atol=1e-6)


def test_bfloat16_prediction_is_close_to_float32(trained):
    data, model = trained
    table = _toy_table(data, model)
    exact = predict_table(model.net, table)
    rounded = predict_table(model.net, table, precision="bfloat16")
    assert rounded.dtype == np.float32 and np.all(np.isfinite(rounded))
    # 8 significant bits per product: a few 1e-3 of the network's [0, 1] output range
    assert np.abs(rounded - exact).max() < 2e-2
    assert not np.array_equal(rounded, exact)


def test_unknown_precision_is_refused(trained):
    data, model = trained
    with pytest.raises(ValueError, match="precision"):
        predict_table(model.net, _toy_table(data, model), precision="float8")


def test_sun_disc_is_added_to_the_prediction(trained):
    from ndfield.model.learn.predict import predict_arrays

    data, model = trained
    hours = data.conditions.subset(np.arange(3))
    sky, sun = data.skymap_cdm2[:3], data.sunpatch_cdm2[:3]
    plain = predict_arrays(model, hours, sky, sun)
    disc = np.zeros_like(plain)
    disc[1, 2, 3] = 4.0e7  # a disc seen through the window in hour 1
    with_disc = predict_arrays(model, hours, sky, sun, sun_disc_cdm2=disc)
    expected = plain + np.where(model.valid[None], disc, 0.0)
    np.testing.assert_allclose(with_disc, expected, rtol=1e-6)
    with pytest.raises(ValueError, match="sun disc"):
        predict_arrays(model, hours, sky, sun, sun_disc_cdm2=disc[:2])
