"""Tests for model/learn/train.py and dataset.py on a tiny room with known light transport."""

from __future__ import annotations

import numpy as np
import pytest

from ndfield.model.learn.dataset import TrainingSet, split_hours
from ndfield.model.learn.network import NetworkShape
from ndfield.model.learn.preprocess import FeatureRanges, LuminanceTransform
from ndfield.model.learn.train import Preset, predict_table, train_network
from tests.model.toy_room import toy_room as _toy_room

TINY = Preset(NetworkShape(32, 2, 16, 32), 25, 20_000, 2048, 512, 10, 25)


def _tables(data: TrainingSet, transform: LuminanceTransform):
    train, val = split_hours(len(data.conditions), 0.2, seed=0)
    avg = data.average_cdm2(train)
    ranges = FeatureRanges()

    def table(index):
        return data.feature_table(index, data.valid, avg, transform, ranges)

    return table(train), table(val), avg, val


def test_training_beats_the_per_pixel_mean_by_a_clear_margin():
    data = _toy_room()
    transform = LuminanceTransform(gamma=1.5)
    train_table, val_table, avg, val = _tables(data, transform)
    net, log = train_network(train_table, val_table, TINY, seed=0)
    pred = transform.inverse(predict_table(net, val_table))
    truth = data.lum_cdm2[val].reshape(len(val), -1)
    err_net = np.mean((np.log10(pred + 1) - np.log10(truth + 1)) ** 2)
    baseline = np.broadcast_to(avg.ravel(), truth.shape)
    err_mean = np.mean((np.log10(baseline + 1) - np.log10(truth + 1)) ** 2)
    assert err_net < 0.3 * err_mean, (err_net, err_mean, log.stopped_because)
    assert log.best_epoch >= 0 and len(log.val_loss) >= 1


def test_training_is_deterministic_for_a_seed():
    data = _toy_room(n_hours=12)
    transform = LuminanceTransform(gamma=1.5)
    train_table, val_table, _, _ = _tables(data, transform)
    short = Preset(NetworkShape(16, 1, 8, 16), 2, 4096, 1024, 512, 10, 5)
    a, _ = train_network(train_table, val_table, short, seed=3)
    b, _ = train_network(train_table, val_table, short, seed=3)
    np.testing.assert_array_equal(predict_table(a, val_table), predict_table(b, val_table))


def test_resume_from_checkpoint_continues_the_same_run(tmp_path):
    data = _toy_room(n_hours=12)
    transform = LuminanceTransform(gamma=1.5)
    train_table, val_table, _, _ = _tables(data, transform)
    full = Preset(NetworkShape(16, 1, 8, 16), 4, 4096, 1024, 512, 10, 10)
    half = Preset(NetworkShape(16, 1, 8, 16), 2, 4096, 1024, 512, 10, 10)
    reference, ref_log = train_network(train_table, val_table, full, seed=1)
    checkpoint = tmp_path / "ckpt.pt"
    train_network(train_table, val_table, half, seed=1, checkpoint_path=checkpoint)
    resumed, log = train_network(train_table, val_table, full, seed=1, checkpoint_path=checkpoint)
    assert len(log.val_loss) == 4
    np.testing.assert_allclose(log.val_loss, ref_log.val_loss, rtol=1e-5)
    np.testing.assert_allclose(
        predict_table(resumed, val_table), predict_table(reference, val_table), atol=1e-5
    )


def test_without_sun_branch():
    data = _toy_room(n_hours=10)
    transform = LuminanceTransform(gamma=1.5)
    train_table, val_table, _, _ = _tables(data, transform)
    short = Preset(NetworkShape(16, 1, 8, 16), 1, 2048, 1024, 512, 10, 5)
    net, _ = train_network(train_table, val_table, short, use_sun_branch=False)
    assert net.sun is None


def test_split_hours_rejects_one_capture():
    with pytest.raises(ValueError):
        split_hours(1)


def test_training_set_rejects_nan_targets():
    data = _toy_room(n_hours=3)
    data.lum_cdm2[0, 0, 0] = np.nan
    with pytest.raises(ValueError, match="lum_cdm2"):
        TrainingSet(
            data.conditions,
            data.lum_cdm2,
            data.skymap_cdm2,
            data.sunpatch_cdm2,
            data.valid,
            data.solid_angle_sr,
        )


def test_samples_outside_learn_are_never_trained_on():
    """A sun-disc-like spike in samples marked not to learn changes nothing."""
    import dataclasses

    data = _toy_room(n_hours=12)
    transform = LuminanceTransform(gamma=1.5)
    learn = np.ones(data.lum_cdm2.shape, dtype=bool)
    learn[::2, 2, 3] = False  # the disc crosses this pixel in every other capture
    spiked = dataclasses.replace(data, lum_cdm2=data.lum_cdm2.copy(), learn=learn)
    spiked.lum_cdm2[::2, 2, 3] = 1.6e9
    clean = dataclasses.replace(data, learn=learn)
    shape = Preset(NetworkShape(16, 1, 8, 16), 2, 4096, 1024, 512, 10, 5)
    nets, logs = [], []
    for case in (clean, spiked):
        train_table, val_table, avg, _ = _tables(case, transform)
        assert avg[2, 3] < 1e6  # the mean leaves the excluded samples out
        net, log = train_network(train_table, val_table, shape, seed=0)
        nets.append(predict_table(net, val_table))
        logs.append(log.val_loss)
    np.testing.assert_array_equal(nets[0], nets[1])
    assert logs[0] == logs[1]


def test_learn_mask_must_match_the_captures():
    import dataclasses

    data = _toy_room(n_hours=4)
    with pytest.raises(ValueError, match="learn"):
        dataclasses.replace(data, learn=np.ones((3, *data.valid.shape), dtype=bool))
